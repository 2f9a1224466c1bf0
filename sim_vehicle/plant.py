"""The simulated hull as the autopilot sees it: the chosen model behind one step function.

``params.model`` picks the physics:

* ``unicycle``: :func:`sim_vehicle.hull.step`, the command (speed, turn rate)
  applied directly through its lags (today's behaviour, bit for bit);
* ``otter``: usv-sim's speed and turn-rate PI loops
  (:mod:`sim_vehicle.rate_control`) turn the same command into two motor
  commands for the 3-DOF Otter (:mod:`sim_vehicle.otter`), integrated in
  sub-steps of at most MAX_SUBSTEP_S (ArduPilot runs these loops at 50 Hz or
  faster); the wind is a force on the hull.

Both states expose x_m, y_m, yaw_rad, speed_m_s (surge through the water) and
yaw_rate_rad_s.  Pure functions of (state, command, params, current, dt).
"""
from __future__ import annotations

import math
from typing import NamedTuple

from sim_vehicle import otter, rate_control
from sim_vehicle.errors import SimValueError
from sim_vehicle.hull import HullCommand, HullParams, HullState
from sim_vehicle.hull import step as unicycle_step

MAX_SUBSTEP_S = 0.02


class OtterHull(NamedTuple):
    """The Otter's physical state and the state of usv-sim's rate loops that drive it."""

    body: otter.OtterState
    rates: rate_control.RateState = rate_control.RateState()

    @property
    def x_m(self) -> float:
        return self.body.x_m

    @property
    def y_m(self) -> float:
        return self.body.y_m

    @property
    def yaw_rad(self) -> float:
        return self.body.yaw_rad

    @property
    def speed_m_s(self) -> float:
        return self.body.u_r_m_s

    @property
    def yaw_rate_rad_s(self) -> float:
        return self.body.yaw_rate_rad_s


PlantState = HullState | OtterHull


def initial(params: HullParams, x_m: float, y_m: float, yaw_rad: float) -> PlantState:
    """At rest in the water (drifting with the current) at the given pose."""
    if params.model == "otter":
        return OtterHull(otter.OtterState(x_m, y_m, yaw_rad))
    return HullState(x_m, y_m, yaw_rad)


def ground_velocity(state: PlantState, current_m_s: tuple[float, float],
                    params: HullParams) -> tuple[float, float]:
    """Velocity over ground (m/s north, east): through the water plus current (and wind drift)."""
    if isinstance(state, OtterHull):
        return otter.ground_velocity(state.body, *current_m_s)
    c, s = math.cos(state.yaw_rad), math.sin(state.yaw_rad)
    return (state.speed_m_s * c + current_m_s[0] + params.wind_drift_north_m_s,
            state.speed_m_s * s + current_m_s[1] + params.wind_drift_east_m_s)


def step(state: PlantState, cmd: HullCommand, params: HullParams, dt_s: float,
         current_m_s: tuple[float, float] | None = None) -> PlantState:
    """Advance the plant by dt_s under a command held over the step (see the module docstring).

    ``current_m_s`` (north, east) overrides the params' constant current.
    """
    if not isinstance(state, OtterHull):
        return unicycle_step(state, cmd, params, dt_s, current_m_s)
    if not (dt_s > 0.0 and math.isfinite(dt_s)):
        raise SimValueError(f"plant.step: dt_s must be finite and > 0, got {dt_s!r}")
    cur_n, cur_e = (params.current_north_m_s, params.current_east_m_s) if current_m_s is None else current_m_s
    v_cmd, w_cmd = cmd.speed_m_s, cmd.yaw_rate_rad_s
    if not (math.isfinite(v_cmd) and math.isfinite(w_cmd)):
        v_cmd = w_cmd = 0.0                # a corrupt command brakes to a stop
    # astern targets are taken, as ArduPilot Rover's speed loop takes them (the rate loop bounds them
    # to -max_speed); the propellers' weaker astern thrust is the hull's business (otter.thrust_of)
    n_sub = max(1, math.ceil(dt_s / MAX_SUBSTEP_S - 1e-9))
    h = dt_s / n_sub
    body, rates = state.body, state.rates
    for _ in range(n_sub):
        if cmd.motors_off:
            rates, left, right = rate_control.RateState(), 0.0, 0.0
        else:
            c, s = math.cos(body.yaw_rad), math.sin(body.yaw_rad)
            vn, ve = otter.ground_velocity(body, cur_n, cur_e)
            # ArduPilot's forward speed: the ground velocity along the heading (EKF, not through the water).
            fwd = vn * c + ve * s
            rates, throttle, steering = rate_control.update(rates, v_cmd, w_cmd, fwd, body.yaw_rate_rad_s,
                                                            params, h)
            left, right = rate_control.mix_skid(throttle, steering, params.mot_thst_asym)
        wind = otter.wind_force(body.yaw_rad, params.wind_drift_north_m_s, params.wind_drift_east_m_s)
        body = otter.step(body, left, right, cur_n, cur_e, wind, h)
    return OtterHull(body, rates)
