"""ArduPilot Rover's mode numbers and the mode sets the autopilot and its telemetry share."""
from __future__ import annotations

import enum
from dataclasses import dataclass


class Mode(enum.IntEnum):
    """ArduPilot Rover mode numbers (HEARTBEAT.custom_mode)."""

    MANUAL = 0
    ACRO = 1
    STEERING = 3
    HOLD = 4
    LOITER = 5
    AUTO = 10
    RTL = 11
    GUIDED = 15
    INITIALISING = 16


class Submode(enum.Enum):
    """What GUIDED is doing (ArduPilot ModeGuided::SubMode)."""

    STOP = "stop"
    LOITER = "loiter"
    TURN_RATE_AND_SPEED = "turn_rate_and_speed"
    HEADING_AND_SPEED = "heading_and_speed"
    WAYPOINT = "waypoint"


SIMULATED_MODES = frozenset({Mode.MANUAL, Mode.HOLD, Mode.LOITER, Mode.AUTO, Mode.RTL, Mode.GUIDED})
INITIAL_MODE = Mode.MANUAL            # ArduPilot Rover INITIAL_MODE default
MANUAL_INPUT_MODES = frozenset({Mode.MANUAL, Mode.ACRO, Mode.STEERING})
AUTOPILOT_MODES = frozenset({Mode.HOLD, Mode.LOITER, Mode.AUTO, Mode.RTL, Mode.GUIDED})
POSITION_MODES = frozenset({Mode.LOITER, Mode.AUTO, Mode.RTL, Mode.GUIDED})   # hold or drive to a position


class FailsafeAction(enum.IntEnum):
    """FS_ACTION values (ArduPilot Rover's FailsafeAction)."""

    NONE = 0
    RTL = 1
    HOLD = 2
    SMARTRTL = 3          # SmartRTL, else RTL, else HOLD (usv-sim has no SmartRTL)
    SMARTRTL_HOLD = 4     # SmartRTL, else HOLD
    TERMINATE = 5         # disarm
    LOITER_HOLD = 6       # LOITER, else HOLD


# The modes each action tries, in order (the first the vehicle can enter wins).
FAILSAFE_MODES: dict[FailsafeAction, tuple[Mode, ...]] = {
    FailsafeAction.NONE: (),
    FailsafeAction.RTL: (Mode.RTL, Mode.HOLD),
    FailsafeAction.HOLD: (Mode.HOLD,),
    FailsafeAction.SMARTRTL: (Mode.RTL, Mode.HOLD),
    FailsafeAction.SMARTRTL_HOLD: (Mode.HOLD,),
    FailsafeAction.TERMINATE: (),
    FailsafeAction.LOITER_HOLD: (Mode.LOITER, Mode.HOLD),
}


@dataclass(frozen=True)
class GcsFailsafe:
    """Since when the GCS is lost (s, None: it is not), and whether FS_ACTION has been taken."""

    lost_since_s: float | None = None
    triggered: bool = False


def gcs_failsafe_step(fs: GcsFailsafe, now_s: float, last_heartbeat_s: float | None, enable: int,
                      timeout_s: float, delay_s: float, mode: Mode) -> tuple[GcsFailsafe, str]:
    """ArduPilot Rover's GCS failsafe (Rover::gcs_failsafe_check, failsafe_trigger): the new state and the event.

    Lost: FS_GCS_ENABLE on, the GCS heard at least once, and not for FS_GCS_TIMEOUT (timeout_s).  Once lost
    for FS_TIMEOUT (delay_s) more, outside RTL and HOLD, the event is "triggered" ("continue_auto" in AUTO
    with FS_GCS_ENABLE 2); "cleared" when a triggered failsafe ends; "" otherwise.
    """
    lost = enable != 0 and last_heartbeat_s is not None and now_s - last_heartbeat_s >= timeout_s
    if not lost:
        return GcsFailsafe(), "cleared" if fs.triggered else ""
    since = now_s if fs.lost_since_s is None else fs.lost_since_s
    if fs.triggered or now_s - since <= delay_s or mode in (Mode.RTL, Mode.HOLD):
        return GcsFailsafe(since, fs.triggered), ""
    event = "continue_auto" if mode == Mode.AUTO and enable == 2 else "triggered"
    return GcsFailsafe(since, True), event
