"""The vessel's tracking controller: eqs. (22)-(26), with the notes' corrections.

Paper setting (literal): v = K_rho * rho (eq. 24); theta_e is the bearing to
the leader minus the heading (eq. 25, computed with atan2 and wrapped to
(-pi, pi]); w = K_P theta_e + K_I int(theta_e) (eq. 26).

Default setting: the vessel steers along the velocity the leader needs of it,
d = u_leader + K_rho (p_leader - p_hull); the speed is d's component along the
heading and the heading target is d's direction.  On a straight line at rest
error this is eq. (24)-(25) plus the leader's velocity fed forward, which
removes the trail of U / K_rho (note 2).  The leader's path turn rate is fed
forward to the turn command.  The estimated drift of current and wind
(onboard.drift) is taken off d, so d is what the hull must do through the
water; its heading then crabs into a cross current.

Both settings: anti-windup (conditional integration while the turn command
saturates, and the integral term bounded), heading target falling back to
the leader's heading when rho (or |d|) is near 0 (note 6), the integrator
reset on a mode change, and a zero command with a reset integrator on any
non-finite input.  Commands are bounded by the vessel's limits.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from usv_common.geometry import clamp, finite, wrap_pi
from usv_common.params import param
from usv_common.vessel import VesselLimits


@dataclass(frozen=True)
class TrackingParams:
    """Gains of eqs. (24) and (26) and the corrections around them."""

    k_rho: float = param(0.8, "1/s", 0.0, 10.0, "speed gain K_rho of eq. (24)")
    k_p: float = param(1.5, "1/s", 0.0, 20.0, "heading proportional gain K_P of eq. (26)")
    k_i: float = param(0.05, "1/s^2", 0.0, 10.0, "heading integral gain K_I of eq. (26)")
    integral_limit_rad_s: float = param(0.2, "rad/s", 0.0, 5.0, "bound on the integral term's turn-rate contribution")
    rho_min_m: float = param(0.3, "m", 0.0, 10.0, "below this the bearing is undefined: steer to the leader's heading")
    velocity_feedforward: bool = param(True, "-", None, None, "steer along leader velocity + K_rho error (default setting)")
    yaw_rate_feedforward: bool = param(True, "-", None, None, "feed the leader's path turn rate forward (default setting)")
    feedforward_min_speed_m_s: float = param(0.5, "m/s", 0.0, 10.0,
                                             "the path turn rate is fed forward only while the leader is this fast")


@dataclass(frozen=True)
class TrackingState:
    """Integrator of eq. (26) and the mode it was accumulated in."""

    integral_rad_s: float = 0.0   # int(theta_e) dt, rad*s
    mode: int = -1


@dataclass(frozen=True)
class TrackTarget:
    """The leader as the tracker sees it (fleet frame)."""

    x_m: float
    y_m: float
    vx_m_s: float
    vy_m_s: float
    ax_m_s2: float
    ay_m_s2: float
    heading_rad: float  # fallback heading when the bearing is undefined


@dataclass(frozen=True)
class TrackCommand:
    """Forward speed and turn rate (positive clockwise), within the vessel's limits."""

    speed_m_s: float
    yaw_rate_rad_s: float
    saturated: bool


ZERO_COMMAND = TrackCommand(0.0, 0.0, False)
_V_EPS_M_S = 0.05  # below this a velocity has no usable direction


def track(state: TrackingState, x_m: float, y_m: float, yaw_rad: float, target: TrackTarget,
          mode: int, limits: VesselLimits, params: TrackingParams, dt_s: float,
          drift_x_m_s: float = 0.0, drift_y_m_s: float = 0.0) -> tuple[TrackingState, TrackCommand]:
    """One controller step from the hull pose (x, y, yaw) toward the target.

    drift_*: the estimated ground velocity the water and wind add (onboard.drift), removed from
    what is asked of the hull (default setting only: the paper's law has no velocity to correct).
    """
    if not finite(x_m, y_m, yaw_rad, target.x_m, target.y_m, target.vx_m_s, target.vy_m_s,
                  target.ax_m_s2, target.ay_m_s2, target.heading_rad, dt_s, drift_x_m_s, drift_y_m_s) \
            or dt_s <= 0.0:
        return TrackingState(0.0, mode), ZERO_COMMAND
    integral = state.integral_rad_s if state.mode == mode else 0.0
    ex = target.x_m - x_m
    ey = target.y_m - y_m
    rho = math.hypot(ex, ey)
    ch, sh = math.cos(yaw_rad), math.sin(yaw_rad)
    ff_rate = 0.0
    if params.velocity_feedforward:
        # the ground velocity wanted, less what the water and wind give for free
        dx = target.vx_m_s + params.k_rho * ex - drift_x_m_s
        dy = target.vy_m_s + params.k_rho * ey - drift_y_m_s
        speed = dx * ch + dy * sh
        if math.hypot(dx, dy) > _V_EPS_M_S:
            want = math.atan2(dy, dx)
        else:
            want = target.heading_rad
    else:
        speed = params.k_rho * rho
        want = math.atan2(ey, ex) if rho > params.rho_min_m else target.heading_rad
    if params.yaw_rate_feedforward:
        v2 = target.vx_m_s ** 2 + target.vy_m_s ** 2
        # only a leader moving along a path has a turn rate to feed forward: a slow one yanked by the
        # leash or the repulsion has v x a / v^2 of any size and sign, which would hold the heading
        # against the proportional term (seen: a vessel stuck abeam of a current for 50 s)
        if v2 > params.feedforward_min_speed_m_s ** 2:
            ff_rate = clamp((target.vx_m_s * target.ay_m_s2 - target.vy_m_s * target.ax_m_s2) / v2,
                            -limits.max_yaw_rate_rad_s, limits.max_yaw_rate_rad_s)
    theta_e = wrap_pi(want - yaw_rad)
    w_lim = limits.max_yaw_rate_rad_s
    i_lim = params.integral_limit_rad_s
    i_term = clamp(params.k_i * integral, -i_lim, i_lim)
    raw = params.k_p * theta_e + i_term + ff_rate
    # conditional integration: do not wind up toward a saturated side
    if not ((raw >= w_lim and theta_e > 0.0) or (raw <= -w_lim and theta_e < 0.0)):
        integral += theta_e * dt_s
        if params.k_i > 0.0:
            bound = i_lim / params.k_i
            integral = clamp(integral, -bound, bound)
    yaw_rate = clamp(raw, -w_lim, w_lim)
    v_cmd = clamp(speed, 0.0, limits.max_speed_m_s)
    saturated = yaw_rate != raw or v_cmd != speed and speed > 0.0
    return TrackingState(integral, mode), TrackCommand(v_cmd, yaw_rate, saturated)
