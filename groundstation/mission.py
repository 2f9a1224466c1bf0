"""The ground station's mission, as pure functions: phases, the schedule and the operator's commands.

``mission_step(state, fleet, commands, config, now_s)`` returns the new state and the
actions the shell performs (broadcast, announce, reply, forward a release, checkpoint,
log).  No sockets, no clock, no logging here: the ground-station process
(groundstation/process.py) turns what it receives into a FleetView and OperatorCommands,
calls the step once per tick and performs the actions; the lockstep simulator
(simulation/lockstep.py) calls the same step on its simulated clock.

Phases (Phase): WAITING until every vessel of the mission is heard with a position and has
acknowledged the formation; ASSIGNING while the slot assignment for where the vessels are
is acknowledged; RUNNING (HOLDING while the operator holds) until the mission's duration;
then DONE, told to the fleet for END_LINGER_S; ABORTED (operator) is for good; FAILED when
the vessels are not ready within the wait timeout.

Times: now_s is the ground station's clock (s); the mission time is now_s less the start
(plus the mission time of a resumed checkpoint).  Positions are in the fleet frame (m, north, east).
"""
from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from enum import Enum

from groundstation.adapt import note as adapt_note
from groundstation.config import GsConfig
from groundstation.goal_guidance import goal_init
from groundstation.reference import GoalPath
from groundstation.scenario import ScheduleItem
from groundstation.station import (GsState, GuidanceStatus, current, frame_of, gs_step, request_scale,
                                   request_shape, set_mission, start_mission)
from usv_common.errors import FormationError, UsvError
from usv_common.geo import Origin
from usv_common.mavlink.ids import UsvCommand
from usv_common.messages import MissionState, ShapeAnnouncement, StructureBroadcast

XY = tuple[float, float]

ANNOUNCE_PERIOD_S = 0.5      # origin and shape repeated this often until every vessel acknowledges
CHECKPOINT_PERIOD_S = 1.0
END_LINGER_S = 2.0           # DONE / ABORTED told this long before the ground station stops
GOAL_LIMIT_M = 1e5           # a goal farther than this from the origin is not a place in the fleet frame


class Phase(Enum):
    """Where the mission is; `word` and `wire` are what an operator reads (status text, USV_MISSION_STATUS)."""

    WAITING = "waiting"
    ASSIGNING = "assigning"
    RUNNING = "running"
    HOLDING = "holding"
    DONE = "done"
    ABORTED = "aborted"
    FAILED = "failed"

    @property
    def word(self) -> str:
        return _WORD[self]

    @property
    def wire(self) -> int:
        return _WIRE[self]


# as the operator has always read them: a hold and an abort are "running" with the mission state beside it
_WORD = {Phase.WAITING: "waiting", Phase.ASSIGNING: "assigning", Phase.RUNNING: "running",
         Phase.HOLDING: "running", Phase.ABORTED: "running", Phase.DONE: "ending", Phase.FAILED: "waiting"}
_WIRE = {Phase.WAITING: 0, Phase.ASSIGNING: 1, Phase.RUNNING: 2, Phase.HOLDING: 2, Phase.ABORTED: 2,
         Phase.DONE: 3, Phase.FAILED: 0}
_OVER = (Phase.DONE, Phase.ABORTED, Phase.FAILED)   # no command but STATUS is taken any more


@dataclass(frozen=True)
class MissionConfig:
    """What is fixed about one mission for the step."""

    vessels: int
    duration_s: float
    wait_timeout_s: float
    origin: Origin
    announce_period_s: float = ANNOUNCE_PERIOD_S   # origin and shape repeats (the airtime allocation may slow them)


@dataclass(frozen=True)
class Mission:
    """The mission's state from tick to tick.

    cfg: the ground station's configuration in force (a GOTO replaces its path).
    pending: the schedule items not yet applied, in time order.
    """

    phase: Phase
    gs: GsState
    cfg: GsConfig
    pending: tuple[ScheduleItem, ...] = ()
    started_s: float | None = None       # the first tick
    mission_t0_s: float | None = None    # mission time 0 on the ground station's clock
    resume_mt_s: float = 0.0             # the mission time a resumed checkpoint had reached
    ended_s: float | None = None         # DONE or ABORTED since
    result: str = ""
    over: bool = False                   # the ground station may stop
    next_announce_s: float = -math.inf
    next_checkpoint_s: float = -math.inf

    def mission_time_s(self, now_s: float) -> float:
        return now_s - self.mission_t0_s if self.mission_t0_s is not None else 0.0


