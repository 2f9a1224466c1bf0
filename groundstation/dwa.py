"""The dynamic window approach (section 3.3.2, eqs. 15-21) on the formation reference point.

The formation is planned as one vessel of radius ``body_radius_m`` centred on
the reference point.  A command (v, omega) is sampled over the window
V = Vm ∩ Vd ∩ Va (eqs. 16-19), each sample is rolled out with eq. (15) over
the horizon, and the admissible samples are scored with eq. (20) (heading,
the "original") or eq. (21) (goal distance, the "improved"), both plus the
clearance and velocity terms.

Frame: x north (m), y east (m), yaw clockwise from north (rad), turn rate
positive clockwise.  Eq. (15) reads x += v dt cos(yaw), y += v dt sin(yaw),
yaw += omega dt.

Decisions the paper leaves open (the loop reference in
``simulation/dwa_reference.py`` implements exactly the same ones, one
sample, step and obstacle at a time):

- sigma: min-max normalisation of each term over the admissible samples,
  its span floored at a physical scale (goal_span_floor_m,
  heading_span_floor_rad, clearance_span_floor_m; the velocity term's floor
  is the window's nominal speed width).  Not "each term divided by its
  sum": that makes a term's weight depend on its offset (a goal distance of
  70 m varying by 1 m would weigh ~1/70 of the velocity term).  The floor:
  pure min-max blows a 5 mm clearance difference, when an obstacle just
  enters range, up to full weight, and the reference stopped in open water.
  A term flat over the window (all clearances saturated, one speed) adds 0.
- clearance of a trajectory = min over steps 1..N and obstacles of
  (distance from the predicted reference to the predicted obstacle centre
  - obstacle radius - body radius), saturated at clearance_cap_m +
  inflation_m ("a constant when no obstacle is near", eq. 20 text).  A
  moving obstacle (constant velocity) is the capsule its circle sweeps from
  where it is at each step to moving_margin_s later: in front of a crossing
  boat is not as safe as beside it.  Inadmissible when < 0 or when eq. (18)
  fails: v > sqrt(2 c decel) or |omega| > sqrt(2 c yaw_accel).
- the clearance term is c - inflation_m (times margin_gain below 0), so a
  grazing path scores worse than one that keeps the margin.
- goal distance (eq. 21) = distance from the trajectory's end point to the
  goal (the closest point along it is flat once heading away and cannot
  steer back), or its closest approach when that is within the goal
  tolerance (it arrives; else the end point makes it slow down to end on
  the goal).  Heading (eq. 20) = pi - |bearing to the goal from the end
  point - end yaw|, or pi when the trajectory arrives.
- the outermost slot: a sample is excluded when v + |omega| rim_radius_m >
  rim_speed_limit_m_s.
- braking: the window's top speed is capped at sqrt(2 decel max(0, d - tol)).
- ties (scores within _TIE_EPS of the best) go to the smallest |omega|, then
  the preferred turn side, then the higher speed, then the lowest index.
- no admissible sample: the safest stop, i.e. the slowest speed of the window
  (maximum deceleration) with the turn rate of most clearance.

Speed: obstacles that cannot come within the saturation are dropped (an
exact bound); a fixed point's distance is found by an exact branch and
bound over the steps (see _min_distance_to_point); moving obstacles are
worked on in blocks that stay below the allocator's mmap threshold.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from usv_common.errors import UsvError
from usv_common.params import param

logger = logging.getLogger(__name__)

EVALUATIONS = ("improved", "original")
OBSTACLE_COLUMNS = 5  # north_m, east_m, radius_m, v_north_m_s, v_east_m_s

# Scores closer than this to the best are ties (the two implementations differ by ulps).
_TIE_EPS = 1e-9
# A term whose spread over the window is below this is flat: it contributes 0.
_FLAT_EPS = 1e-9
# Safety slack (m) of the exact obstacle pruning bound.
_PRUNE_SLACK_M = 1e-6
# Work arrays of at most this many float64 (< 128 KiB, glibc's mmap threshold) are recycled, not faulted in.
_BLOCK_ELEMENTS = 16000


class DwaInputError(UsvError, ValueError):
    """A planner input (state, goal, obstacle array) that cannot be planned on."""


@dataclass(frozen=True)
class DwaParams:
    """The DWA of the reference point and the navigator around it (one group)."""

    evaluation: str = param("improved", "-", None, None,
                            "eq. 21 (goal distance, 'improved') or eq. 20 (heading, 'original')",
                            choices=EVALUATIONS)
    v_min_m_s: float = param(0.0, "m/s", 0.0, 10.0, "lowest reference speed (eq. 16); 0 lets it stop")
    v_max_m_s: float = param(1.5, "m/s", 0.01, 20.0, "top reference speed (eq. 16)")
    omega_max_rad_s: float = param(0.3, "rad/s", 0.001, 3.0, "turn-rate bound, either side (eq. 16)")
    accel_m_s2: float = param(0.3, "m/s^2", 0.001, 10.0, "speed increase per second in the window (eq. 17)")
    decel_m_s2: float = param(0.5, "m/s^2", 0.001, 10.0, "braking of eqs. 17-18 and of the goal approach")
    yaw_accel_rad_s2: float = param(0.5, "rad/s^2", 0.001, 10.0, "turn-rate change per second (eqs. 17-18)")
    v_samples: int = param(15, "-", 1, 401, "speeds sampled over the window")
    omega_samples: int = param(31, "-", 1, 401, "turn rates sampled over the window")
    horizon_s: float = param(6.0, "s", 0.1, 30.0, "prediction horizon of each sample")
    step_s: float = param(0.1, "s", 0.01, 1.0, "integration step of eq. 15 over the horizon")
    plan_period_s: float = param(0.1, "s", 0.01, 2.0, "dt of the dynamic window (eq. 17): the planning period")
    alpha: float = param(1.0, "-", 0.0, 10.0, "weight of the goal term (goal distance or heading)")
    beta: float = param(0.8, "-", 0.0, 10.0, "weight of the clearance term")
    gamma: float = param(0.5, "-", 0.0, 10.0, "weight of the velocity term")
    goal_span_floor_m: float = param(1.0, "m", 0.0, 100.0,
                                     "sigma: the goal-distance term's span is floored at this (0: pure min-max)")
    heading_span_floor_rad: float = param(0.3, "rad", 0.0, 3.2,
                                          "sigma: the heading term's span is floored at this (0: pure min-max)")
    clearance_span_floor_m: float = param(1.0, "m", 0.0, 100.0,
                                          "sigma: the clearance term's span is floored at this (0: pure min-max)")
    inflation_m: float = param(1.0, "m", 0.0, 20.0,
                               "clearance margin scored beyond body + obstacle radius")
    moving_margin_s: float = param(2.0, "s", 0.0, 30.0,
                                   "a moving obstacle also occupies where it will be this much later")
    margin_gain: float = param(3.0, "-", 1.0, 100.0,
                               "slope of the clearance term inside the inflation margin, relative to outside")
    clearance_cap_m: float = param(3.0, "m", 0.1, 50.0,
                                   "scored clearance saturates here: the constant dist() with nothing near")
    goal_tolerance_m: float = param(1.0, "m", 0.05, 20.0, "at the goal within this; zero command")
    reversal_penalty: float = param(0.2, "-", 0.0, 10.0,
                                    "score penalty of turning against prefer_turn_sign (oscillation guard)")
    turn_deadband_rad_s: float = param(0.02, "rad/s", 0.0, 1.0,
                                       "turn rates within this are straight, no turn side")
    turn_hold_s: float = param(3.0, "s", 0.0, 60.0,
                               "navigator: after a change of turn side, prefer it for this long")
    static_speed_m_s: float = param(0.05, "m/s", 0.0, 5.0,
                                    "navigator: obstacles slower than this are static (routed around)")
    encounter_lookahead_s: float = param(30.0, "s", 0.0, 300.0,
                                         "navigator: a moving obstacle whose closest approach to the straight "
                                         "run to the subgoal is within this and too close is passed astern "
                                         "(0: off)")
    route_margin_m: float = param(0.5, "m", 0.0, 20.0,
                                  "navigator: route clearance beyond body radius + inflation")
    route_polygon_sides: int = param(16, "-", 6, 64, "navigator: sides of the polygon around each circle")
    switch_radius_m: float = param(4.0, "m", 0.1, 100.0, "navigator: next waypoint within this of the current")
    stuck_progress_m: float = param(1.0, "m", 0.01, 100.0,
                                    "navigator: the remaining route must shrink by this ...")
    stuck_window_s: float = param(15.0, "s", 1.0, 600.0, "navigator: ... within this, else stuck")
    max_replans: int = param(2, "-", 0, 20, "navigator: stuck re-plans before the goal is unreachable")

    def n_steps(self) -> int:
        """Steps of eq. (15) over the horizon."""
        return max(1, int(round(self.horizon_s / self.step_s)))

    def saturation_m(self) -> float:
        """Clearance beyond which nothing changes (m): cap of the scored term plus inflation."""
        return self.clearance_cap_m + self.inflation_m

    def velocity_span_floor_m_s(self) -> float:
        """The velocity term's span floor (m/s): the nominal width of the window's speeds."""
        return (self.accel_m_s2 + self.decel_m_s2) * self.plan_period_s

    def check(self) -> None:
        """Cross-field rules; raises ValueError."""
        if self.v_min_m_s >= self.v_max_m_s:
            raise ValueError(f"v_min_m_s ({self.v_min_m_s}) must be below v_max_m_s ({self.v_max_m_s})")
        if self.alpha + self.beta + self.gamma <= 0.0:
            raise ValueError("alpha + beta + gamma must be positive")
        if self.step_s > self.horizon_s:
            raise ValueError(f"step_s ({self.step_s}) must not exceed horizon_s ({self.horizon_s})")
        need = max(self.v_max_m_s ** 2 / (2.0 * self.decel_m_s2),
                   self.omega_max_rad_s ** 2 / (2.0 * self.yaw_accel_rad_s2))
        if self.saturation_m() < need:
            raise ValueError(
                f"clearance_cap_m + inflation_m ({self.saturation_m():.3f} m) must be at least the "
                f"stopping distance of eq. 18 ({need:.3f} m), or open water would slow the reference")
        brake = self.goal_tolerance_m + self.v_max_m_s ** 2 / (2.0 * self.decel_m_s2)
        if self.switch_radius_m < brake:
            raise ValueError(
                f"switch_radius_m ({self.switch_radius_m}) must be at least goal_tolerance_m + "
                f"v_max^2/(2 decel) = {brake:.3f} m, or the reference brakes at every waypoint")


@dataclass(frozen=True)
class DwaState:
    """The reference point: position (m, fleet frame), yaw (rad, cw from north), speed, turn rate (cw +)."""

    x_m: float
    y_m: float
    yaw_rad: float
    speed_m_s: float
    yaw_rate_rad_s: float


@dataclass(frozen=True)
class DwaResult:
    """The command, with what the planner saw.

    status: "ok", "no_admissible" (the safest stop; score is -inf) or
    "at_goal" (zero command; samples 0).  min_clearance_m is the chosen
    trajectory's clearance (saturated at clearance_cap_m + inflation_m).
    """

    speed_m_s: float
    yaw_rate_rad_s: float
    admissible: int
    samples: int
    min_clearance_m: float
    score: float
    status: str


@dataclass(frozen=True)
class Window:
    """The dynamic window V = Vm ∩ Vd (eqs. 16-17) with the goal braking cap (m/s, rad/s)."""

    v_lo_m_s: float
    v_hi_m_s: float
    omega_lo_rad_s: float
    omega_hi_rad_s: float


@dataclass(frozen=True)
class DwaEvaluation:
    """Every sample of one plan, for tests and diagnostics. Arrays have shape (S,), S = v_samples * omega_samples.

    Sample s is speed index s // omega_samples, turn-rate index s % omega_samples.
    score is -inf where not admissible.  index is the chosen sample.
    """

    window: Window
    speed_m_s: np.ndarray
    yaw_rate_rad_s: np.ndarray
    rim_ok: np.ndarray
    admissible: np.ndarray
    clearance_m: np.ndarray
    goal_term: np.ndarray
    clearance_term: np.ndarray
    velocity_term: np.ndarray
    score: np.ndarray
    index: int
    status: str


def _clamp(value: float, lo: float, hi: float) -> float:
    return lo if value < lo else hi if value > hi else value


def dynamic_window(state: DwaState, goal_distance_m: float, params: DwaParams) -> Window:
    """Vm ∩ Vd (eqs. 16-17) over one planning period, the speed capped to stop at the goal.

    When the current speed lies outside Vm the window collapses onto the
    nearest bound (the intersection would be empty).
    """
    p = params
    dt = p.plan_period_s
    v_lo = _clamp(state.speed_m_s - p.decel_m_s2 * dt, p.v_min_m_s, p.v_max_m_s)
    v_hi = _clamp(state.speed_m_s + p.accel_m_s2 * dt, p.v_min_m_s, p.v_max_m_s)
    v_cap = math.sqrt(2.0 * p.decel_m_s2 * max(0.0, goal_distance_m - p.goal_tolerance_m))
    v_hi = max(v_lo, min(v_hi, v_cap))
    w_lo = _clamp(state.yaw_rate_rad_s - p.yaw_accel_rad_s2 * dt, -p.omega_max_rad_s, p.omega_max_rad_s)
    w_hi = _clamp(state.yaw_rate_rad_s + p.yaw_accel_rad_s2 * dt, -p.omega_max_rad_s, p.omega_max_rad_s)
    return Window(v_lo, v_hi, w_lo, w_hi)


def sample_grid(lo: float, hi: float, n: int) -> np.ndarray:
    """n values from lo to hi, symmetric about the middle (exactly 0 there for a symmetric odd grid). Shape (n,)."""
    mid = 0.5 * (lo + hi)
    half = 0.5 * (hi - lo)
    if n == 1:
        return np.array([mid])
    frac = (2.0 * np.arange(n) - (n - 1)) / (n - 1)
    return mid + half * frac


def check_inputs(state: DwaState, goal_xy: tuple[float, float], obstacles: np.ndarray,
                 body_radius_m: float) -> np.ndarray:
    """Validate the inputs; return the obstacles as a float array of shape (K, 5)."""
    values = (state.x_m, state.y_m, state.yaw_rad, state.speed_m_s, state.yaw_rate_rad_s,
              float(goal_xy[0]), float(goal_xy[1]), body_radius_m)
    if not all(math.isfinite(v) for v in values):
        raise DwaInputError(f"dwa: non-finite state, goal or body radius: {values!r}")
    if body_radius_m < 0.0:
        raise DwaInputError(f"dwa: body_radius_m must be >= 0, got {body_radius_m}")
    obs = np.asarray(obstacles, dtype=float)
    if obs.size == 0:
        return np.zeros((0, OBSTACLE_COLUMNS))
    if obs.ndim != 2 or obs.shape[1] != OBSTACLE_COLUMNS:
        raise DwaInputError(f"dwa: obstacles must have shape (K, 5), got {obs.shape}")
    if not np.all(np.isfinite(obs)):
        raise DwaInputError("dwa: non-finite obstacle row")
    if np.any(obs[:, 2] < 0.0):
        raise DwaInputError("dwa: negative obstacle radius")
    return obs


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
    return np.sqrt(ex)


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
class _Trajectories:
    """Per-sample results of the rollouts (S,): clearance, end point relative to the goal, closest approach."""

    clearance_m: np.ndarray
    end_x_m: np.ndarray
    end_y_m: np.ndarray
    goal_min_m: np.ndarray | None
    yaw_end_rad: np.ndarray


def _trajectories(state: DwaState, v: np.ndarray, w: np.ndarray, n: int, dt: float, goal_xy: tuple[float, float],
                  obstacles: np.ndarray, body_radius_m: float, saturation_m: float, moving_margin_s: float,
                  goal_reach_m: float | None) -> _Trajectories:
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
    return _Trajectories(clearance, end_x, end_y, goal_min, yaw_end)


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
    def of(cx: np.ndarray, cy: np.ndarray, u: np.ndarray) -> "_Arcs":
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
    return np.sqrt(d2.T).ravel()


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


def _prune(state: DwaState, obstacles: np.ndarray, reach_m_s: float, horizon_s: float,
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
    return obstacles[lower <= saturation_m + _PRUNE_SLACK_M]


def _wrap_pi(a: np.ndarray) -> np.ndarray:
    """Wrap to (-pi, pi], the same operations as usv_common.geometry.wrap_pi."""
    r = np.fmod(a + math.pi, 2.0 * math.pi)
    r = np.where(r <= 0.0, r + 2.0 * math.pi, r)
    return r - math.pi


def _normalise(term: np.ndarray, mask: np.ndarray, floor: float) -> np.ndarray:
    """Min-max over the admissible samples (mask), the span floored at floor; 0 where flat or not admissible.

    Shape (S,).
    """
    vals = term[mask]
    lo = float(vals.min())
    hi = float(vals.max())
    span = hi - lo
    if span <= _FLAT_EPS:
        return np.zeros_like(term)
    return np.where(mask, (term - lo) / max(span, floor), 0.0)


def dwa_evaluate(state: DwaState, goal_xy: tuple[float, float], obstacles: np.ndarray,
                 body_radius_m: float, rim_radius_m: float, rim_speed_limit_m_s: float,
                 params: DwaParams, prefer_turn_sign: int = 0) -> DwaEvaluation:
    """Score every sample of the window (no goal-tolerance shortcut). See the module docstring."""
    obs = check_inputs(state, goal_xy, obstacles, body_radius_m)
    return _evaluate(state, goal_xy, obs, body_radius_m, rim_radius_m, rim_speed_limit_m_s, params,
                     prefer_turn_sign)


def _evaluate(state: DwaState, goal_xy: tuple[float, float], obs: np.ndarray, body_radius_m: float,
              rim_radius_m: float, rim_speed_limit_m_s: float, p: DwaParams,
              prefer_turn_sign: int) -> DwaEvaluation:
    """dwa_evaluate on validated inputs."""
    gx, gy = float(goal_xy[0]), float(goal_xy[1])
    d_goal = math.sqrt((gx - state.x_m) ** 2 + (gy - state.y_m) ** 2)
    win = dynamic_window(state, d_goal, p)
    n = p.n_steps()
    dt = p.step_s
    sat = p.saturation_m()
    v_grid = sample_grid(win.v_lo_m_s, win.v_hi_m_s, p.v_samples)
    w_grid = sample_grid(win.omega_lo_rad_s, win.omega_hi_rad_s, p.omega_samples)
    nv, nw = len(v_grid), len(w_grid)
    s_count = nv * nw
    v = np.repeat(v_grid, nw)
    w = np.tile(w_grid, nv)
    near = _prune(state, obs, float(v_grid.max()), n * dt, body_radius_m, sat, p.moving_margin_s)
    # Only when some trajectory may come within the goal tolerance are all its steps needed.
    may_arrive = d_goal - float(v_grid.max()) * n * dt <= p.goal_tolerance_m + _PRUNE_SLACK_M
    traj = _trajectories(state, v_grid, w_grid, n, dt, (gx, gy), near, body_radius_m, sat,
                         p.moving_margin_s, p.goal_tolerance_m if may_arrive else None)
    clearance = traj.clearance_m

    rim_ok = v + np.abs(w) * rim_radius_m <= rim_speed_limit_m_s
    safe = (clearance >= 0.0) & (v <= np.sqrt(2.0 * np.maximum(clearance, 0.0) * p.decel_m_s2)) \
        & (np.abs(w) <= np.sqrt(2.0 * np.maximum(clearance, 0.0) * p.yaw_accel_rad_s2))
    admissible = rim_ok & safe

    d_end = np.sqrt(traj.end_x_m * traj.end_x_m + traj.end_y_m * traj.end_y_m)
    if traj.goal_min_m is None:
        d_min = d_end
        arrives = np.zeros(s_count, dtype=bool)
    else:
        d_min = traj.goal_min_m
        arrives = d_min <= p.goal_tolerance_m
    if p.evaluation == "improved":
        # A trajectory that arrives scores its closest approach, any other its end point.
        goal_term = -np.where(arrives, d_min, d_end)
    else:
        bearing = np.arctan2(-traj.end_y_m, -traj.end_x_m)
        goal_term = np.where(arrives, math.pi, math.pi - np.abs(_wrap_pi(bearing - traj.yaw_end_rad)))
    excess = clearance - p.inflation_m
    clearance_term = np.where(excess < 0.0, p.margin_gain * excess, excess)
    velocity_term = v.copy()

    against = (w * prefer_turn_sign < -p.turn_deadband_rad_s) if prefer_turn_sign != 0 \
        else np.zeros(s_count, dtype=bool)
    score = np.full(s_count, -math.inf)
    if admissible.any():
        goal_floor = p.goal_span_floor_m if p.evaluation == "improved" else p.heading_span_floor_rad
        total = (p.alpha * _normalise(goal_term, admissible, goal_floor)
                 + p.beta * _normalise(clearance_term, admissible, p.clearance_span_floor_m)
                 + p.gamma * _normalise(velocity_term, admissible, p.velocity_span_floor_m_s()))
        total = total - p.reversal_penalty * against
        score[admissible] = total[admissible]
        best = float(score[admissible].max())
        cand = np.flatnonzero(admissible & (score >= best - _TIE_EPS))
        if len(cand) == 1:
            index = int(cand[0])
        else:
            order = np.lexsort((cand, -v[cand], against[cand], np.abs(w[cand])))
            index = int(cand[order[0]])
        status = "ok"
    else:
        # Safest stop: slowest speed (row 0), the turn of most clearance, rim respected if possible.
        row = np.arange(nw)
        ok = rim_ok[row] if rim_ok[row].any() else np.ones(nw, dtype=bool)
        cands = row[ok]
        best_c = float(clearance[cands].max())
        cand = cands[clearance[cands] >= best_c - _TIE_EPS]
        order = np.lexsort((cand, np.abs(w[cand])))
        index = int(cand[order[0]])
        status = "no_admissible"
    return DwaEvaluation(win, v, w, rim_ok, admissible, clearance, goal_term, clearance_term,
                         velocity_term, score, index, status)


def dwa_plan(state: DwaState, goal_xy: tuple[float, float], obstacles: np.ndarray, body_radius_m: float,
             rim_radius_m: float, rim_speed_limit_m_s: float, params: DwaParams,
             prefer_turn_sign: int = 0) -> DwaResult:
    """One DWA command for the reference point.

    obstacles: shape (K, 5) (north_m, east_m, radius_m, v_north_m_s,
    v_east_m_s), predicted at constant velocity; K may be 0.
    body_radius_m: the formation as one vessel. rim_radius_m,
    rim_speed_limit_m_s: the outermost slot's distance and a vessel's top
    speed. prefer_turn_sign: +1 (clockwise), -1 or 0: samples turning the
    other way lose params.reversal_penalty.
    """
    obs = check_inputs(state, goal_xy, obstacles, body_radius_m)
    gx, gy = float(goal_xy[0]), float(goal_xy[1])
    d_goal = math.sqrt((gx - state.x_m) ** 2 + (gy - state.y_m) ** 2)
    if d_goal <= params.goal_tolerance_m:
        c_now = point_clearance(state.x_m, state.y_m, obs, body_radius_m, params.saturation_m(),
                                params.moving_margin_s)
        return DwaResult(0.0, 0.0, 0, 0, c_now, 0.0, "at_goal")
    ev = _evaluate(state, goal_xy, obs, body_radius_m, rim_radius_m, rim_speed_limit_m_s,
                   params, prefer_turn_sign)
    i = ev.index
    if ev.status == "no_admissible":
        logger.debug("dwa: no admissible sample at (%.2f, %.2f): safest stop", state.x_m, state.y_m)
    return DwaResult(float(ev.speed_m_s[i]), float(ev.yaw_rate_rad_s[i]), int(ev.admissible.sum()),
                     len(ev.score), float(ev.clearance_m[i]), float(ev.score[i]), ev.status)
