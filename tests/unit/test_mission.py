"""The ground station's mission step (groundstation/mission.py): each phase under each kind of tick, each
operator command with good and bad arguments, the schedule, and the acknowledgement rules. Pure: no sockets."""
from __future__ import annotations

import logging
import math
from dataclasses import replace
from pathlib import Path

import pytest

from groundstation.mission import (ANNOUNCE_PERIOD_S, END_LINGER_S, Announce, Broadcast, FleetView, ForwardRelease,
                                   Log, Mission, MissionConfig, OperatorCommand, Phase, Reply, SaveCheckpoint,
                                   Scheduled, ack_after_shape_ack, ack_after_state, mission_command, mission_init,
                                   mission_step, mission_tick)
from groundstation.reference import GoalPath
from groundstation.scenario import ScheduleItem, load_scenario
from groundstation.station import GuidanceStatus, current, gs_init
from usv_common.mavlink.ids import UsvCommand
from usv_common.messages import MissionState

ROOT = Path(__file__).resolve().parents[2]
SC = load_scenario(ROOT / "config" / "scenarios" / "shape_change.yaml")   # three vessels, optimal assignment
CFG = SC.gs_config()
N = SC.vessels
WAIT_S = 10.0
MC = MissionConfig(N, SC.duration_s, WAIT_S, SC.origin)
DT = 0.1
START = tuple((x, y) for x, y, _yaw in SC.start_poses(0))
FIRST_VERSION = 7


def view(m: Mission, heard: bool = True, acked: bool = True, overridden: tuple[bool, ...] = (False,) * N
         ) -> FleetView:
    """The fleet as the ground station knows it: every vessel heard (or none), acknowledging the version in force."""
    return FleetView(START if heard else (None,) * N, (m.gs.shape_version if acked else -1,) * N, overridden)


def fresh() -> Mission:
    return mission_init(gs_init(CFG, SC.shape, SC.scale, first_version=FIRST_VERSION), CFG, SC.schedule)


def in_phase(phase: Phase) -> tuple[Mission, float]:
    """A mission brought to a phase the way a ground station gets there; returns it and the time it got there."""
    m, t = fresh(), 0.0
    if phase == Phase.WAITING:
        return m, t
    if phase == Phase.FAILED:
        m, _ = mission_tick(m, view(m, heard=False), MC, DT, 0.0)
        m, _ = mission_tick(m, view(m, heard=False), MC, DT, WAIT_S + 1.0)
        return m, WAIT_S + 1.0
    m, _ = mission_tick(m, view(m), MC, DT, t)          # heard and acknowledged: the assignment
    if phase == Phase.ASSIGNING:
        return m, t
    t += DT
    m, _ = mission_tick(m, view(m), MC, DT, t)          # the assignment acknowledged: running
    if phase == Phase.RUNNING:
        return m, t
    cmd = {Phase.HOLDING: UsvCommand.HOLD, Phase.ABORTED: UsvCommand.ABORT}.get(phase)
    if cmd is not None:
        m, _ = mission_command(m, OperatorCommand(1, int(cmd)), view(m), MC, t)
        return m, t
    assert phase == Phase.DONE
    t += SC.duration_s
    m = replace(m, pending=())
    m, _ = mission_tick(m, view(m), MC, DT, t)
    return m, t


def kinds(actions: list) -> list[str]:
    return [type(a).__name__ for a in actions]


def broadcast_of(actions: list) -> Broadcast:
    (b,) = [a for a in actions if isinstance(a, Broadcast)]
    return b


