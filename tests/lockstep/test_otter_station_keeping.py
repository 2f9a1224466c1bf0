"""Issue 10's otter acceptance in the lockstep: paper 4.6 with Otter hulls and a 0.4 m/s current onto the
obstacle (config/scenarios/obstacle_current_otter.yaml).  After the goal each hull must hold its point
against the current (the steady window of the metric is almost all station keeping)."""
import pytest

from simulation.lockstep import simulate
from analysis.metrics import compute_metrics
from groundstation.scenario import load_scenario
from tests.helpers.scenario import SC


@pytest.fixture(scope="module")
def metrics():
    return compute_metrics(simulate(load_scenario(SC / "obstacle_current_otter.yaml")))


def test_goal_reached_clear_of_the_obstacle(metrics):
    assert metrics["reached_goal"] is True
    assert metrics["min_obstacle_clearance_m"] >= 1.0


def test_formation_counts_as_formed_and_holds_station_in_the_current(metrics):
    assert metrics["time_to_form_s"] is not None
    rms = metrics["tracking_error_m"]["rms"]
    assert rms is not None and rms <= 0.15
    assert metrics["min_separation_m"] >= 2.5


def test_station_keeping_does_not_saturate_at_rest(metrics):
    # the limit cycle this replaces had 69 % of the commands saturated
    assert metrics["commands_saturated_fraction"] <= 0.25
