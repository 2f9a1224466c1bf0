"""Paper-style figures of a run (matplotlib, the optional ``plot`` extra).

Fleet frame: x north, y east (m).  Every map is drawn north up and east
right, so the horizontal axis is y (east) and the vertical axis is x
(north), with equal aspect.  Headings are clockwise from north.

matplotlib is imported inside the functions and drawn through its Agg canvas
on a plain ``Figure`` (no pyplot, no global backend switch), so importing this
module never needs matplotlib; without it the functions raise PlotUnavailable.

- ``plot_run(rec, out_dir, prefix)``: trajectories, neighbour distances,
  reference distances and (with obstacles) obstacle distances of one
  RunRecord, from the lockstep simulator or a tlog (paper Figures 7-22).
- ``plot_dwa_compare(paths, obstacles, out_path, ...)``: the paths of the
  original and the improved DWA evaluation around the obstacles (Figure 19);
  ``plot_dwa_runs(runs, scenario, out_path)`` draws it from
  simulation.dwa_compare's rollouts (``CompareReport.single``).
"""
from __future__ import annotations

import logging
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np

from simulation.lockstep import RunRecord
from analysis.metrics import design_distances
from groundstation.reference import GoalPath, WaypointPath
from usv_common.errors import UsvError

if TYPE_CHECKING:
    from simulation.dwa_compare import CompareScenario, RunMetrics

logger = logging.getLogger(__name__)

INSTALL_HINT = "install the plot extra: pip install 'usv-formation[plot]'"
MARKER_EVERY_S = 20.0      # vessel markers on the trajectory map (paper: a few per run)
DPI = 120
MAP_MAX_IN = (7.0, 12.0)   # largest map axes (width, height); the map follows the data's aspect
MAP_MIN_IN = 3.5           # smallest side of a map's axes
SERIES_SIZE_IN = (10.0, 6.5)
LEGEND_RIGHT = MappingProxyType({"loc": "upper left", "bbox_to_anchor": (1.01, 1.0), "borderaxespad": 0.0,
                                 "fontsize": 8})   # outside the axes, so it never hides data
# a slender triangle pointing up (+north in plot coordinates), rotated per marker to the heading
HEADING_MARKER = np.array([[0.0, 1.0], [-0.55, -0.7], [0.0, -0.35], [0.55, -0.7], [0.0, 1.0]])
HEADING_MARKER.setflags(write=False)


class PlotUnavailable(UsvError, RuntimeError):
    """matplotlib is not installed (the ``plot`` extra)."""


def _matplotlib() -> tuple[Any, Any]:
    """(Figure, FigureCanvasAgg), or PlotUnavailable."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as exc:
        raise PlotUnavailable(f"plotting needs matplotlib ({exc}); {INSTALL_HINT}") from exc
    return Figure, FigureCanvasAgg


def _new_figure(size_in: tuple[float, float]) -> Any:
    Figure, FigureCanvasAgg = _matplotlib()
    fig = Figure(figsize=size_in, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Any, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    logger.info("wrote %s", path)
    return path


def _colours(n: int) -> list[Any]:
    from matplotlib import colormaps
    cmap = colormaps["tab10" if n <= 10 else "tab20"]
    return [cmap(k % cmap.N) for k in range(n)]


def _setting(rec: RunRecord) -> str:
    sc = rec.scenario
    return f"{sc.name} ({sc.setting} setting, seed {rec.seed})"


def _ne(xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Plot coordinates (east, north) of fleet-frame points (..., 2) = (x north, y east)."""
    return xy[..., 1], xy[..., 0]


def _heading_marker(yaw_rad: float) -> np.ndarray:
    """HEADING_MARKER turned to a heading clockwise from north, in (east, north) coordinates."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    m = HEADING_MARKER
    return np.column_stack((m[:, 0] * c + m[:, 1] * s, -m[:, 0] * s + m[:, 1] * c))


def _marker_ticks(t_s: np.ndarray, every_s: float) -> np.ndarray:
    """Indices of the first sample at or after each multiple of every_s, and the last sample."""
    if t_s.size == 0:
        return np.zeros(0, dtype=int)
    marks = np.arange(t_s[0], t_s[-1] + 1e-9, every_s)
    idx = np.unique(np.clip(np.searchsorted(t_s, marks - 1e-9), 0, t_s.size - 1))
    # the final pose too, unless a regular marker is already close to it
    if t_s[-1] - t_s[idx[-1]] >= 0.5 * every_s:
        idx = np.append(idx, t_s.size - 1)
    return idx


def _obstacle_centres(obstacles: np.ndarray, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centres (T, K) north and east of obstacles moving at their constant velocity."""
    x = obstacles[None, :, 0] + obstacles[None, :, 3] * t_s[:, None]
    y = obstacles[None, :, 1] + obstacles[None, :, 4] * t_s[:, None]
    return x, y