# ---------------------------------------------------------------- phases x ticks
# (phase, heard, acked, dt after reaching the phase) -> next phase, actions, mission state broadcast (None: none)
PHASE_TABLE = [
    (Phase.WAITING, False, False, 0.0, Phase.WAITING, ["Announce", "Broadcast"], MissionState.IDLE),
    (Phase.WAITING, True, False, 0.0, Phase.WAITING, ["Announce", "Broadcast"], MissionState.IDLE),
    (Phase.WAITING, False, True, 0.0, Phase.WAITING, ["Broadcast"], MissionState.IDLE),   # acknowledged: no repeat
    (Phase.WAITING, True, True, 0.0, Phase.ASSIGNING, ["Log", "Announce", "Broadcast"], MissionState.IDLE),
    # the wait counts from the first tick, however late it comes
    (Phase.WAITING, False, False, WAIT_S + 0.5, Phase.WAITING, ["Announce", "Broadcast"], MissionState.IDLE),
    (Phase.ASSIGNING, True, False, DT, Phase.ASSIGNING, ["Broadcast"], MissionState.IDLE),
    (Phase.ASSIGNING, True, True, DT, Phase.RUNNING, ["Log", "Broadcast"], MissionState.RUNNING),
    (Phase.RUNNING, True, True, DT, Phase.RUNNING, ["SaveCheckpoint", "Broadcast"], MissionState.RUNNING),
    (Phase.HOLDING, True, True, DT, Phase.HOLDING, ["SaveCheckpoint", "Broadcast"], MissionState.HOLD),
    (Phase.DONE, True, True, DT, Phase.DONE, ["Broadcast"], MissionState.DONE),
    (Phase.ABORTED, True, True, DT, Phase.ABORTED, ["Broadcast"], MissionState.ABORTED),
    (Phase.FAILED, True, True, DT, Phase.FAILED, [], None),
]


@pytest.mark.parametrize("phase, heard, acked, after_s, nxt, acts, told", PHASE_TABLE)
def test_phase_tick(phase: Phase, heard: bool, acked: bool, after_s: float, nxt: Phase, acts: list[str],
                    told: MissionState | None) -> None:
    m, t = in_phase(phase)
    new, actions = mission_tick(m, view(m, heard, acked), MC, DT, t + after_s)
    assert new.phase == nxt
    assert kinds(actions) == acts
    if told is not None:
        b = broadcast_of(actions)
        assert b.bc.mission == told and b.bc.time_s == t + after_s and b.bc.shape_version == new.gs.shape_version


def test_waiting_to_assigning_announces_the_assignment_for_where_the_vessels_are() -> None:
    m = fresh()
    new, actions = mission_tick(m, view(m), MC, DT, 0.0)
    (ann,) = [a for a in actions if isinstance(a, Announce)]
    assert new.gs.shape_version == FIRST_VERSION + 1 == ann.ann.version
    assert ann.ann == current(new.gs) and sorted(ann.ann.assignment) == list(range(N))
    assert new.gs.mission == MissionState.IDLE            # nobody moves until the assignment is acknowledged
    # the formation goes out before the broadcast that names its version
    assert kinds(actions).index("Announce") < kinds(actions).index("Broadcast")


def test_announcements_repeat_at_their_period_until_acknowledged() -> None:
    m = fresh()
    times = [0.0, 0.1, 0.4, 0.5, 0.6, 1.0]
    announced = []
    for t in times:
        m, actions = mission_tick(m, view(m, heard=False, acked=False), MC, DT, t)
        announced.append(any(isinstance(a, Announce) for a in actions))
    assert announced == [True, False, False, True, False, True]
    assert ANNOUNCE_PERIOD_S == 0.5
    m, actions = mission_tick(m, view(m, heard=False, acked=True), MC, DT, 2.0)
    assert not any(isinstance(a, Announce) for a in actions)


def test_wait_timeout_names_the_vessels_not_ready() -> None:
    m = fresh()
    m, _ = mission_tick(m, view(m, heard=False), MC, DT, 0.0)
    fv = FleetView((START[0], None, START[2]), (m.gs.shape_version, m.gs.shape_version, -1), (False,) * N)
    new, actions = mission_tick(m, fv, MC, DT, WAIT_S + 0.01)
    assert new.phase == Phase.FAILED and new.over
    assert new.result == f"vessels [1, 2] not ready within {WAIT_S:.0f} s"
    assert actions == [Log(logging.ERROR, new.result)]


