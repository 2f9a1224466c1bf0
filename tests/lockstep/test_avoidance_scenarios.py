"""Section 4.6 and beyond: the formation as one vessel around obstacles (lockstep)."""

import pytest

from simulation.lockstep import simulate
from analysis.metrics import compute_metrics
from groundstation.scenario import load_scenario
from tests.helpers.scenario import SC, write_scenario


def metrics(name, setting=None):
    return compute_metrics(simulate(load_scenario(SC / f"{name}.yaml", setting)))


def test_obstacle_avoidance_meets_the_paper_bars():
    m = metrics("obstacle_avoidance")
    assert m["reached_goal"] and m["time_to_goal_s"] <= 150.0
    assert m["min_obstacle_clearance_m"] >= 1.0
    assert m["avoidance_formation_error_m"]["max"] <= 0.7
    assert m["min_separation_m"] >= 2.5


@pytest.mark.parametrize("name", ["obstacle_field", "crossing_vessel", "u_trap"])
def test_harder_fields_reach_the_goal_safely(name):
    m = metrics(name)
    assert m["reached_goal"], m["reason"]
    assert m["min_obstacle_clearance_m"] >= 1.0
    assert m["min_separation_m"] >= 2.5


def test_unreachable_goal_is_reported_within_60s(tmp_path):
    p = write_scenario(tmp_path / "inside.yaml", SC / "obstacle_avoidance.yaml", duration_s=60,
                       **{"path.goal": [20, 20]})
    m = compute_metrics(simulate(load_scenario(p)))
    assert m["status"] == "unreachable" and m["reason"]
    assert m["reached_goal"] is False
