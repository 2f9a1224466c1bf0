"""Issue 14 in the lockstep: the passages run whole, with the formation reshaping (and without)."""
from __future__ import annotations

import math

import pytest

from simulation.lockstep import simulate
from analysis.metrics import compute_metrics
from groundstation.scenario import load_scenario
from tests.helpers.scenario import SC, write_scenario


@pytest.mark.parametrize("name", ["passage_wall_gap", "passage_column", "passage_block12"])
def test_passages_within_1_5_the_straight_line_time_and_safe(name):
    sc = load_scenario(SC / f"{name}.yaml")
    m = compute_metrics(simulate(sc))
    straight_s = math.dist(sc.path.start_xy, sc.path.goal_xy) / sc.params.dwa.v_max_m_s
    assert m["reached_goal"], m["reason"]
    assert m["time_to_goal_s"] <= 1.5 * straight_s
    assert m["min_obstacle_clearance_m"] >= 1.0
    assert m["min_separation_m"] >= 2.5
    # it reshaped for the passage and restored afterwards, each decision recorded
    shaped = [d for d in m["decisions"] if "reshaped" in d]
    assert shaped and "restored" in m["decisions"][-1]


def test_without_adapt_the_pentagon_goes_around_the_wall(tmp_path):
    p = write_scenario(tmp_path / "no_adapt.yaml", SC / "passage_wall_gap.yaml", remove=["formation.adapt"])
    m = compute_metrics(simulate(load_scenario(p)))
    assert not any("reshaped" in d for d in m["decisions"])
    assert m["time_to_goal_s"] is None or m["time_to_goal_s"] > 1.5 * 100.0 / 1.5
