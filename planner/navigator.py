"""Goal seeking for the reference point: global route + DWA + oscillation guard + progress monitor.

A pure state machine: ``nav_init`` plans a route around the static
obstacles, ``nav_step`` (called at the planning rate with the simulated or
monotonic time t_s) returns the next state and one command.

- Route: a visibility graph around the static obstacles (speed below
  static_speed_m_s) inflated by body radius + inflation + route margin
  (planner/route.py).  Moving obstacles are left to the DWA.
- Subgoal: the current waypoint; advance when within switch_radius_m of it
  or when the next one is visible with the inflation margin.  Re-plan when the
  straight line to the subgoal would hit a static obstacle (blocked).
- Give way: a moving obstacle crossing (not overtaking, not head-on) whose
  closest approach to our straight run to the subgoal is too close within
  encounter_lookahead_s makes the subgoal a point astern of it; in its
  short horizon the DWA alone turns ahead of a crossing boat and ends up
  escorting it.  With the rules of the road (colregs, the default setting)
  this is replaced by planner/colregs.py: each encounter classified
  (head-on, crossing give-way or stand-on, overtaking) and one early,
  substantial course alteration held, the DWA preferring its side.
- Turning onto the goal: the top speed is capped so the turning circle
  the rim allows reaches the goal (turn_speed_cap); a big formation
  otherwise orbits a goal inside its turning circle.
- Oscillation guard: after the turn side changes, the DWA prefers the new
  side for turn_hold_s (prefer_turn_sign), so it cannot flip every tick.
- Progress: the remaining route length (to the subgoal, then along the
  route) must shrink by stuck_progress_m within stuck_window_s, else the
  output is "stuck" for that tick and the route is re-planned from here;
  after max_replans such re-plans without getting closer to the goal than
  ever before (by stuck_progress_m), the goal is "unreachable".
  A goal inside an obstacle or enclosed is "unreachable" at once.  So with
  the defaults a goal is given up within 3 x 15 s = 45 s of no progress.

Statuses: "moving", "reached" (zero command, sticky until the goal changes),
"stuck" (one tick, re-planned), "unreachable" (zero command, sticky, with
the reason).
"""
from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass

import numpy as np

from planner.colregs import ColregsParams, Encounter, aside_point, colregs_step, still_coming
from planner.dwa import DwaParams, DwaResult, DwaState, check_inputs, dwa_plan, point_clearance
from planner.route import Route, plan_route, segment_clear

logger = logging.getLogger(__name__)

_EVENTS_KEPT = 200    # decisions kept in the navigator's state
_KEEP_COURSE_RAD_S = 1e-3  # the DWA's turn-rate bound while standing on by slowing (the course is kept)
_GOAL_CHANGE_M = 1e-6  # a goal moved by more than this is a new goal
_CROSSING_COS = math.cos(math.radians(30.0))  # tracks within 30 deg of ours (or opposed) do not cross


@dataclass(frozen=True)
class NavState:
    """Navigator memory between ticks (fleet frame, m; times in s of the injected clock)."""

    goal_xy: tuple[float, float]
    route: Route
    wp_index: int
    last_turn_sign: int
    turn_changed_t_s: float
    best_remaining_m: float
    best_t_s: float          # nan until the first step
    status: str
    reason: str
    replans: int             # every re-plan (blocked or stuck)
    stuck_count: int         # stuck re-plans since the last record approach to the goal
    record_goal_m: float     # closest straight-line distance to the goal so far
    reversals: int           # changes of turn side (diagnostics)
    route_body_m: float = math.nan           # the body the route was planned for (m)
    encounters: tuple[Encounter, ...] = ()   # COLREGs encounters in progress
    aside_xy: tuple[float, float] | None = None  # at the goal: the point held while a vessel goes by
    events: tuple[tuple[float, str], ...] = ()  # decisions (t_s, text), the last _EVENTS_KEPT


@dataclass(frozen=True)
class NavOutput:
    """One command for the reference point (m/s, rad/s clockwise) with the navigator's view."""

    speed_m_s: float
    yaw_rate_rad_s: float
    status: str
    reason: str
    subgoal_xy: tuple[float, float]
    dwa: DwaResult


def _static(obstacles: np.ndarray, params: DwaParams) -> np.ndarray:
    """Rows of obstacles (K, 5) slower than static_speed_m_s."""
    if len(obstacles) == 0:
        return obstacles
    speed = np.hypot(obstacles[:, 3], obstacles[:, 4])
    static: np.ndarray = obstacles[speed <= params.static_speed_m_s]
    return static


