"""COLREGs compliance judged from the --record CSV alone, by a judge with geometry of its own.

Nothing here uses the planner's classification or its state: the run is recorded with
``usv-gs simulate --record`` and judged by analysis/encounter_judge.py (the csv module, the
tracks, textbook numbers), the same judge benchmarks/planner_figures.py prints the verdicts of.
"""
from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from analysis.encounter_judge import goal, judge, radii, read_csv
from usv_cli.main import main

SC = Path(__file__).resolve().parents[2] / "config" / "scenarios"


def record(tmp_path, scenario: Path, name="run.csv") -> dict:
    out = tmp_path / name
    assert main(["simulate", str(scenario), "--record", str(out), "-q"]) == 0
    return read_csv(out)


CASES = [
    ("colregs_head_on", ["head_on"]),
    ("colregs_crossing_starboard", ["give_way"]),
    ("colregs_crossing_port", ["stand_on"]),
    ("colregs_overtaking", ["overtaking"]),
    ("colregs_all", ["head_on", "give_way", "stand_on", "overtaking"]),
]


@pytest.mark.parametrize("name, expected", CASES)
def test_encounters_comply_with_the_rules_of_the_road(tmp_path, name, expected):
    sc = SC / f"{name}.yaml"
    rows = record(tmp_path, sc)
    for k, (want, r) in enumerate(zip(expected, radii(sc))):
        situation, ok, why = judge(rows, k, r, goal(sc))
        assert situation == want, f"boat {k}: the tracks show {situation}, the scenario means {want}"
        assert ok, f"boat {k} ({situation}): {why}"


@pytest.mark.parametrize("name, flaw", [
    ("colregs_head_on", "passed starboard to starboard"),
    ("colregs_crossing_port", "altered to port"),
])
def test_the_judge_flags_the_planner_without_the_rules(tmp_path, name, flaw):
    doc = yaml.safe_load((SC / f"{name}.yaml").read_text())
    doc.setdefault("params", {})["colregs"] = {"enabled": False}
    sc = tmp_path / f"{name}.yaml"
    sc.write_text(yaml.safe_dump(doc))
    rows = record(tmp_path, sc)
    situation, ok, why = judge(rows, 0, radii(sc)[0], goal(sc))
    assert not ok and flaw in why, (situation, why)


@pytest.mark.parametrize("boat, expected", [
    ({"x_m": 110, "y_m": -4, "radius_m": 2.0, "vx_m_s": -1.5, "vy_m_s": 0.0}, "head_on"),    # faster, to port
    ({"x_m": 80, "y_m": 40, "radius_m": 2.0, "vx_m_s": -0.5, "vy_m_s": -0.8}, "give_way"),   # oblique, closing
    ({"x_m": 80, "y_m": -40, "radius_m": 2.0, "vx_m_s": -0.5, "vy_m_s": 0.8}, "stand_on"),   # oblique, closing
    ({"x_m": 55, "y_m": -55, "radius_m": 2.0, "vx_m_s": 0.0, "vy_m_s": 1.5}, "stand_on"),    # fast crossing
    ({"x_m": 20, "y_m": -1, "radius_m": 2.0, "vx_m_s": 0.8, "vy_m_s": 0.0}, "overtaking"),  # then it reaches the goal
])
def test_variants_of_the_encounters_comply(tmp_path, boat, expected):
    doc = yaml.safe_load((SC / "colregs_head_on.yaml").read_text())
    doc["obstacles"] = [boat]
    sc = tmp_path / "variant.yaml"
    sc.write_text(yaml.safe_dump(doc))
    situation, ok, why = judge(record(tmp_path, sc), 0, boat["radius_m"], goal(sc))
    assert situation == expected and ok, (situation, why)
