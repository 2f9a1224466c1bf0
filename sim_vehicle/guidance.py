"""The boat's guidance laws: steer to a heading, drive toward a point, hold station (loiter).

Pure functions of (targets, nav solution, ServerParams, HullParams): turn rates in
rad/s (+ clockwise), speeds in m/s, positions in the vehicle's local frame (x
north, y east, m).  ``nav`` is the server's NavSolution (x_m, y_m, yaw_rad and
the ground velocity vel_north_m_s, vel_east_m_s).
"""
from __future__ import annotations

import math
from typing import Any

from sim_vehicle.hull import HullCommand
from usv_common.geometry import wrap_pi

STOP = HullCommand(0.0, 0.0)          # speed and turn-rate targets of zero
# Loiter within LOIT_RADIUS: a resting hull starts back at this fraction of the radius (it overshoots by
# its stopping distance while it turns and speeds up against the current) and keeps driving until it is
# within the settle fraction, so a steady current is held inside the radius, not at its edge.
LOITER_RETURN_FRACTION = 0.75
LOITER_SETTLE_FRACTION = 0.25
LOITER_WEATHERVANE_MIN_M_S = 0.05     # drift below which a loitering hull keeps its heading


def steer_to(heading_rad: float, nav: Any, params: Any, hull: Any) -> float:
    """Proportional heading controller (ATC_STR_ANG_P): turn rate, clamped to the hull's."""
    rate = params.heading_gain_1_s * wrap_pi(heading_rad - nav.yaw_rad)
    limit = hull.max_yaw_rate_rad_s
    return max(-limit, min(limit, rate))


def drive_toward(bearing_rad: float, speed_m_s: float, nav: Any, params: Any, hull: Any) -> HullCommand:
    # ArduPilot loiter: 45 deg of heading error gives 75 % speed, 90 deg or more 50 %.
    err = abs(wrap_pi(bearing_rad - nav.yaw_rad))
    ratio = 1.0 - 0.5 * min(err / (0.5 * math.pi), 1.0)
    return HullCommand(speed_m_s * ratio, steer_to(bearing_rad, nav, params, hull))


def loiter(point: tuple[float, float], returning: bool, nav: Any, params: Any, hull: Any,
           speed_cap_m_s: float) -> tuple[HullCommand, bool]:
    """Station keeping within LOIT_RADIUS, as ArduPilot's boat loiter, holding against a current.

    Returns (command, returning).  ArduPilot asks (distance - radius) x LOIT_SPEED_GAIN of its
    ground-speed loop, which a current pushes to the edge of the radius; here a hull at rest
    starts back at LOITER_RETURN_FRACTION of the radius and asks distance x gain until it is
    within LOITER_SETTLE_FRACTION, so it holds inside the radius whatever the hull model; its
    speed falls with the cosine of the heading error (none at 90 degrees or more) so a
    skid-steer hull turns on the spot rather than being carried off while it turns.
    """
    dn, de = point[0] - nav.x_m, point[1] - nav.y_m
    dist_m = math.hypot(dn, de)
    radius_m = params.loit_radius_m
    if dist_m > LOITER_RETURN_FRACTION * radius_m:
        returning = True
    elif dist_m <= LOITER_SETTLE_FRACTION * radius_m:
        returning = False
    if not returning:
        # Near the point: zero speed, bow turned against the drift (weathervaning), so a hull
        # whose speed loop measures ground speed holds the current on its bow.
        drift_m_s = math.hypot(nav.vel_north_m_s, nav.vel_east_m_s)
        if drift_m_s < LOITER_WEATHERVANE_MIN_M_S:
            return STOP, returning
        return HullCommand(0.0, steer_to(math.atan2(-nav.vel_east_m_s, -nav.vel_north_m_s), nav, params, hull)), \
            returning
    speed = min(dist_m * params.loiter_speed_gain_1_s, speed_cap_m_s)
    bearing_rad = math.atan2(de, dn)
    # Turn (nearly) in place first: sailing on while turning carries the hull off downstream.
    ratio = max(math.cos(wrap_pi(bearing_rad - nav.yaw_rad)), 0.0)
    return HullCommand(speed * ratio, steer_to(bearing_rad, nav, params, hull)), returning