def _route_clearance(body_radius_m: float, params: DwaParams) -> float:
    return body_radius_m + params.inflation_m + params.route_margin_m


def _plan(xy: tuple[float, float], goal_xy: tuple[float, float], static: np.ndarray,
          body_radius_m: float, params: DwaParams) -> Route:
    return plan_route(xy, goal_xy, static, _route_clearance(body_radius_m, params),
                      hard_clearance_m=body_radius_m, polygon_sides=params.route_polygon_sides)


def _plan_best(xy: tuple[float, float], goal_xy: tuple[float, float], static: np.ndarray,
               bodies: tuple[float, ...], params: DwaParams, penalty_m: float) -> tuple[Route, float]:
    """The route of the allowed body (first: the formation as it is) that is shortest, others paying penalty_m.

    Unreachable only when no body has a route; the reason names each.
    """
    best: tuple[float, Route, float] | None = None
    reasons = []
    for k, body in enumerate(bodies):
        r = _plan(xy, goal_xy, static, body, params)
        if not r.reachable:
            reasons.append(f"body {body:.1f} m: {r.reason}")
            continue
        cost = r.length_m + (penalty_m if k else 0.0)
        if best is None or cost < best[0] - 1e-9:
            best = (cost, r, body)
    if best is None:
        if len(bodies) == 1:
            return _plan(xy, goal_xy, static, bodies[0], params), bodies[0]
        why = "no route for any allowed configuration: " + "; ".join(reasons)
        return Route(False, (), math.inf, why), bodies[-1]
    return best[1], best[2]


def _astern_subgoal(xy: tuple[float, float], subgoal: tuple[float, float], obstacles: np.ndarray,
                    body_radius_m: float, params: DwaParams) -> tuple[float, float] | None:
    """A point astern of the most urgent crossing vessel, or None when none threatens.

    Our run is taken straight to the subgoal at v_max; a moving obstacle
    threatens when the closest point of approach (both at constant velocity)
    comes within its radius + body + inflation + route margin before
    encounter_lookahead_s.  Aiming astern of it is the give-way manoeuvre the
    DWA cannot find alone: in its short horizon, turning ahead of a crossing
    vessel looks safer than turning behind it.
    """
    p = params
    if p.encounter_lookahead_s <= 0.0 or len(obstacles) == 0:
        return None
    speed = np.hypot(obstacles[:, 3], obstacles[:, 4])
    moving = obstacles[speed > p.static_speed_m_s]
    if len(moving) == 0:
        return None
    bx, by = subgoal[0] - xy[0], subgoal[1] - xy[1]
    dist = math.hypot(bx, by)
    if dist <= 0.0:
        return None
    ux, uy = p.v_max_m_s * bx / dist, p.v_max_m_s * by / dist
    rx = moving[:, 0] - xy[0]
    ry = moving[:, 1] - xy[1]
    vx = moving[:, 3] - ux
    vy = moving[:, 4] - uy
    vv = np.maximum(vx * vx + vy * vy, 1e-12)
    t_cpa = np.clip(-(rx * vx + ry * vy) / vv, 0.0, min(p.encounter_lookahead_s, dist / p.v_max_m_s))
    d_cpa = np.hypot(rx + vx * t_cpa, ry + vy * t_cpa)
    keep = moving[:, 2] + body_radius_m + p.inflation_m + p.route_margin_m
    # Crossing only: overtaking and head-on encounters stay with the DWA.
    cos_angle = (moving[:, 3] * ux + moving[:, 4] * uy) / (np.hypot(moving[:, 3], moving[:, 4]) * p.v_max_m_s)
    threat = np.flatnonzero((d_cpa < keep) & (np.abs(cos_angle) < _CROSSING_COS))
    if len(threat) == 0:
        return None
    k = int(threat[np.argmin(t_cpa[threat])])
    o = moving[k]
    sp = math.hypot(o[3], o[4])
    return (float(o[0] - o[3] / sp * keep[k]), float(o[1] - o[4] / sp * keep[k]))


