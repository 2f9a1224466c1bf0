"""The run summary (analysis.report): a sweep's worst case over its seeds, and the lines a person reads."""
from __future__ import annotations

from typing import Any

import pytest

from analysis.report import aggregate, format_value, summary_lines


def run(seed: int, **over: Any) -> dict[str, Any]:
    m: dict[str, Any] = {
        "scenario": "three_line", "setting": "default", "seed": seed, "vessels": 3, "duration_s": 120.0,
        "wall_time_s": 2.0, "realtime_factor": 60.0, "time_to_form_s": 30.0, "time_to_goal_s": 90.0,
        "min_separation_m": 6.0, "min_obstacle_clearance_m": None, "commands_saturated_fraction": 0.1,
        "reference_distance_error_m": 0.2, "reference_path_length_m": 100.0,
        "formation_error_m": {"max": 0.05, "rms": 0.02}, "tracking_error_m": {"max": 0.03, "rms": 0.01},
        "avoidance_formation_error_m": None, "reached_goal": True, "settle_times_s": [4.0],
        "final_distances_m": {"0-1": 7.07},
    }
    m.update(over)
    return m


@pytest.mark.parametrize("value, unit, nd, expect", [
    (None, "m", 3, "n/a"),
    (True, "", 3, "yes"),
    (False, "", 3, "no"),
    (1.23456, "m", 2, "1.23 m"),
    (0.5, "", 1, "0.5"),
    (7, "s", 3, "7 s"),
])
def test_format_value(value: Any, unit: str, nd: int, expect: str) -> None:
    assert format_value(value, unit, nd) == expect


def test_aggregate_takes_each_metric_at_its_worst_and_names_the_worst_separation_seed() -> None:
    runs = [run(0), run(1, min_separation_m=4.5, time_to_form_s=41.0, realtime_factor=20.0,
                        formation_error_m={"max": 0.09, "rms": 0.01}, settle_times_s=[6.0]),
            run(2, commands_saturated_fraction=0.3, reached_goal=False)]
    agg = aggregate(runs)
    assert agg["seeds"] == [0, 1, 2]
    assert agg["min_separation_m"] == 4.5 and agg["worst_separation_seed"] == 1
    assert agg["time_to_form_s"] == 41.0 and agg["realtime_factor"] == 20.0
    assert agg["commands_saturated_fraction"] == 0.3
    assert agg["formation_error_m"] == {"max": 0.09, "rms": 0.02}
    assert agg["reached_goal"] is False
    assert agg["settle_times_s_max"] == 6.0
    assert agg["min_obstacle_clearance_m"] is None        # no seed had an obstacle
    assert agg["runs"] == runs


def test_aggregate_has_no_time_to_form_when_one_seed_never_formed() -> None:
    assert aggregate([run(0), run(1, time_to_form_s=None)])["time_to_form_s"] is None


def test_summary_of_one_run_and_of_a_sweep() -> None:
    one = summary_lines(run(0))
    assert one[0] == "three_line (default setting, seed 0): 3 vessels, 120.0 s simulated in 2.00 s, realtime x60"
    assert "  min separation     6.00 m" in one
    assert "  reached goal       yes  after 90.0 s" in one
    assert "  final distances    0-1: 7.07 m" in one
    assert one[-1] == "  saturated commands 10.0 %"
    sweep = summary_lines(aggregate([run(0), run(1, min_separation_m=4.5)]))
    assert sweep[0] == ("three_line (default setting, seeds 0-1, worst case): 3 vessels, 120.0 s simulated, "
                        "slowest realtime x60")
    assert "  min separation     4.50 m  (worst seed 1)" in sweep
    assert "  settle after changes (worst) 4.0 s" in sweep
