"""Which mode the onboard process wants its autopilot in: a pure decision.

Inputs: the mission state of a fresh broadcast (None when the broadcast is
stale: the ground station is lost), whether this process has latched an
abort, whether the hull is outside the geofence, the mode the vehicle
reports, and the configured failsafe mode.  Output: the mode to ask for, or
None to leave the vehicle alone.

Every stop (hold, abort, done, fence, lost ground station) goes to the
failsafe mode: LOITER by default, since on an ArduPilot boat HOLD stops the
motors and a held fleet in a current drifts, into each other or onto an
obstacle; LOITER holds station within LOIT_RADIUS against the water.

The operator's authority (after ArduPilot's companion-computer convention):
once this process commands the vehicle, a mode change or a disarm it did not
make, or an operator's mode, arm or manual-control request relayed from a
GCS, is a takeover.  From then on this process sends nothing to the vehicle
and never switches it back by itself; the operator hands it back by setting
GUIDED again, or with `usv-gs release N`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from usv_common.mavlink.ids import MODE_GUIDED, MODE_HOLD, MODE_LOITER, MODE_MANUAL, MODE_NAMES  # noqa: F401
from usv_common.messages import MissionState

FAILSAFE_MODES = {"loiter": MODE_LOITER, "hold": MODE_HOLD}


def wanted_mode(mission: MissionState | None, aborted: bool, outside_fence: bool, vehicle_mode: int | None,
                failsafe_mode: int) -> int | None:
    """The autopilot mode to ask for, or None to leave the vehicle as it is."""
    if aborted or outside_fence:
        return failsafe_mode
    if mission == MissionState.RUNNING:
        return MODE_GUIDED
    if mission is None:
        # broadcast stale: stop if we had been moving it, otherwise leave the vehicle alone
        return failsafe_mode if vehicle_mode == MODE_GUIDED else None
    if mission == MissionState.IDLE:
        return None
    return failsafe_mode


@dataclass(frozen=True)
class Drive:
    """What the onboard process does with its vehicle this tick (onboard/process.py performs it).

    want: the mode it means (None: leave the vehicle alone; also while the operator has it);
    set_mode / arm: ask the vehicle now (at most one, and only when the retry is due);
    send: send speed and turn rate (the vehicle is GUIDED and armed); zero: what is sent is
    zero (not active, or this process does not mean GUIDED); aborted: the abort latch after this tick.
    """

    want: int | None
    set_mode: bool = False
    arm: bool = False
    send: bool = False
    zero: bool = False
    aborted: bool = False


def drive_decision(mission: MissionState | None, aborted: bool, outside_fence: bool, override: bool,
                   vehicle_known: bool, vehicle_mode: int | None, vehicle_armed: bool, retry_due: bool,
                   active: bool, failsafe_mode: int) -> Drive:
    """The mode, arming and command decision of one tick, from the mission and what the vehicle reports.

    mission: of a fresh broadcast (None: stale); aborted: the latch so far; override: the operator
    has the vehicle (nothing is asked or sent); vehicle_known: its system id has been heard;
    retry_due: the last mode or arm request is at least MODE_RETRY_S old; active: the node's
    command is meant (the leader is tracked).
    """
    aborted = aborted or mission == MissionState.ABORTED     # latched: never moves again
    if override:
        return Drive(None, aborted=aborted)
    want = wanted_mode(mission, aborted, outside_fence, vehicle_mode, failsafe_mode)
    ask = want is not None and vehicle_known and retry_due
    set_mode = ask and vehicle_mode != want
    arm = ask and not set_mode and want == MODE_GUIDED and not vehicle_armed
    send = vehicle_mode == MODE_GUIDED and vehicle_armed and vehicle_known
    zero = send and not (active and want == MODE_GUIDED)
    return Drive(want, set_mode, arm, send, zero, aborted)


# ---------------------------------------------------------------- the operator's authority
@dataclass(frozen=True)
class Authority:
    """Who has the vehicle: this process, or (after a takeover) the operator.

    engaged: this process has had the vehicle in a mode it asked for (it
    commands it); before that, the operator's mode changes are just the
    boat's state.  override: an operator (or the autopilot itself) changed the
    mode or disarmed; this process commands nothing until handed back.
    """

    engaged: bool = False
    override: bool = False
    last_mode: int | None = None
    last_armed: bool = False
    requested_mode: int | None = None
    reason: str = ""


def request(a: Authority, mode: int) -> Authority:
    """This process is about to ask for `mode`."""
    return replace(a, requested_mode=mode)


def authority_step(a: Authority, vehicle_mode: int | None, vehicle_armed: bool,
                   operator_request: str | None = None, handback_asked: bool = False) -> tuple[Authority, str | None]:
    """Update from what the vehicle reports (and an operator request seen on the relay).

    handback_asked: a GCS asked for GUIDED on the relay (after a disarm the mode
    never changed, so this is how the operator hands back from a GCS).

    Returns the new authority and an event text when it changed hands:
    "takeover: ..." or "handed back: ...".
    """
    if vehicle_mode is None:
        return a, None
    event: str | None = None
    changed = a.last_mode is not None and vehicle_mode != a.last_mode
    disarmed = a.last_armed and not vehicle_armed
    if a.override:
        if (changed and vehicle_mode == MODE_GUIDED) or handback_asked:
            a = release(a)
            event = "handed back: the operator set GUIDED"
    elif a.engaged:
        if operator_request is not None:
            event = f"takeover: {operator_request}"
        elif changed and vehicle_mode != a.requested_mode:
            event = f"takeover: mode changed to {mode_name(vehicle_mode)} by someone else"
        elif disarmed:
            event = "takeover: disarmed by someone else"
        if event is not None:
            a = replace(a, override=True, reason=event[len("takeover: "):])
    elif a.requested_mode is not None and vehicle_mode == a.requested_mode:
        a = replace(a, engaged=True)
    return replace(a, last_mode=vehicle_mode, last_armed=vehicle_armed), event


def release(a: Authority) -> Authority:
    """The ground station's operator hands the vehicle back (usv-gs release)."""
    return replace(a, override=False, engaged=False, requested_mode=None, reason="")



