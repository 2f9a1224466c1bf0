"""ArduPilot Rover's mode numbers and the mode sets the autopilot and its telemetry share."""
from __future__ import annotations

import enum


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


SIMULATED_MODES = frozenset({Mode.MANUAL, Mode.HOLD, Mode.LOITER, Mode.RTL, Mode.GUIDED})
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
