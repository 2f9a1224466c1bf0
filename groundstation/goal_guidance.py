"""Reference guidance to a goal with the improved DWA (paper 3.3, 4.6).

The whole formation is one larger vessel: its radius is the farthest slot at
the current scale plus a hull radius and a margin; its turn rate is limited
so that the outermost slot never needs more than a vessel can give
(v + |w| r_max <= rim_speed_fraction * v_max of a vessel, the DWA's rim
constraint).  The navigator (route + DWA + oscillation guard + progress
monitor) plans at the DWA's planning period; between plans the reference is
a unicycle following the last command within the window's accelerations,
and its velocity, acceleration, heading rate and heading acceleration feed
eqs. (13)-(14).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from planner.dwa import DwaInputError, DwaState
from planner.navigator import NavState, nav_init, nav_step
from groundstation.reference import GoalPath, ReferenceState
from usv_common.geometry import clamp, wrap_pi
from usv_common.virtual_structure import Shape

if TYPE_CHECKING:
    from groundstation.station import GsConfig


@dataclass(frozen=True)
class GoalState:
    """The navigator's memory and the reference's unicycle motion."""

    nav: NavState
    speed_m_s: float = 0.0
    yaw_rate_rad_s: float = 0.0
    cmd_speed_m_s: float = 0.0
    cmd_yaw_rate_rad_s: float = 0.0
    next_plan_s: float = 0.0
    status: str = "moving"
    reason: str = ""


def body_radius_m(cfg: "GsConfig", shape: Shape, scale: float) -> float:
    """The formation as one vessel: farthest slot + hull radius + margin."""
    return shape.max_radius_m() * scale + cfg.limits.hull_radius_m + cfg.formation.body_margin_m


def rim(cfg: "GsConfig", shape: Shape, scale: float) -> tuple[float, float]:
    """(outermost slot radius, its speed bound): v + |w| r <= bound."""
    return shape.max_radius_m() * scale, cfg.formation.rim_speed_fraction * cfg.limits.max_speed_m_s


def goal_init(cfg: "GsConfig", path: GoalPath, shape: Shape, scale: float,
              start_xy: tuple[float, float] | None = None, heading_rad: float | None = None,
              route_bodies: tuple[float, ...] | None = None) -> GoalState:
    """Plan from the path's start (or from start_xy/heading_rad when a mission resumes).

    route_bodies: the bodies of the allowed configurations (groundstation/adapt.py), the original first.
    """
    xy = path.start_xy if start_xy is None else start_xy
    start = DwaState(xy[0], xy[1], path.heading_rad if heading_rad is None else heading_rad, 0.0, 0.0)
    nav = nav_init(start, path.goal_xy, cfg.obstacles, body_radius_m(cfg, shape, scale), cfg.dwa, route_bodies,
                   cfg.formation.adapt_penalty_m)
    return GoalState(nav, status=nav.status, reason=nav.reason)


def goal_step(g: GoalState, ref: ReferenceState, cfg: "GsConfig", shape: Shape, scale: float,
              t_s: float, dt_s: float, body_m: float | None = None,
              route_bodies: tuple[float, ...] | None = None) -> tuple[GoalState, ReferenceState, str, str]:
    """Plan if due, then move the reference by dt toward the planned (v, w).

    body_m: the DWA's body when the formation adapts (default: body_radius_m of shape and scale);
    route_bodies: the allowed configurations' bodies for the route (groundstation/adapt.py).
    """
    p = cfg.dwa
    assert isinstance(cfg.path, GoalPath)
    cmd_v, cmd_w, nav, status, reason = g.cmd_speed_m_s, g.cmd_yaw_rate_rad_s, g.nav, g.status, g.reason
    next_plan = g.next_plan_s
    if t_s + 1e-9 >= next_plan:
        # obstacles move at constant velocity: where they are now
        obs = cfg.obstacles.copy()
        if len(obs):
            obs[:, 0] += obs[:, 3] * t_s
            obs[:, 1] += obs[:, 4] * t_s
        state = DwaState(ref.x_m, ref.y_m, ref.heading_rad, g.speed_m_s, g.yaw_rate_rad_s)
        r_rim, v_rim = rim(cfg, shape, scale)
        try:
            body = body_radius_m(cfg, shape, scale) if body_m is None else body_m
            nav, out = nav_step(nav, state, cfg.path.goal_xy, obs, body, r_rim, v_rim, p, t_s, cfg.colregs,
                                route_bodies, cfg.formation.adapt_penalty_m)
            cmd_v, cmd_w, status, reason = out.speed_m_s, out.yaw_rate_rad_s, out.status, out.reason
        except DwaInputError as exc:
            # a state the planner cannot plan on (non-finite): the safe output is to stop
            cmd_v, cmd_w, status, reason = 0.0, 0.0, "error", str(exc)
        next_plan = max(next_plan + p.plan_period_s, t_s + 0.5 * p.plan_period_s)
    # the unicycle follows the command within the window's accelerations (eq. 17)
    v0, w0 = g.speed_m_s, g.yaw_rate_rad_s
    v = v0 + clamp(cmd_v - v0, -p.decel_m_s2 * dt_s, p.accel_m_s2 * dt_s)
    w = w0 + clamp(cmd_w - w0, -p.yaw_accel_rad_s2 * dt_s, p.yaw_accel_rad_s2 * dt_s)
    v_dot, w_dot = (v - v0) / dt_s, (w - w0) / dt_s
    heading = wrap_pi(ref.heading_rad + 0.5 * (w0 + w) * dt_s)
    hm = ref.heading_rad + 0.25 * (w0 + w) * dt_s          # mid-step heading
    vm = 0.5 * (v0 + v)
    x = ref.x_m + vm * math.cos(hm) * dt_s
    y = ref.y_m + vm * math.sin(hm) * dt_s
    c, s = math.cos(heading), math.sin(heading)
    new_ref = ReferenceState(
        x, y, v * c, v * s,
        v_dot * c - v * w * s, v_dot * s + v * w * c,       # d/dt of v (cos, sin)
        heading, w, w_dot, ref.waypoint, status == "reached", ref.path_length_m + vm * dt_s)
    return (GoalState(nav, v, w, cmd_v, cmd_w, next_plan, status, reason), new_ref, status, reason)
