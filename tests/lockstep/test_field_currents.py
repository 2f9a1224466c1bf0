"""The formation in a current (lockstep): every direction, random starts.

The full acceptance sweep (8 directions x 20 starts, both hulls) is
benchmarks/field_sweep.py; this keeps a slice of it as a test.
"""
import math

import pytest

from analysis.sweep import Job, run_jobs

SC = "config/scenarios/three_line.yaml"


def _current(mag: float, deg: float) -> dict:
    a = math.radians(deg)
    return {"hull": {"current_north_m_s": mag * math.cos(a), "current_east_m_s": mag * math.sin(a)}}


def test_half_a_metre_per_second_from_eight_directions():
    jobs = [Job(SC, seed, overrides=_current(0.5, 45.0 * k), tag=(k, seed)) for k in range(8) for seed in (0, 1)]
    for m in run_jobs(jobs):
        assert m["time_to_form_s"] is not None, m["tag"]
        assert m["min_separation_m"] >= 2.5, m["tag"]
        rms = m["tracking_error_m"]["rms"]
        assert rms is not None and rms <= 0.1, (m["tag"], m["time_to_form_s"], rms)   # None: formed too late


def test_without_the_drift_estimate_a_current_leaves_the_trail():
    """The estimate is what removes the trail: off, the hull trails by current / K_rho."""
    over = _current(0.5, 180.0)
    on, off = run_jobs([Job(SC, 0, overrides=over), Job(SC, 0, overrides={**over, "drift": {"enabled": False}})])
    assert on["tracking_error_m"]["rms"] < 0.05
    assert off["tracking_error_m"]["rms"] == pytest.approx(0.5 / 0.8, abs=0.05)


def test_sweep_in_parallel_equals_serial():
    jobs = [Job(SC, s, overrides=_current(0.3, 90.0)) for s in (2, 3)]
    strip = ("wall_time_s", "realtime_factor")
    a = [{k: v for k, v in m.items() if k not in strip} for m in run_jobs(jobs, 1)]
    b = [{k: v for k, v in m.items() if k not in strip} for m in run_jobs(jobs, 2)]
    assert a == b
