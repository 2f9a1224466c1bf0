"""The simulated vessel on the link: an imitation of ArduPilot Rover with a boat frame.

Layers, each usable alone:

* :class:`VehicleServer` - the autopilot's MAVLink behaviour, sockets-free and
  clock-free: :meth:`VehicleServer.handle` takes one decoded message and the
  simulated time, :meth:`VehicleServer.control` turns the navigation solution
  into a :class:`~sim_vehicle.hull.HullCommand`, :meth:`VehicleServer.outgoing`
  returns the replies and the telemetry that is due.  Messages are dispatched
  through a table of handlers, commands through a second table.
* :class:`~sim_vehicle.link.Link` - one MAVLink 2 connection;
  :class:`~sim_vehicle.vehicle.SimVehicle` and :func:`~sim_vehicle.vehicle.run` -
  one hull on its link and the fixed-rate loop;
  :mod:`sim_vehicle.params` - the parameter table and protocol;
  :mod:`sim_vehicle.telemetry` - the message builders; :mod:`sim_vehicle.battery`.

Frames and units: the local frame is the vehicle's own EKF origin (= its home),
x north (m), y east (m), yaw clockwise from north (rad), yaw rate positive
clockwise.  SI inside; MAVLink scalings (degE7, mm, cm/s, cdeg, ms, mV) only in
the ``_msg_*`` builders.

Behaviour copied from ArduPilot Rover (Rover/GCS_MAVLink_Rover.cpp,
Rover/mode_guided.cpp, Rover/mode_loiter.cpp, libraries/GCS_MAVLink):

* boots in MANUAL (``INITIAL_MODE`` default 0); simulated modes are MANUAL 0,
  HOLD 4, LOITER 5, GUIDED 15 (another mode number is refused with FAILED, as
  ArduPilot answers a mode it cannot enter);
* entering GUIDED or LOITER, arming in them, and a guided timeout all start
  the boat's loiter: hold station at the stopping point within
  ``loit_radius_m``, driving back when pushed out, bow turned against the drift
  (see ``_loiter_update`` for where this departs from ArduPilot's law);
* HOLD and disarmed stop the motors: the boat drifts with current and wind;
* the hull is ``HullParams.model``: the unicycle takes the speed / turn-rate
  targets directly, the otter through usv-sim's PI loops (sim_vehicle.plant);
* GPS_RAW_INT (EXTENDED_STATUS stream) carries the receiver preset's fix type
  and satellites; positions and heading carry its errors (sim_vehicle.sensors);
* SET_POSITION_TARGET_LOCAL_NED is ignored outside GUIDED (and, a project
  choice, while disarmed); ignore bits are read as ArduPilot does (any bit of a
  group set = the group is ignored); a target whose acceleration is not ignored
  is dropped with STATUSTEXT "Ignoring SET_POSITION_TARGET_LOCAL_NED; set
  ACC_IGNORE in mask"; speed is clamped to ``wp_speed_m_s`` (WP_SPEED);
* speed/turn-rate and speed/heading targets time out after ``guid_timeout_s``
  (GUID_TIMEOUT) with STATUSTEXT "target not received last 3.0 secs,
  stopping"; position targets do not time out;
* every COMMAND_LONG / COMMAND_INT addressed to us gets a COMMAND_ACK:
  UNSUPPORTED for an unknown command, FAILED where ArduPilot fails, DENIED
  for a parameter that cannot be valid (non-finite, negative interval);
  SET_MODE is answered with COMMAND_ACK(command=11) as ArduPilot does.
"""
from __future__ import annotations

import dataclasses
import enum
import logging
import math
from dataclasses import dataclass, field
from typing import Any, Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sim_vehicle.geo import GeoOrigin
from sim_vehicle import sensors
from sim_vehicle.hull import HullCommand, HullParams, wrap_pi
from sim_vehicle.link import COMPONENT_ID, WARN_INTERVAL_S, Message, RateLimitedWarning

log = logging.getLogger(__name__)

STOP = HullCommand(0.0, 0.0)                          # speed and turn-rate targets of zero
MOTORS_OFF = HullCommand(0.0, 0.0, motors_off=True)   # HOLD, disarmed: no thrust, the hull drifts
RESULT_ACCEPTED: int = mavlink2.MAV_RESULT_ACCEPTED     # COMMAND_ACK.result values
RESULT_DENIED: int = mavlink2.MAV_RESULT_DENIED
RESULT_FAILED: int = mavlink2.MAV_RESULT_FAILED
RESULT_UNSUPPORTED: int = mavlink2.MAV_RESULT_UNSUPPORTED
MAVLINK_VERSION = 3                            # HEARTBEAT.mavlink_version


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


SIMULATED_MODES = frozenset({Mode.MANUAL, Mode.HOLD, Mode.LOITER, Mode.GUIDED})
INITIAL_MODE = Mode.MANUAL            # ArduPilot Rover INITIAL_MODE default
_MANUAL_INPUT_MODES = frozenset({Mode.MANUAL, Mode.ACRO, Mode.STEERING})
_AUTOPILOT_MODES = frozenset({Mode.HOLD, Mode.LOITER, Mode.AUTO, Mode.RTL, Mode.GUIDED})


