"""Figures without a run: the DWA comparison's PNG from given paths, the heading marker's direction."""
from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from analysis.plots import _heading_marker, plot_dwa_compare
from tests.helpers.figures import check_pngs, needs_matplotlib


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