def mission_init(gs: GsState, cfg: GsConfig, schedule: Sequence[ScheduleItem], resume_mt_s: float = 0.0) -> Mission:
    return Mission(Phase.WAITING, gs, cfg, tuple(schedule), resume_mt_s=resume_mt_s)


@dataclass(frozen=True)
class FleetView:
    """What the ground station knows of the fleet this tick, per vessel (index = vessel).

    positions: the hull's (x, y) from its last USV_STATE, None if not heard or not finite.
    acked_versions: the formation version each acknowledged (-1: none since its last disagreement).
    overridden: its last USV_STATE says an operator has the vehicle.
    """

    positions: tuple[XY | None, ...]
    acked_versions: tuple[int, ...]
    overridden: tuple[bool, ...]

    def all_positions(self) -> list[XY] | None:
        if any(p is None for p in self.positions):
            return None
        return [p for p in self.positions if p is not None]


@dataclass(frozen=True)
class OperatorCommand:
    """One USV_COMMAND from the control port; reply_to is the shell's address, passed back untouched."""

    seq: int
    command: int
    param1: float = 0.0
    param2: float = 0.0
    lat_e7: int = 0
    lon_e7: int = 0
    text: str = ""
    reply_to: object = None


# ---------------------------------------------------------------- actions
@dataclass(frozen=True)
class Broadcast:
    """Send the virtual structure to every vessel."""

    bc: StructureBroadcast


@dataclass(frozen=True)
class Announce:
    """Send the origin and this formation (shape and assignment) to every vessel."""

    ann: ShapeAnnouncement


@dataclass(frozen=True)
class Reply:
    """Answer an operator command (USV_COMMAND_ACK; for STATUS, the mission and fleet status too).

    The shell logs the outcome and, for STATUS, adds what only it knows (its ports' refusals, its recording).
    """

    command: OperatorCommand
    ok: bool
    text: str
    status: bool = False


@dataclass(frozen=True)
class ForwardRelease:
    """Tell the fleet that this vessel (system id) is handed back to the formation."""

    sysid: int


@dataclass(frozen=True)
class SaveCheckpoint:
    mission_time_s: float


@dataclass(frozen=True)
class Scheduled:
    """A schedule item was applied at this mission time (refused: why, else empty)."""

    mission_time_s: float
    item: ScheduleItem
    refused: str = ""


@dataclass(frozen=True)
class Log:
    level: int
    text: str


Action = Broadcast | Announce | Reply | ForwardRelease | SaveCheckpoint | Scheduled | Log


# ---------------------------------------------------------------- acknowledgements
def all_acked(fleet: FleetView, version: int) -> bool:
    return all(v >= version for v in fleet.acked_versions)


def ack_after_shape_ack(acked_version: int, ack_version: int, version: int) -> int:
    """A USV_SHAPE_ACK: only the version in force counts (versions are not ordered across restarts)."""
    return ack_version if ack_version == version else acked_version


def ack_after_state(acked_version: int, state_version: int, no_shape: bool, version: int) -> tuple[int, bool]:
    """A USV_STATE: a vessel on another version (e.g. a restarted onboard process) must acknowledge again.

    Returns (the acknowledged version, whether to announce again at once: it had acknowledged).
    """
    if state_version != version or no_shape:
        return -1, acked_version >= version
    return acked_version, False


def announce_now(m: Mission) -> Mission:
    """Announce at the next tick, not at the period (a vessel that had acknowledged lost the formation)."""
    return replace(m, next_announce_s=-math.inf)


# ---------------------------------------------------------------- the tick
def _structure(m: Mission, now_s: float) -> Broadcast:
    """The structure where it stands (the phases that do not step it), stamped with the ground station's clock."""
    gs = m.gs
    return Broadcast(StructureBroadcast(now_s, gs.mission, gs.shape_version, frame_of(gs)))