def test_running_moves_the_reference_and_starts_the_mission_clock() -> None:
    m, t = in_phase(Phase.RUNNING)
    assert m.mission_t0_s == t and m.gs.mission == MissionState.RUNNING
    x0 = m.gs.ref.x_m
    for k in range(1, 11):
        m, actions = mission_tick(m, view(m), MC, DT, t + k * DT)
    assert m.gs.ref.x_m > x0 and m.gs.time_s == pytest.approx(10 * DT)
    assert m.mission_time_s(t + 10 * DT) == pytest.approx(10 * DT)


def test_holding_keeps_the_reference_still() -> None:
    m, t = in_phase(Phase.RUNNING)
    for k in range(1, 6):
        m, _ = mission_tick(m, view(m), MC, DT, t + k * DT)
    m, _ = mission_command(m, OperatorCommand(1, int(UsvCommand.HOLD)), view(m), MC, t)
    ref = m.gs.ref
    m, actions = mission_tick(m, view(m), MC, DT, t + 6 * DT)
    assert (m.gs.ref.x_m, m.gs.ref.y_m) == (ref.x_m, ref.y_m) and m.gs.ref.vx_m_s == 0.0
    assert broadcast_of(actions).bc.mission == MissionState.HOLD


def test_the_end_tells_running_last_then_done_then_stops() -> None:
    m, t = in_phase(Phase.RUNNING)
    m = replace(m, pending=())
    t_end = t + SC.duration_s
    m, actions = mission_tick(m, view(m), MC, DT, t_end)
    assert m.phase == Phase.DONE and m.result == "completed" and m.ended_s == t_end
    assert broadcast_of(actions).bc.mission == MissionState.RUNNING       # the tick's structure, then the end
    assert Log(logging.INFO, f"mission complete after {SC.duration_s:.1f} s") in actions
    m, actions = mission_tick(m, view(m), MC, DT, t_end + END_LINGER_S)
    assert broadcast_of(actions).bc.mission == MissionState.DONE and not m.over
    m, actions = mission_tick(m, view(m), MC, DT, t_end + END_LINGER_S + DT)
    assert m.over and kinds(actions) == ["Broadcast"]
    assert mission_tick(m, view(m), MC, DT, t_end + 10.0) == (m, [])


def test_an_abort_is_told_for_its_linger_then_the_ground_station_stops() -> None:
    m, t = in_phase(Phase.ABORTED)
    m, actions = mission_tick(m, view(m), MC, DT, t + END_LINGER_S + DT)
    assert m.over and m.result == "aborted" and broadcast_of(actions).bc.mission == MissionState.ABORTED


def test_checkpoints_at_their_period_with_the_mission_time() -> None:
    m, t = in_phase(Phase.RUNNING)
    saved = []
    for k in range(1, 25):
        m, actions = mission_tick(m, view(m), MC, DT, t + k * DT)
        saved += [a.mission_time_s for a in actions if isinstance(a, SaveCheckpoint)]
    assert saved == pytest.approx([0.1, 1.1, 2.1])


def test_a_resumed_mission_counts_on_from_its_checkpoint() -> None:
    m = mission_init(gs_init(CFG, SC.shape, SC.scale), CFG, (), resume_mt_s=30.0)
    m, _ = mission_tick(m, view(m), MC, DT, 100.0)
    m, _ = mission_tick(m, view(m), MC, DT, 100.1)
    assert m.phase == Phase.RUNNING and m.mission_time_s(100.1) == pytest.approx(30.0)


# ---------------------------------------------------------------- the schedule
def test_the_schedule_applies_each_item_once_at_its_time() -> None:
    m, t = in_phase(Phase.RUNNING)
    assert [i.t_s for i in m.pending] == [200.0, 300.0]
    m, actions = mission_tick(m, view(m), MC, DT, t + 199.9)
    assert not any(isinstance(a, Scheduled) for a in actions) and m.gs.shape_name == "triangle"
    v = m.gs.shape_version
    m, actions = mission_tick(m, view(m), MC, DT, t + 200.0)
    assert [a for a in actions if isinstance(a, Scheduled)] == [Scheduled(200.0, ScheduleItem(200.0, "line"))]
    assert m.gs.shape_name == "line" and m.gs.shape_version == v + 1 and len(m.pending) == 1
    # the new formation goes out at once, before the broadcast naming it
    assert kinds(actions)[-2:] == ["Announce", "Broadcast"]
    m, actions = mission_tick(m, view(m), MC, DT, t + 200.1)
    assert not any(isinstance(a, Scheduled) for a in actions)