class Submode(enum.Enum):
    """What GUIDED is doing (ArduPilot ModeGuided::SubMode)."""

    STOP = "stop"
    LOITER = "loiter"
    TURN_RATE_AND_SPEED = "turn_rate_and_speed"
    HEADING_AND_SPEED = "heading_and_speed"
    WAYPOINT = "waypoint"


# SET_POSITION_TARGET_*.type_mask groups (POSITION_TARGET_TYPEMASK) as Rover
# reads them (Rover/defines.h): horizontal bits only, a group is ignored when
# any of its bits is set; the z bits (2, 5, 8) do not matter to a boat.
MASK_POS_IGNORE = 0b000_000_011
MASK_VEL_IGNORE = 0b000_011_000
MASK_ACC_IGNORE = 0b011_000_000
MASK_YAW_IGNORE = 1 << 10
MASK_YAW_RATE_IGNORE = 1 << 11
_BODY_FRAMES = frozenset({mavlink2.MAV_FRAME_BODY_NED, mavlink2.MAV_FRAME_BODY_OFFSET_NED})
_LOCAL_FRAMES = frozenset({mavlink2.MAV_FRAME_LOCAL_NED, mavlink2.MAV_FRAME_LOCAL_OFFSET_NED}) | _BODY_FRAMES

# Telemetry the server can stream (MAV_CMD_SET_MESSAGE_INTERVAL / REQUEST_MESSAGE).
MSG_HEARTBEAT = mavlink2.MAVLINK_MSG_ID_HEARTBEAT
MSG_SYS_STATUS = mavlink2.MAVLINK_MSG_ID_SYS_STATUS
MSG_SYSTEM_TIME = mavlink2.MAVLINK_MSG_ID_SYSTEM_TIME
MSG_ATTITUDE = mavlink2.MAVLINK_MSG_ID_ATTITUDE
MSG_LOCAL_POSITION_NED = mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED
MSG_GLOBAL_POSITION_INT = mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
MSG_VFR_HUD = mavlink2.MAVLINK_MSG_ID_VFR_HUD
MSG_GPS_RAW_INT = mavlink2.MAVLINK_MSG_ID_GPS_RAW_INT
STATUSTEXT_LEN = 50                   # chars of STATUSTEXT.text
GPS_HDOP_CENTI = 80                   # GPS_RAW_INT eph, epv: HDOP / VDOP x 100 of an open-sky fix
GPS_VDOP_CENTI = 120
HEARTBEAT_INTERVAL_S = 1.0            # ArduPilot sends HEARTBEAT at 1 Hz

# REQUEST_DATA_STREAM groups, as ArduPilot files these messages.
_DATA_STREAMS: dict[int, tuple[int, ...]] = {
    mavlink2.MAV_DATA_STREAM_EXTENDED_STATUS: (MSG_SYS_STATUS, MSG_GPS_RAW_INT),
    mavlink2.MAV_DATA_STREAM_POSITION: (MSG_GLOBAL_POSITION_INT, MSG_LOCAL_POSITION_NED),
    mavlink2.MAV_DATA_STREAM_EXTRA1: (MSG_ATTITUDE,),
    mavlink2.MAV_DATA_STREAM_EXTRA2: (MSG_VFR_HUD,),
    mavlink2.MAV_DATA_STREAM_EXTRA3: (MSG_SYSTEM_TIME,),
}

# SYS_STATUS sensor bits reported present, enabled and healthy.
_SENSORS = (mavlink2.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink2.MAV_SYS_STATUS_SENSOR_3D_ACCEL
            | mavlink2.MAV_SYS_STATUS_SENSOR_3D_MAG | mavlink2.MAV_SYS_STATUS_SENSOR_GPS
            | mavlink2.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
            | mavlink2.MAV_SYS_STATUS_SENSOR_YAW_POSITION
            | mavlink2.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
            | mavlink2.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | mavlink2.MAV_SYS_STATUS_AHRS)
_TIME_EPS_S = 1e-9                    # tolerance on sums of fixed ticks
# Loiter within LOIT_RADIUS: a resting hull starts back at this fraction of the radius (it overshoots by
# its stopping distance while it turns and speeds up against the current) and keeps driving until it is
# within the settle fraction, so a steady current is held inside the radius, not at its edge.
LOITER_RETURN_FRACTION = 0.75
LOITER_SETTLE_FRACTION = 0.25
LOITER_WEATHERVANE_MIN_M_S = 0.05     # drift below which a loitering hull keeps its heading


def _param(default: float, unit: str, lo: float, hi: float, doc: str) -> Any:
    """Declare one parameter: default, unit, inclusive range [lo, hi], meaning."""
    return field(default=default, metadata={"unit": unit, "min": lo, "max": hi, "doc": doc})