def _waiting(m: Mission, fleet: FleetView, mc: MissionConfig, dt_s: float, now_s: float
             ) -> tuple[Mission, list[Action]]:
    """Until every vessel is heard with a position and acknowledges: then the assignment for where they are."""
    pos = fleet.all_positions()
    started = m.started_s if m.started_s is not None else now_s
    if pos is not None and all_acked(fleet, m.gs.shape_version):
        gs = set_mission(start_mission(m.gs, m.cfg, pos), MissionState.IDLE)   # running once acknowledged
        m = replace(m, gs=gs, phase=Phase.ASSIGNING)
        return m, [Log(logging.INFO, f"all {mc.vessels} vessels ready: announcing the slot assignment "
                                     f"{current(gs).assignment}"), _structure(m, now_s)]
    if now_s - started > mc.wait_timeout_s:
        heard = zip(fleet.positions, fleet.acked_versions, strict=True)
        missing = [v for v, (p, a) in enumerate(heard) if p is None or a < 0]
        result = f"vessels {missing} not ready within {mc.wait_timeout_s:.0f} s"
        return replace(m, phase=Phase.FAILED, result=result, over=True), [Log(logging.ERROR, result)]
    return m, [_structure(m, now_s)]


def _assigning(m: Mission, fleet: FleetView, mc: MissionConfig, dt_s: float, now_s: float
               ) -> tuple[Mission, list[Action]]:
    """Until every vessel acknowledges the assignment: then the mission runs (its clock starts)."""
    if not all_acked(fleet, m.gs.shape_version):
        return m, [_structure(m, now_s)]
    m = replace(m, gs=set_mission(m.gs, MissionState.RUNNING), phase=Phase.RUNNING,
                mission_t0_s=now_s - m.resume_mt_s)
    return m, [Log(logging.INFO, "mission started"), _structure(m, now_s)]


def _apply_schedule(m: Mission, fleet: FleetView, mt: float) -> tuple[Mission, list[Action]]:
    acts: list[Action] = []
    pending = list(m.pending)
    gs = m.gs
    while pending and pending[0].t_s <= mt + 1e-9:
        item = pending.pop(0)
        try:
            if item.shape is not None:
                gs = request_shape(gs, m.cfg, item.shape, fleet.all_positions())
            elif item.scale is not None:
                gs = request_scale(gs, m.cfg, float(item.scale))
            acts.append(Scheduled(mt, item))
        except (UsvError, ValueError) as exc:
            acts.append(Scheduled(mt, item, str(exc)))
    return replace(m, gs=gs, pending=tuple(pending)), acts


def _live(m: Mission, fleet: FleetView, mc: MissionConfig, dt_s: float, now_s: float) -> tuple[Mission, list[Action]]:
    """RUNNING or HOLDING: the schedule, one gs_step (its broadcast goes out), a checkpoint, the end."""
    mt = m.mission_time_s(now_s)
    m, acts = _apply_schedule(m, fleet, mt)
    gs, bc, _ann = gs_step(m.gs, m.cfg, dt_s, stamp_s=now_s)
    m = replace(m, gs=gs)
    acts.append(Broadcast(bc))
    if now_s >= m.next_checkpoint_s:
        m = replace(m, next_checkpoint_s=now_s + CHECKPOINT_PERIOD_S)
        acts.append(SaveCheckpoint(mt))
    if mt >= mc.duration_s:
        m = replace(m, gs=set_mission(m.gs, MissionState.DONE), phase=Phase.DONE, ended_s=now_s, result="completed")
        acts.append(Log(logging.INFO, f"mission complete after {mt:.1f} s"))
    return m, acts


def _ended(m: Mission, fleet: FleetView, mc: MissionConfig, dt_s: float, now_s: float
           ) -> tuple[Mission, list[Action]]:
    """DONE or ABORTED: told to the fleet, then (after END_LINGER_S) the ground station may stop."""
    if m.ended_s is not None and now_s - m.ended_s > END_LINGER_S:
        m = replace(m, over=True)
    return m, [_structure(m, now_s)]


def _failed(m: Mission, fleet: FleetView, mc: MissionConfig, dt_s: float, now_s: float
            ) -> tuple[Mission, list[Action]]:
    return m, []


_Tick = Callable[[Mission, FleetView, MissionConfig, float, float], tuple[Mission, list[Action]]]
# each phase's tick: its decision and its broadcast
_TICKS: dict[Phase, _Tick] = {Phase.WAITING: _waiting, Phase.ASSIGNING: _assigning, Phase.RUNNING: _live,
                              Phase.HOLDING: _live, Phase.DONE: _ended, Phase.ABORTED: _ended,
                              Phase.FAILED: _failed}