@pytest.mark.parametrize("item, refused", [
    (ScheduleItem(1.0, shape="pentagon"), "unknown shape 'pentagon'"),
    (ScheduleItem(1.0, scale=50.0), "scale"),
    (ScheduleItem(1.0, scale=1.5), ""),
])
def test_a_schedule_item_refused_is_reported_and_the_mission_goes_on(item: ScheduleItem, refused: str) -> None:
    m, t = in_phase(Phase.RUNNING)
    m = replace(m, pending=(item,))
    m, actions = mission_tick(m, view(m), MC, DT, t + 1.0)
    (done,) = [a for a in actions if isinstance(a, Scheduled)]
    assert done.item == item and (refused in done.refused if refused else done.refused == "")
    assert m.phase == Phase.RUNNING and m.pending == ()
    assert m.gs.scale_target == (1.5 if item.scale == 1.5 else SC.scale)


def test_a_shape_change_without_every_position_is_refused() -> None:
    m, t = in_phase(Phase.RUNNING)
    fv = FleetView((START[0], None, START[2]), (m.gs.shape_version,) * N, (False,) * N)
    m, actions = mission_tick(replace(m, pending=(ScheduleItem(1.0, "line"),)), fv, MC, DT, t + 1.0)
    (done,) = [a for a in actions if isinstance(a, Scheduled)]
    assert "needs every vessel's position" in done.refused and m.gs.shape_name == "triangle"


# ---------------------------------------------------------------- operator commands
def cmd(c: int, param1: float = 0.0, param2: float = 0.0, text: str = "", lat_e7: int = 0, lon_e7: int = 0
        ) -> OperatorCommand:
    return OperatorCommand(42, int(c), param1, param2, lat_e7, lon_e7, text, reply_to=("127.0.0.1", 9))


def reply_of(actions: list) -> Reply:
    (r,) = [a for a in actions if isinstance(a, Reply)]
    return r


STATUS_TABLE = [
    (Phase.WAITING, "waiting, mission idle", 0),
    (Phase.ASSIGNING, "assigning, mission idle", 1),
    (Phase.RUNNING, "running, mission running", 2),
    (Phase.HOLDING, "running, mission hold", 2),
    (Phase.ABORTED, "running, mission aborted", 2),
    (Phase.DONE, "ending, mission done", 3),
]


@pytest.mark.parametrize("phase, text, wire", STATUS_TABLE)
def test_status_in_every_phase(phase: Phase, text: str, wire: int) -> None:
    m, t = in_phase(phase)
    new, actions = mission_command(m, cmd(UsvCommand.STATUS), view(m), MC, t)
    assert new == m
    assert actions == [Reply(cmd(UsvCommand.STATUS), True, text, status=True)]
    assert phase.wire == wire