def _draw_obstacles(ax: Any, obstacles: np.ndarray, t_end_s: float, margin_m: float = 0.0,
                    t_closest_s: Sequence[float] | None = None) -> None:
    """Circles at t=0; a moving one also (faded) at its closest approach and at t_end_s, with an arrow."""
    from matplotlib.patches import Circle
    for k, (x, y, r, vx, vy) in enumerate(obstacles):
        first = k == 0
        ax.add_patch(Circle((y, x), r, facecolor="0.55", edgecolor="0.2", alpha=0.6, zorder=1,
                            label="obstacle" if first else None))
        if margin_m > 0.0:
            ax.add_patch(Circle((y, x), r + margin_m, fill=False, edgecolor="0.35", linestyle=":", lw=0.8,
                                zorder=1, label="obstacle + body radius" if first else None))
        if (vx == 0.0 and vy == 0.0) or t_end_s <= 0.0:
            continue
        xe, ye = x + vx * t_end_s, y + vy * t_end_s
        ax.annotate("", xy=(ye, xe), xytext=(y, x), zorder=2,
                    arrowprops={"arrowstyle": "->", "color": "0.3", "lw": 1.0, "shrinkA": 0, "shrinkB": 0})
        moments = [(t_end_s, "0.8", "--")]
        if t_closest_s is not None and 0.0 < t_closest_s[k] < t_end_s:
            moments.append((float(t_closest_s[k]), "0.65", "-"))
        for tm, face, ls in moments:
            xm, ym = x + vx * tm, y + vy * tm
            ax.add_patch(Circle((ym, xm), r, facecolor=face, edgecolor="0.3", linestyle=ls, alpha=0.6, zorder=1))
            # label below the circle, clear of the arrow along its track
            ax.annotate(f"t={tm:.0f} s", (ym, xm - r), xytext=(0, -3), textcoords="offset points", fontsize=7,
                        color="0.25", ha="center", va="top")
        ax.annotate("t=0", (y, x - r), xytext=(0, -3), textcoords="offset points", fontsize=7, color="0.25",
                    ha="center", va="top")


def _map_axes(fig: Any) -> Any:
    ax = fig.add_subplot()
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east y (m)")
    ax.set_ylabel("north x (m)")
    ax.grid(True, lw=0.4, alpha=0.5)
    return ax


def _map_size(east: np.ndarray, north: np.ndarray, legend_in: float = 2.6) -> tuple[float, float]:
    """Figure size (in) whose map axes follow the data's aspect within MAP_MAX_IN and MAP_MIN_IN."""
    ok = np.isfinite(east) & np.isfinite(north)
    w = max(float(np.ptp(east[ok])), 1.0) if np.any(ok) else 1.0
    h = max(float(np.ptp(north[ok])), 1.0) if np.any(ok) else 1.0
    ratio = h / w
    if ratio <= 1.0:
        ax_w = MAP_MAX_IN[0]
        ax_h = max(ax_w * ratio, MAP_MIN_IN)
    else:
        # a long run north: a tall map, no narrower than MAP_MIN_IN (equal aspect widens the east range)
        ax_h = min(MAP_MAX_IN[0] * ratio, MAP_MAX_IN[1])
        ax_w = max(ax_h / ratio, MAP_MIN_IN)
    return ax_w + legend_in + 0.8, ax_h + 1.0


def _draw_changes(ax: Any, changes: Sequence[tuple[float, float]]) -> None:
    """Shape switches as vertical lines, scale ramps as shaded spans (one legend entry)."""
    for k, (a, b) in enumerate(changes):
        label = "shape/scale change" if k == 0 else None
        if b - a > 1e-6:
            ax.axvspan(a, b, color="0.85", alpha=0.6, lw=0, label=label)
        else:
            ax.axvline(a, color="0.4", lw=0.9, ls="-.", label=label)


