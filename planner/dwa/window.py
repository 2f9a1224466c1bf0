"""The dynamic window (eqs. 16-19): the commands reachable within one planning period, and which of them
are admissible.

V = Vm ∩ Vd ∩ Va.  Vm (eq. 16) bounds speed and turn rate; Vd (eq. 17) is what the accelerations reach
within plan_period_s; Va (eq. 18) keeps the commands that can stop before the trajectory's clearance is
used up.  Decisions the paper leaves open:

- when the current speed lies outside Vm the window collapses onto the nearest bound;
- braking: the window's top speed is capped at sqrt(2 decel max(0, d - tol)), so the reference stops on
  the goal;
- the outermost slot: a sample is excluded when v + |omega| rim_radius_m > rim_speed_limit_m_s (the
  vessel there would have to go faster than it can);
- samples are spread symmetrically over the window (exactly 0 in the middle of a symmetric odd grid).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from usv_common.geometry import clamp
from planner.dwa.params import DwaParams, DwaState


@dataclass(frozen=True)
class Window:
    """The dynamic window V = Vm ∩ Vd (eqs. 16-17) with the goal braking cap (m/s, rad/s)."""

    v_lo_m_s: float
    v_hi_m_s: float
    omega_lo_rad_s: float
    omega_hi_rad_s: float


def dynamic_window(state: DwaState, goal_distance_m: float, params: DwaParams) -> Window:
    """Vm ∩ Vd (eqs. 16-17) over one planning period, the speed capped to stop at the goal.

    When the current speed lies outside Vm the window collapses onto the
    nearest bound (the intersection would be empty).
    """
    p = params
    dt = p.plan_period_s
    v_lo = clamp(state.speed_m_s - p.decel_m_s2 * dt, p.v_min_m_s, p.v_max_m_s)
    v_hi = clamp(state.speed_m_s + p.accel_m_s2 * dt, p.v_min_m_s, p.v_max_m_s)
    v_cap = math.sqrt(2.0 * p.decel_m_s2 * max(0.0, goal_distance_m - p.goal_tolerance_m))
    v_hi = max(v_lo, min(v_hi, v_cap))
    w_lo = clamp(state.yaw_rate_rad_s - p.yaw_accel_rad_s2 * dt, -p.omega_max_rad_s, p.omega_max_rad_s)
    w_hi = clamp(state.yaw_rate_rad_s + p.yaw_accel_rad_s2 * dt, -p.omega_max_rad_s, p.omega_max_rad_s)
    return Window(v_lo, v_hi, w_lo, w_hi)


def sample_grid(lo: float, hi: float, n: int) -> np.ndarray:
    """n values from lo to hi, symmetric about the middle (exactly 0 there for a symmetric odd grid). Shape (n,)."""
    mid = 0.5 * (lo + hi)
    half = 0.5 * (hi - lo)
    if n == 1:
        return np.array([mid])
    frac = (2.0 * np.arange(n) - (n - 1)) / (n - 1)
    return mid + half * frac



def admissible(v: np.ndarray, w: np.ndarray, clearance_m: np.ndarray, rim_radius_m: float,
               rim_speed_limit_m_s: float, p: DwaParams) -> tuple[np.ndarray, np.ndarray]:
    """(rim_ok, admissible) of each sample, shape (S,): the outermost slot's speed, then eq. (18).

    v, w: the samples' speed (m/s) and turn rate (rad/s); clearance_m: their trajectories' clearance.
    Admissible: the rim respected, clearance >= 0, v <= sqrt(2 c decel) and |w| <= sqrt(2 c yaw_accel).
    """
    rim_ok = v + np.abs(w) * rim_radius_m <= rim_speed_limit_m_s
    safe = (clearance_m >= 0.0) & (v <= np.sqrt(2.0 * np.maximum(clearance_m, 0.0) * p.decel_m_s2)) \
        & (np.abs(w) <= np.sqrt(2.0 * np.maximum(clearance_m, 0.0) * p.yaw_accel_rad_s2))
    return rim_ok, rim_ok & safe
