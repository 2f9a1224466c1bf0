"""The DWA step: sample the window, roll the samples out, score them with the critics, choose the command.

Decisions the paper leaves open:

- ties (scores within _TIE_EPS of the best) go to the smallest |omega|, then the preferred turn side, then
  the higher speed, then the lowest index;
- no admissible sample: the safest stop, i.e. the slowest speed of the window (maximum deceleration) with
  the turn rate of most clearance (the outermost slot's speed respected if any such sample does);
- within the goal tolerance: the zero command, nothing sampled.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from planner.dwa.critics import Samples, against_turn_side, critics_for, weighted_sum
from planner.dwa.params import DwaParams, DwaResult, DwaState, check_inputs
from planner.dwa.rollout import PRUNE_SLACK_M, point_clearance, prune_obstacles, roll_out
from planner.dwa.window import Window, admissible, dynamic_window, sample_grid

logger = logging.getLogger(__name__)

# Scores closer than this to the best are ties (the two implementations differ by ulps).
_TIE_EPS = 1e-9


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


def dwa_evaluate(state: DwaState, goal_xy: tuple[float, float], obstacles: np.ndarray,
                 body_radius_m: float, rim_radius_m: float, rim_speed_limit_m_s: float,
                 params: DwaParams, prefer_turn_sign: int = 0) -> DwaEvaluation:
    """Score every sample of the window (no goal-tolerance shortcut). See the package docstring."""
    obs = check_inputs(state, goal_xy, obstacles, body_radius_m)
    return _evaluate(state, goal_xy, obs, body_radius_m, rim_radius_m, rim_speed_limit_m_s, params,
                     prefer_turn_sign)


def _best(score: np.ndarray, ok: np.ndarray, v: np.ndarray, w: np.ndarray, against: np.ndarray) -> int:
    """The highest score among ok (S,); ties to the smallest |w|, the preferred side, the higher speed, the index."""
    best = float(score[ok].max())
    cand = np.flatnonzero(ok & (score >= best - _TIE_EPS))
    if len(cand) == 1:
        return int(cand[0])
    order = np.lexsort((cand, -v[cand], against[cand], np.abs(w[cand])))
    return int(cand[order[0]])


def _safest_stop(clearance: np.ndarray, rim_ok: np.ndarray, w: np.ndarray, nw: int) -> int:
    """Slowest speed (row 0), the turn of most clearance, rim respected if possible; ties to the smallest |w|."""
    row = np.arange(nw)
    ok = rim_ok[row] if rim_ok[row].any() else np.ones(nw, dtype=bool)
    cands = row[ok]
    best_c = float(clearance[cands].max())
    cand = cands[clearance[cands] >= best_c - _TIE_EPS]
    order = np.lexsort((cand, np.abs(w[cand])))
    return int(cand[order[0]])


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
    near = prune_obstacles(state, obs, float(v_grid.max()), n * dt, body_radius_m, sat, p.moving_margin_s)
    # Only when some trajectory may come within the goal tolerance are all its steps needed.
    may_arrive = d_goal - float(v_grid.max()) * n * dt <= p.goal_tolerance_m + PRUNE_SLACK_M
    traj = roll_out(state, v_grid, w_grid, n, dt, (gx, gy), near, body_radius_m, sat,
                    p.moving_margin_s, p.goal_tolerance_m if may_arrive else None)
    clearance = traj.clearance_m
    rim_ok, ok = admissible(v, w, clearance, rim_radius_m, rim_speed_limit_m_s, p)

    samples = Samples(v, w, traj)
    critics = critics_for(p)
    goal_term, clearance_term, velocity_term = (c.term(samples, p) for c in critics)
    against = against_turn_side(samples, prefer_turn_sign, p)
    score = np.full(s_count, -math.inf)
    if ok.any():
        total = weighted_sum(critics, (goal_term, clearance_term, velocity_term), ok, against, p)
        score[ok] = total[ok]
        index = _best(score, ok, v, w, against)
        status = "ok"
    else:
        index = _safest_stop(clearance, rim_ok, w, nw)
        status = "no_admissible"
    return DwaEvaluation(win, v, w, rim_ok, ok, clearance, goal_term, clearance_term,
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