@dataclass(frozen=True)
class ServerParams:
    """Autopilot parameters of the simulated vessel (ArduPilot names in the docs)."""

    guid_timeout_s: float = _param(3.0, "s", 0.1, 60.0,
                                   "GUID_TIMEOUT: stop when speed/turn targets stop for this long")
    loit_radius_m: float = _param(2.0, "m", 0.0, 100.0, "LOIT_RADIUS: loiter holds station within this")
    loiter_speed_gain_1_s: float = _param(0.5, "1/s", 0.01, 10.0,
                                          "LOIT_SPEED_GAIN: loiter speed per metre outside the radius")
    wp_speed_m_s: float = _param(2.0, "m/s", 0.1, 20.0, "WP_SPEED: cap on guided speed targets and waypoint speed")
    wp_radius_m: float = _param(2.0, "m", 0.1, 100.0,
                                "WP_RADIUS: a position target is reached within this distance")
    heading_gain_1_s: float = _param(1.5, "1/s", 0.05, 20.0,
                                     "heading controller: turn rate per radian of heading error")
    battery_voltage_v: float = _param(12.6, "V", 0.0, 60.0, "battery voltage reported in SYS_STATUS")
    stream_rate_hz: float = _param(1.0, "Hz", 0.05, 50.0,
                                   "default rate of each telemetry message (ArduPilot SRn_* groups)")
    sim_rate_hz: float = _param(50.0, "Hz", 5.0, 1000.0, "physics and autopilot rate, in simulated time")

    def check(self) -> None:
        """Raise ValueError naming the field when a value is non-finite or out of range."""
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            lo, hi, unit = f.metadata["min"], f.metadata["max"], f.metadata["unit"]
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
                raise ValueError(f"ServerParams.{f.name}: expected a finite number, got {value!r}")
            if not lo <= value <= hi:
                raise ValueError(f"ServerParams.{f.name}: {value!r} is out of range, allowed [{lo}, {hi}] {unit}")


@dataclass(frozen=True)
class Home:
    """Where a vehicle boots: WGS-84 position (deg), height (m AMSL), heading (deg cw from north)."""

    lat_deg: float = -35.363261       # ArduPilot SITL's default home (CMAC)
    lon_deg: float = 149.165230
    alt_m: float = 584.0
    heading_deg: float = 353.0


@dataclass(frozen=True)
class NavSolution:
    """The autopilot's estimate of its state in its local frame (what an EKF would give).

    Position x_m north, y_m east (m) from the EKF origin; yaw_rad cw from north;
    speed_m_s surge through the water; yaw_rate_rad_s + clockwise; ground
    velocity vel_north_m_s, vel_east_m_s (m/s, includes drift).
    """

    x_m: float
    y_m: float
    yaw_rad: float
    speed_m_s: float = 0.0
    yaw_rate_rad_s: float = 0.0
    vel_north_m_s: float = 0.0
    vel_east_m_s: float = 0.0


@dataclass(frozen=True)
class CommandArgs:
    """One COMMAND_LONG or COMMAND_INT, reduced to what the handlers need."""

    command: int
    params: tuple[float, float, float, float, float, float, float]
    source_system: int
    source_component: int


@dataclass
class ServerStats:
    """Counters of what the server received and refused."""

    received: int = 0
    unknown_type: int = 0
    not_for_us: int = 0
    handler_errors: int = 0
    targets_accepted: int = 0
    targets_ignored: int = 0
    targets_dropped: int = 0
    guided_timeouts: int = 0


