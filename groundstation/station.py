"""One tick of the ground station, as a pure function.

The ground station moves the reference point (eq. 3, or the DWA for a goal),
ramps the scale, switches shapes, and emits one StructureBroadcast per tick
plus the ShapeAnnouncement of the current version.  Shape and scale requests
(from a mission schedule or an operator) go through :func:`request_shape`
and :func:`request_scale`, which enforce eq. (11) as documented in
usv_common/virtual_structure.py.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from enum import Enum
from typing import Any
from collections.abc import Mapping, Sequence

import numpy as np

from groundstation.adapt import AdaptState, Configuration, adapt_decide, adapt_init, body_of, configurations, dwa_body_m
from groundstation.assignment import assign_slots
from groundstation.config import FormationParams, GsConfig  # noqa: F401  (FormationParams re-exported)
from groundstation.goal_guidance import GoalState, goal_init, goal_step
from groundstation.reference import GoalPath, ReferenceState, path_start, reference_step
from usv_common.errors import FormationError
from usv_common.messages import MissionState, ShapeAnnouncement, StructureBroadcast
from usv_common.virtual_structure import Shape, StructureFrame, check_scale, check_shape, slot_target

XY = tuple[float, float]


class GuidanceStatus(str, Enum):
    """Where the reference is going: the path's or the goal navigator's word (planner/navigator.py)."""

    MOVING = "moving"
    REACHED = "reached"          # the path's end or the goal: sticky until a new goal
    STUCK = "stuck"              # one tick: the navigator re-plans from here
    UNREACHABLE = "unreachable"  # no route to the goal: zero command, sticky
    ERROR = "error"              # a state the planner cannot plan on: stopped (groundstation/goal_guidance.py)

    # read, printed and written to JSON as the word itself, as when it was a string
    __str__ = str.__str__
    __format__ = str.__format__  # type: ignore[assignment]


@dataclass(frozen=True)
class GsState:
    """What the ground station carries from tick to tick."""

    time_s: float
    mission: MissionState
    ref: ReferenceState
    shape_name: str
    shape_version: int
    formations: Mapping[int, ShapeAnnouncement]   # every announced version (shape + assignment)
    scale: float
    scale_target: float
    scale_rate_1_s: float = 0.0
    goal: GoalState | None = None   # for a goal path
    reached_time_s: float | None = None
    status: GuidanceStatus = GuidanceStatus.MOVING
    reason: str = ""
    adapt: AdaptState | None = None   # when the mission allows reshaping
    adapt_configs: tuple[Configuration, ...] = ()  # its configurations, the original first
    next_adapt_s: float = 0.0
    decisions: tuple = ()      # the formation's decisions (t_s, text), the last _DECISIONS_KEPT


_DECISIONS_KEPT = 200


def gs_init(cfg: GsConfig, shape_name: str, scale: float, first_version: int = 0) -> GsState:
    """Initial state, with the shape and scale checked against eq. (11).

    first_version: the formation version to start counting from (a restarted ground
    station starts elsewhere, so vessels cannot mistake its versions for the old ones).
    """
    shape = cfg.shapes[shape_name]
    check_shape(shape, cfg.leader.r0_m)
    _check_scale(cfg, scale)
    goal = None
    adapt: Any = None
    configs: tuple[Any, ...] = ()
    if isinstance(cfg.path, GoalPath):
        if cfg.adapt is not None:
            configs = configurations(cfg, cfg.adapt, shape_name, scale)
            adapt = adapt_init(configs, 0.0, shape_name, scale)
        goal = goal_init(cfg, cfg.path, shape, scale, route_bodies=tuple(c.body_m for c in configs) or None)
    identity = tuple(range(len(shape.slots)))
    v = first_version
    return GsState(0.0, MissionState.IDLE, path_start(cfg.path), shape_name, v,
                   {v: ShapeAnnouncement(v, shape, identity)}, scale, scale, goal=goal, adapt=adapt,
                   adapt_configs=configs)


def gs_resume(cfg: GsConfig, shape_name: str, scale: float, x_m: float, y_m: float, heading_rad: float,
              waypoint: int, path_length_m: float, first_version: int = 0) -> GsState:
    """A restarted ground station's state: the reference at rest where the mission left it."""
    st = gs_init(cfg, shape_name, scale, first_version)
    ref = ReferenceState(x_m, y_m, heading_rad=heading_rad, waypoint=waypoint, path_length_m=path_length_m)
    goal = st.goal
    if isinstance(cfg.path, GoalPath):
        goal = goal_init(cfg, cfg.path, cfg.shapes[shape_name], scale, (x_m, y_m), heading_rad,
                         tuple(c.body_m for c in st.adapt_configs) or None)
    return replace(st, ref=ref, goal=goal)