# (phase, command, its arguments) -> accepted?, reply text contains, the phase after
COMMAND_TABLE = [
    (Phase.RUNNING, cmd(UsvCommand.SHAPE, text="line"), True, "shape line (version", Phase.RUNNING),
    (Phase.RUNNING, cmd(UsvCommand.SHAPE, text="pentagon"), False, "unknown shape 'pentagon'", Phase.RUNNING),
    (Phase.WAITING, cmd(UsvCommand.SHAPE, text="line"), True, "shape line", Phase.WAITING),
    (Phase.RUNNING, cmd(UsvCommand.SCALE, 1.5), True, "scale to 1.5 at 0.02/s", Phase.RUNNING),
    (Phase.RUNNING, cmd(UsvCommand.SCALE, 50.0), False, "scale", Phase.RUNNING),
    (Phase.RUNNING, cmd(UsvCommand.SCALE, math.nan), False, "", Phase.RUNNING),
    (Phase.RUNNING, cmd(UsvCommand.GOTO, 100.0, -20.0), True, "goto (100.0, -20.0) m", Phase.RUNNING),
    (Phase.RUNNING, cmd(UsvCommand.GOTO, math.nan, 0.0), False, "is not a place in the fleet frame", Phase.RUNNING),
    (Phase.RUNNING, cmd(UsvCommand.GOTO, 2e5, 0.0), False, "is not a place in the fleet frame", Phase.RUNNING),
    (Phase.RUNNING, cmd(UsvCommand.GOTO_LATLON, lat_e7=round(SC.origin.lat_deg * 1e7),
                        lon_e7=round(SC.origin.lon_deg * 1e7)), True, "goto (0.0, ", Phase.RUNNING),
    (Phase.RUNNING, cmd(UsvCommand.GOTO_LATLON, lat_e7=0, lon_e7=0), False, "not a place", Phase.RUNNING),
    (Phase.RUNNING, cmd(UsvCommand.HOLD), True, "holding: every vessel to zero speed", Phase.HOLDING),
    (Phase.WAITING, cmd(UsvCommand.HOLD), False, "cannot hold: the mission is idle", Phase.WAITING),
    (Phase.HOLDING, cmd(UsvCommand.HOLD), False, "cannot hold: the mission is hold", Phase.HOLDING),
    (Phase.HOLDING, cmd(UsvCommand.RESUME), True, "resumed", Phase.RUNNING),
    (Phase.RUNNING, cmd(UsvCommand.RESUME), False, "cannot resume: the mission is running", Phase.RUNNING),
    (Phase.WAITING, cmd(UsvCommand.ABORT), True, "aborted: every vessel to its failsafe mode", Phase.ABORTED),
    (Phase.RUNNING, cmd(UsvCommand.ABORT), True, "aborted", Phase.ABORTED),
    (Phase.HOLDING, cmd(UsvCommand.ABORT), True, "aborted", Phase.ABORTED),
    (Phase.RUNNING, cmd(UsvCommand.RELEASE, 2.0), False, "vessel 2 is not under an operator's override",
     Phase.RUNNING),
    (Phase.RUNNING, cmd(UsvCommand.RELEASE, 9.0), False, "no vessel with system id 9 in this mission (1..3)",
     Phase.RUNNING),
    (Phase.RUNNING, cmd(UsvCommand.RELEASE, math.nan), False, "no vessel with system id nan", Phase.RUNNING),
    (Phase.RUNNING, cmd(99), False, "unknown command 99", Phase.RUNNING),
    (Phase.DONE, cmd(UsvCommand.ABORT), False, "the mission is ending (done)", Phase.DONE),
    (Phase.DONE, cmd(UsvCommand.SHAPE, text="line"), False, "the mission is ending (done)", Phase.DONE),
    (Phase.ABORTED, cmd(UsvCommand.RESUME), False, "the mission is running (aborted)", Phase.ABORTED),
    (Phase.ABORTED, cmd(UsvCommand.ABORT), False, "the mission is running (aborted)", Phase.ABORTED),
    (Phase.ABORTED, cmd(99), False, "the mission is running (aborted)", Phase.ABORTED),
]


@pytest.mark.parametrize("phase, c, ok, text, after", COMMAND_TABLE)
def test_command(phase: Phase, c: OperatorCommand, ok: bool, text: str, after: Phase) -> None:
    m, t = in_phase(phase)
    new, actions = mission_command(m, c, view(m), MC, t)
    r = reply_of(actions)
    assert (r.ok, r.command, r.status) == (ok, c, False)
    assert text in r.text
    assert new.phase == after
    if not ok:
        assert new == m and kinds(actions) == ["Reply"]      # a refusal changes nothing