class VehicleServer:
    """ArduPilot Rover's MAVLink behaviour, without sockets, clock or physics.

    The caller feeds decoded messages with :meth:`handle`, asks for the hull
    command each tick with :meth:`control`, and sends what :meth:`outgoing`
    returns.  All times are simulated seconds since boot.
    """

    def __init__(self, sysid: int, origin: GeoOrigin, hull: HullParams,
                 params: ServerParams = ServerParams(), unix_time_at_boot_s: float = 0.0) -> None:
        if not 1 <= sysid <= 255:
            raise ValueError(f"VehicleServer: sysid must be in [1, 255], got {sysid!r}")
        params.check()
        self.sysid = sysid
        self.origin = origin
        self.hull = hull
        self.params = params
        self.unix_time_at_boot_s = unix_time_at_boot_s
        self.stats = ServerStats()
        self._warn = RateLimitedWarning(WARN_INTERVAL_S)
        self.mode = INITIAL_MODE
        self.armed = False
        self.submode = Submode.STOP
        self.last_gcs_heartbeat_s: float | None = None
        self._nav = NavSolution(0.0, 0.0, 0.0)
        self._outbox: list[Message] = []
        self._statustext_id = 0
        # Guided targets (ArduPilot ModeGuided) and the loiter point.
        self._target_time_s = -math.inf
        self._target_speed_m_s = 0.0
        self._target_yaw_rate_rad_s = 0.0
        self._target_heading_rad = 0.0
        self._destination = (0.0, 0.0)
        self._loiter_point = (0.0, 0.0)
        self._loiter_returning = False
        self._handlers: dict[str, Callable[[Any, float], None]] = {
            "HEARTBEAT": self._on_heartbeat,
            "COMMAND_LONG": self._on_command_long,
            "COMMAND_INT": self._on_command_int,
            "SET_MODE": self._on_set_mode,
            "SET_POSITION_TARGET_LOCAL_NED": self._on_set_position_target_local_ned,
            "REQUEST_DATA_STREAM": self._on_request_data_stream,
        }
        self._commands: dict[int, Callable[[CommandArgs, float], int]] = {
            mavlink2.MAV_CMD_DO_SET_MODE: self._cmd_do_set_mode,
            mavlink2.MAV_CMD_COMPONENT_ARM_DISARM: self._cmd_arm_disarm,
            mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL: self._cmd_set_message_interval,
            mavlink2.MAV_CMD_GET_MESSAGE_INTERVAL: self._cmd_get_message_interval,
            mavlink2.MAV_CMD_REQUEST_MESSAGE: self._cmd_request_message,
        }
        self._submodes: dict[Submode, Callable[[float, NavSolution], HullCommand]] = {
            Submode.STOP: lambda now_s, nav: STOP,
            Submode.LOITER: self._loiter_update,
            Submode.TURN_RATE_AND_SPEED: self._turn_rate_and_speed_update,
            Submode.HEADING_AND_SPEED: self._heading_and_speed_update,
            Submode.WAYPOINT: self._waypoint_update,
        }
        self._builders: dict[int, Callable[[float, NavSolution], Message]] = {
            MSG_HEARTBEAT: self._msg_heartbeat,
            MSG_SYS_STATUS: self._msg_sys_status,
            MSG_SYSTEM_TIME: self._msg_system_time,
            MSG_ATTITUDE: self._msg_attitude,
            MSG_LOCAL_POSITION_NED: self._msg_local_position_ned,
            MSG_GLOBAL_POSITION_INT: self._msg_global_position_int,
            MSG_VFR_HUD: self._msg_vfr_hud,
            MSG_GPS_RAW_INT: self._msg_gps_raw_int,
        }
        # Per message id: interval (s, None = off) and next due time (s).
        self._interval_s: dict[int, float | None] = {i: self._default_interval_s(i) for i in self._builders}
        self._next_due_s: dict[int, float] = {i: 0.0 for i in self._builders}

    # ----------------------------------------------------------------- input
    def handle(self, msg: Message, now_s: float) -> None:
        """Dispatch one decoded message; unknown types are counted, handler errors contained."""
        self.stats.received += 1
        handler = self._handlers.get(msg.get_type())
        if handler is None:
            self.stats.unknown_type += 1
            return
        try:
            handler(msg, now_s)
        except Exception:  # one bad message must not stop the vehicle
            self.stats.handler_errors += 1
            self._warn.warn(now_s, "sysid %d: handler for %s failed", self.sysid, msg.get_type(), exc_info=True)

    def _for_us(self, target_system: int, target_component: int | None = None) -> bool:
        """MAVLink routing: act on messages addressed to us or broadcast (0)."""
        if target_system not in (0, self.sysid):
            self.stats.not_for_us += 1
            return False
        if target_component is not None and target_component not in (0, COMPONENT_ID):
            self.stats.not_for_us += 1
            return False
        return True

    def _on_heartbeat(self, msg: Any, now_s: float) -> None:
        if msg.type == mavlink2.MAV_TYPE_GCS:
            self.last_gcs_heartbeat_s = now_s

    def _on_command_long(self, msg: Any, now_s: float) -> None:
        if not self._for_us(msg.target_system, msg.target_component):
            return
        params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        self._run_command(CommandArgs(msg.command, params, msg.get_srcSystem(), msg.get_srcComponent()), now_s)

    def _on_command_int(self, msg: Any, now_s: float) -> None:
        if not self._for_us(msg.target_system, msg.target_component):
            return
        params = (msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z)
        self._run_command(CommandArgs(msg.command, params, msg.get_srcSystem(), msg.get_srcComponent()), now_s)

    def _run_command(self, args: CommandArgs, now_s: float) -> None:
        handler = self._commands.get(args.command)
        if handler is None:
            result = RESULT_UNSUPPORTED
        else:
            try:
                result = handler(args, now_s)
            except Exception:  # answer FAILED rather than leave the sender waiting
                self.stats.handler_errors += 1
                self._warn.warn(now_s, "sysid %d: command %d failed", self.sysid, args.command, exc_info=True)
                result = RESULT_FAILED
        self._ack(args.command, result, args.source_system, args.source_component)

    def _ack(self, command: int, result: int, to_system: int, to_component: int) -> None:
        self._outbox.append(mavlink2.MAVLink_command_ack_message(
            command, result, progress=0, result_param2=0,
            target_system=to_system, target_component=to_component))

    def _on_set_mode(self, msg: Any, now_s: float) -> None:
        if not self._for_us(msg.target_system):
            return
        result = self._set_mode_common(msg.base_mode, msg.custom_mode, now_s)
        self._ack(mavlink2.MAVLINK_MSG_ID_SET_MODE, result, msg.get_srcSystem(), msg.get_srcComponent())

    # -------------------------------------------------------------- commands
    def _cmd_do_set_mode(self, args: CommandArgs, now_s: float) -> int:
        base_mode, custom_mode = args.params[0], args.params[1]
        if not (math.isfinite(base_mode) and math.isfinite(custom_mode)) or custom_mode < 0:
            return RESULT_DENIED
        return self._set_mode_common(int(base_mode), int(custom_mode), now_s)

    def _set_mode_common(self, base_mode: int, custom_mode: int, now_s: float) -> int:
        if not base_mode & mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return RESULT_UNSUPPORTED  # only custom modes, as ArduPilot
        return RESULT_ACCEPTED if self.set_mode(custom_mode, now_s) else RESULT_FAILED

    def set_mode(self, mode_number: int, now_s: float) -> bool:
        """Enter a mode; False when it is not one of the simulated modes."""
        if mode_number not in SIMULATED_MODES:
            log.debug("sysid %d: mode %d refused (simulated: %s)", self.sysid, mode_number,
                     ", ".join(m.name for m in sorted(SIMULATED_MODES)))
            return False
        mode = Mode(mode_number)
        if mode == self.mode:
            return True  # ArduPilot does not re-enter the current mode
        self.mode = mode
        self._clear_targets()
        if mode in (Mode.GUIDED, Mode.LOITER):
            self._start_loiter()
        log.info("sysid %d: mode %s at t=%.2f s", self.sysid, mode.name, now_s)
        return True

    def _cmd_arm_disarm(self, args: CommandArgs, now_s: float) -> int:
        request = args.params[0]
        if request == 1.0:
            if not self.armed:
                self.armed = True
                self._clear_targets()
                if self.mode in (Mode.GUIDED, Mode.LOITER):
                    self._start_loiter()
                log.info("sysid %d: armed at t=%.2f s", self.sysid, now_s)
            return RESULT_ACCEPTED
        if request == 0.0:
            if self.armed:
                self.armed = False
                self._clear_targets()
                log.info("sysid %d: disarmed at t=%.2f s", self.sysid, now_s)
            return RESULT_ACCEPTED
        return RESULT_UNSUPPORTED  # param1 neither 0 nor 1, as ArduPilot

    def _cmd_set_message_interval(self, args: CommandArgs, now_s: float) -> int:
        msg_id, interval_us = args.params[0], args.params[1]
        if not (math.isfinite(msg_id) and math.isfinite(interval_us)) or (interval_us < 0 and interval_us != -1):
            return RESULT_DENIED
        msg_id_int = int(msg_id)
        if msg_id_int not in self._builders:
            return RESULT_FAILED  # ArduPilot: a message it cannot stream
        if interval_us == 0:
            self._interval_s[msg_id_int] = self._default_interval_s(msg_id_int)
        elif interval_us == -1:
            self._interval_s[msg_id_int] = None
        else:
            # ArduPilot keeps ms resolution and caps at 60 s.
            self._interval_s[msg_id_int] = min(max(interval_us, 1000.0), 60.0e6) * 1e-6
        self._next_due_s[msg_id_int] = now_s
        return RESULT_ACCEPTED

    def _cmd_get_message_interval(self, args: CommandArgs, now_s: float) -> int:
        msg_id = args.params[0]
        if not math.isfinite(msg_id) or not 0 <= msg_id <= 0xFFFF:
            return RESULT_DENIED   # MESSAGE_INTERVAL's message_id is a uint16
        interval = self._interval_s.get(int(msg_id), None)
        # MESSAGE_INTERVAL: -1 = not sent, otherwise the interval in us.
        interval_us = -1 if interval is None else int(round(interval * 1e6))
        self._outbox.append(mavlink2.MAVLink_message_interval_message(int(msg_id), interval_us))
        return RESULT_ACCEPTED

    def _cmd_request_message(self, args: CommandArgs, now_s: float) -> int:
        msg_id = args.params[0]
        if not math.isfinite(msg_id):
            return RESULT_DENIED
        builder = self._builders.get(int(msg_id))
        if builder is None:
            return RESULT_FAILED
        self._outbox.append(builder(now_s, self._nav))
        return RESULT_ACCEPTED

    def _on_request_data_stream(self, msg: Any, now_s: float) -> None:
        """Deprecated REQUEST_DATA_STREAM, still honoured by ArduPilot: a rate (Hz) per group."""
        if not self._for_us(msg.target_system, msg.target_component):
            return
        if msg.req_stream_id == mavlink2.MAV_DATA_STREAM_ALL:
            ids = [i for group in _DATA_STREAMS.values() for i in group]
        else:
            ids = list(_DATA_STREAMS.get(msg.req_stream_id, ()))
        for msg_id in ids:
            on = msg.start_stop != 0 and msg.req_message_rate > 0
            self._interval_s[msg_id] = 1.0 / msg.req_message_rate if on else None
            self._next_due_s[msg_id] = now_s

    def _default_interval_s(self, msg_id: int) -> float:
        return HEARTBEAT_INTERVAL_S if msg_id == MSG_HEARTBEAT else 1.0 / self.params.stream_rate_hz

    # ---------------------------------------------------------- guided input
    def _on_set_position_target_local_ned(self, msg: Any, now_s: float) -> None:
        if not self._for_us(msg.target_system, msg.target_component):
            return
        if self.mode != Mode.GUIDED or not self.armed or msg.coordinate_frame not in _LOCAL_FRAMES:
            self.stats.targets_ignored += 1
            return
        mask = msg.type_mask
        pos_ignore = bool(mask & MASK_POS_IGNORE)
        vel_ignore = bool(mask & MASK_VEL_IGNORE)
        acc_ignore = bool(mask & MASK_ACC_IGNORE)
        yaw_ignore = bool(mask & MASK_YAW_IGNORE)
        yaw_rate_ignore = bool(mask & MASK_YAW_RATE_IGNORE)
        if not acc_ignore:
            self.stats.targets_dropped += 1
            self.statustext(mavlink2.MAV_SEVERITY_INFO,
                            "Ignoring SET_POSITION_TARGET_LOCAL_NED; set ACC_IGNORE in mask")
            return
        values = ([] if pos_ignore else [msg.x, msg.y]) + ([] if vel_ignore else [msg.vx, msg.vy]) \
            + ([] if yaw_ignore else [msg.yaw]) + ([] if yaw_rate_ignore else [msg.yaw_rate])
        if not all(math.isfinite(v) for v in values):
            # A corrupt setpoint: hold station rather than keep the old target.
            self.stats.targets_dropped += 1
            self._warn.warn(now_s, "sysid %d: non-finite SET_POSITION_TARGET_LOCAL_NED, holding station",
                            self.sysid)
            self._start_loiter()
            return
        nav = self._nav
        body = msg.coordinate_frame in _BODY_FRAMES
        if not pos_ignore:
            self.stats.targets_accepted += 1
            self._set_destination(msg.coordinate_frame, msg.x, msg.y, nav)
            return
        yaw_offset = nav.yaw_rad if body else 0.0
        speed = 0.0
        if not vel_ignore:
            speed = min(math.hypot(msg.vx, msg.vy), self.params.wp_speed_m_s)
            if (not yaw_ignore or not yaw_rate_ignore) and msg.vx < 0.0:
                speed = -speed  # ArduPilot's reverse; the hull clamps it to zero
        # (velocity used, yaw used, yaw rate used) -> target, as ArduPilot's
        # handle_set_position_target_local_ned; other combinations are ignored.
        used = (not vel_ignore, not yaw_ignore, not yaw_rate_ignore)
        if used in ((True, False, False), (True, True, False), (False, True, False)):
            heading = msg.yaw if not yaw_ignore else math.atan2(msg.vy, msg.vx)
            self._set_heading_and_speed(heading + yaw_offset, speed, now_s)
        elif used in ((True, False, True), (False, False, True)):
            self._set_turn_rate_and_speed(msg.yaw_rate, speed, now_s)
        else:
            self.stats.targets_ignored += 1
            return
        self.stats.targets_accepted += 1

    def _set_turn_rate_and_speed(self, yaw_rate_rad_s: float, speed_m_s: float, now_s: float) -> None:
        self.submode = Submode.TURN_RATE_AND_SPEED
        self._target_time_s = now_s
        self._target_yaw_rate_rad_s = yaw_rate_rad_s
        self._target_speed_m_s = speed_m_s

    def _set_heading_and_speed(self, heading_rad: float, speed_m_s: float, now_s: float) -> None:
        self.submode = Submode.HEADING_AND_SPEED
        self._target_time_s = now_s
        self._target_heading_rad = wrap_pi(heading_rad)
        self._target_speed_m_s = speed_m_s

    def _set_destination(self, frame: int, x_m: float, y_m: float, nav: NavSolution) -> None:
        if frame == mavlink2.MAV_FRAME_LOCAL_NED:
            self._destination = (x_m, y_m)  # relative to the EKF origin
        elif frame == mavlink2.MAV_FRAME_LOCAL_OFFSET_NED:
            self._destination = (nav.x_m + x_m, nav.y_m + y_m)
        else:  # body frames: forward / right offsets
            c, s = math.cos(nav.yaw_rad), math.sin(nav.yaw_rad)
            self._destination = (nav.x_m + x_m * c - y_m * s, nav.y_m + x_m * s + y_m * c)
        self.submode = Submode.WAYPOINT

    def _clear_targets(self) -> None:
        self.submode = Submode.STOP
        self._target_time_s = -math.inf
        self._target_speed_m_s = 0.0
        self._target_yaw_rate_rad_s = 0.0

    def _start_loiter(self) -> None:
        """Hold station at the point where braking at max decel would stop the hull."""
        nav = self._nav
        v = max(nav.speed_m_s, 0.0)
        stop_m = v * v / (2.0 * self.hull.max_decel_m_s2)
        self._loiter_point = (nav.x_m + stop_m * math.cos(nav.yaw_rad), nav.y_m + stop_m * math.sin(nav.yaw_rad))
        self._loiter_returning = False
        self.submode = Submode.LOITER

    # --------------------------------------------------------------- control
    def control(self, now_s: float, nav: NavSolution) -> HullCommand:
        """The hull command for this tick, from the mode, the targets and the nav solution."""
        self._nav = nav
        if not self.armed:
            return MOTORS_OFF  # disarmed: no thrust
        if self.mode == Mode.GUIDED:
            return self._submodes[self.submode](now_s, nav)
        if self.mode == Mode.LOITER:
            return self._loiter_update(now_s, nav)
        return MOTORS_OFF  # HOLD (motors off, the boat drifts); MANUAL with no RC input

    def _check_timeout(self, now_s: float) -> bool:
        """ArduPilot's guided timeout; True (and loiter started) when the target is stale."""
        if now_s - self._target_time_s > self.params.guid_timeout_s:
            self.stats.guided_timeouts += 1
            self.statustext(mavlink2.MAV_SEVERITY_WARNING,
                            f"target not received last {self.params.guid_timeout_s:.1f} secs, stopping")
            self._start_loiter()
            return True
        return False

    def _turn_rate_and_speed_update(self, now_s: float, nav: NavSolution) -> HullCommand:
        if self._check_timeout(now_s):
            return self._loiter_update(now_s, nav)
        return HullCommand(self._target_speed_m_s, self._target_yaw_rate_rad_s)

    def _heading_and_speed_update(self, now_s: float, nav: NavSolution) -> HullCommand:
        if self._check_timeout(now_s):
            return self._loiter_update(now_s, nav)
        return HullCommand(self._target_speed_m_s, self._steer_to(self._target_heading_rad, nav))

    def _waypoint_update(self, now_s: float, nav: NavSolution) -> HullCommand:
        dn, de = self._destination[0] - nav.x_m, self._destination[1] - nav.y_m
        dist_m = math.hypot(dn, de)
        if dist_m <= self.params.wp_radius_m:
            self._start_loiter()
            return self._loiter_update(now_s, nav)
        # Arrive at a speed the hull can brake from within the remaining distance.
        speed = min(self.params.wp_speed_m_s, math.sqrt(2.0 * self.hull.max_decel_m_s2 * dist_m))
        return self._drive_toward(math.atan2(de, dn), speed, nav)

    def _loiter_update(self, now_s: float, nav: NavSolution) -> HullCommand:
        """Station keeping within LOIT_RADIUS, as ArduPilot's boat loiter, holding against a current.

        ArduPilot asks (distance - radius) x LOIT_SPEED_GAIN of its ground-speed loop, which a
        current pushes to the edge of the radius; here a hull at rest starts back at
        LOITER_RETURN_FRACTION of the radius and asks distance x gain until it is within
        LOITER_SETTLE_FRACTION, so it holds inside the radius whatever the hull model; its speed
        falls with the cosine of the heading error (none at 90 degrees or more) so a skid-steer
        hull turns on the spot rather than being carried off while it turns.
        """
        dn, de = self._loiter_point[0] - nav.x_m, self._loiter_point[1] - nav.y_m
        dist_m = math.hypot(dn, de)
        radius_m = self.params.loit_radius_m
        if dist_m > LOITER_RETURN_FRACTION * radius_m:
            self._loiter_returning = True
        elif dist_m <= LOITER_SETTLE_FRACTION * radius_m:
            self._loiter_returning = False
        if not self._loiter_returning:
            # Near the point: zero speed, bow turned against the drift (weathervaning), so a hull
            # whose speed loop measures ground speed holds the current on its bow.
            drift_m_s = math.hypot(nav.vel_north_m_s, nav.vel_east_m_s)
            if drift_m_s < LOITER_WEATHERVANE_MIN_M_S:
                return STOP
            return HullCommand(0.0, self._steer_to(math.atan2(-nav.vel_east_m_s, -nav.vel_north_m_s), nav))
        speed = min(dist_m * self.params.loiter_speed_gain_1_s, self.params.wp_speed_m_s)
        bearing_rad = math.atan2(de, dn)
        # Turn (nearly) in place first: sailing on while turning carries the hull off downstream.
        ratio = max(math.cos(wrap_pi(bearing_rad - nav.yaw_rad)), 0.0)
        return HullCommand(speed * ratio, self._steer_to(bearing_rad, nav))

    def _drive_toward(self, bearing_rad: float, speed_m_s: float, nav: NavSolution) -> HullCommand:
        # ArduPilot loiter: 45 deg of heading error gives 75 % speed, 90 deg or more 50 %.
        err = abs(wrap_pi(bearing_rad - nav.yaw_rad))
        ratio = 1.0 - 0.5 * min(err / (0.5 * math.pi), 1.0)
        return HullCommand(speed_m_s * ratio, self._steer_to(bearing_rad, nav))

    def _steer_to(self, heading_rad: float, nav: NavSolution) -> float:
        """Proportional heading controller: turn rate (rad/s, + clockwise), clamped to the hull's."""
        rate = self.params.heading_gain_1_s * wrap_pi(heading_rad - nav.yaw_rad)
        limit = self.hull.max_yaw_rate_rad_s
        return max(-limit, min(limit, rate))

    # ---------------------------------------------------------------- output
    def statustext(self, severity: int, text: str) -> None:
        """Queue a STATUSTEXT; text longer than one message goes in MAVLink 2 chunks.

        One chunk has id 0; a longer text gets a non-zero id and chunk_seq
        0, 1, ..., and a final empty chunk when its length is a multiple of 50,
        so the receiver sees the terminating NUL.
        """
        log.debug("sysid %d: STATUSTEXT %s", self.sysid, text)
        raw = text.encode("ascii", "replace")
        if len(raw) <= STATUSTEXT_LEN:
            self._outbox.append(mavlink2.MAVLink_statustext_message(severity, raw))
            return
        self._statustext_id = self._statustext_id % 0xFFFF + 1
        chunks = [raw[i:i + STATUSTEXT_LEN] for i in range(0, len(raw), STATUSTEXT_LEN)]
        if len(raw) % STATUSTEXT_LEN == 0:
            chunks.append(b"")
        for seq, chunk in enumerate(chunks):
            self._outbox.append(mavlink2.MAVLink_statustext_message(severity, chunk, id=self._statustext_id,
                                                                    chunk_seq=seq))

    def outgoing(self, now_s: float, nav: NavSolution | None = None) -> list[Message]:
        """Replies queued since the last call, then every telemetry message due at now_s."""
        if nav is not None:
            self._nav = nav
        out, self._outbox = self._outbox, []
        for msg_id, interval in self._interval_s.items():
            if interval is None or now_s + _TIME_EPS_S < self._next_due_s[msg_id]:
                continue
            out.append(self._builders[msg_id](now_s, self._nav))
            # Drift-free schedule; after a gap (rate change) restart from now.
            nxt = self._next_due_s[msg_id] + interval
            self._next_due_s[msg_id] = nxt if nxt > now_s + _TIME_EPS_S else now_s + interval
        return out

    def message_interval_s(self, msg_id: int) -> float | None:
        """Current interval of a streamed message (s), None when it is off or unknown."""
        return self._interval_s.get(msg_id)

    @staticmethod
    def _boot_ms(now_s: float) -> int:
        return int(round(now_s * 1000.0)) & 0xFFFFFFFF

    def _base_mode(self) -> int:
        base: int = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.mode in _MANUAL_INPUT_MODES:
            base |= mavlink2.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        if self.mode in _AUTOPILOT_MODES:
            base |= mavlink2.MAV_MODE_FLAG_GUIDED_ENABLED
        if self.armed:
            base |= mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
        return base

    def _msg_heartbeat(self, now_s: float, nav: NavSolution) -> Message:
        # ArduPilot Rover: STANDBY in HOLD, ACTIVE otherwise.
        status = mavlink2.MAV_STATE_STANDBY if self.mode == Mode.HOLD else mavlink2.MAV_STATE_ACTIVE
        return mavlink2.MAVLink_heartbeat_message(
            mavlink2.MAV_TYPE_SURFACE_BOAT, mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA,
            self._base_mode(), int(self.mode), status, MAVLINK_VERSION)

    def _msg_sys_status(self, now_s: float, nav: NavSolution) -> Message:
        voltage_mv = int(round(self.params.battery_voltage_v * 1000.0))
        return mavlink2.MAVLink_sys_status_message(
            _SENSORS, _SENSORS, _SENSORS, 0, voltage_mv,
            -1, -1,                # current (cA) and remaining (%) not measured
            0, 0, 0, 0, 0, 0)

    def _msg_system_time(self, now_s: float, nav: NavSolution) -> Message:
        unix_us = int(round((self.unix_time_at_boot_s + now_s) * 1e6))
        return mavlink2.MAVLink_system_time_message(unix_us, self._boot_ms(now_s))

    def _msg_attitude(self, now_s: float, nav: NavSolution) -> Message:
        return mavlink2.MAVLink_attitude_message(self._boot_ms(now_s), 0.0, 0.0, nav.yaw_rad, 0.0, 0.0,
                                                 nav.yaw_rate_rad_s)

    def _msg_local_position_ned(self, now_s: float, nav: NavSolution) -> Message:
        return mavlink2.MAVLink_local_position_ned_message(self._boot_ms(now_s), nav.x_m, nav.y_m, 0.0,
                                                           nav.vel_north_m_s, nav.vel_east_m_s, 0.0)

    def _msg_global_position_int(self, now_s: float, nav: NavSolution) -> Message:
        lat_deg, lon_deg = self.origin.to_global(nav.x_m, nav.y_m)
        return mavlink2.MAVLink_global_position_int_message(
            self._boot_ms(now_s),
            int(round(lat_deg * 1e7)), int(round(lon_deg * 1e7)),       # degE7
            int(round(self.origin.alt_m * 1000.0)), 0,                   # mm AMSL, mm above home
            _int16(nav.vel_north_m_s * 100.0), _int16(nav.vel_east_m_s * 100.0), 0,  # cm/s
            _heading_cdeg(nav.yaw_rad))

    def _msg_gps_raw_int(self, now_s: float, nav: NavSolution) -> Message:
        """The receiver: fix type and satellites of the hull's GNSS preset, course and speed over ground."""
        preset = sensors.GNSS_PRESETS[self.hull.gnss]
        lat_deg, lon_deg = self.origin.to_global(nav.x_m, nav.y_m)
        ground_m_s = math.hypot(nav.vel_north_m_s, nav.vel_east_m_s)
        cog_cdeg = _heading_cdeg(math.atan2(nav.vel_east_m_s, nav.vel_north_m_s)) if ground_m_s > 0.0 else 0
        h_acc_mm = int(round(max(preset.horizontal_rms_m, 0.001) * 1000.0))
        return mavlink2.MAVLink_gps_raw_int_message(
            int(round((self.unix_time_at_boot_s + now_s) * 1e6)), preset.fix_type,
            int(round(lat_deg * 1e7)), int(round(lon_deg * 1e7)), int(round(self.origin.alt_m * 1000.0)),
            GPS_HDOP_CENTI, GPS_VDOP_CENTI, int(round(ground_m_s * 100.0)) & 0xFFFF, cog_cdeg,
            preset.satellites, alt_ellipsoid=0, h_acc=h_acc_mm, v_acc=2 * h_acc_mm, vel_acc=0, hdg_acc=0, yaw=0)

    def _msg_vfr_hud(self, now_s: float, nav: NavSolution) -> Message:
        ground_m_s = math.hypot(nav.vel_north_m_s, nav.vel_east_m_s)
        throttle_pct = int(round(100.0 * max(nav.speed_m_s, 0.0) / self.hull.max_speed_m_s))
        heading_deg = _heading_cdeg(nav.yaw_rad) // 100
        return mavlink2.MAVLink_vfr_hud_message(nav.speed_m_s, ground_m_s, heading_deg,
                                                min(throttle_pct, 100), self.origin.alt_m, 0.0)


def _int16(value: float) -> int:
    return max(-32768, min(32767, int(round(value))))


def _heading_cdeg(yaw_rad: float) -> int:
    """Heading in centidegrees, [0, 36000)."""
    return int(round(math.degrees(yaw_rad) * 100.0)) % 36000