def mode_name(mode: int | None) -> str:
    return "?" if mode is None else MODE_NAMES.get(mode, str(mode))


_CMD_DO_SET_MODE, _CMD_ARM_DISARM = mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_CMD_COMPONENT_ARM_DISARM


def asks_for_guided(msg: Any) -> bool:
    """A GCS's request for GUIDED (the operator's hand-back from a GCS)."""
    kind = msg.get_type()
    if kind == "SET_MODE":
        return int(msg.custom_mode) == MODE_GUIDED
    if kind in ("COMMAND_LONG", "COMMAND_INT") and int(msg.command) == _CMD_DO_SET_MODE:
        return math.isfinite(msg.param2) and int(msg.param2) == MODE_GUIDED
    return False


def operator_request(msg: Any) -> str | None:
    """What an operator's message relayed to the vehicle takes away from this process, or None.

    A mode other than GUIDED, a disarm, or manual control is a takeover; asking
    for GUIDED or arming is not (it hands back, or changes nothing).
    """
    kind = msg.get_type()
    if kind in ("MANUAL_CONTROL", "RC_CHANNELS_OVERRIDE"):
        return f"manual control ({kind}) from a GCS"
    if kind == "SET_MODE":
        mode = int(msg.custom_mode)
        return None if mode == MODE_GUIDED else f"a GCS asked for {mode_name(mode)}"
    if kind in ("COMMAND_LONG", "COMMAND_INT"):
        cmd = int(msg.command)
        if cmd == _CMD_DO_SET_MODE:
            p2 = msg.param2
            mode = int(p2) if math.isfinite(p2) else -1
            return None if mode == MODE_GUIDED else f"a GCS asked for {mode_name(mode)}"
        if cmd == _CMD_ARM_DISARM and math.isfinite(msg.param1) and msg.param1 == 0.0:
            return "a GCS disarmed the vehicle"
    return None