def mission_tick(m: Mission, fleet: FleetView, mc: MissionConfig, dt_s: float, now_s: float
                 ) -> tuple[Mission, list[Action]]:
    """One ground-station tick of period dt_s at now_s: phase, schedule, structure; announce, broadcast."""
    if m.over:
        return m, []
    if m.started_s is None:
        m = replace(m, started_s=now_s)
    version = m.gs.shape_version
    m, acts = _TICKS[m.phase](m, fleet, mc, dt_s, now_s)
    if m.phase == Phase.FAILED:
        return m, acts
    if m.gs.shape_version != version:
        m = announce_now(m)   # a new formation (the start's assignment, the schedule, formation.adapt)
    m, ann = _announce(m, fleet, mc.announce_period_s, now_s)
    # the formation goes out before the broadcast that names its version
    return m, [a for a in acts if not isinstance(a, Broadcast)] + ann + [a for a in acts if isinstance(a, Broadcast)]


def _announce(m: Mission, fleet: FleetView, period_s: float, now_s: float) -> tuple[Mission, list[Action]]:
    if now_s < m.next_announce_s:
        return m, []
    m = replace(m, next_announce_s=now_s + period_s)
    if all_acked(fleet, m.gs.shape_version):
        return m, []
    return m, [Announce(current(m.gs))]


# ---------------------------------------------------------------- operator commands
class CommandRefused(FormationError):
    """An operator command the mission cannot take now, or with these arguments."""


_Handler = Callable[[Mission, OperatorCommand, FleetView, MissionConfig, float], tuple[Mission, str, list[Action]]]


def _cmd_shape(m: Mission, c: OperatorCommand, fleet: FleetView, mc: MissionConfig, now_s: float
               ) -> tuple[Mission, str, list[Action]]:
    gs = request_shape(m.gs, m.cfg, c.text, fleet.all_positions())
    return replace(m, gs=gs, next_announce_s=-math.inf), f"shape {c.text} (version {gs.shape_version})", []


def _cmd_scale(m: Mission, c: OperatorCommand, fleet: FleetView, mc: MissionConfig, now_s: float
               ) -> tuple[Mission, str, list[Action]]:
    gs = request_scale(m.gs, m.cfg, float(c.param1))
    return replace(m, gs=gs), f"scale to {c.param1:g} at {m.cfg.formation.scale_rate_1_s:g}/s", []


def _goto(m: Mission, x: float, y: float) -> tuple[Mission, str, list[Action]]:
    """A new goal: the reference goes there with the DWA, from where it is."""
    if not (math.isfinite(x) and math.isfinite(y)) or max(abs(x), abs(y)) > GOAL_LIMIT_M:
        raise CommandRefused(f"goal ({x}, {y}) is not a place in the fleet frame")
    gs = m.gs
    r = gs.ref
    path = GoalPath((r.x_m, r.y_m), r.heading_rad, (x, y))
    cfg = dataclasses.replace(m.cfg, path=path)
    g = goal_init(cfg, path, current(gs).shape, gs.scale, (r.x_m, r.y_m), r.heading_rad)
    g = dataclasses.replace(g, speed_m_s=math.hypot(r.vx_m_s, r.vy_m_s), yaw_rate_rad_s=r.heading_rate_rad_s)
    gs = dataclasses.replace(gs, goal=g, status=GuidanceStatus(g.status), reason=g.reason, reached_time_s=None,
                             ref=dataclasses.replace(r, done=False))
    return replace(m, gs=gs, cfg=cfg), f"goto ({x:.1f}, {y:.1f}) m", []


def _cmd_goto(m: Mission, c: OperatorCommand, fleet: FleetView, mc: MissionConfig, now_s: float
              ) -> tuple[Mission, str, list[Action]]:
    return _goto(m, float(c.param1), float(c.param2))


def _cmd_goto_latlon(m: Mission, c: OperatorCommand, fleet: FleetView, mc: MissionConfig, now_s: float
                     ) -> tuple[Mission, str, list[Action]]:
    x, y = mc.origin.to_local(c.lat_e7 * 1e-7, c.lon_e7 * 1e-7)
    return _goto(m, x, y)


def _cmd_hold(m: Mission, c: OperatorCommand, fleet: FleetView, mc: MissionConfig, now_s: float
              ) -> tuple[Mission, str, list[Action]]:
    if m.phase != Phase.RUNNING:
        raise CommandRefused(f"cannot hold: the mission is {m.gs.mission.name.lower()}")
    m = replace(m, gs=set_mission(m.gs, MissionState.HOLD), phase=Phase.HOLDING)
    return m, "holding: every vessel to zero speed and its failsafe mode (LOITER by default)", []


