"""The messages the simulated autopilot sends, built from its state; MAVLink scalings live only here.

Each builder is ``(server, now_s, nav) -> message``; the server streams them by
message id (SET_MESSAGE_INTERVAL, REQUEST_DATA_STREAM groups) and answers
REQUEST_MESSAGE with them.  Units in: SI (m, m/s, rad, s, V, A); out: degE7,
mm, cm/s, cdeg, ms, mV, cA, as ArduPilot sends them.

SYS_STATUS bits follow ArduPilot's update_sensor_status_flags: the sensors
(gyro, accelerometer, compass, GPS, AHRS, battery, pre-arm checks) are present,
enabled and healthy; the controllers are enabled only in the modes that use
them (rate and heading control in every autopilot mode, position control in
GUIDED/LOITER/RTL/AUTO), motor outputs when armed; the geofence is neither
present nor enabled but reported healthy, as ArduPilot does when no fence is
breached (a GCS that sees it unhealthy reports a fence breach); the battery
turns unhealthy below BATTERY_LOW_FRACTION.
"""
from __future__ import annotations

import math
from collections.abc import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sim_vehicle import battery, mission_protocol, sensors
from sim_vehicle.context import Autopilot, NavSolution
from sim_vehicle.link import Message
from sim_vehicle.modes import AUTOPILOT_MODES, MANUAL_INPUT_MODES, POSITION_MODES, Mode
from usv_common.mavlink.ids import HEARTBEAT_MAVLINK_VERSION


MAVLINK_VERSION = HEARTBEAT_MAVLINK_VERSION   # HEARTBEAT.mavlink_version
GPS_HDOP_CENTI = 80                   # GPS_RAW_INT eph, epv: HDOP / VDOP x 100 of an open-sky fix
GPS_VDOP_CENTI = 120
BATTERY_LOW_FRACTION = 0.2            # SYS_STATUS battery bit unhealthy below this charge
# AUTOPILOT_VERSION: the ArduPilot Rover release whose behaviour usv-sim imitates (4.5.0, a dev build).
FLIGHT_SW_VERSION = (4 << 24) | (5 << 16) | (0 << 8) | int(mavlink2.FIRMWARE_VERSION_TYPE_DEV)
FLIGHT_CUSTOM_VERSION = b"usvsim\x00\x00"   # where ArduPilot puts its git hash
# What usv-sim does as ArduPilot Rover does (GCS_MAVLINK_Rover::capabilities and the common ones);
# no fence, rally or FTP protocol, so not their bits.
CAPABILITIES = (mavlink2.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT | mavlink2.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
                | mavlink2.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | mavlink2.MAV_PROTOCOL_CAPABILITY_MISSION_INT
                | mavlink2.MAV_PROTOCOL_CAPABILITY_COMMAND_INT | mavlink2.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | mavlink2.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED)

_S = mavlink2
SENSORS_ALWAYS = (_S.MAV_SYS_STATUS_SENSOR_3D_GYRO | _S.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                  | _S.MAV_SYS_STATUS_SENSOR_3D_MAG | _S.MAV_SYS_STATUS_SENSOR_GPS | _S.MAV_SYS_STATUS_AHRS
                  | _S.MAV_SYS_STATUS_PREARM_CHECK)
CONTROL_RATE = _S.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL | _S.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION \
    | _S.MAV_SYS_STATUS_SENSOR_YAW_POSITION
CONTROL_POSITION = _S.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
MOTORS = _S.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
BATTERY = _S.MAV_SYS_STATUS_SENSOR_BATTERY
GEOFENCE = _S.MAV_SYS_STATUS_GEOFENCE
SENSORS_PRESENT = SENSORS_ALWAYS | CONTROL_RATE | CONTROL_POSITION | MOTORS | BATTERY

Builder = Callable[[Autopilot, float, NavSolution], Message]


def boot_ms(now_s: float) -> int:
    return int(round(now_s * 1000.0)) & 0xFFFFFFFF


def int16(value: float) -> int:
    return max(-32768, min(32767, int(round(value))))


def heading_cdeg(yaw_rad: float) -> int:
    """Heading in centidegrees, [0, 36000)."""
    return int(round(math.degrees(yaw_rad) * 100.0)) % 36000


def base_mode(srv: Autopilot) -> int:
    base: int = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if srv.mode in MANUAL_INPUT_MODES:
        base |= mavlink2.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    if srv.mode in AUTOPILOT_MODES:
        base |= mavlink2.MAV_MODE_FLAG_GUIDED_ENABLED
    if srv.armed:
        base |= mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
    return base


def heartbeat(srv: Autopilot, now_s: float, nav: NavSolution) -> Message:
    # ArduPilot Rover: CRITICAL in a failsafe, STANDBY in HOLD, ACTIVE otherwise.
    if srv.failsafe_triggered:
        status = mavlink2.MAV_STATE_CRITICAL
    elif srv.mode == Mode.HOLD:
        status = mavlink2.MAV_STATE_STANDBY
    else:
        status = mavlink2.MAV_STATE_ACTIVE
    return mavlink2.MAVLink_heartbeat_message(
        mavlink2.MAV_TYPE_SURFACE_BOAT, mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA,
        base_mode(srv), int(srv.mode), status, MAVLINK_VERSION)