def _trajectories(rec: RunRecord, path: Path) -> Path:
    from matplotlib.lines import Line2D
    from matplotlib.markers import MarkerStyle
    sc = rec.scenario
    t = rec.t_s
    n = rec.hull_xy.shape[1]
    colours = _colours(n)
    obs = sc.obstacles
    active = rec.active[:, :, None]
    leader = np.where(active, rec.leader_xy, np.nan)
    slot = rec.slot_xy
    # the figure's size follows everything drawn (obstacles at start and end)
    pts = [rec.hull_xy.reshape(-1, 2), rec.ref_xy]
    # moving obstacles are drawn until the mission ends (the goal reached) or the run does
    t_end = float(t[-1]) if t.size else 0.0
    if rec.reached_time_s is not None and 0.0 < rec.reached_time_s < t_end:
        t_end = float(rec.reached_time_s)
    t_closest: list[float] = []
    if obs.shape[0]:
        cx, cy = _obstacle_centres(obs, t)
        gap = np.hypot(rec.hull_xy[:, :, None, 0] - cx[:, None, :], rec.hull_xy[:, :, None, 1] - cy[:, None, :])
        gap = np.where(np.isfinite(gap), gap, np.inf).min(axis=1)                  # (T, K)
        t_closest = [float(t[int(np.argmin(gap[:, k]))]) for k in range(obs.shape[0])]
        ox, oy = _obstacle_centres(obs, np.array([0.0, t_end]))
        r = np.broadcast_to(obs[:, 2], ox.shape)
        pts.append(np.column_stack(((ox - r).ravel(), (oy - r).ravel())))
        pts.append(np.column_stack(((ox + r).ravel(), (oy + r).ravel())))
    allp = np.concatenate(pts)
    fig = _new_figure(_map_size(allp[:, 1], allp[:, 0]))
    ax = _map_axes(fig)
    if obs.shape[0]:
        _draw_obstacles(ax, obs, t_end, t_closest_s=t_closest)
    ax.plot(*_ne(rec.ref_xy), color="k", lw=1.0, ls="-.", alpha=0.7, zorder=2)
    marks = _marker_ticks(t, MARKER_EVERY_S)
    for i in range(n):
        c = colours[i]
        # the hull wide and pale underneath, so the leader and structure point stay visible on it
        ax.plot(*_ne(rec.hull_xy[:, i]), color=c, lw=2.6, alpha=0.45, solid_capstyle="round", zorder=3)
        ax.plot(*_ne(leader[:, i]), color=c, lw=1.0, ls="--", zorder=4)
        ax.plot(*_ne(slot[:, i]), color="k", lw=0.9, ls=":", zorder=4)
        for k in marks:
            e, nn = rec.hull_xy[k, i, 1], rec.hull_xy[k, i, 0]
            if math.isfinite(e) and math.isfinite(nn) and math.isfinite(rec.hull_yaw[k, i]):
                ax.plot(e, nn, marker=_heading_marker(float(rec.hull_yaw[k, i])), ms=11, color=c,
                        mec="k", mew=0.5, ls="none", zorder=5)
    if isinstance(sc.path, GoalPath):
        gx, gy = sc.path.goal_xy
        ax.plot(gy, gx, marker="*", ms=14, color="gold", mec="k", ls="none", zorder=6)
    elif isinstance(sc.path, WaypointPath):
        wp = np.array(sc.path.points, dtype=float).reshape(-1, 2)
        ax.plot(wp[:, 1], wp[:, 0], marker="x", ms=8, color="k", ls="none", zorder=6)
    # legend: one colour per vessel, then the line-style key
    handles: list[Any] = [Line2D([], [], color=colours[i], lw=2.0, label=f"USV {i + 1}") for i in range(n)]
    handles += [
        Line2D([], [], color="0.3", lw=2.6, alpha=0.45, label="hull"),
        Line2D([], [], color="0.3", lw=1.0, ls="--", label="virtual leader"),
        Line2D([], [], color="k", lw=0.9, ls=":", label="structure point"),
        Line2D([], [], color="k", lw=1.0, ls="-.", alpha=0.7, label="reference point"),
        Line2D([], [], marker=MarkerStyle(_heading_marker(0.0)), ms=11, color="0.6", mec="k", mew=0.5, ls="none",
               label=f"vessel, every {MARKER_EVERY_S:.0f} s"),
    ]
    if obs.shape[0]:
        from matplotlib.patches import Patch
        handles.append(Patch(facecolor="0.55", edgecolor="0.2", alpha=0.6, label="obstacle"))
        if np.any(obs[:, 3:5] != 0.0):
            handles.append(Patch(facecolor="0.65", edgecolor="0.3", alpha=0.6,
                                 label="moving obstacle, closest approach"))
            handles.append(Patch(facecolor="0.8", edgecolor="0.3", ls="--", alpha=0.6,
                                 label=f"moving obstacle, t={t_end:.0f} s"))
    if isinstance(sc.path, GoalPath):
        handles.append(Line2D([], [], marker="*", ms=12, color="gold", mec="k", ls="none", label="goal"))
    elif isinstance(sc.path, WaypointPath):
        handles.append(Line2D([], [], marker="x", ms=8, color="k", ls="none", label="waypoint"))
    ax.legend(handles=handles, **LEGEND_RIGHT)
    ax.set_title(f"{_setting(rec)}: trajectories\n(north up; {t[-1]:.0f} s)" if t.size else _setting(rec),
                 fontsize=10)
    return _save(fig, path)