def turn_speed_cap(state: DwaState, subgoal: tuple[float, float], rim_radius_m: float,
                   rim_speed_limit_m_s: float, params: DwaParams) -> float:
    """Top speed (m/s) at which the formation can still turn onto the subgoal instead of orbiting it.

    The circle tangent to the heading through the subgoal has radius
    R = d / (2 |sin a|) (d the distance, a the bearing off the bow).  At speed
    v the turn rate is bounded by omega_max and by the rim, (V - v) / r, so
    the turn radius v / omega fits R for v <= min(R omega_max, R V / (r + R)).
    A large formation (r big) must slow to turn: without this the DWA keeps
    its speed and circles a goal inside its turning circle.
    """
    dx, dy = subgoal[0] - state.x_m, subgoal[1] - state.y_m
    d = math.hypot(dx, dy)
    a = math.remainder(math.atan2(dy, dx) - state.yaw_rad, 2.0 * math.pi)
    s = abs(math.sin(a)) if abs(a) < 0.5 * math.pi else 1.0        # behind the beam: the tightest circle
    if s < 1e-6 or d <= 0.0:
        return params.v_max_m_s
    r_need = d / (2.0 * s)
    cap = min(r_need * params.omega_max_rad_s, r_need * rim_speed_limit_m_s / (rim_radius_m + r_need))
    return min(params.v_max_m_s, cap)


def _remaining_m(xy: tuple[float, float], route: Route, index: int) -> float:
    """Distance to waypoint index, then along the route to its end (m)."""
    wps = route.waypoints
    if not wps:
        return math.inf
    total = math.hypot(wps[index][0] - xy[0], wps[index][1] - xy[1])
    for a, b in zip(wps[index:-1], wps[index + 1:], strict=True):
        total += math.hypot(b[0] - a[0], b[1] - a[1])
    return total


def nav_init(start: DwaState, goal_xy: tuple[float, float], obstacles: np.ndarray,
             body_radius_m: float, params: DwaParams, route_bodies: tuple[float, ...] | None = None,
             route_penalty_m: float = 0.0) -> NavState:
    """Plan the route for a new goal. obstacles (K, 5) as for dwa_plan.

    route_bodies: the bodies (m) of the configurations the formation may take
    (groundstation/adapt.py), the one in force first; the route is planned for
    the best of them (others pay route_penalty_m).  Default: body_radius_m only.
    """
    obs = check_inputs(start, goal_xy, obstacles, body_radius_m)
    goal = (float(goal_xy[0]), float(goal_xy[1]))
    bodies = route_bodies or (body_radius_m,)
    route, route_body = _plan_best((start.x_m, start.y_m), goal, _static(obs, params), bodies, params,
                                   route_penalty_m)
    status = "moving" if route.reachable else "unreachable"
    if not route.reachable:
        logger.warning("navigator: goal %s unreachable: %s", goal, route.reason)
    record = math.hypot(goal[0] - start.x_m, goal[1] - start.y_m)
    return NavState(goal, route, 0, 0, -math.inf, math.inf, math.nan, status, route.reason, 0, 0, record, 0,
                    route_body)


def _stop(nav: NavState, state: DwaState, obs: np.ndarray, body_radius_m: float,
          params: DwaParams) -> NavOutput:
    """Zero command (the DWA's at-goal answer), for "reached" and "unreachable"."""
    c_now = point_clearance(state.x_m, state.y_m, obs, body_radius_m, params.saturation_m())
    res = DwaResult(0.0, 0.0, 0, 0, c_now, 0.0, "at_goal")
    return NavOutput(0.0, 0.0, nav.status, nav.reason, nav.goal_xy, res)


