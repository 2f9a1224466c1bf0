"""The DWA of planner/dwa/ written as plain per-sample Python loops: the reference.

Same window, same sample grid, same rollout (eq. 15, with v constant:
x_k - x_0 = v dt sum_{j<k} cos(yaw_j)), same clearance (every step against
every obstacle, no pruning, no branch and bound), same admissibility (eqs.
18-19 and the rim rule), same floored min-max normalisation and the same
tie-break, one sample, one step and one obstacle at a time with the math
module.  It exists to check the vectorised planner (tests: the same command
on random states) and to measure its speed-up (benchmarks/bench_dwa.py);
do not use it to steer.
"""
from __future__ import annotations

import math

import numpy as np

from planner.dwa import DwaInputError, DwaParams, DwaResult, DwaState
from usv_common.geometry import clamp, wrap_pi

_TIE_EPS = 1e-9
_FLAT_EPS = 1e-9


def _grid(lo: float, hi: float, n: int) -> list[float]:
    mid = 0.5 * (lo + hi)
    half = 0.5 * (hi - lo)
    if n == 1:
        return [mid]
    return [mid + half * ((2.0 * i - (n - 1)) / (n - 1)) for i in range(n)]


def _capsule_distance(ex: float, ey: float, sx: float, sy: float) -> float:
    """Distance from (ex, ey), relative to an obstacle's centre, to the segment 0 -> (sx, sy)."""
    ss = sx * sx + sy * sy
    if ss > 0.0:
        u = (ex * sx + ey * sy) / ss
        u = min(max(u, 0.0), 1.0)
        ex = ex - u * sx
        ey = ey - u * sy
    return math.sqrt(ex * ex + ey * ey)


def _rows(obstacles: np.ndarray) -> list[tuple[float, float, float, float, float]]:
    obs = np.asarray(obstacles, dtype=float)
    if obs.size == 0:
        return []
    if obs.ndim != 2 or obs.shape[1] != 5:
        raise DwaInputError(f"dwa_reference: obstacles must have shape (K, 5), got {obs.shape}")
    rows = [tuple(float(c) for c in row) for row in obs]
    for row in rows:
        if not all(math.isfinite(c) for c in row) or row[2] < 0.0:
            raise DwaInputError(f"dwa_reference: bad obstacle row {row!r}")
    return rows  # type: ignore[return-value]


def _normalised(values: list[float], admissible: list[bool], floor: float) -> list[float]:
    vals = [t for t, ok in zip(values, admissible, strict=True) if ok]
    lo = min(vals)
    hi = max(vals)
    span = hi - lo
    denom = span if span > floor else floor
    out = []
    for t, ok in zip(values, admissible, strict=True):
        out.append((t - lo) / denom if ok and span > _FLAT_EPS else 0.0)
    return out


