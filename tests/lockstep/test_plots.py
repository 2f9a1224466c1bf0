"""Figures of whole runs (lockstep and the DWA comparison): every PNG written and valid; a clear error without
matplotlib."""
from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

from simulation.lockstep import RunRecord, simulate
from analysis.plots import PlotUnavailable, plot_dwa_compare, plot_dwa_runs, plot_run
from groundstation.scenario import load_scenario
from tests.helpers.figures import check_pngs, needs_matplotlib
from tests.helpers.scenario import SC, write_scenario

RUN_FIGURES = ("trajectories", "neighbour_distances", "reference_distances")


def short_run(tmp_path: Path, name: str, duration_s: float) -> RunRecord:
    """A lockstep run of a shipped scenario, cut to duration_s (its schedule kept if it fits)."""
    return simulate(load_scenario(write_scenario(tmp_path / f"{name}.yaml", SC / f"{name}.yaml",
                                                 duration_s=duration_s)))


@needs_matplotlib
@pytest.mark.parametrize("name, duration_s, extra", [
    ("obstacle_avoidance", 40.0, ("obstacle_distances",)),   # static obstacle
    ("crossing_vessel", 40.0, ("obstacle_distances",)),      # moving obstacle (start, closest, end)
    ("obstacle_field", 30.0, ("obstacle_distances",)),       # many obstacles: the nearest per hull
    ("shape_change", 215.0, ()),                              # a shape switch at 200 s
])
def test_plot_run_writes_every_figure(tmp_path, name, duration_s, extra):
    rec = short_run(tmp_path, name, duration_s)
    out = tmp_path / "figs"
    paths = plot_run(rec, out, prefix=f"{name}_")
    check_pngs(paths, [out / f"{name}_{f}.png" for f in RUN_FIGURES + extra])


@needs_matplotlib
def test_single_vessel_has_no_neighbour_figure(tmp_path):
    rec = short_run(tmp_path, "line_tracking", 20.0)
    assert rec.hull_xy.shape[1] == 1
    paths = plot_run(rec, tmp_path)
    check_pngs(paths, [tmp_path / "trajectories.png", tmp_path / "reference_distances.png"])


def test_without_matplotlib_plotting_raises_plot_unavailable(tmp_path, monkeypatch):
    rec = short_run(tmp_path, "line_tracking", 2.0)
    # a None entry in sys.modules makes the import raise ImportError, as when not installed
    for mod in ("matplotlib", "matplotlib.figure", "matplotlib.backends", "matplotlib.backends.backend_agg"):
        monkeypatch.setitem(sys.modules, mod, None)
    with pytest.raises(PlotUnavailable, match=r"pip install 'usv-formation\[plot\]'") as err:
        plot_run(rec, tmp_path / "none")
    assert isinstance(err.value, RuntimeError)
    with pytest.raises(PlotUnavailable):
        plot_dwa_compare({}, np.zeros((0, 5)), tmp_path / "none" / "dwa.png")
    assert not (tmp_path / "none").exists()


@needs_matplotlib
def test_gaps_as_in_a_tlog_record_are_drawn_without_warnings(tmp_path):
    # record_from_tlog leaves NaN before a vessel's first state and an unknown version before the first shape
    rec = short_run(tmp_path, "obstacle_avoidance", 20.0)
    rec.hull_xy[:10, 0] = np.nan
    rec.hull_yaw[:10, 0] = np.nan
    rec.ref_xy[:5] = np.nan
    rec.shape_version[:5] = -1
    paths = plot_run(rec, tmp_path / "gaps")
    assert len(paths) == 4


@needs_matplotlib
def test_dwa_runs_of_the_comparison_are_drawn(tmp_path):
    from planner.dwa import DwaParams
    from simulation.dwa_compare import CompareScenario, paper_like_scenario
    from simulation.dwa_compare import simulate as rollout

    base = paper_like_scenario()
    sc = CompareScenario(base.name, base.start, base.goal_xy, base.obstacles, time_limit_s=20.0)
    runs = {e: rollout(sc, dataclasses.replace(DwaParams(), evaluation=e)) for e in ("original", "improved")}
    assert all(r.path_xy.shape[1] == 2 and len(r.path_xy) > 1 for r in runs.values())
    out = plot_dwa_runs(runs, sc, tmp_path / "dwa_compare.png")
    check_pngs([out], [tmp_path / "dwa_compare.png"])
