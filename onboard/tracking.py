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

Ground-speed autopilots (``speed_reference: ground``, ArduPilot's speed loop
and the simulated Otter behind it): the speed target is ground speed along
the heading, so the along-heading current is the autopilot's business and
the command is u = g . h with g = u_leader + K_rho (p_leader - p_hull) the
ground velocity wanted; only the heading is chosen against the drift,
psi_d = direction of g - c_hat.  With the leader at rest (slower than
``rest_speed_m_s``, as its structure point) the law keeps station as a boat must with two fixed
propellers: g's correction is capped at ``station_speed_m_s``; inside
``station_reverse_range_m`` and in slack water (drift below half
``station_reverse_m_s``: astern thrust is weak, the bow goes into a current)
it backs up (down to ``station_reverse_m_s``) rather than turning round for
a point behind it, with hysteresis on the choice; within a small deadband of |g - c_hat| it keeps its heading; the
heading gain and turn rate are the gentler ``station_k_p`` and
``station_max_yaw_rate_rad_s``, and the yaw-rate feedforward is off (v x a /
v^2 is undefined as the leader stops).  Pointed along g - c_hat with c_hat
the full drift (onboard.drift's cross-heading observer), the bow stands into
the current and a small tilt ferries the hull sideways.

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
    velocity_feedforward: bool = param(True, "-", None, None,
                                       "steer along leader velocity + K_rho error (default setting)")
    yaw_rate_feedforward: bool = param(True, "-", None, None,
                                       "feed the leader's path turn rate forward (default setting)")
    feedforward_min_speed_m_s: float = param(0.5, "m/s", 0.0, 10.0,
                                             "the path turn rate is fed forward only while the leader is this fast")
    speed_reference: str = param("auto", "-", None, None,
                                 "what the autopilot's speed target is: speed through the water (the paper's eq. 1 "
                                 "hull) or ground speed along the heading (ArduPilot's speed loop, set this on a real "
                                 "boat); ground enables the station-keeping law; auto: the simulated hull's "
                                 "(ground for the otter), water elsewhere", choices=("auto", "water", "ground"))
    rest_speed_m_s: float = param(0.1, "m/s", 0.0, 5.0, "ground: leader slower than this is at rest (station keeping)")
    station_k_rho: float = param(0.3, "1/s", 0.0, 10.0,
                                 "ground, at rest: position gain (slower than the heading loop: the hull moves "
                                 "sideways only by turning)")
    station_speed_m_s: float = param(0.4, "m/s", 0.01, 5.0, "ground, at rest: largest correcting ground speed")
    station_reverse_m_s: float = param(0.3, "m/s", 0.0, 5.0, "ground, at rest: largest astern speed")
    station_reverse_range_m: float = param(3.0, "m", 0.0, 100.0,
                                           "ground, at rest: back up to a point behind within this (else turn round)")
    station_reverse_max_drift_m_s: float = param(0.15, "m/s", 0.0, 5.0,
                                                 "ground, at rest: back up only while the drift estimate is below "
                                                 "this (astern thrust is weak: into a stronger current the bow goes)")
    station_deadband_m_s: float = param(0.03, "m/s", 0.0, 1.0,
                                        "ground, at rest: keep the heading while the wanted velocity through the "
                                        "drift is below this")
    station_k_p: float = param(0.8, "1/s", 0.0, 20.0, "ground, at rest: heading gain")
    station_max_yaw_rate_rad_s: float = param(0.3, "rad/s", 0.01, 5.0, "ground, at rest: largest turn rate")


@dataclass(frozen=True)
class TrackingState:
    """Integrator of eq. (26) and the mode it was accumulated in."""

    integral_rad_s: float = 0.0   # int(theta_e) dt, rad*s
    mode: int = -1
    reversing: bool = False       # ground, at rest: backing up to the point (hysteresis)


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
    structure_speed_m_s: float = 0.0   # speed of the structure point the leader follows (rest detection)


@dataclass(frozen=True)
class TrackCommand:
    """Forward speed and turn rate (positive clockwise), within the vessel's limits."""

    speed_m_s: float
    yaw_rate_rad_s: float
    saturated: bool


ZERO_COMMAND = TrackCommand(0.0, 0.0, False)
_V_EPS_M_S = 0.05  # below this a velocity has no usable direction
_REVERSE_ON_COS = -0.2    # point this far behind the beam (cos of the bearing): back up
_REVERSE_OFF_COS = 0.2    # ... until it is this far ahead of it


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
    if params.velocity_feedforward and params.speed_reference == "ground":
        return _track_ground(integral, state.reversing and state.mode == mode, x_m, y_m, yaw_rad, target, mode,
                             limits, params, dt_s, drift_x_m_s, drift_y_m_s)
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


def _heading_rate(integral: float, theta_e: float, ff_rate: float, k_p: float, w_lim: float,
                  params: TrackingParams, dt_s: float) -> tuple[float, float, float]:
    """Eq. (26) with conditional integration: (new integral, bounded rate, raw rate)."""
    i_lim = params.integral_limit_rad_s
    raw = k_p * theta_e + clamp(params.k_i * integral, -i_lim, i_lim) + ff_rate
    if not ((raw >= w_lim and theta_e > 0.0) or (raw <= -w_lim and theta_e < 0.0)):
        integral += theta_e * dt_s
        if params.k_i > 0.0:
            bound = i_lim / params.k_i
            integral = clamp(integral, -bound, bound)
    return integral, clamp(raw, -w_lim, w_lim), raw


def _track_ground(integral: float, reversing: bool, x_m: float, y_m: float, yaw_rad: float, target: TrackTarget,
                  mode: int, limits: VesselLimits, params: TrackingParams, dt_s: float,
                  drift_x_m_s: float, drift_y_m_s: float) -> tuple[TrackingState, TrackCommand]:
    """The default law for a ground-speed autopilot, with station keeping at rest (module docstring)."""
    ex = target.x_m - x_m
    ey = target.y_m - y_m
    ch, sh = math.cos(yaw_rad), math.sin(yaw_rad)
    lead_v2 = target.vx_m_s ** 2 + target.vy_m_s ** 2
    # at rest: the point is still and the leader has come to it (a leader leashed to a far hull is slow too)
    at_rest = lead_v2 < params.rest_speed_m_s ** 2 and not target.structure_speed_m_s >= params.rest_speed_m_s
    k = params.station_k_rho if at_rest else params.k_rho
    cx, cy = k * ex, k * ey
    if at_rest:
        # a slow, capped approach: a hull that cannot brake hard must not be sent fast at a point
        c = math.hypot(cx, cy)
        if c > params.station_speed_m_s:
            cx, cy = cx * params.station_speed_m_s / c, cy * params.station_speed_m_s / c
    # ground velocity wanted; the heading is its direction through the drift
    gx, gy = target.vx_m_s + cx, target.vy_m_s + cy
    dx, dy = gx - drift_x_m_s, gy - drift_y_m_s
    d = math.hypot(dx, dy)
    ff_rate = 0.0
    if at_rest:
        want = math.atan2(dy, dx) if d > params.station_deadband_m_s else yaw_rad
        rho = math.hypot(ex, ey)
        cos_b = math.cos(want - yaw_rad)
        # back up to a point just behind instead of turning round (hysteresis on the choice); astern
        # thrust is weak, so only in slack water: into a current the bow goes
        slack = params.station_reverse_m_s > 0.0 and \
            math.hypot(drift_x_m_s, drift_y_m_s) <= params.station_reverse_max_drift_m_s
        near = rho <= params.station_reverse_range_m
        if not (near and slack):
            reversing = False
        elif reversing:
            reversing = cos_b < _REVERSE_OFF_COS
        else:
            reversing = cos_b < _REVERSE_ON_COS
        if reversing:
            want += math.pi
        k_p = params.station_k_p
        w_lim = min(limits.max_yaw_rate_rad_s, params.station_max_yaw_rate_rad_s)
        # astern near the point only (backing up to it, or easing back bow into a current), not while turning round
        v_lo = -params.station_reverse_m_s if near else 0.0
    else:
        reversing = False
        want = math.atan2(dy, dx) if d > _V_EPS_M_S else target.heading_rad
        if params.yaw_rate_feedforward and lead_v2 > max(params.feedforward_min_speed_m_s, _V_EPS_M_S) ** 2:
            # the leader's path turn rate v x a / v^2: undefined as it slows, so only for a moving leader
            ff_rate = clamp((target.vx_m_s * target.ay_m_s2 - target.vy_m_s * target.ax_m_s2) / lead_v2,
                            -limits.max_yaw_rate_rad_s, limits.max_yaw_rate_rad_s)
        k_p = params.k_p
        w_lim = limits.max_yaw_rate_rad_s
        v_lo = 0.0
    theta_e = wrap_pi(want - yaw_rad)
    integral, yaw_rate, raw = _heading_rate(integral, theta_e, ff_rate, k_p, w_lim, params, dt_s)
    # the autopilot holds ground speed along the heading: ask for g's component there
    speed = gx * ch + gy * sh
    v_cmd = clamp(speed, v_lo, limits.max_speed_m_s)
    saturated = yaw_rate != raw or (v_cmd != speed and speed > 0.0)
    return TrackingState(integral, mode, reversing), TrackCommand(v_cmd, yaw_rate, saturated)