def dwa_plan_loop(state: DwaState, goal_xy: tuple[float, float], obstacles: np.ndarray,
                  body_radius_m: float, rim_radius_m: float, rim_speed_limit_m_s: float,
                  params: DwaParams, prefer_turn_sign: int = 0) -> DwaResult:
    """The reference DWA: same signature and result as planner.dwa.dwa_plan."""
    p = params
    values = (state.x_m, state.y_m, state.yaw_rad, state.speed_m_s, state.yaw_rate_rad_s,
              float(goal_xy[0]), float(goal_xy[1]), body_radius_m)
    if not all(math.isfinite(v) for v in values) or body_radius_m < 0.0:
        raise DwaInputError(f"dwa_reference: bad state, goal or body radius: {values!r}")
    rows = _rows(obstacles)
    m_s = p.moving_margin_s
    gx, gy = float(goal_xy[0]), float(goal_xy[1])
    sat = p.clearance_cap_m + p.inflation_m
    d_goal = math.sqrt((gx - state.x_m) ** 2 + (gy - state.y_m) ** 2)

    if d_goal <= p.goal_tolerance_m:
        c_now = sat
        for ox, oy, r, ovx, ovy in rows:
            d = _capsule_distance(state.x_m - ox, state.y_m - oy, ovx * m_s, ovy * m_s)
            c_now = min(c_now, (d - r) - body_radius_m)
        return DwaResult(0.0, 0.0, 0, 0, c_now, 0.0, "at_goal")

    # Window: eqs. 16-17 and the braking cap.
    dt_w = p.plan_period_s
    v_lo = clamp(state.speed_m_s - p.decel_m_s2 * dt_w, p.v_min_m_s, p.v_max_m_s)
    v_hi = clamp(state.speed_m_s + p.accel_m_s2 * dt_w, p.v_min_m_s, p.v_max_m_s)
    v_cap = math.sqrt(2.0 * p.decel_m_s2 * max(0.0, d_goal - p.goal_tolerance_m))
    v_hi = max(v_lo, min(v_hi, v_cap))
    w_lo = clamp(state.yaw_rate_rad_s - p.yaw_accel_rad_s2 * dt_w, -p.omega_max_rad_s, p.omega_max_rad_s)
    w_hi = clamp(state.yaw_rate_rad_s + p.yaw_accel_rad_s2 * dt_w, -p.omega_max_rad_s, p.omega_max_rad_s)
    v_grid = _grid(v_lo, v_hi, p.v_samples)
    w_grid = _grid(w_lo, w_hi, p.omega_samples)
    n = max(1, int(round(p.horizon_s / p.step_s)))
    dt = p.step_s

    speeds: list[float] = []
    rates: list[float] = []
    rim_ok: list[bool] = []
    clearances: list[float] = []
    goal_terms: list[float] = []
    for v in v_grid:
        for w in w_grid:
            th = state.yaw_rad
            sum_cos = 0.0
            sum_sin = 0.0
            c = sat
            d_min = math.inf
            gex = gey = 0.0
            for k in range(1, n + 1):
                # Eq. (15) with v constant: x_k - x_0 = v dt sum_{j<k} cos(yaw_j).
                sum_cos += math.cos(th)
                sum_sin += math.sin(th)
                dx = v * dt * sum_cos
                dy = v * dt * sum_sin
                th += w * dt
                t = dt * k
                for ox, oy, r, ovx, ovy in rows:
                    if ovx != 0.0 or ovy != 0.0:
                        ex = dx + (state.x_m - (ox + ovx * t))     # relative to the obstacle now
                        ey = dy + (state.y_m - (oy + ovy * t))
                        d = _capsule_distance(ex, ey, ovx * m_s, ovy * m_s)
                    else:
                        d = _capsule_distance(dx + (state.x_m - ox), dy + (state.y_m - oy), 0.0, 0.0)
                    c = min(c, (d - r) - body_radius_m)
                gex = dx + (state.x_m - gx)                        # relative to the goal
                gey = dy + (state.y_m - gy)
                d_min = min(d_min, math.sqrt(gex * gex + gey * gey))
            d_end = math.sqrt(gex * gex + gey * gey)
            if p.evaluation == "improved":
                goal_terms.append(-(d_min if d_min <= p.goal_tolerance_m else d_end))
            elif d_min <= p.goal_tolerance_m:
                goal_terms.append(math.pi)
            else:
                bearing = math.atan2(-gey, -gex)
                goal_terms.append(math.pi - abs(wrap_pi(bearing - th)))
            speeds.append(v)
            rates.append(w)
            rim_ok.append(v + abs(w) * rim_radius_m <= rim_speed_limit_m_s)
            clearances.append(c)

    admissible = []
    for v, w, c, rim in zip(speeds, rates, clearances, rim_ok, strict=True):
        cc = max(c, 0.0)
        admissible.append(rim and c >= 0.0 and v <= math.sqrt(2.0 * cc * p.decel_m_s2)
                          and abs(w) <= math.sqrt(2.0 * cc * p.yaw_accel_rad_s2))
    count = len(speeds)
    n_adm = sum(1 for a in admissible if a)

    if n_adm == 0:
        nw = len(w_grid)
        row = list(range(nw))
        if any(rim_ok[j] for j in row):
            row = [j for j in row if rim_ok[j]]
        best_c = max(clearances[j] for j in row)
        # the calmest turn among the clearest; ties to the lowest index
        calm_key: tuple[float, int] | None = None
        pick = row[0]
        for j in row:
            if clearances[j] >= best_c - _TIE_EPS:
                calm = (abs(rates[j]), j)
                if calm_key is None or calm < calm_key:
                    calm_key, pick = calm, j
        return DwaResult(speeds[pick], rates[pick], 0, count, clearances[pick], -math.inf, "no_admissible")

    g_floor = p.goal_span_floor_m if p.evaluation == "improved" else p.heading_span_floor_rad
    v_floor = (p.accel_m_s2 + p.decel_m_s2) * p.plan_period_s
    g_hat = _normalised(goal_terms, admissible, g_floor)
    c_terms = []
    for c in clearances:
        excess = c - p.inflation_m
        c_terms.append(p.margin_gain * excess if excess < 0.0 else excess)
    c_hat = _normalised(c_terms, admissible, p.clearance_span_floor_m)
    v_hat = _normalised(speeds, admissible, v_floor)
    scores = []
    againsts = []
    for s in range(count):
        against = prefer_turn_sign != 0 and rates[s] * prefer_turn_sign < -p.turn_deadband_rad_s
        total = p.alpha * g_hat[s] + p.beta * c_hat[s] + p.gamma * v_hat[s]
        total = total - p.reversal_penalty * (1.0 if against else 0.0)
        scores.append(total if admissible[s] else -math.inf)
        againsts.append(against)
    best = max(scores[s] for s in range(count) if admissible[s])
    pick = -1
    best_key: tuple[float, bool, float, int] | None = None
    for s in range(count):
        if admissible[s] and scores[s] >= best - _TIE_EPS:
            key = (abs(rates[s]), againsts[s], -speeds[s], s)
            if best_key is None or key < best_key:
                best_key, pick = key, s
    return DwaResult(speeds[pick], rates[pick], n_adm, count, clearances[pick], scores[pick], "ok")
