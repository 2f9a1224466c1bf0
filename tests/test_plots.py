"""Figures of a run: every PNG written and valid; a clear error without matplotlib."""
from __future__ import annotations

import dataclasses
import importlib.util
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose

from simulation.lockstep import RunRecord, simulate
from analysis.plots import PlotUnavailable, _heading_marker, plot_dwa_compare, plot_dwa_runs, plot_run
from groundstation.scenario import load_scenario

needs_matplotlib = pytest.mark.skipif(importlib.util.find_spec("matplotlib") is None,
                                      reason="matplotlib not installed (the test extra has it)")

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "config" / "scenarios"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
MIN_PNG_BYTES = 10_000   # a blank 1000 x 500 figure is a few kB; a drawn one is tens of kB
RUN_FIGURES = ("trajectories", "neighbour_distances", "reference_distances")


def short_run(tmp_path: Path, name: str, duration_s: float) -> RunRecord:
    """A lockstep run of a shipped scenario, cut to duration_s (its schedule kept if it fits)."""
    raw = yaml.safe_load((SCENARIOS / f"{name}.yaml").read_text())
    raw["duration_s"] = duration_s
    p = tmp_path / f"{name}.yaml"
    p.write_text(yaml.safe_dump(raw))
    return simulate(load_scenario(p))


def png_size(path: Path) -> tuple[int, int]:
    """Width and height (px) from a PNG's IHDR chunk, after checking the signature."""
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC, f"{path.name} is not a PNG"
    assert data[12:16] == b"IHDR"
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def check_pngs(paths: list[Path], expected: list[Path]) -> None:
    assert paths == expected
    for p in paths:
        assert p.is_file(), p
        w, h = png_size(p)
        assert w >= 400 and h >= 300, (p.name, w, h)
        assert p.stat().st_size > MIN_PNG_BYTES, (p.name, p.stat().st_size)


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


@needs_matplotlib
def test_dwa_compare_writes_a_png(tmp_path):
    s = np.linspace(0.0, 1.0, 50)[:, None]
    paths = {"original": s * [[20.0, 10.0]], "improved": s * [[50.0, 50.0]] + np.sin(np.pi * s) * [[0.0, 8.0]]}
    obstacles = np.array([[12.0, 10.0, 2.0, 0.0, 0.0], [30.0, 26.0, 2.5, 0.0, 0.0]])
    out = plot_dwa_compare(paths, obstacles, tmp_path / "sub" / "dwa.png", start_xy=(0.0, 0.0),
                           goal_xy=(50.0, 50.0), body_radius_m=1.0, notes={"original": "stopped"})
    check_pngs([out], [tmp_path / "sub" / "dwa.png"])


@pytest.mark.parametrize("yaw_rad, tip_east_north", [
    (0.0, (0.0, 1.0)),               # heading north: the tip points up
    (math.pi / 2, (1.0, 0.0)),       # east: right
    (math.pi, (0.0, -1.0)),          # south: down
    (-math.pi / 2, (-1.0, 0.0)),     # west: left
])
def test_heading_marker_points_along_heading_north_up(yaw_rad, tip_east_north):
    assert_allclose(_heading_marker(yaw_rad)[0], tip_east_north, atol=1e-12)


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


def test_importing_plots_does_not_import_matplotlib():
    code = "import sys, analysis.plots; sys.exit('matplotlib' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], cwd=ROOT, timeout=60).returncode == 0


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
