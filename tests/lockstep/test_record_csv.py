"""usv-gs simulate --record: the long-format time series, its rates, and reading it back."""
from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from usv_cli.main import main
from simulation.lockstep import simulate
from analysis.metrics import compute_metrics
from analysis.record_csv import (
    COLUMNS,
    KINDS,
    RecordError,
    read_record,
    record_ticks,
)
from groundstation.scenario import load_scenario

SC = Path(__file__).resolve().parents[2] / "config" / "scenarios"


@pytest.fixture(scope="module")
def crossing():
    sc = load_scenario(SC / "crossing_vessel.yaml")
    return sc, simulate(sc)


@pytest.mark.parametrize("rate_hz, expected_rows", [(None, 1501), (10.0, 1501), (2.0, 301), (0.5, 76), (100.0, 3001)])
def test_rows_at_the_gs_tick_or_the_given_rate(crossing, rate_hz, expected_rows):
    _, rec = crossing      # 150 s at the 20 Hz node tick, ground station at 10 Hz
    assert len(record_ticks(rec, rate_hz)) == expected_rows


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf])
def test_a_bad_rate_is_refused(crossing, bad):
    with pytest.raises(RecordError):
        record_ticks(crossing[1], bad)


def test_the_csv_has_the_columns_kinds_and_values(crossing, tmp_path):
    _, rec = crossing
    out = tmp_path / "r.csv"
    assert main(["simulate", str(SC / "crossing_vessel.yaml"), "--record", str(out), "--record-rate", "1", "-q"]) == 0
    with open(out, newline="") as fh:
        rows = list(csv.reader(fh))
    assert tuple(rows[0]) == COLUMNS
    kinds = {r[1] for r in rows[1:]}
    assert kinds == set(KINDS)
    per_tick = 3 * 3 + 1 + 1          # hull, leader, structure per vessel; reference; one obstacle
    assert len(rows) - 1 == 151 * per_tick
    # the reference's id is 0; the obstacle moves at its declared velocity
    at_10 = [r for r in rows[1:] if r[0] == "10.000"]
    ob = next(r for r in at_10 if r[1] == "obstacle")
    assert (float(ob[3]), float(ob[4]), float(ob[6])) == pytest.approx((40.0, 20.0, 1.0))
    assert next(r for r in at_10 if r[1] == "reference")[2] == "0"
    hull0 = next(r for r in at_10 if r[1] == "hull" and r[2] == "0")
    k = round(10.0 / (rec.t_s[1] - rec.t_s[0]))
    np.testing.assert_allclose([float(hull0[3]), float(hull0[4])], rec.hull_xy[k, 0], atol=1e-4)
    assert -math.pi <= float(hull0[5]) <= math.pi


def test_read_back_gives_the_same_metrics_of_geometry(crossing, tmp_path):
    sc, rec = crossing
    out = tmp_path / "r.csv"
    assert main(["simulate", str(SC / "crossing_vessel.yaml"), "--record", str(out), "-q"]) == 0
    back = read_record(out, sc)
    m0, m1 = compute_metrics(rec), compute_metrics(back)
    assert m1["min_separation_m"] == pytest.approx(m0["min_separation_m"], abs=1e-3)
    assert m1["min_obstacle_clearance_m"] == pytest.approx(m0["min_obstacle_clearance_m"], abs=1e-3)
    assert m1["final_distances_m"] == pytest.approx(m0["final_distances_m"], abs=1e-3)


def test_a_csv_of_another_scenario_is_refused(tmp_path):
    out = tmp_path / "r.csv"
    assert main(["simulate", str(SC / "crossing_vessel.yaml"), "--record", str(out), "--record-rate", "0.2", "-q"]) == 0
    with pytest.raises(RecordError):
        read_record(out, load_scenario(SC / "four_square.yaml"))
    bad = tmp_path / "bad.csv"
    bad.write_text("t,kind\n")
    with pytest.raises(RecordError):
        read_record(bad, load_scenario(SC / "crossing_vessel.yaml"))


def test_plot_reads_the_csv_back(tmp_path):
    pytest.importorskip("matplotlib")
    out = tmp_path / "r.csv"
    assert main(["simulate", str(SC / "crossing_vessel.yaml"), "--record", str(out), "--record-rate", "2", "-q"]) == 0
    assert main(["plot", str(out), "--out", str(tmp_path / "fig")]) == 2          # needs --scenario
    assert main(["plot", str(out), "--scenario", str(SC / "crossing_vessel.yaml"), "--out", str(tmp_path / "fig")]) == 0
    assert (tmp_path / "fig" / "crossing_vessel_trajectories.png").stat().st_size > 10000
