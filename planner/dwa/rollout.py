"""Trajectory prediction: every sample (v, omega) rolled out with eq. (15) over the horizon, reduced to what
the critics score (clearance, end point, closest approach to the goal).

Eq. (15): x += v dt cos(yaw), y += v dt sin(yaw), yaw += omega dt (x north, y east, yaw clockwise from
north).  Decisions the paper leaves open:

- clearance of a trajectory = min over steps 1..N and obstacles of (distance from the predicted reference
  to the predicted obstacle centre - obstacle radius - body radius), saturated at clearance_cap_m +
  inflation_m ("a constant when no obstacle is near", eq. 20 text).  A moving obstacle (constant
  velocity) is the capsule its circle sweeps from where it is at each step to moving_margin_s later: in
  front of a crossing boat is not as safe as beside it.
- the closest approach to the goal is needed only when some trajectory may come within the goal
  tolerance; it is exact there.

Speed: obstacles that cannot come within the saturation are dropped (an exact bound); a fixed point's
distance is found by an exact branch and bound over the steps (see _min_distance_to_point); moving
obstacles are worked on in blocks that stay below the allocator's mmap threshold.  The loop reference
(simulation/dwa_reference.py) computes the same expressions in the same order.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planner.dwa.params import DwaState

# Safety slack (m) of the exact obstacle pruning bound.
PRUNE_SLACK_M = 1e-6
# Work arrays of at most this many float64 (< 128 KiB, glibc's mmap threshold) are recycled, not faulted in.
_BLOCK_ELEMENTS = 16000


def _capsule_distance(ex: np.ndarray, ey: np.ndarray, sx: float, sy: float) -> np.ndarray:
    """Distance (m) from points at (ex, ey) relative to an obstacle's centre to the segment 0 -> (sx, sy).

    The segment is where the obstacle's centre will be over the next
    moving_margin_s (a point for a static obstacle).  ex, ey are overwritten.
    """
    ss = sx * sx + sy * sy
    if ss > 0.0:
        u = (ex * sx + ey * sy) / ss
        np.clip(u, 0.0, 1.0, out=u)
        ex -= u * sx
        ey -= u * sy
    np.multiply(ex, ex, out=ex)
    np.multiply(ey, ey, out=ey)
    np.add(ex, ey, out=ex)
    dist: np.ndarray = np.sqrt(ex)
    return dist


def point_clearance(x_m: float, y_m: float, obstacles: np.ndarray, body_radius_m: float,
                    saturation_m: float, moving_margin_s: float = 0.0) -> float:
    """Clearance (m) of the body at (x, y) now, saturated. obstacles (K, 5)."""
    c = saturation_m
    for ox, oy, r, vx, vy in obstacles.tolist():
        ex = np.array([x_m - ox])
        ey = np.array([y_m - oy])
        d = float(_capsule_distance(ex, ey, vx * moving_margin_s, vy * moving_margin_s)[0])
        c = min(c, (d - r) - body_radius_m)
    return float(c)


@dataclass(frozen=True)
class Trajectories:
    """Per-sample results of the rollouts (S,): clearance, end point relative to the goal, closest approach."""

    clearance_m: np.ndarray
    end_x_m: np.ndarray
    end_y_m: np.ndarray
    goal_min_m: np.ndarray | None
    yaw_end_rad: np.ndarray


def roll_out(state: DwaState, v: np.ndarray, w: np.ndarray, n: int, dt: float, goal_xy: tuple[float, float],
             obstacles: np.ndarray, body_radius_m: float, saturation_m: float, moving_margin_s: float,
             goal_reach_m: float | None) -> Trajectories:
    """Roll out eq. (15) for every (v, w) pair and reduce each trajectory to what the scoring needs.

    Sample s = i * W + j pairs v[i] (V,) with w[j] (W,).  With v constant
    along a trajectory, step k sits at start + u_i (cx, cy)[k, j] with
    u_i = v_i dt and (cx, cy) the running sums of (cos, sin) of the yaw:
    shape (n, W), they depend on w only.  The loop reference computes the
    same expressions in the same order, so both get the same numbers.

    Clearance: obstacles (K, 5) move at constant velocity; a moving one is
    the capsule swept by its circle from where it is at each step to
    moving_margin_s later.  goal_min_m (the closest approach to the goal,
    exact where within goal_reach_m, else above it) only when goal_reach_m
    is given.
    """
    nv, nw = len(v), len(w)
    s_count = nv * nw
    inc = np.empty((n, nw))
    inc[0] = state.yaw_rad
    inc[1:] = w * dt
    yaw = np.cumsum(inc, axis=0)                               # (n, W): yaw before each step
    cx = np.cumsum(np.cos(yaw), axis=0)                        # (n, W)
    cy = np.cumsum(np.sin(yaw), axis=0)
    u = v * dt                                                 # (V,)
    arcs = _Arcs.of(cx, cy, u)
    gx_rel = state.x_m - float(goal_xy[0])                     # start relative to the goal
    gy_rel = state.y_m - float(goal_xy[1])
    end_x = (u[:, None] * cx[-1][None, :] + gx_rel).ravel()    # end points relative to the goal (S,)
    end_y = (u[:, None] * cy[-1][None, :] + gy_rel).ravel()

    clearance = np.full(s_count, saturation_m)
    moving = []
    for ox, oy, r, vx, vy in obstacles.tolist():
        if vx != 0.0 or vy != 0.0:
            moving.append((ox, oy, r, vx, vy))
        else:
            d = _min_distance_to_point(arcs, state.x_m - ox, state.y_m - oy, saturation_m + r + body_radius_m)
            np.minimum(clearance, (d - r) - body_radius_m, out=clearance)
    if moving:
        _moving_clearance(state, cx, cy, u, moving, body_radius_m, dt, moving_margin_s, clearance)

    goal_min = None
    if goal_reach_m is not None:
        goal_min = _min_distance_to_point(arcs, gx_rel, gy_rel, goal_reach_m)
    yaw_end = np.tile(yaw[-1] + w * dt, nv)
    return Trajectories(clearance, end_x, end_y, goal_min, yaw_end)


@dataclass(frozen=True)
class _Arcs:
    """The rollouts' shared geometry: step k of sample (i, j) sits at start + u_i (cx, cy)[j, k].

    Turn-rate major (W, n) arrays, so the per-point bounds below read contiguous rows.
    """

    cx: np.ndarray          # (W, n) running sums of cos(yaw)
    cy: np.ndarray
    cc: np.ndarray          # cx^2 + cy^2
    neg_half_inv_cc: np.ndarray
    u: np.ndarray           # (V,) v dt
    u_lo: float
    u_hi: float

    @staticmethod
    def of(cx: np.ndarray, cy: np.ndarray, u: np.ndarray) -> _Arcs:
        cxt = np.ascontiguousarray(cx.T)
        cyt = np.ascontiguousarray(cy.T)
        cc = cxt * cxt + cyt * cyt
        return _Arcs(cxt, cyt, cc, -0.5 / np.where(cc > 0.0, cc, 1.0), u, float(u.min()), float(u.max()))


def _min_distance_to_point(arcs: _Arcs, rx: float, ry: float, reach_m: float) -> np.ndarray:
    """Closest distance (m) of each trajectory's steps to a fixed point, where it is within reach_m. -> (S,).

    Sample s = i * W + j; (rx, ry) is the start relative to the point.
    Exact where the distance is <= reach_m; elsewhere some value above
    reach_m (inf).

    Branch and bound over the steps: per turn rate and step the squared
    distance, r^2 + u (2 r.c + u cc), is a parabola in u, so over
    [u_lo, u_hi] it lies between its clipped vertex (lower) and the larger
    end (upper).  A step whose lower bound exceeds the smallest upper bound
    of its turn rate, or reach_m, cannot matter: only the few candidate
    steps are evaluated, with the loop's own formula (u * c + r), so both
    agree exactly.
    """
    a = arcs
    nw = a.cx.shape[0]
    nv = len(a.u)
    r2 = rx * rx + ry * ry
    rc2 = (2.0 * rx) * a.cx + (2.0 * ry) * a.cy                 # (W, n)
    u_star = np.clip(rc2 * a.neg_half_inv_cc, a.u_lo, a.u_hi)
    lower = (u_star * a.cc + rc2) * u_star
    upper = np.maximum((a.u_lo * a.cc + rc2) * a.u_lo, (a.u_hi * a.cc + rc2) * a.u_hi).min(axis=1)   # (W,)
    # Slack covers rounding of the bounds (squared metres at up to ~1e4 m^2).
    limit = np.minimum(upper, reach_m * reach_m - r2) + 1e-9 * (r2 + reach_m * reach_m + 1.0)
    cols, steps = np.nonzero(lower <= limit[:, None])         # grouped by column
    d2 = np.full((nw, nv), math.inf)
    if len(cols):
        starts = np.flatnonzero(np.concatenate(([True], cols[1:] != cols[:-1])))
        ex = a.cx[cols, steps][:, None] * a.u[None, :] + rx  # (P, V): as the loop, u * c + r
        ey = a.cy[cols, steps][:, None] * a.u[None, :] + ry
        np.multiply(ex, ex, out=ex)
        np.multiply(ey, ey, out=ey)
        np.add(ex, ey, out=ex)
        d2[cols[starts]] = np.minimum.reduceat(ex, starts, axis=0)   # (W', V)
    dist: np.ndarray = np.sqrt(d2.T).ravel()
    return dist


def _moving_clearance(state: DwaState, cx: np.ndarray, cy: np.ndarray, u: np.ndarray,
                      moving: list[tuple[float, float, float, float, float]], body_radius_m: float, dt: float,
                      moving_margin_s: float, clearance: np.ndarray) -> None:
    """Lower clearance (S,) in place for moving obstacles (rows north, east, radius, v_north, v_east).

    Positions are formed explicitly, in blocks of speed rows small enough
    (< 128 KiB) that the allocator recycles them (fresh large temporaries
    cost page faults that dominate the arithmetic).
    """
    n, nw = cx.shape
    nv = len(u)
    vdt = np.repeat(u, nw)                                     # (S,)
    t = (dt * np.arange(1, n + 1))[:, None]                    # (n, 1)
    rel = [(state.x_m - (ox + vx * t), state.y_m - (oy + vy * t), r, vx * moving_margin_s, vy * moving_margin_s)
           for ox, oy, r, vx, vy in moving]
    rows_per_block = max(1, _BLOCK_ELEMENTS // (n * nw))
    for i0 in range(0, nv, rows_per_block):
        nrow = min(rows_per_block, nv - i0)
        sl = slice(i0 * nw, (i0 + nrow) * nw)
        dx = np.tile(cx, (1, nrow))                            # (n, B) displacement from the start
        dy = np.tile(cy, (1, nrow))
        np.multiply(dx, vdt[sl], out=dx)
        np.multiply(dy, vdt[sl], out=dy)
        ex = np.empty_like(dx)
        ey = np.empty_like(dy)
        out = clearance[sl]
        for rx_k, ry_k, r, sx, sy in rel:
            np.add(dx, rx_k, out=ex)                           # relative to the obstacle at each step
            np.add(dy, ry_k, out=ey)
            d_min = _capsule_distance(ex, ey, sx, sy).min(axis=0)
            np.minimum(out, (d_min - r) - body_radius_m, out=out)


def prune_obstacles(state: DwaState, obstacles: np.ndarray, reach_m_s: float, horizon_s: float,
                    body_radius_m: float, saturation_m: float, moving_margin_s: float) -> np.ndarray:
    """Drop obstacles that cannot come within saturation_m of any trajectory (exact bound).

    Every predicted point lies within reach_m_s * t of the start, and an
    obstacle's capsule within |v_obs| * (t + moving_margin_s) of where it is.
    """
    if len(obstacles) == 0:
        return obstacles
    dx = obstacles[:, 0] - state.x_m
    dy = obstacles[:, 1] - state.y_m
    dist = np.sqrt(dx * dx + dy * dy)
    speed = np.hypot(obstacles[:, 3], obstacles[:, 4])
    closing = reach_m_s * horizon_s + speed * (horizon_s + moving_margin_s)
    lower = dist - closing - obstacles[:, 2] - body_radius_m
    kept: np.ndarray = obstacles[lower <= saturation_m + PRUNE_SLACK_M]
    return kept

