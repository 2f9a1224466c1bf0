"""COMMAND_LONG / COMMAND_INT handlers of the simulated autopilot, one function per command.

Each handler is ``(server, args, now_s) -> MAV_RESULT``; :data:`COMMANDS` is the
table the server dispatches through (a command not in it is answered
UNSUPPORTED).  Results follow ArduPilot Rover (Rover/GCS_MAVLink_Rover.cpp,
libraries/GCS_MAVLink/GCS_Common.cpp): DENIED for a parameter that can never be
valid, FAILED where the vehicle cannot do it now.

A location in COMMAND_INT is x, y in degE7; in COMMAND_LONG params 5, 6 in
degrees (``CommandArgs.is_int`` tells which), as ArduPilot converts one into the
other.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from collections.abc import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sim_vehicle.context import Autopilot
from sim_vehicle.modes import Mode


ACCEPTED: int = mavlink2.MAV_RESULT_ACCEPTED
DENIED: int = mavlink2.MAV_RESULT_DENIED
FAILED: int = mavlink2.MAV_RESULT_FAILED
UNSUPPORTED: int = mavlink2.MAV_RESULT_UNSUPPORTED
# DO_CHANGE_SPEED param1 (SPEED_TYPE): a boat has no climb or descent speed.
_SPEED_TYPES_REFUSED = frozenset({mavlink2.SPEED_TYPE_CLIMB_SPEED, mavlink2.SPEED_TYPE_DESCENT_SPEED})


@dataclass(frozen=True)
class CommandArgs:
    """One COMMAND_LONG or COMMAND_INT, reduced to what the handlers need."""

    command: int
    params: tuple[float, float, float, float, float, float, float]
    source_system: int
    source_component: int
    is_int: bool = False          # COMMAND_INT: params[4], params[5] are x, y (degE7 for a location)


Handler = Callable[[Autopilot, CommandArgs, float], int]


def do_set_mode(srv: Autopilot, args: CommandArgs, now_s: float) -> int:
    base_mode, custom_mode = args.params[0], args.params[1]
    if not (math.isfinite(base_mode) and math.isfinite(custom_mode)) or custom_mode < 0:
        return DENIED
    return srv.set_mode_common(int(base_mode), int(custom_mode), now_s)


def arm_disarm(srv: Autopilot, args: CommandArgs, now_s: float) -> int:
    request = args.params[0]
    if request == 1.0:
        srv.arm(True, now_s)
        return ACCEPTED
    if request == 0.0:
        srv.arm(False, now_s)
        return ACCEPTED
    return UNSUPPORTED  # param1 neither 0 nor 1, as ArduPilot


def set_message_interval(srv: Autopilot, args: CommandArgs, now_s: float) -> int:
    msg_id, interval_us = args.params[0], args.params[1]
    if not (math.isfinite(msg_id) and math.isfinite(interval_us)) or (interval_us < 0 and interval_us != -1):
        return DENIED
    msg_id_int = int(msg_id)
    if msg_id_int not in srv.builders:
        return FAILED  # ArduPilot: a message it cannot stream
    if interval_us == 0:
        interval_s = srv.default_interval_s(msg_id_int)
    elif interval_us == -1:
        interval_s = None
    else:
        interval_s = min(max(interval_us, 1000.0), 60.0e6) * 1e-6   # ArduPilot: ms resolution, at most 60 s
    srv.set_interval(msg_id_int, interval_s, now_s)
    return ACCEPTED


def get_message_interval(srv: Autopilot, args: CommandArgs, now_s: float) -> int:
    msg_id = args.params[0]
    if not math.isfinite(msg_id) or not 0 <= msg_id <= 0xFFFF:
        return DENIED   # MESSAGE_INTERVAL's message_id is a uint16
    interval = srv.message_interval_s(int(msg_id))
    # MESSAGE_INTERVAL: -1 = not sent, otherwise the interval in us.
    interval_us = -1 if interval is None else int(round(interval * 1e6))
    srv.send(mavlink2.MAVLink_message_interval_message(int(msg_id), interval_us))
    return ACCEPTED


def request_message(srv: Autopilot, args: CommandArgs, now_s: float) -> int:
    msg_id = args.params[0]
    if not math.isfinite(msg_id):
        return DENIED
    return ACCEPTED if srv.send_now(int(msg_id), now_s) else FAILED


def get_home_position(srv: Autopilot, args: CommandArgs, now_s: float) -> int:
    srv.send_now(mavlink2.MAVLINK_MSG_ID_HOME_POSITION, now_s)
    return ACCEPTED


def request_autopilot_capabilities(srv: Autopilot, args: CommandArgs, now_s: float) -> int:
    if args.params[0] != 1.0:
        return FAILED   # ArduPilot answers only param1 = 1 (send the version)
    srv.send_now(mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION, now_s)
    return ACCEPTED


def do_change_speed(srv: Autopilot, args: CommandArgs, now_s: float) -> int:
    """param1 speed type (airspeed is taken as ground speed, as ArduPilot), param2 speed (m/s)."""
    speed_type, speed = args.params[0], args.params[1]
    if not (math.isfinite(speed_type) and math.isfinite(speed)) or int(speed_type) in _SPEED_TYPES_REFUSED:
        return DENIED
    return ACCEPTED if srv.set_desired_speed(speed) else FAILED


def do_reposition(srv: Autopilot, args: CommandArgs, now_s: float) -> int:
    """Drive to a location in GUIDED, then hold there (param1 speed if > 0, param2 bit 0: may change mode)."""
    speed, flags = args.params[0], args.params[1]
    x, y = args.params[4], args.params[5]
    if not all(math.isfinite(v) for v in (speed, flags, x, y)):
        return DENIED
    change_mode = int(flags) & mavlink2.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE
    if srv.mode != Mode.GUIDED and not change_mode:
        return DENIED
    if x == 0 and y == 0:
        return DENIED   # ArduPilot: (0, 0) is no location
    lat_deg, lon_deg = (x * 1e-7, y * 1e-7) if args.is_int else (x, y)
    if not (-90.0 <= lat_deg <= 90.0 and -180.0 <= lon_deg <= 180.0):
        return DENIED
    if srv.mode != Mode.GUIDED and not srv.set_mode(Mode.GUIDED, now_s):
        return FAILED
    if speed > 0.0 and not srv.set_desired_speed(speed):
        return FAILED
    srv.go_to(*srv.origin.to_local(lat_deg, lon_deg))
    return ACCEPTED


def return_to_launch(srv: Autopilot, args: CommandArgs, now_s: float) -> int:
    return ACCEPTED if srv.set_mode(Mode.RTL, now_s) else FAILED


COMMANDS: dict[int, Handler] = {
    mavlink2.MAV_CMD_DO_SET_MODE: do_set_mode,
    mavlink2.MAV_CMD_COMPONENT_ARM_DISARM: arm_disarm,
    mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL: set_message_interval,
    mavlink2.MAV_CMD_GET_MESSAGE_INTERVAL: get_message_interval,
    mavlink2.MAV_CMD_REQUEST_MESSAGE: request_message,
    mavlink2.MAV_CMD_GET_HOME_POSITION: get_home_position,
    mavlink2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: request_autopilot_capabilities,
    mavlink2.MAV_CMD_DO_CHANGE_SPEED: do_change_speed,
    mavlink2.MAV_CMD_DO_REPOSITION: do_reposition,
    mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH: return_to_launch,
}