def current(state: GsState) -> ShapeAnnouncement:
    """The announcement in force."""
    return state.formations[state.shape_version]


def _announce(state: GsState, cfg: GsConfig, name: str, shape: Shape, hull_xy: Sequence[XY] | None) -> GsState:
    """A new version of the formation: shape, and the assignment for where the hulls are."""
    assignment = current(state).assignment
    if cfg.formation.assignment == "optimal":
        if hull_xy is None or len(hull_xy) != len(shape.slots):
            raise FormationError("optimal slot assignment needs every vessel's position")
        frame = frame_of(state)
        points = [slot_target(frame, s) for s in shape.slots]
        assignment = assign_slots(hull_xy, [(p.x_m, p.y_m) for p in points])
    version = state.shape_version + 1
    formations = dict(state.formations)
    formations[version] = ShapeAnnouncement(version, shape, assignment)
    return replace(state, shape_name=name, shape_version=version, formations=formations)


def start_mission(state: GsState, cfg: GsConfig, hull_xy: Sequence[XY] | None) -> GsState:
    """Assign the slots for where the vessels are (optimal assignment) and start."""
    if cfg.formation.assignment == "optimal":
        state = _announce(state, cfg, state.shape_name, current(state).shape, hull_xy)
    return replace(state, mission=MissionState.RUNNING)


def _check_scale(cfg: GsConfig, scale: float) -> None:
    f = cfg.formation
    check_scale(scale, cfg.leader.r0_m, cfg.leader.r0_min_m, f.scale_min, f.scale_max)


def request_shape(state: GsState, cfg: GsConfig, name: str, hull_xy: Sequence[XY] | None = None) -> GsState:
    """Switch to a named shape (a new version); FormationError if refused."""
    if name not in cfg.shapes:
        known = ", ".join(sorted(cfg.shapes))
        raise FormationError(f"unknown shape {name!r} (known: {known})")
    shape = cfg.shapes[name]
    n = len(current(state).shape.slots)
    if len(shape.slots) != n:
        raise FormationError(f"shape {name!r} has {len(shape.slots)} slots, the fleet has {n}")
    check_shape(shape, cfg.leader.r0_m)
    return _announce(state, cfg, name, shape, hull_xy)


def request_scale(state: GsState, cfg: GsConfig, scale: float) -> GsState:
    """Ramp to a new scale at the configured rate; FormationError if refused."""
    _check_scale(cfg, scale)
    return replace(state, scale_target=float(scale))


def set_mission(state: GsState, mission: MissionState) -> GsState:
    """Start, hold, resume, abort or end the mission."""
    return replace(state, mission=mission)


def frame_of(state: GsState) -> StructureFrame:
    """The virtual structure's frame as broadcast."""
    r = state.ref
    return StructureFrame(r.x_m, r.y_m, r.vx_m_s, r.vy_m_s, r.ax_m_s2, r.ay_m_s2, r.heading_rad,
                          r.heading_rate_rad_s, r.heading_accel_rad_s2, state.scale, state.scale_rate_1_s, 0.0)


