"""The formation reference point: eq. (3) with a guidance law per path type.

The reference is a double integrator p' = u, u' = tau (eq. 3).  tau is a
velocity-tracking law: for a line or a circle the wanted velocity is the
cruise speed along the path plus a bounded correction toward it (with the
circle's centripetal acceleration fed forward); for waypoints it is the
line-of-sight to the next point, slowed so it can stop at the last one.
The heading follows the velocity and is kept when the reference stops
(note 7); its rate is the velocity's turn rate (u x tau / |u|^2), which is
what eqs. (13)-(14) need.

The `goal` path (DWA) drives the reference as a unicycle instead: see
groundstation/goal_guidance.py.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from usv_common.geometry import clamp, wrap_pi
from usv_common.params import param

_V_EPS_M_S = 0.05  # below this the velocity has no direction: keep the heading


@dataclass(frozen=True)
class ReferenceParams:
    """Guidance of the reference point."""

    cruise_speed_m_s: float = param(1.0, "m/s", 0.0, 10.0, "speed of the reference along its path")
    max_accel_m_s2: float = param(0.2, "m/s^2", 0.01, 5.0, "bound on |tau| of eq. (3)")
    k_velocity: float = param(0.8, "1/s", 0.01, 10.0, "gain of tau toward the wanted velocity")
    k_cross: float = param(0.2, "1/s", 0.0, 5.0, "cross-track correction gain toward a line or circle")
    max_cross_fraction: float = param(0.5, "-", 0.0, 1.0, "cross-track correction bound, as a fraction of cruise")
    waypoint_radius_m: float = param(2.0, "m", 0.1, 100.0, "switch to the next waypoint within this")
    goal_tolerance_m: float = param(1.0, "m", 0.05, 50.0, "the path is done within this of its last point")
    max_heading_accel_rad_s2: float = param(0.5, "rad/s^2", 0.0, 10.0, "bound on the broadcast heading acceleration")


@dataclass(frozen=True)
class LinePath:
    """Straight line from start along heading (rad, clockwise from north)."""

    start_xy: tuple[float, float]
    heading_rad: float


@dataclass(frozen=True)
class CirclePath:
    """Circle about centre; clockwise seen from above when clockwise is true."""

    centre_xy: tuple[float, float]
    radius_m: float
    clockwise: bool
    start_angle_rad: float  # bearing of the start point from the centre, clockwise from north


@dataclass(frozen=True)
class WaypointPath:
    """A list of points visited in order from start; the reference stops at the last."""

    start_xy: tuple[float, float]
    points: tuple[tuple[float, float], ...]


@dataclass(frozen=True)
class GoalPath:
    """Go from start to goal with the DWA around the obstacles."""

    start_xy: tuple[float, float]
    heading_rad: float
    goal_xy: tuple[float, float]


Path = LinePath | CirclePath | WaypointPath | GoalPath


@dataclass(frozen=True)
class ReferenceState:
    """The reference point in the fleet frame, with its heading (clockwise from north)."""

    x_m: float
    y_m: float
    vx_m_s: float = 0.0
    vy_m_s: float = 0.0
    ax_m_s2: float = 0.0
    ay_m_s2: float = 0.0
    heading_rad: float = 0.0
    heading_rate_rad_s: float = 0.0
    heading_accel_rad_s2: float = 0.0
    waypoint: int = 0
    done: bool = False
    path_length_m: float = 0.0


def path_start(path: Path) -> ReferenceState:
    """The reference at rest at the start of its path, heading along it."""
    if isinstance(path, LinePath):
        return ReferenceState(path.start_xy[0], path.start_xy[1], heading_rad=wrap_pi(path.heading_rad))
    if isinstance(path, CirclePath):
        a = path.start_angle_rad
        x = path.centre_xy[0] + path.radius_m * math.cos(a)
        y = path.centre_xy[1] + path.radius_m * math.sin(a)
        heading = a + (math.pi / 2 if path.clockwise else -math.pi / 2)
        return ReferenceState(x, y, heading_rad=wrap_pi(heading))
    if isinstance(path, WaypointPath):
        first = path.points[0]
        heading = math.atan2(first[1] - path.start_xy[1], first[0] - path.start_xy[0])
        return ReferenceState(path.start_xy[0], path.start_xy[1], heading_rad=heading)
    return ReferenceState(path.start_xy[0], path.start_xy[1], heading_rad=wrap_pi(path.heading_rad))


def _wanted(state: ReferenceState, path: Path, p: ReferenceParams) -> tuple[float, float, float, float, int, bool]:
    """(wanted vx, vy, feedforward ax, ay, waypoint index, done) for line, circle and waypoints."""
    cruise = p.cruise_speed_m_s
    cross_max = p.max_cross_fraction * cruise
    if isinstance(path, LinePath):
        tx, ty = math.cos(path.heading_rad), math.sin(path.heading_rad)
        nx, ny = -ty, tx
        e = (state.x_m - path.start_xy[0]) * nx + (state.y_m - path.start_xy[1]) * ny
        c = clamp(-p.k_cross * e, -cross_max, cross_max)
        return cruise * tx + c * nx, cruise * ty + c * ny, 0.0, 0.0, 0, False
    if isinstance(path, CirclePath):
        rx, ry = state.x_m - path.centre_xy[0], state.y_m - path.centre_xy[1]
        r = math.hypot(rx, ry)
        if r < 1e-6:
            rx, ry, r = 1.0, 0.0, 1.0
        ox, oy = rx / r, ry / r                      # outward unit
        sgn = 1.0 if path.clockwise else -1.0
        tx, ty = -sgn * oy, sgn * ox                  # clockwise: outward turned +90 deg
        c = clamp(p.k_cross * (path.radius_m - r), -cross_max, cross_max)
        ac = cruise * cruise / path.radius_m          # centripetal, inward
        return cruise * tx + c * ox, cruise * ty + c * oy, -ac * ox, -ac * oy, 0, False
    if isinstance(path, WaypointPath):
        i = state.waypoint
        pts = path.points
        while i < len(pts) - 1 and math.hypot(pts[i][0] - state.x_m, pts[i][1] - state.y_m) <= p.waypoint_radius_m:
            i += 1
        dx, dy = pts[i][0] - state.x_m, pts[i][1] - state.y_m
        d = math.hypot(dx, dy)
        last = i == len(pts) - 1
        if last and d <= p.goal_tolerance_m and math.hypot(state.vx_m_s, state.vy_m_s) < _V_EPS_M_S:
            return 0.0, 0.0, 0.0, 0.0, i, True
        speed = cruise
        if last:
            # stop at the last point: v <= sqrt(2 a d), and slow linearly in the last metres
            speed = min(cruise, math.sqrt(2.0 * 0.5 * p.max_accel_m_s2 * d), p.k_velocity * d)
        if d < 1e-9:
            return 0.0, 0.0, 0.0, 0.0, i, last
        return speed * dx / d, speed * dy / d, 0.0, 0.0, i, False
    raise TypeError(f"reference guidance does not drive {type(path).__name__}")


def heading_from_velocity(vx: float, vy: float, ax: float, ay: float, last_heading: float) -> tuple[float, float]:
    """Heading of the velocity and its rate (clockwise positive); kept when stopped."""
    v2 = vx * vx + vy * vy
    if v2 < _V_EPS_M_S ** 2:
        return last_heading, 0.0
    return math.atan2(vy, vx), (vx * ay - vy * ax) / v2


def reference_step(state: ReferenceState, path: Path, p: ReferenceParams, dt_s: float) -> ReferenceState:
    """Advance the reference by dt along a line, circle or waypoint path (eq. 3)."""
    if state.done:
        return ReferenceState(state.x_m, state.y_m, heading_rad=state.heading_rad,
                              waypoint=state.waypoint, done=True, path_length_m=state.path_length_m)
    wvx, wvy, ffx, ffy, wp, done = _wanted(state, path, p)
    if done:
        return ReferenceState(state.x_m, state.y_m, heading_rad=state.heading_rad, waypoint=wp, done=True,
                              path_length_m=state.path_length_m)
    ax = ffx + p.k_velocity * (wvx - state.vx_m_s)
    ay = ffy + p.k_velocity * (wvy - state.vy_m_s)
    a = math.hypot(ax, ay)
    if a > p.max_accel_m_s2:
        ax *= p.max_accel_m_s2 / a
        ay *= p.max_accel_m_s2 / a
    vx = state.vx_m_s + ax * dt_s
    vy = state.vy_m_s + ay * dt_s
    x = state.x_m + vx * dt_s
    y = state.y_m + vy * dt_s
    heading, rate = heading_from_velocity(vx, vy, ax, ay, state.heading_rad)
    accel = clamp((rate - state.heading_rate_rad_s) / dt_s, -p.max_heading_accel_rad_s2, p.max_heading_accel_rad_s2)
    return ReferenceState(x, y, vx, vy, ax, ay, heading, rate, accel, wp, False,
                          state.path_length_m + math.hypot(vx, vy) * dt_s)
