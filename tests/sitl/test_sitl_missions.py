"""SITL: the ground station, onboard processes and simulated vessels as separate OS
processes on 127.0.0.1 (ports chosen by the OS), judged from the tlog by the same
metrics as the lockstep run of the same mission.

Agreement tolerances with the lockstep run (stated here, reported in the issue note):
time to form within 15 s, steady formation error (max) within 0.15 m of the lockstep's,
final neighbour distances within 0.1 m of each other.
"""
from pathlib import Path

import numpy as np

from simulation.lockstep import simulate
from analysis.metrics import compute_metrics
from groundstation.scenario import load_scenario
from tests.helpers.scenario import SC, write_scenario
from tests.helpers.sitl import assert_no_orphans, run_sitl


def compressed(tmp_path: Path, name: str, **overrides: object) -> Path:
    """A shipped scenario, shortened, under its own name in tmp_path."""
    return write_scenario(tmp_path / f"{name}.yaml", SC / f"{name}.yaml", **overrides)


def check_against_lockstep(path: Path, m: dict) -> None:
    ls = compute_metrics(simulate(load_scenario(path)))
    why = f"SITL {m} vs lockstep {ls}"
    assert m["time_to_form_s"] is not None and abs(m["time_to_form_s"] - ls["time_to_form_s"]) <= 15.0, why
    assert abs(m["formation_error_m"]["max"] - ls["formation_error_m"]["max"]) <= 0.15, why
    np.testing.assert_allclose(sorted(m["final_distances_m"].values()), sorted(ls["final_distances_m"].values()),
                               atol=0.1, err_msg=why)


def test_three_line_over_mavlink(tmp_path):
    path = compressed(tmp_path, "three_line", duration_s=120)
    code, m, pids = run_sitl(path, tmp_path / "run", speedup=5.0)
    assert_no_orphans(pids)
    assert code == 0 and m is not None
    assert m["min_separation_m"] >= 2.5
    assert m["formation_error_m"]["max"] is not None and m["formation_error_m"]["max"] <= 0.2
    check_against_lockstep(path, m)
    assert (tmp_path / "run" / "mission.tlog").stat().st_size > 0


def test_shape_change_over_mavlink(tmp_path):
    path = compressed(tmp_path, "shape_change", duration_s=230, **{"schedule.0.t_s": 110, "schedule.1.t_s": 170})
    code, m, pids = run_sitl(path, tmp_path / "run", speedup=5.0)
    assert_no_orphans(pids)
    assert code == 0 and m is not None
    assert m["min_separation_m"] >= 2.5, m
    assert m["formation_error_m"]["max"] is not None and m["formation_error_m"]["max"] <= 0.2, m
    assert len(m["settle_times_s"]) == 2 and all(s is not None and s <= 60 for s in m["settle_times_s"]), m
    check_against_lockstep(path, m)


def test_obstacle_avoidance_over_mavlink(tmp_path):
    path = SC / "obstacle_avoidance.yaml"
    code, m, pids = run_sitl(path, tmp_path / "run", speedup=5.0)
    assert_no_orphans(pids)
    assert code == 0 and m is not None
    assert m["reached_goal"] and m["min_obstacle_clearance_m"] >= 1.0 and m["min_separation_m"] >= 2.5
    assert m["formation_error_m"]["max"] is not None and m["formation_error_m"]["max"] <= 0.2
    ls = compute_metrics(simulate(load_scenario(path)))
    assert abs(m["time_to_goal_s"] - ls["time_to_goal_s"]) <= 5.0
    assert abs(m["min_obstacle_clearance_m"] - ls["min_obstacle_clearance_m"]) <= 0.5
