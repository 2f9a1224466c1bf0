"""usv-sim's own speed and turn-rate loops, between the GUIDED target and the motors.

As ArduPilot Rover's AR_AttitudeControl: the speed loop (ATC_SPEED_P/I, with
the CRUISE_SPEED / CRUISE_THROTTLE feedforward) turns the speed target into
throttle, measuring speed as the ground velocity along the heading (as
``get_forward_speed`` does, so a head current is felt and the integrator
makes up for it); the turn-rate loop (ATC_STR_RAT_FF/P/I) turns the rate target
into steering.  Targets are slewed by the acceleration limits first
(ATC_ACCEL_MAX / ATC_DECEL_MAX, ATC_STR_ACC_MAX).  Integrators stop growing
while their output is saturated in the direction of the error (anti-windup)
and are reset when the motors are off.  The skid-steer mixer then shares the
motors fairly between the two (left = throttle + steering, right = throttle -
steering, each in [-1, 1]; MOT_STR_THR_MIX 0.5), with MOT_THST_ASYM as
AP_MotorsUGV's skid mixer: the mix is in thrust, astern reaching only
-1/asym of the ahead thrust, and a negative motor output is scaled up by asym
so equal outputs give equal thrust both ways (a pivot then has no net thrust
to creep ahead with).

Units: speed m/s, yaw rate rad/s (+ clockwise), throttle and steering in [-1, 1].
Pure functions of (state, targets, measurements, params, dt).
"""
from __future__ import annotations

from typing import Any, NamedTuple

from usv_common.geometry import clamp


class RateState(NamedTuple):
    """Slewed targets and integrator outputs of the two loops (a NamedTuple: cheap to build)."""

    speed_target_m_s: float = 0.0
    rate_target_rad_s: float = 0.0
    speed_i: float = 0.0          # throttle from the speed integrator
    steer_i: float = 0.0          # steering from the turn-rate integrator


def _slew(current: float, target: float, up: float, down: float, dt_s: float) -> float:
    """Move current toward target at most up*dt (away from zero) or down*dt (toward zero)."""
    step_up = up * dt_s if abs(target) > abs(current) else down * dt_s
    return clamp(target, current - step_up, current + step_up)


def _pi(error: float, ff: float, p: float, i: float, imax: float, integ: float, dt_s: float) -> tuple[float, float]:
    """One PI update with feedforward: (output clamped to [-1, 1], new integrator)."""
    trial = clamp(integ + i * error * dt_s, -imax, imax)
    out = ff + p * error + trial
    if (out > 1.0 and error > 0.0) or (out < -1.0 and error < 0.0):
        trial = integ                 # anti-windup: do not push further into saturation
        out = ff + p * error + trial
    return clamp(out, -1.0, 1.0), trial


def update(state: RateState, speed_target_m_s: float, rate_target_rad_s: float, speed_m_s: float,
           yaw_rate_rad_s: float, params: Any, dt_s: float) -> tuple[RateState, float, float]:
    """(new state, throttle, steering) for the targets and the measured forward speed and turn rate.

    ``params`` is a HullParams (max_*, atc_*, cruise_*).
    """
    v_t = clamp(speed_target_m_s, -params.max_speed_m_s, params.max_speed_m_s)
    w_t = clamp(rate_target_rad_s, -params.max_yaw_rate_rad_s, params.max_yaw_rate_rad_s)
    v_t = _slew(state.speed_target_m_s, v_t, params.max_accel_m_s2, params.max_decel_m_s2, dt_s)
    w_t = _slew(state.rate_target_rad_s, w_t, params.max_yaw_accel_rad_s2, params.max_yaw_accel_rad_s2, dt_s)
    ff_thr = v_t * params.cruise_throttle / params.cruise_speed_m_s
    throttle, speed_i = _pi(v_t - speed_m_s, ff_thr, params.atc_speed_p, params.atc_speed_i,
                            params.atc_speed_imax, state.speed_i, dt_s)
    steering, steer_i = _pi(w_t - yaw_rate_rad_s, params.atc_str_rat_ff * w_t, params.atc_str_rat_p,
                            params.atc_str_rat_i, params.atc_str_rat_imax, state.steer_i, dt_s)
    return RateState(v_t, w_t, speed_i, steer_i), throttle, steering


def mix_skid(throttle: float, steering: float, thrust_asym: float = 1.0) -> tuple[float, float]:
    """Skid-steer mixing: (left, right) motor commands in [-1, 1].

    As AP_MotorsUGV with MOT_STR_THR_MIX = 0.5 (its default): when |throttle| +
    |steering| exceeds 1 both are scaled down by the same factor, so the speed
    loop keeps a say in a hard turn (the Otter's weaker astern thrust would
    otherwise push it ahead whenever it turns on the spot).  ``thrust_asym``
    (MOT_THST_ASYM, >= 1): the steering is kept within what astern thrust can
    balance, and negative outputs are scaled up by it (1: today's mixer exactly).
    """
    throttle = clamp(throttle, -1.0, 1.0)
    steering = clamp(steering, -1.0, 1.0)
    saturation = abs(throttle) + abs(steering)
    if saturation > 1.0:
        throttle, steering = throttle / saturation, steering / saturation
    if thrust_asym <= 1.0:
        return throttle + steering, throttle - steering
    # in thrust (ahead full = 1): astern reaches -1/asym; keep the steering where both motors can follow it
    lower = -1.0 / thrust_asym
    throttle = max(throttle, lower)
    best = 0.5 * (1.0 + lower)
    steer_range = max(throttle, 0.0) - lower if throttle < best else 1.0 - best
    steering = clamp(steering, -steer_range, steer_range)
    left, right = throttle + steering, throttle - steering
    left = clamp(left * thrust_asym if left < 0.0 else left, -1.0, 1.0)
    right = clamp(right * thrust_asym if right < 0.0 else right, -1.0, 1.0)
    return left, right