def nav_step(nav: NavState, state: DwaState, goal_xy: tuple[float, float], obstacles: np.ndarray,
             body_radius_m: float, rim_radius_m: float, rim_speed_limit_m_s: float,
             params: DwaParams, t_s: float, colregs: ColregsParams | None = None,
             route_bodies: tuple[float, ...] | None = None, route_penalty_m: float = 0.0
             ) -> tuple[NavState, NavOutput]:
    """One planning tick at time t_s (s). Returns the new state and the command.

    colregs: the rules of the road for moving obstacles (planner/colregs.py);
    None or disabled: the plain give-way astern of crossing vessels.
    route_bodies, route_penalty_m: as for nav_init (re-plans choose again).
    """
    p = params
    obs = check_inputs(state, goal_xy, obstacles, body_radius_m)
    if not math.isfinite(t_s):
        raise ValueError(f"navigator: non-finite time {t_s!r}")
    goal = (float(goal_xy[0]), float(goal_xy[1]))
    if math.hypot(goal[0] - nav.goal_xy[0], goal[1] - nav.goal_xy[1]) > _GOAL_CHANGE_M:
        nav = dataclasses.replace(nav_init(state, goal, obs, body_radius_m, p, route_bodies, route_penalty_m),
                                  events=nav.events)
    xy = (state.x_m, state.y_m)
    d_goal = math.hypot(goal[0] - xy[0], goal[1] - xy[1])
    if colregs is not None and colregs.enabled:
        aside, why = nav.aside_xy, nav.reason
        if aside is None and (nav.status == "reached" or d_goal <= p.goal_tolerance_m):
            aside, why = aside_point(xy, state.yaw_rad, obs, body_radius_m, p.inflation_m, p.static_speed_m_s, colregs)
            if aside is not None:
                logger.info("navigator: t=%.1f s: %s", t_s, why)
                nav = dataclasses.replace(nav, events=(nav.events + ((t_s, f"t={t_s:.1f} s: {why}"),))[-_EVENTS_KEPT:])
        elif aside is not None and not still_coming(xy, obs, body_radius_m, p.inflation_m, p.static_speed_m_s,
                                                    colregs):
            aside = None                     # it has gone by: back to the goal
            nav = dataclasses.replace(nav, aside_xy=None, reason="", best_t_s=math.nan)
        if aside is not None:
            # at the goal, a vessel would run into the formation: hold a point aside (status moving)
            nav = dataclasses.replace(nav, status="moving", reason=why, aside_xy=aside, best_t_s=math.nan)
            res = dwa_plan(state, aside, obs, body_radius_m, rim_radius_m, rim_speed_limit_m_s, p, 0)
            return nav, NavOutput(res.speed_m_s, res.yaw_rate_rad_s, "moving", why, aside, res)
    if nav.status in ("unreachable", "reached"):
        return nav, _stop(nav, state, obs, body_radius_m, p)

    if d_goal <= p.goal_tolerance_m:
        nav = dataclasses.replace(nav, status="reached", reason="")
        return nav, _stop(nav, state, obs, body_radius_m, p)

    static = _static(obs, p)
    bodies = route_bodies or (body_radius_m,)
    # without alternatives the route follows the body as it is (an operator may scale it)
    route_body = nav.route_body_m if route_bodies and math.isfinite(nav.route_body_m) else body_radius_m
    hard_r = static[:, 2] + route_body
    keep_r = static[:, 2] + route_body + p.inflation_m
    centres = static[:, :2]
    route, idx = nav.route, nav.wp_index
    replans, reason = nav.replans, ""

    # Re-plan when the straight line to the subgoal would hit a static obstacle.
    if not segment_clear(xy, route.waypoints[idx], centres, hard_r):
        (route, route_body), idx, replans = _plan_best(xy, goal, static, bodies, p, route_penalty_m), 0, replans + 1
        reason = "re-planned: the leg to the subgoal was blocked"
        logger.info("navigator: %s at (%.1f, %.1f)", reason, xy[0], xy[1])
        if not route.reachable:
            nav = dataclasses.replace(nav, route=route, wp_index=0, status="unreachable",
                                      reason=route.reason, replans=replans)
            return nav, _stop(nav, state, obs, body_radius_m, p)
        nav = dataclasses.replace(nav, best_remaining_m=math.inf, best_t_s=math.nan)

    # Advance: close to the subgoal, or the next waypoint already in view with the margin.
    wps = route.waypoints
    while idx < len(wps) - 1:
        near = math.hypot(wps[idx][0] - xy[0], wps[idx][1] - xy[1]) <= p.switch_radius_m
        if near or segment_clear(xy, wps[idx + 1], centres, keep_r):
            idx += 1
        else:
            break

    # Progress monitor on the remaining route length.
    remaining = _remaining_m(xy, route, idx)
    best_m, best_t = nav.best_remaining_m, nav.best_t_s
    if math.isnan(best_t) or remaining < best_m - p.stuck_progress_m:
        best_m, best_t = remaining, t_s
    status = "moving"
    stuck_count, record = nav.stuck_count, nav.record_goal_m
    if d_goal < record - p.stuck_progress_m:
        # Closer than ever: earlier stuck episodes were transient. Bounded: at most d0 / stuck_progress_m times.
        stuck_count, record = 0, d_goal
    if t_s - best_t > p.stuck_window_s:
        stuck_count += 1
        if stuck_count > p.max_replans:
            why = (f"no progress of {p.stuck_progress_m:.1f} m in {p.stuck_window_s:.0f} s "
                   f"after {p.max_replans} re-plans; {remaining:.1f} m of route left")
            logger.warning("navigator: goal %s unreachable: %s", goal, why)
            nav = dataclasses.replace(nav, route=route, wp_index=idx, status="unreachable",
                                      reason=why, replans=replans, stuck_count=stuck_count,
                                      record_goal_m=record)
            return nav, _stop(nav, state, obs, body_radius_m, p)
        (route, route_body), idx, replans = _plan_best(xy, goal, static, bodies, p, route_penalty_m), 0, replans + 1
        status = "stuck"
        reason = f"stuck: no progress of {p.stuck_progress_m:.1f} m in {p.stuck_window_s:.0f} s; re-planned"
        logger.info("navigator: %s (%d of %d)", reason, stuck_count, p.max_replans)
        if not route.reachable:
            nav = dataclasses.replace(nav, route=route, wp_index=0, status="unreachable",
                                      reason=route.reason, replans=replans, stuck_count=stuck_count)
            return nav, _stop(nav, state, obs, body_radius_m, p)
        best_m, best_t = _remaining_m(xy, route, 0), t_s

    # Oscillation guard: keep the side chosen last for turn_hold_s.
    prefer = nav.last_turn_sign if t_s - nav.turn_changed_t_s < p.turn_hold_s else 0
    subgoal = route.waypoints[idx]
    encounters, events, plan_p = nav.encounters, nav.events, p
    if colregs is not None and colregs.enabled:
        run = math.atan2(subgoal[1] - xy[1], subgoal[0] - xy[0])
        encounters, rules, new = colregs_step(encounters, xy, run, p.v_max_m_s, obs, body_radius_m, p.inflation_m,
                                              p.static_speed_m_s, colregs, t_s)
        for text in new:
            logger.info("navigator: %s", text)
        if new:
            events = (events + tuple((t_s, text) for text in new))[-_EVENTS_KEPT:]
        if rules.subgoal_xy is not None:
            subgoal, prefer = rules.subgoal_xy, rules.prefer_turn_sign
            plan_p = dataclasses.replace(p, reversal_penalty=colregs.turn_penalty)
            off = abs(math.remainder((rules.course_rad or 0.0) - state.yaw_rad, 2.0 * math.pi))
            if rules.speed_cap_m_s is not None:
                # standing on by slowing: the course is kept
                plan_p = dataclasses.replace(plan_p, v_max_m_s=max(p.v_min_m_s + 0.05, rules.speed_cap_m_s),
                                             omega_max_rad_s=_KEEP_COURSE_RAD_S)
            elif off > math.radians(colregs.on_course_deg):
                # slow enough that the outermost slot allows a readily apparent turn rate
                v_turn = rim_speed_limit_m_s - colregs.turn_rate_rad_s * rim_radius_m
                v_cap = max(p.v_min_m_s + 0.05, min(p.v_max_m_s, v_turn))
                plan_p = dataclasses.replace(plan_p, v_max_m_s=v_cap)
            reason = reason or rules.reason
    else:
        astern = _astern_subgoal(xy, subgoal, obs, body_radius_m, p)
        if astern is not None:
            subgoal = astern
            reason = reason or "giving way: passing astern of a crossing vessel"
    # the goal only: a waypoint is switched past within switch_radius_m, the goal must be reached
    cap = turn_speed_cap(state, subgoal, rim_radius_m, rim_speed_limit_m_s, p) if subgoal == goal else math.inf
    if cap < plan_p.v_max_m_s:
        plan_p = dataclasses.replace(plan_p, v_max_m_s=max(p.v_min_m_s + 0.05, cap))
    res = dwa_plan(state, subgoal, obs, body_radius_m, rim_radius_m, rim_speed_limit_m_s, plan_p, prefer)
    sign = 0
    if res.yaw_rate_rad_s > p.turn_deadband_rad_s:
        sign = 1
    elif res.yaw_rate_rad_s < -p.turn_deadband_rad_s:
        sign = -1
    last_sign, changed_t, reversals = nav.last_turn_sign, nav.turn_changed_t_s, nav.reversals
    if sign != 0 and sign != last_sign:
        reversals += 1 if last_sign != 0 else 0
        last_sign, changed_t = sign, t_s
    if res.status == "no_admissible" and not reason:
        reason = "no admissible command: safest stop"

    nav = NavState(goal, route, idx, last_sign, changed_t, best_m, best_t, "moving", "",
                   replans, stuck_count, record, reversals, route_body, encounters=encounters, events=events)
    return nav, NavOutput(res.speed_m_s, res.yaw_rate_rad_s, status, reason, subgoal, res)