def sensor_bits(srv: Autopilot) -> tuple[int, int, int]:
    """(present, enabled, health) of SYS_STATUS for the current mode, arming and battery."""
    enabled = SENSORS_ALWAYS | BATTERY
    if srv.mode in AUTOPILOT_MODES:
        enabled |= CONTROL_RATE
    if srv.mode in POSITION_MODES:
        enabled |= CONTROL_POSITION
    if srv.armed:
        enabled |= MOTORS
    health = SENSORS_PRESENT | GEOFENCE
    if battery.remaining_fraction(srv.battery, srv.params) < BATTERY_LOW_FRACTION:
        health &= ~BATTERY
    return SENSORS_PRESENT, enabled, health


def sys_status(srv: Autopilot, now_s: float, nav: NavSolution) -> Message:
    present, enabled, health = sensor_bits(srv)
    bat = srv.battery
    return mavlink2.MAVLink_sys_status_message(
        present, enabled, health, 0,
        int(round(bat.voltage_v * 1000.0)), int16(bat.current_a * 100.0),        # mV, cA
        int(round(100.0 * battery.remaining_fraction(bat, srv.params))),          # %
        0, 0, 0, 0, 0, 0)


def battery_status(srv: Autopilot, now_s: float, nav: NavSolution) -> Message:
    bat = srv.battery
    cells = [min(int(round(bat.voltage_v * 1000.0)), 65534)] + [65535] * 9       # one pack voltage, rest unused
    return mavlink2.MAVLink_battery_status_message(
        0, mavlink2.MAV_BATTERY_FUNCTION_ALL, mavlink2.MAV_BATTERY_TYPE_LIPO, 32767,  # temperature unknown
        cells, int16(bat.current_a * 100.0), int(round(bat.consumed_mah)),
        int(round(bat.consumed_j / 100.0)),                                        # hJ
        int(round(100.0 * battery.remaining_fraction(bat, srv.params))),
        time_remaining=0, charge_state=mavlink2.MAV_BATTERY_CHARGE_STATE_OK)


def system_time(srv: Autopilot, now_s: float, nav: NavSolution) -> Message:
    unix_us = int(round((srv.unix_time_at_boot_s + now_s) * 1e6))
    return mavlink2.MAVLink_system_time_message(unix_us, boot_ms(now_s))


def attitude(srv: Autopilot, now_s: float, nav: NavSolution) -> Message:
    return mavlink2.MAVLink_attitude_message(boot_ms(now_s), 0.0, 0.0, nav.yaw_rad, 0.0, 0.0, nav.yaw_rate_rad_s)


def local_position_ned(srv: Autopilot, now_s: float, nav: NavSolution) -> Message:
    return mavlink2.MAVLink_local_position_ned_message(boot_ms(now_s), nav.x_m, nav.y_m, 0.0,
                                                       nav.vel_north_m_s, nav.vel_east_m_s, 0.0)


def global_position_int(srv: Autopilot, now_s: float, nav: NavSolution) -> Message:
    lat_deg, lon_deg = srv.origin.to_global(nav.x_m, nav.y_m)
    return mavlink2.MAVLink_global_position_int_message(
        boot_ms(now_s),
        int(round(lat_deg * 1e7)), int(round(lon_deg * 1e7)),       # degE7
        int(round(srv.origin.alt_m * 1000.0)), 0,                    # mm AMSL, mm above home
        int16(nav.vel_north_m_s * 100.0), int16(nav.vel_east_m_s * 100.0), 0,  # cm/s
        heading_cdeg(nav.yaw_rad))


def gps_raw_int(srv: Autopilot, now_s: float, nav: NavSolution) -> Message:
    """The receiver: fix type and satellites of the hull's GNSS preset, course and speed over ground."""
    preset = sensors.GNSS_PRESETS[srv.hull.gnss]
    lat_deg, lon_deg = srv.origin.to_global(nav.x_m, nav.y_m)
    ground_m_s = math.hypot(nav.vel_north_m_s, nav.vel_east_m_s)
    cog_cdeg = heading_cdeg(math.atan2(nav.vel_east_m_s, nav.vel_north_m_s)) if ground_m_s > 0.0 else 0
    h_acc_mm = int(round(max(preset.horizontal_rms_m, 0.001) * 1000.0))
    return mavlink2.MAVLink_gps_raw_int_message(
        int(round((srv.unix_time_at_boot_s + now_s) * 1e6)), preset.fix_type,
        int(round(lat_deg * 1e7)), int(round(lon_deg * 1e7)), int(round(srv.origin.alt_m * 1000.0)),
        GPS_HDOP_CENTI, GPS_VDOP_CENTI, int(round(ground_m_s * 100.0)) & 0xFFFF, cog_cdeg,
        preset.satellites, alt_ellipsoid=0, h_acc=h_acc_mm, v_acc=2 * h_acc_mm, vel_acc=0, hdg_acc=0, yaw=0)


