"""The project's MAVLink identifiers, in one place: system and component ids, command numbers,
ArduPilot Rover mode numbers and the message sets relayed between a GCS and a vessel's autopilot.

Every process imports them from here, so the ground station, the onboard process, the operator CLI
and the analysis agree by construction.  Standard MAVLink numbers are taken from pymavlink's common
dialect where it names them.
"""
from __future__ import annotations

from enum import IntEnum

from pymavlink.dialects.v20 import common as _mav

GS_SYSID = 250                 # the ground station's system id on the fleet link
GS_COMPONENT = _mav.MAV_COMP_ID_MISSIONPLANNER             # 190: the ground station's component id
COMPANION_COMPONENT = _mav.MAV_COMP_ID_ONBOARD_COMPUTER   # 191: each vessel's onboard process
CLI_SYSID, CLI_COMPID = 255, _mav.MAV_COMP_ID_MISSIONPLANNER   # the operator CLI on the control link
DEFAULT_GCS_SYSIDS: tuple[int, ...] = (255, 254)          # QGroundControl / MAVProxy and a second GCS
MAV_TYPE_GCS = _mav.MAV_TYPE_GCS                           # 6: a heartbeat of this type is not a vehicle
SIK_RADIO_SYSID, SIK_RADIO_COMPID = 51, 68                 # '3', 'D': what SiK radios put on RADIO_STATUS
# HEARTBEAT.mavlink_version: common.xml's <version> (3), which pymavlink does not name
HEARTBEAT_MAVLINK_VERSION = 3
# HEARTBEAT(type, autopilot, base_mode, custom_mode, system_status, mavlink_version) of a station that is no
# vehicle (the ground station, the operator's tools): a GCS, no autopilot, active
GCS_HEARTBEAT = (MAV_TYPE_GCS, _mav.MAV_AUTOPILOT_INVALID, 0, 0, _mav.MAV_STATE_ACTIVE, HEARTBEAT_MAVLINK_VERSION)


class UsvCommand(IntEnum):
    """USV_COMMAND.command: the operator's commands to the ground station (and RELEASE on to a vessel)."""

    STATUS = 1
    SHAPE = 2
    SCALE = 3
    GOTO = 4
    GOTO_LATLON = 5
    HOLD = 6
    RESUME = 7
    ABORT = 8
    RELEASE = 9


# ArduPilot Rover mode numbers (custom_mode of its HEARTBEAT)
MODE_MANUAL, MODE_HOLD, MODE_LOITER, MODE_GUIDED = 0, 4, 5, 15
MODE_NAMES = {0: "MANUAL", 1: "ACRO", 3: "STEERING", 4: "HOLD", 5: "LOITER", 10: "AUTO", 11: "RTL", 15: "GUIDED",
              16: "INITIALISING"}

# a ground control station's requests the ground station relays to one vessel's autopilot
GCS_TO_VEHICLE = ("COMMAND_LONG", "COMMAND_INT", "SET_MODE", "PARAM_REQUEST_READ", "PARAM_REQUEST_LIST",
                  "PARAM_SET", "REQUEST_DATA_STREAM")
# what the vessel relays from its autopilot for the ground control station
VEHICLE_TO_GCS = ("HEARTBEAT", "GLOBAL_POSITION_INT", "ATTITUDE", "SYS_STATUS", "VFR_HUD", "GPS_RAW_INT",
                  "BATTERY_STATUS", "STATUSTEXT", "COMMAND_ACK", "PARAM_VALUE", "HOME_POSITION",
                  "AUTOPILOT_VERSION", "MESSAGE_INTERVAL")
# relayed whenever they come (the rest at the onboard's GCS rates): answers and the vehicle's own word
VEHICLE_TO_GCS_ALWAYS = ("HEARTBEAT", "STATUSTEXT", "COMMAND_ACK", "PARAM_VALUE", "HOME_POSITION",
                         "AUTOPILOT_VERSION", "MESSAGE_INTERVAL")