def test_shape_command_makes_a_new_version_announced_at_the_next_tick() -> None:
    m, t = in_phase(Phase.RUNNING)
    v = m.gs.shape_version
    m, _ = mission_command(m, cmd(UsvCommand.SHAPE, text="line"), view(m), MC, t)
    assert m.gs.shape_version == v + 1 and m.gs.shape_name == "line"
    _, actions = mission_tick(m, view(m, acked=False), MC, DT, t + DT)
    assert any(isinstance(a, Announce) and a.ann.version == v + 1 for a in actions)


def test_scale_command_sets_the_target_the_scale_ramps_to() -> None:
    m, t = in_phase(Phase.RUNNING)
    m, _ = mission_command(m, cmd(UsvCommand.SCALE, 1.5), view(m), MC, t)
    assert m.gs.scale_target == 1.5 and m.gs.scale == SC.scale
    m, _ = mission_tick(m, view(m), MC, DT, t + DT)
    assert m.gs.scale == pytest.approx(SC.scale + CFG.formation.scale_rate_1_s * DT)


def test_goto_sends_the_reference_to_the_goal_from_where_it_is() -> None:
    m, t = in_phase(Phase.RUNNING)
    for k in range(1, 4):
        m, _ = mission_tick(m, view(m), MC, DT, t + k * DT)
    here = (m.gs.ref.x_m, m.gs.ref.y_m)
    m, _ = mission_command(m, cmd(UsvCommand.GOTO, 100.0, -20.0), view(m), MC, t)
    assert isinstance(m.cfg.path, GoalPath) and m.cfg.path.goal_xy == (100.0, -20.0)
    assert m.cfg.path.start_xy == here and m.gs.goal is not None
    assert m.gs.status == GuidanceStatus.MOVING and m.gs.reached_time_s is None


def test_release_of_an_overridden_vessel_is_forwarded_to_the_fleet() -> None:
    m, t = in_phase(Phase.RUNNING)
    fv = view(m, overridden=(False, True, False))
    new, actions = mission_command(m, cmd(UsvCommand.RELEASE, 2.0), fv, MC, t)
    assert new == m
    assert actions == [ForwardRelease(2), Reply(cmd(UsvCommand.RELEASE, 2.0), True,
                                                "vessel 2 released: it rejoins the formation from where it is")]


def test_every_command_has_a_handler() -> None:
    from groundstation.mission import COMMANDS
    assert set(COMMANDS) == set(UsvCommand)


def test_mission_step_takes_the_commands_before_the_tick() -> None:
    m, t = in_phase(Phase.RUNNING)
    m, actions = mission_step(m, view(m), [cmd(UsvCommand.HOLD)], MC, DT, t + DT)
    assert m.phase == Phase.HOLDING
    assert kinds(actions)[0] == "Reply" and broadcast_of(actions).bc.mission == MissionState.HOLD


# ---------------------------------------------------------------- acknowledgements
@pytest.mark.parametrize("acked, ack, version, out", [
    (-1, 5, 5, 5),      # the version in force
    (-1, 4, 5, -1),     # an older one does not count
    (5, 6, 5, 5),       # nor a newer one (a restarted ground station's)
])
def test_ack_after_shape_ack(acked: int, ack: int, version: int, out: int) -> None:
    assert ack_after_shape_ack(acked, ack, version) == out


@pytest.mark.parametrize("acked, state_version, no_shape, version, out", [
    (5, 5, False, 5, (5, False)),     # agrees
    (5, 4, False, 5, (-1, True)),     # a restarted onboard process: acknowledge again, announce at once
    (5, 5, True, 5, (-1, True)),      # it lost the shape
    (-1, 4, False, 5, (-1, False)),   # had not acknowledged: the period's announcement is enough
])
def test_ack_after_state(acked: int, state_version: int, no_shape: bool, version: int,
                         out: tuple[int, bool]) -> None:
    assert ack_after_state(acked, state_version, no_shape, version) == out


def test_guidance_status_reads_as_its_word() -> None:
    import json
    s = GuidanceStatus.REACHED
    assert s == "reached" and f"{s}" == "reached" and str(s) == "reached" and json.dumps(s) == '"reached"'