def _series_figure(title: str, ylabel: str, err_label: str) -> tuple[Any, Any, Any]:
    fig = _new_figure(SERIES_SIZE_IN)
    top, bottom = fig.subplots(2, 1, sharex=True, height_ratios=(2.2, 1.0))
    top.set_title(title, fontsize=10)
    top.set_ylabel(ylabel)
    bottom.set_ylabel(err_label)
    bottom.set_xlabel("time (s)")
    for ax in (top, bottom):
        ax.grid(True, lw=0.4, alpha=0.5)
    bottom.axhline(0.0, color="k", lw=0.8, ls="--")
    return fig, top, bottom


def _error_limits(err: np.ndarray) -> tuple[float, float]:
    """y range of the deviation panel: what the second half of the run reaches, at least +-0.5 m."""
    late = err[err.shape[0] // 2:]
    late = late[np.isfinite(late)]
    span = max(0.5, 1.3 * float(np.max(np.abs(late)))) if late.size else 0.5
    return -span, span


def _design_known(rec: RunRecord) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """metrics.design_distances, with NaN where the record's shape version has no announced formation."""
    ii, jj, d_pair, d_ref = design_distances(rec)
    unknown = ~np.isin(rec.shape_version, list(rec.formations))
    d_pair = d_pair.copy()
    d_ref = d_ref.copy()
    d_pair[unknown] = np.nan
    d_ref[unknown] = np.nan
    return ii, jj, d_pair, d_ref


def _design_series(rec: RunRecord, path: Path, measured: np.ndarray, design: np.ndarray, labels: list[str],
                   what: str, ylabel: str) -> Path:
    from matplotlib.lines import Line2D
    t = rec.t_s
    colours = _colours(len(labels))
    fig, top, bottom = _series_figure(f"{_setting(rec)}: {what}", ylabel, "distance - design (m)")
    for ax in (top, bottom):
        _draw_changes(ax, rec.changes)
    for k, label in enumerate(labels):
        c = colours[k]
        top.plot(t, measured[:, k], color=c, lw=1.3, label=label)
        top.plot(t, design[:, k], color=c, lw=1.0, ls="--", alpha=0.9)
        bottom.plot(t, measured[:, k] - design[:, k], color=c, lw=1.0)
    bottom.set_ylim(*_error_limits(measured - design))
    handles, _ = top.get_legend_handles_labels()
    handles.append(Line2D([], [], color="0.3", lw=1.0, ls="--", label="design value"))
    top.legend(handles=handles, **LEGEND_RIGHT)
    if t.size:
        top.set_xlim(float(t[0]), float(t[-1]))
    return _save(fig, path)


def _neighbour_distances(rec: RunRecord, path: Path) -> Path | None:
    ii, jj, d_pair, _ = _design_known(rec)
    if len(ii) == 0:
        return None
    h = rec.hull_xy
    dist = np.hypot(h[:, ii, 0] - h[:, jj, 0], h[:, ii, 1] - h[:, jj, 1])
    labels = [f"USV {i + 1}-{j + 1}" for i, j in zip(ii, jj, strict=True)]
    return _design_series(rec, path, dist, d_pair, labels, "distances between vessels", "hull distance (m)")


def _reference_distances(rec: RunRecord, path: Path) -> Path:
    _, _, _, d_ref = _design_known(rec)
    h = rec.hull_xy
    dist = np.hypot(h[:, :, 0] - rec.ref_xy[:, None, 0], h[:, :, 1] - rec.ref_xy[:, None, 1])
    labels = [f"USV {i + 1}" for i in range(h.shape[1])]
    return _design_series(rec, path, dist, d_ref, labels, "distance of each hull to the reference point",
                          "distance to reference (m)")


def _obstacle_distances(rec: RunRecord, path: Path) -> Path:
    t = rec.t_s
    obs = rec.scenario.obstacles
    n = rec.hull_xy.shape[1]
    ox, oy = _obstacle_centres(obs, t)
    edge = np.hypot(rec.hull_xy[:, :, None, 0] - ox[:, None, :],
                    rec.hull_xy[:, :, None, 1] - oy[:, None, :]) - obs[None, None, :, 2]   # (T, N, K)
    colours = _colours(n)
    styles = ["-", "--", "-.", ":"]
    curves: list[np.ndarray] = []
    fig = _new_figure((SERIES_SIZE_IN[0], 4.5))
    ax = fig.add_subplot()
    ax.grid(True, lw=0.4, alpha=0.5)
    for i in range(n):
        if obs.shape[0] > len(styles):
            # a field of obstacles: one curve per hull, to whichever obstacle is nearest
            nearest = np.where(np.isfinite(edge[:, i]), edge[:, i], np.inf).min(axis=1)
            nearest[~np.isfinite(nearest)] = np.nan
            ax.plot(t, nearest, color=colours[i], lw=1.3, label=f"USV {i + 1}, nearest obstacle")
            curves.append(nearest)
            continue
        for k in range(obs.shape[0]):
            lab = f"USV {i + 1}" + (f", obstacle {k + 1}" if obs.shape[0] > 1 else "")
            ax.plot(t, edge[:, i, k], color=colours[i], lw=1.3, ls=styles[k], label=lab)
            curves.append(edge[:, i, k])
    hull_r = rec.scenario.params.vessel.hull_radius_m
    ax.axhline(0.0, color="k", lw=0.9, label="obstacle edge")
    ax.axhline(hull_r, color="firebrick", lw=0.9, ls="--", label=f"contact (hull radius {hull_r:g} m)")
    shown = np.column_stack(curves)                                                     # (T, C)
    finite = np.isfinite(shown)
    if np.any(finite):
        flat = np.where(np.isfinite(edge), edge, np.inf)
        k_t, k_i, k_o = np.unravel_index(int(np.argmin(flat)), edge.shape)
        closest = float(edge[k_t, k_i, k_o])
        ax.plot(t[k_t], closest, marker="o", color="firebrick", ms=5, ls="none",
                label=f"closest {closest:.2f} m (USV {k_i + 1}, t={t[k_t]:.1f} s)")
        # the interesting part is near the obstacles: clip the y range to the start's distances
        # (at least 25 m) and the time range to when some curve is within it
        start = shown[0][finite[0]]
        start_top = float(np.max(start)) if start.size else 0.0
        y_top = 1.1 * min(float(np.max(shown[finite])), max(25.0, 3.0 * closest, start_top))
        ax.set_ylim(-0.5, y_top)
        near = np.flatnonzero(np.any(np.where(finite, shown, np.inf) <= y_top, axis=1))
        if t.size and near.size:
            t_hi = float(t[near[-1]])
            ax.set_xlim(float(t[0]), min(float(t[-1]), t_hi + 0.15 * (t_hi - float(t[0])) + 1.0))
    ax.set_xlabel("time (s)")
    ax.set_ylabel("hull centre to obstacle edge (m)")
    ax.set_title(f"{_setting(rec)}: distance of each hull to the obstacles", fontsize=10)
    ax.legend(**LEGEND_RIGHT)
    return _save(fig, path)


def plot_run(rec: RunRecord, out_dir: Path, prefix: str = "") -> list[Path]:
    """Write the figures of one run as PNG files in out_dir; return their paths.

    ``{prefix}trajectories.png`` (Figures 7, 9, 12, 15, 17a, 18a, 21),
    ``{prefix}neighbour_distances.png`` (8, 10, 17b, 18b, 22b; with two or more vessels),
    ``{prefix}reference_distances.png`` (13, 16) and, with obstacles,
    ``{prefix}obstacle_distances.png`` (22a).  Raises PlotUnavailable without matplotlib.
    """
    _matplotlib()
    out_dir = Path(out_dir)
    out: list[Path] = [_trajectories(rec, out_dir / f"{prefix}trajectories.png")]
    p = _neighbour_distances(rec, out_dir / f"{prefix}neighbour_distances.png")
    if p is not None:
        out.append(p)
    out.append(_reference_distances(rec, out_dir / f"{prefix}reference_distances.png"))
    if rec.scenario.obstacles.shape[0]:
        out.append(_obstacle_distances(rec, out_dir / f"{prefix}obstacle_distances.png"))
    return out


def plot_dwa_compare(paths: Mapping[str, np.ndarray], obstacles: np.ndarray, out_path: Path, *,
                     start_xy: tuple[float, float] | None = None, goal_xy: tuple[float, float] | None = None,
                     body_radius_m: float = 0.0, notes: Mapping[str, str] | None = None,
                     title: str | None = None) -> Path:
    """The DWA comparison map (paper Figure 19): one path per evaluation around the obstacles.

    paths: evaluation name ("original", "improved", ...) -> (M, 2) fleet-frame points
    (x north, y east, m) of the rollout; obstacles (K, 5): x, y, radius, vx, vy, drawn
    where they are at t=0 (the comparison's fields are static); body_radius_m > 0 also
    draws each obstacle grown by it (the rollout's collision boundary); notes[name], if
    given, is appended to that path's legend entry (for example why it stopped).
    plot_dwa_runs draws it from simulation.dwa_compare's rollouts.
    """
    _matplotlib()
    obstacles = np.asarray(obstacles, dtype=float).reshape(-1, 5)
    arrs = {name: np.asarray(p, dtype=float).reshape(-1, 2) for name, p in paths.items()}
    pts = [p for p in arrs.values()]
    if obstacles.shape[0]:
        r = obstacles[:, 2:3] + body_radius_m
        pts += [obstacles[:, :2] - r, obstacles[:, :2] + r]
    for xy in (start_xy, goal_xy):
        if xy is not None:
            pts.append(np.array([xy], dtype=float))
    allp = np.concatenate(pts) if pts else np.zeros((0, 2))
    fig = _new_figure(_map_size(allp[:, 1], allp[:, 0], legend_in=2.2))
    ax = _map_axes(fig)
    if obstacles.shape[0]:
        _draw_obstacles(ax, obstacles, 0.0, body_radius_m)
    styles = {"original": ("tab:red", "--"), "improved": ("tab:blue", "-")}
    fallback = _colours(len(arrs) + 2)
    for k, (name, p) in enumerate(arrs.items()):
        colour, ls = styles.get(name, (fallback[k + 2], "-"))
        label = {"original": "original evaluation (eq. 20)", "improved": "improved evaluation (eq. 21)"}.get(
            name, name)
        if notes and notes.get(name):
            label += f"\n{notes[name]}"
        ax.plot(p[:, 1], p[:, 0], color=colour, ls=ls, lw=1.8, label=label, zorder=3)
        if p.shape[0]:
            ax.plot(p[-1, 1], p[-1, 0], marker="o", ms=5, color=colour, ls="none", zorder=4)
    if start_xy is not None:
        ax.plot(start_xy[1], start_xy[0], marker="s", ms=8, color="k", ls="none", label="start", zorder=5)
    if goal_xy is not None:
        ax.plot(goal_xy[1], goal_xy[0], marker="*", ms=14, color="gold", mec="k", ls="none", label="goal",
                zorder=5)
    ax.legend(**LEGEND_RIGHT)
    ax.set_title(title or "DWA: original against improved evaluation (north up)", fontsize=10)
    return _save(fig, Path(out_path))


def plot_dwa_runs(runs: Mapping[str, RunMetrics], scenario: CompareScenario, out_path: Path,
                  title: str | None = None) -> Path:
    """plot_dwa_compare of simulation.dwa_compare rollouts of one scenario.

    runs: evaluation -> RunMetrics with path_xy (``CompareReport.single``, or
    ``{e: dwa_compare.simulate(scenario, params_e)}``); the legend tells whether each
    reached the goal (time and path length) or why it stopped.
    """
    notes = {name: (f"goal in {r.time_to_goal_s:.0f} s, path {r.path_length_m:.0f} m" if r.reached else r.failure)
             for name, r in runs.items()}
    sc = scenario
    return plot_dwa_compare({name: r.path_xy for name, r in runs.items()}, sc.obstacles, out_path,
                            start_xy=(sc.start.x_m, sc.start.y_m), goal_xy=sc.goal_xy,
                            body_radius_m=sc.body_radius_m, notes=notes,
                            title=title or f"DWA on {sc.name}: original against improved evaluation (north up)")
