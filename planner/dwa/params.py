"""The DWA's parameters, the reference point's state, the result and the input check.

Frame: x north (m), y east (m), yaw clockwise from north (rad), turn rate positive clockwise.
Obstacles are rows (north_m, east_m, radius_m, v_north_m_s, v_east_m_s), predicted at constant velocity.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from usv_common.errors import UsvError
from usv_common.params import param

EVALUATIONS = ("improved", "original")
OBSTACLE_COLUMNS = 5  # north_m, east_m, radius_m, v_north_m_s, v_east_m_s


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

