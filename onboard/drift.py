"""Drift estimation: the ground velocity the water and wind add to the hull.

Under a current c (and wind leeway) the hull's ground velocity is its
velocity through the water plus c, so a tracker that asks for ground
velocity d and gets d + c trails its leader by c / K_rho.  The estimate
c_hat is an integral of the tracking error, as in integral line-of-sight
guidance (Borhaug, Pavlov, Pettersen, IEEE CDC 2008): the tracker asks the
water for d - c_hat and

    c_hat' = -k_i * (p_leader - p_hull)

so at rest error the hull's ground velocity is the leader's whatever the
(constant) current, and the closed loop of the position error is
e'' + K_rho e' + k_i e = 0 (critically damped at k_i = K_rho^2 / 4).

The estimate also absorbs whatever else biases the achieved ground velocity:
a compass bias, an autopilot whose speed loop has a steady error.  It is
not told the current, and nothing here assumes how the autopilot controls
speed (through the water or over ground).

Anti-windup and reset rules:
- integrate only while actively steering, with the error inside
  ``gate_m`` (forming from far away is not drift), the command not
  saturated, and the leader in steady motion (moving, not manoeuvring
  hard): the error of a manoeuvre is the hull's lag, and a hull at rest
  cannot show which way the water goes;
- the estimate is bounded by ``limit_m_s`` (a current beyond that is
  beyond what this vessel can fight while keeping speed in hand);
- it is kept through a hold (the water did not change), and reset to zero
  when the own fix is lost or the process starts.

Cross-heading observer (ground-speed autopilots only, ``speed_reference:
ground`` in the tracking parameters): an autopilot that holds ground speed
along the heading cancels the along-heading current itself, so the position
integral above learns only the part across the heading, which is wrong the
moment the heading changes (at rest it can change by anything).  In steady
motion the hull's ground velocity across the heading is the drift's
component there (the autopilot does not act sideways), so

    o' = gain * n (n . v_ground - n . o),     n the starboard unit vector

observes the drift o one direction at a time; every heading the hull takes
adds a direction, and at rest the tracker can point the bow into o.  It
learns only while the heading is steady (``lateral_max_yaw_rate_rad_s``:
the side slip of a turn is not drift) and is bounded like the integral.
The drift the tracker takes off is the sum of the two, and the observer's
innovation is of the sum (the integral may already hold what it sees).

Frame: fleet frame, x north, y east (m/s).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from usv_common.params import param


@dataclass(frozen=True)
class DriftParams:
    """The drift (current and leeway) estimator."""

    enabled: bool = param(True, "-", None, None, "estimate and reject the drift of current and wind (default setting)")
    gain_1_s2: float = param(0.04, "1/s^2", 0.0, 5.0,
                             "integral gain k_i: estimate rate per metre of tracking error "
                             "(critically damped at K_rho^2 / 4)")
    limit_m_s: float = param(1.0, "m/s", 0.0, 10.0, "largest drift estimate (per the estimate's magnitude)")
    gate_m: float = param(3.0, "m", 0.1, 100.0, "integrate only while the hull is within this of its leader")
    min_speed_m_s: float = param(0.2, "m/s", 0.0, 10.0,
                                 "integrate only while the leader moves at least this fast (an underactuated "
                                 "hull at rest cannot show which way the water goes)")
    max_accel_m_s2: float = param(0.1, "m/s^2", 0.0, 10.0,
                                  "integrate only while the leader accelerates (or turns) less than this: "
                                  "the error of a manoeuvre is lag, not drift")
    lateral_gain_1_s: float = param(0.3, "1/s", 0.0, 20.0,
                                    "ground-speed autopilots: rate of the cross-heading drift observer")
    lateral_max_yaw_rate_rad_s: float = param(0.05, "rad/s", 0.0, 5.0,
                                              "observe across the heading only while turning slower than this")


@dataclass(frozen=True)
class DriftState:
    """The estimated drift, fleet frame (m/s)."""

    x_m_s: float = 0.0            # the integral of the tracking error
    y_m_s: float = 0.0
    obs_x_m_s: float = 0.0        # the cross-heading observer (ground-speed autopilots)
    obs_y_m_s: float = 0.0
    yaw_rad: float = math.nan     # heading at the last observation (its rate gates the observer)

    @property
    def total(self) -> tuple[float, float]:
        """The drift the tracker takes off (m/s north, east)."""
        return self.x_m_s + self.obs_x_m_s, self.y_m_s + self.obs_y_m_s


ZERO_DRIFT = DriftState()


def drift_update(state: DriftState, ex_m: float, ey_m: float, leader_speed_m_s: float, leader_accel_m_s2: float,
                 saturated: bool, params: DriftParams, dt_s: float) -> DriftState:
    """One step of the estimator from the tracking error e = leader - hull (m)."""
    if not params.enabled:
        return ZERO_DRIFT
    if saturated or dt_s <= 0.0 or not (math.isfinite(ex_m) and math.isfinite(ey_m)):
        return state
    if (math.hypot(ex_m, ey_m) > params.gate_m or not leader_speed_m_s >= params.min_speed_m_s
            or not leader_accel_m_s2 <= params.max_accel_m_s2):
        return state
    # the hull is behind (e toward the leader): the water pushes against us, c_hat moves opposite e
    x = state.x_m_s - params.gain_1_s2 * ex_m * dt_s
    y = state.y_m_s - params.gain_1_s2 * ey_m * dt_s
    x, y = _bounded(x, y, params.limit_m_s)
    return DriftState(x, y, state.obs_x_m_s, state.obs_y_m_s, state.yaw_rad)


def _bounded(x: float, y: float, limit: float) -> tuple[float, float]:
    mag = math.hypot(x, y)
    if mag > limit:
        k = limit / mag
        return x * k, y * k
    return x, y


def lateral_update(state: DriftState, yaw_rad: float, vx_m_s: float, vy_m_s: float,
                   params: DriftParams, dt_s: float) -> DriftState:
    """One step of the cross-heading observer from the heading and the ground velocity (fleet frame)."""
    if not params.enabled:
        return ZERO_DRIFT
    if dt_s <= 0.0 or not (math.isfinite(yaw_rad) and math.isfinite(vx_m_s) and math.isfinite(vy_m_s)):
        return state
    prev = state.yaw_rad
    x, y = state.obs_x_m_s, state.obs_y_m_s
    steady = math.isfinite(prev) and abs(math.remainder(yaw_rad - prev, math.tau)) <= \
        params.lateral_max_yaw_rate_rad_s * dt_s
    if steady:
        nx, ny = -math.sin(yaw_rad), math.cos(yaw_rad)     # starboard, fleet frame (x north, y east)
        # innovation of the total: the integral may already hold part of this (learnt in motion)
        innov = (vx_m_s - x - state.x_m_s) * nx + (vy_m_s - y - state.y_m_s) * ny
        k = min(1.0, params.lateral_gain_1_s * dt_s) * innov
        x, y = _bounded(x + k * nx, y + k * ny, params.limit_m_s)
    return DriftState(state.x_m_s, state.y_m_s, x, y, yaw_rad)