def vfr_hud(srv: Autopilot, now_s: float, nav: NavSolution) -> Message:
    """Throttle: percent of top speed demanded of the motors (0 with the motors off), as ArduPilot's output."""
    ground_m_s = math.hypot(nav.vel_north_m_s, nav.vel_east_m_s)
    throttle_pct = 0 if srv.last_command.motors_off else \
        int(round(100.0 * max(nav.speed_m_s, 0.0) / srv.hull.max_speed_m_s))
    heading_deg = heading_cdeg(nav.yaw_rad) // 100
    return mavlink2.MAVLink_vfr_hud_message(nav.speed_m_s, ground_m_s, heading_deg,
                                            min(throttle_pct, 100), srv.origin.alt_m, 0.0)


def home_position(srv: Autopilot, now_s: float, nav: NavSolution) -> Message:
    """Home = the EKF origin, where the vehicle booted (ArduPilot: x, y, z = 0, level quaternion)."""
    return mavlink2.MAVLink_home_position_message(
        int(round(srv.origin.lat_deg * 1e7)), int(round(srv.origin.lon_deg * 1e7)),
        int(round(srv.origin.alt_m * 1000.0)), 0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0,
        time_usec=int(round((srv.unix_time_at_boot_s + now_s) * 1e6)))


def autopilot_version(srv: Autopilot, now_s: float, nav: NavSolution) -> Message:
    return mavlink2.MAVLink_autopilot_version_message(
        CAPABILITIES, FLIGHT_SW_VERSION, 0, 0, 0, FLIGHT_CUSTOM_VERSION, bytes(8), bytes(8),
        0, 0, 0x5553_5653_494D_0000 | srv.sysid, uid2=bytes(18))   # uid: "USVSIM" + sysid


STATUSTEXT_LEN = 50                   # chars of STATUSTEXT.text


def statustext_chunks(severity: int, text: str, last_id: int) -> tuple[list[Message], int]:
    """STATUSTEXT message(s) for a text, and the chunk id used (last_id when one message was enough).

    One chunk has id 0; a longer text gets a non-zero id and chunk_seq 0, 1, ..., and a final
    empty chunk when its length is a multiple of 50, so the receiver sees the terminating NUL.
    """
    raw = text.encode("ascii", "replace")
    if len(raw) <= STATUSTEXT_LEN:
        return [mavlink2.MAVLink_statustext_message(severity, raw)], last_id
    chunk_id = last_id % 0xFFFF + 1
    chunks = [raw[i:i + STATUSTEXT_LEN] for i in range(0, len(raw), STATUSTEXT_LEN)]
    if len(raw) % STATUSTEXT_LEN == 0:
        chunks.append(b"")
    return [mavlink2.MAVLink_statustext_message(severity, chunk, id=chunk_id, chunk_seq=seq)
            for seq, chunk in enumerate(chunks)], chunk_id


BUILDERS: dict[int, Builder] = {
    mavlink2.MAVLINK_MSG_ID_HEARTBEAT: heartbeat,
    mavlink2.MAVLINK_MSG_ID_SYS_STATUS: sys_status,
    mavlink2.MAVLINK_MSG_ID_SYSTEM_TIME: system_time,
    mavlink2.MAVLINK_MSG_ID_ATTITUDE: attitude,
    mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED: local_position_ned,
    mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: global_position_int,
    mavlink2.MAVLINK_MSG_ID_VFR_HUD: vfr_hud,
    mavlink2.MAVLINK_MSG_ID_GPS_RAW_INT: gps_raw_int,
    mavlink2.MAVLINK_MSG_ID_BATTERY_STATUS: battery_status,
    mavlink2.MAVLINK_MSG_ID_MISSION_CURRENT: mission_protocol.mission_current,
}
# Sent only when asked (REQUEST_MESSAGE, GET_HOME_POSITION, REQUEST_AUTOPILOT_CAPABILITIES).
ON_REQUEST: dict[int, Builder] = {
    mavlink2.MAVLINK_MSG_ID_HOME_POSITION: home_position,
    mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION: autopilot_version,
}
# REQUEST_DATA_STREAM groups, as ArduPilot files these messages.
DATA_STREAMS: dict[int, tuple[int, ...]] = {
    mavlink2.MAV_DATA_STREAM_EXTENDED_STATUS: (mavlink2.MAVLINK_MSG_ID_SYS_STATUS, mavlink2.MAVLINK_MSG_ID_GPS_RAW_INT,
                                               mavlink2.MAVLINK_MSG_ID_MISSION_CURRENT),
    mavlink2.MAV_DATA_STREAM_POSITION: (mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
                                        mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED),
    mavlink2.MAV_DATA_STREAM_EXTRA1: (mavlink2.MAVLINK_MSG_ID_ATTITUDE,),
    mavlink2.MAV_DATA_STREAM_EXTRA2: (mavlink2.MAVLINK_MSG_ID_VFR_HUD,),
    mavlink2.MAV_DATA_STREAM_EXTRA3: (mavlink2.MAVLINK_MSG_ID_SYSTEM_TIME, mavlink2.MAVLINK_MSG_ID_BATTERY_STATUS),
}
