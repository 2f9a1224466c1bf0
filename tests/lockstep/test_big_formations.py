"""A twelve-vessel block past two obstacles, the whole mission in the lockstep."""
from analysis.metrics import compute_metrics
from groundstation.scenario import load_scenario
from simulation.lockstep import simulate
from tests.helpers.scenario import SC


def test_a_twelve_vessel_block_reaches_the_goal_past_two_obstacles():
    m = compute_metrics(simulate(load_scenario(SC / "block12_two_obstacles.yaml")))
    assert m["reached_goal"], m["reason"]
    assert m["min_obstacle_clearance_m"] >= 1.0 and m["min_separation_m"] >= 2.5