def _cmd_resume(m: Mission, c: OperatorCommand, fleet: FleetView, mc: MissionConfig, now_s: float
                ) -> tuple[Mission, str, list[Action]]:
    if m.phase != Phase.HOLDING:
        raise CommandRefused(f"cannot resume: the mission is {m.gs.mission.name.lower()}")
    return replace(m, gs=set_mission(m.gs, MissionState.RUNNING), phase=Phase.RUNNING), "resumed", []


def _cmd_abort(m: Mission, c: OperatorCommand, fleet: FleetView, mc: MissionConfig, now_s: float
               ) -> tuple[Mission, str, list[Action]]:
    m = replace(m, gs=set_mission(m.gs, MissionState.ABORTED), phase=Phase.ABORTED, result="aborted", ended_s=now_s)
    return m, "aborted: every vessel to its failsafe mode (LOITER by default), for good", []


def _cmd_release(m: Mission, c: OperatorCommand, fleet: FleetView, mc: MissionConfig, now_s: float
                 ) -> tuple[Mission, str, list[Action]]:
    """Hand an overridden vessel back to the formation (usv-gs release SYSID).

    Only a vessel whose last state says an operator took it; the vessel re-seeds its leader on its hull.
    """
    sysid = int(c.param1) if math.isfinite(c.param1) else -1
    if not 1 <= sysid <= mc.vessels:
        raise CommandRefused(f"no vessel with system id {c.param1:g} in this mission (1..{mc.vessels})")
    if not fleet.overridden[sysid - 1]:
        raise CommandRefused(f"vessel {sysid} is not under an operator's override: nothing to release")
    return m, f"vessel {sysid} released: it rejoins the formation from where it is", [ForwardRelease(sysid)]


def _cmd_status(m: Mission, c: OperatorCommand, fleet: FleetView, mc: MissionConfig, now_s: float
                ) -> tuple[Mission, str, list[Action]]:
    adapted = adapt_note(m.gs.adapt, m.gs.adapt_configs)
    return m, f"{m.phase.word}, mission {m.gs.mission.name.lower()}" + (f"; {adapted}" if adapted else ""), []


COMMANDS: dict[UsvCommand, _Handler] = {
    UsvCommand.STATUS: _cmd_status,
    UsvCommand.SHAPE: _cmd_shape,
    UsvCommand.SCALE: _cmd_scale,
    UsvCommand.GOTO: _cmd_goto,
    UsvCommand.GOTO_LATLON: _cmd_goto_latlon,
    UsvCommand.HOLD: _cmd_hold,
    UsvCommand.RESUME: _cmd_resume,
    UsvCommand.ABORT: _cmd_abort,
    UsvCommand.RELEASE: _cmd_release,
}
ANYTIME = (UsvCommand.STATUS,)   # answered after the mission is over too


def mission_command(m: Mission, c: OperatorCommand, fleet: FleetView, mc: MissionConfig, now_s: float
                    ) -> tuple[Mission, list[Action]]:
    """One operator command: its effect, then its reply (and what it sends on to the fleet)."""
    try:
        cmd: UsvCommand | None = UsvCommand(c.command)
    except ValueError:
        cmd = None
    acts: list[Action] = []
    ok = True
    try:
        if cmd not in ANYTIME and m.phase in _OVER:
            ok, answer = False, f"the mission is {m.phase.word} ({m.gs.mission.name.lower()})"
        elif cmd is None:
            ok, answer = False, f"unknown command {c.command}"
        else:
            m, answer, acts = COMMANDS[cmd](m, c, fleet, mc, now_s)
    except (UsvError, ValueError) as exc:
        ok, answer, acts = False, str(exc), []
    return m, [*acts, Reply(c, ok, answer, status=cmd == UsvCommand.STATUS)]


def mission_step(m: Mission, fleet: FleetView, commands: Sequence[OperatorCommand], mc: MissionConfig,
                 dt_s: float, now_s: float) -> tuple[Mission, list[Action]]:
    """The operator's commands in arrival order, then one tick."""
    acts: list[Action] = []
    for c in commands:
        m, a = mission_command(m, c, fleet, mc, now_s)
        acts += a
    m, a = mission_tick(m, fleet, mc, dt_s, now_s)
    return m, acts + a
