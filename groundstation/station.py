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
from dataclasses import dataclass, field, replace
from typing import Any, Mapping, Sequence

import numpy as np

from groundstation.assignment import assign_slots
from groundstation.reference import GoalPath, Path, ReferenceParams, ReferenceState, path_start, reference_step
from onboard.virtual_leader import LeaderParams
from usv_common.errors import FormationError
from usv_common.messages import MissionState, ShapeAnnouncement, StructureBroadcast
from usv_common.params import param
from usv_common.vessel import VesselLimits
from usv_common.virtual_structure import Shape, StructureFrame, check_scale, check_shape, slot_target

XY = tuple[float, float]


@dataclass(frozen=True)
class FormationParams:
    """How the ground station changes the formation."""

    rate_hz: float = param(10.0, "Hz", 1.0, 100.0, "ground-station tick and broadcast rate")
    scale_rate_1_s: float = param(0.02, "1/s", 0.001, 1.0, "largest rate of change of the scale l")
    scale_min: float = param(0.3, "-", 0.05, 1.0, "smallest scale an operator may ask for")
    scale_max: float = param(3.0, "-", 1.0, 20.0, "largest scale an operator may ask for")
    body_margin_m: float = param(0.5, "m", 0.0, 20.0, "added to farthest slot + hull radius for the DWA's one-vessel radius")
    rim_speed_fraction: float = param(0.9, "-", 0.1, 1.0, "outermost slot speed bound, as a fraction of a vessel's top speed")
    adapt_lookahead_m: float = param(45.0, "m", 1.0, 1000.0,
                                     "formation.adapt: the route this far ahead must fit the configuration in force")
    adapt_hold_s: float = param(10.0, "s", 0.0, 600.0, "formation.adapt: restore no sooner than this after a change")
    adapt_settle_s: float = param(15.0, "s", 0.0, 600.0,
                                  "formation.adapt: after a shape change the body is the larger of the two this long")
    adapt_penalty_m: float = param(20.0, "m", 0.0, 10000.0,
                                   "formation.adapt: a route needing another configuration must be this much shorter")
    adapt_period_s: float = param(1.0, "s", 0.1, 60.0, "formation.adapt: how often the configuration is decided")
    assignment: str = param("optimal", "-", None, None,
                            "vessel-to-slot assignment at start and shape change: optimal (least squared distance) "
                            "or fixed (vessel i to slot i, the paper)", choices=("optimal", "fixed"))


@dataclass(frozen=True)
class GsConfig:
    """Everything fixed about a mission, as the ground station needs it."""

    shapes: Mapping[str, Shape]
    path: Path
    reference: ReferenceParams = field(default_factory=ReferenceParams)
    formation: FormationParams = field(default_factory=FormationParams)
    leader: LeaderParams = field(default_factory=LeaderParams)
    limits: VesselLimits = field(default_factory=VesselLimits)
    obstacles: np.ndarray = field(default_factory=lambda: np.zeros((0, 5)))
    dwa: Any = None  # planner.dwa.DwaParams for a goal path
    colregs: Any = None  # planner.colregs.ColregsParams (None: no rules of the road)
    adapt: Any = None    # groundstation.adapt.AdaptSpec (None: the formation keeps its shape and scale)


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
    goal: Any = None           # groundstation.goal_guidance.GoalState for a goal path
    reached_time_s: float | None = None
    status: str = "moving"
    reason: str = ""
    adapt: Any = None          # groundstation.adapt.AdaptState when the mission allows reshaping
    adapt_configs: tuple = ()  # its configurations, the original first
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
        from groundstation.goal_guidance import goal_init
        if cfg.adapt is not None:
            from groundstation.adapt import adapt_init, configurations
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
        from groundstation.goal_guidance import goal_init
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

    from groundstation.adapt import adapt_decide
    f = cfg.formation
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


def gs_step(state: GsState, cfg: GsConfig, dt_s: float) -> tuple[GsState, StructureBroadcast, ShapeAnnouncement]:
    """Advance the ground station by dt; return the broadcast and the current shape."""
    t = state.time_s + dt_s
    ref, goal, status, reason = state.ref, state.goal, state.status, state.reason
    if state.mission == MissionState.RUNNING:
        if goal is not None:
            from groundstation.goal_guidance import goal_step
            if state.adapt is not None and t + 1e-9 >= state.next_adapt_s:
                state = _adapt(state, cfg, t)
                ref, goal = state.ref, state.goal
            shape = current(state).shape
            body, bodies = None, None
            if state.adapt is not None:
                from groundstation.adapt import body_of, dwa_body_m
                end_on = state.shape_name != state.adapt_configs[0].shape
                body = dwa_body_m(state.adapt, body_of(cfg, shape, state.scale, end_on), cfg.formation.adapt_settle_s, t)
                bodies = tuple(c.body_m for c in state.adapt_configs)
            goal, ref, status, reason = goal_step(goal, ref, cfg, shape, state.scale, t, dt_s, body, bodies)
        else:
            ref = reference_step(ref, cfg.path, cfg.reference, dt_s)
            status = "reached" if ref.done else "moving"
    else:
        # hold the reference where it is (nothing moves unless RUNNING)
        ref = ReferenceState(ref.x_m, ref.y_m, heading_rad=ref.heading_rad, waypoint=ref.waypoint,
                             done=ref.done, path_length_m=ref.path_length_m)
    reached = state.reached_time_s
    if reached is None and status == "reached":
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
    bc = StructureBroadcast(t, new.mission, new.shape_version, frame_of(new))
    return new, bc, current(new)