def _adapt(state: GsState, cfg: GsConfig, t: float) -> GsState:
    """Decide the configuration for the route ahead (groundstation/adapt.py) and ask for it."""
    import logging

    f = cfg.formation
    assert state.goal is not None and state.adapt is not None   # _adapt runs only on a goal path that adapts
    nav = state.goal.nav
    obs = cfg.obstacles
    static = obs[np.hypot(obs[:, 3], obs[:, 4]) <= cfg.dwa.static_speed_m_s] if len(obs) else obs
    wps = nav.route.waypoints[nav.wp_index:] if nav.route.reachable else (nav.goal_xy,)
    st, why = adapt_decide(state.adapt, state.adapt_configs, (state.ref.x_m, state.ref.y_m), wps, static,
                           cfg.dwa.inflation_m, f.adapt_lookahead_m, f.adapt_hold_s, t)
    state = replace(state, adapt=st, next_adapt_s=t + f.adapt_period_s)
    if not why:
        return state
    logging.getLogger(__name__).info("ground station: %s", why)
    want = st.active
    if want.shape != state.shape_name:
        # the hulls are near their structure points: assign the new slots from there
        ann = current(state)
        frame = frame_of(state)
        where = [(p.x_m, p.y_m) for p in (slot_target(frame, ann.shape.slots[ann.assignment[v]])
                                          for v in range(len(ann.assignment)))]
        state = _announce(state, cfg, want.shape, cfg.shapes[want.shape], where)
    state = replace(state, scale_target=want.scale,
                    decisions=(state.decisions + ((t, why),))[-_DECISIONS_KEPT:])
    return state


def gs_step(state: GsState, cfg: GsConfig, dt_s: float,
            stamp_s: float | None = None) -> tuple[GsState, StructureBroadcast, ShapeAnnouncement]:
    """Advance the ground station by dt; return the broadcast and the current shape.

    stamp_s: the ground station's clock, which the broadcast carries (vessels take only
    increasing stamps); by default the state's own time.
    """
    t = state.time_s + dt_s
    ref, goal, status, reason = state.ref, state.goal, state.status, state.reason
    if state.mission == MissionState.RUNNING:
        if goal is not None:
            if state.adapt is not None and t + 1e-9 >= state.next_adapt_s:
                state = _adapt(state, cfg, t)
                ref, goal = state.ref, state.goal
            shape = current(state).shape
            body, bodies = None, None
            if state.adapt is not None:
                end_on = state.shape_name != state.adapt_configs[0].shape
                body = dwa_body_m(state.adapt, body_of(cfg, shape, state.scale, end_on),
                                  cfg.formation.adapt_settle_s, t)
                bodies = tuple(c.body_m for c in state.adapt_configs)
            assert goal is not None   # gs_init made one for the goal path
            goal, ref, word, reason = goal_step(goal, ref, cfg, shape, state.scale, t, dt_s, body, bodies)
            status = GuidanceStatus(word)
        else:
            ref = reference_step(ref, cfg.path, cfg.reference, dt_s)
            status = GuidanceStatus.REACHED if ref.done else GuidanceStatus.MOVING
    else:
        # hold the reference where it is (nothing moves unless RUNNING)
        ref = ReferenceState(ref.x_m, ref.y_m, heading_rad=ref.heading_rad, waypoint=ref.waypoint,
                             done=ref.done, path_length_m=ref.path_length_m)
    reached = state.reached_time_s
    if reached is None and status == GuidanceStatus.REACHED:
        reached = t
    # scale ramp toward its target at the configured rate
    diff = state.scale_target - state.scale
    step = cfg.formation.scale_rate_1_s * dt_s
    if abs(diff) <= step:
        scale, rate = state.scale_target, (diff / dt_s if dt_s > 0 else 0.0)
    else:
        rate = math.copysign(cfg.formation.scale_rate_1_s, diff)
        scale = state.scale + rate * dt_s
    if abs(diff) <= 1e-12:
        rate = 0.0
    new = replace(state, time_s=t, ref=ref, goal=goal, status=status, reason=reason, scale=scale,
                  scale_rate_1_s=rate, reached_time_s=reached)
    bc = StructureBroadcast(t if stamp_s is None else stamp_s, new.mission, new.shape_version, frame_of(new))
    return new, bc, current(new)
