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
  :mod:`sim_vehicle.params` - the parameter table, :mod:`sim_vehicle.param_protocol` its
  MAVLink protocol; :mod:`sim_vehicle.mission_protocol` - the mission messages;
  :mod:`sim_vehicle.telemetry` - the message builders; :mod:`sim_vehicle.battery`.
* :class:`~sim_vehicle.context.Autopilot` - what those handler modules may see of the
  server: they take it, not the server class, so none of them imports the server.

Frames and units: the local frame is the vehicle's own EKF origin (= its home),
x north (m), y east (m), yaw clockwise from north (rad), yaw rate positive
clockwise.  SI inside; MAVLink scalings only in :mod:`sim_vehicle.telemetry`.

Behaviour copied from ArduPilot Rover (Rover/GCS_MAVLink_Rover.cpp,
Rover/mode_guided.cpp, mode_loiter.cpp, mode_rtl.cpp, failsafe.cpp,
libraries/GCS_MAVLink):

* boots in MANUAL (``INITIAL_MODE`` default 0); simulated modes are MANUAL 0,
  HOLD 4, LOITER 5, AUTO 10 (with a mission, :mod:`sim_vehicle.mission`), RTL
  11, GUIDED 15 (another mode number is refused with FAILED, as ArduPilot
  answers a mode it cannot enter);
* entering GUIDED or LOITER, arming in them, a guided timeout and reaching a
  GUIDED destination or home in RTL all start the boat's loiter: hold station
  at the stopping point within LOIT_RADIUS, driving back when pushed out, bow
  turned against the drift (see :func:`sim_vehicle.guidance.loiter`);
* RTL drives home (the EKF origin) at RTL_SPEED (0: WP_SPEED), says "Reached
  destination" within WP_RADIUS, then loiters there, still in RTL;
* HOLD and disarmed stop the motors: the boat drifts with current and wind;
* the hull is ``HullParams.model``: the unicycle takes the speed / turn-rate
  targets directly, the otter through usv-sim's PI loops (sim_vehicle.plant);
* SET_POSITION_TARGET_LOCAL_NED is ignored outside GUIDED (and, a project
  choice, while disarmed); ignore bits are read as ArduPilot does (any bit of a
  group set = the group is ignored); a target whose acceleration is not ignored
  is dropped with STATUSTEXT "Ignoring SET_POSITION_TARGET_LOCAL_NED; set
  ACC_IGNORE in mask"; speed is clamped to WP_SPEED;
* speed/turn-rate and speed/heading targets time out after GUID_TIMEOUT with
  STATUSTEXT "target not received last 3.0 secs, stopping"; position targets
  (and DO_REPOSITION) do not time out; DO_CHANGE_SPEED sets the speed of
  waypoints, RTL and loiter, refused (FAILED) under velocity targets;
* GCS failsafe (FS_GCS_ENABLE): no HEARTBEAT from SYSID_MYGCS for
  FS_GCS_TIMEOUT, then FS_TIMEOUT more, runs FS_ACTION (not in RTL or HOLD,
  never before that GCS was first heard); HEARTBEAT turns CRITICAL;
* the parameter protocol over :data:`sim_vehicle.params.TABLE`, applied live;
* every COMMAND_LONG / COMMAND_INT addressed to us gets a COMMAND_ACK
  (:mod:`sim_vehicle.commands`); SET_MODE is answered with COMMAND_ACK(command=11).
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any
from collections.abc import Callable, Mapping

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sim_vehicle import battery, commands, guidance, guided, mission, mission_protocol, param_protocol, telemetry
from sim_vehicle.commands import CommandArgs
from sim_vehicle.context import NavSolution, ServerStats
from sim_vehicle.errors import SimValueError
from sim_vehicle.geo import GeoOrigin
from sim_vehicle.hull import HullCommand, HullParams
from sim_vehicle.link import COMPONENT_ID, WARN_INTERVAL_S, Message
from sim_vehicle.modes import (FAILSAFE_MODES, INITIAL_MODE, SIMULATED_MODES, FailsafeAction, GcsFailsafe, Mode,
                               Submode, gcs_failsafe_step)
from sim_vehicle.params import ParamTable, ServerParams, param_value
from usv_common.geometry import wrap_pi
from usv_common.ratelimit import RateLimitedLog

log = logging.getLogger(__name__)

STOP = guidance.STOP                                  # speed and turn-rate targets of zero
MOTORS_OFF = HullCommand(0.0, 0.0, motors_off=True)   # HOLD, disarmed: no thrust, the hull drifts
RESULT_ACCEPTED: int = mavlink2.MAV_RESULT_ACCEPTED     # COMMAND_ACK.result values
RESULT_DENIED: int = mavlink2.MAV_RESULT_DENIED
RESULT_FAILED: int = mavlink2.MAV_RESULT_FAILED
RESULT_UNSUPPORTED: int = mavlink2.MAV_RESULT_UNSUPPORTED


MSG_HEARTBEAT = mavlink2.MAVLINK_MSG_ID_HEARTBEAT
MSG_SYS_STATUS = mavlink2.MAVLINK_MSG_ID_SYS_STATUS
MSG_SYSTEM_TIME = mavlink2.MAVLINK_MSG_ID_SYSTEM_TIME
MSG_ATTITUDE = mavlink2.MAVLINK_MSG_ID_ATTITUDE
MSG_LOCAL_POSITION_NED = mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED
MSG_GLOBAL_POSITION_INT = mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
MSG_VFR_HUD = mavlink2.MAVLINK_MSG_ID_VFR_HUD
MSG_GPS_RAW_INT = mavlink2.MAVLINK_MSG_ID_GPS_RAW_INT
MSG_BATTERY_STATUS = mavlink2.MAVLINK_MSG_ID_BATTERY_STATUS
MSG_HOME_POSITION = mavlink2.MAVLINK_MSG_ID_HOME_POSITION
MSG_AUTOPILOT_VERSION = mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION
HEARTBEAT_INTERVAL_S = 1.0            # ArduPilot sends HEARTBEAT at 1 Hz
PARAMS_PER_TICK = 10                  # PARAM_VALUEs of a PARAM_REQUEST_LIST sent per tick (ArduPilot paces them)

_TIME_EPS_S = 1e-9                    # tolerance on sums of fixed ticks


@dataclass(frozen=True)
class Home:
    """Where a vehicle boots: WGS-84 position (deg), height (m AMSL), heading (deg cw from north)."""

    lat_deg: float = -35.363261       # ArduPilot SITL's default home (CMAC)
    lon_deg: float = 149.165230
    alt_m: float = 584.0
    heading_deg: float = 353.0


class VehicleServer:
    """ArduPilot Rover's MAVLink behaviour, without sockets, clock or physics.

    The caller feeds decoded messages with :meth:`handle`, asks for the hull
    command each tick with :meth:`control`, and sends what :meth:`outgoing`
    returns.  All times are simulated seconds since boot.
    """

    def __init__(self, sysid: int, origin: GeoOrigin, hull: HullParams,
                 params: ServerParams | None = None, unix_time_at_boot_s: float = 0.0,
                 stored: Mapping[str, float] | None = None,
                 param_store: Callable[[Mapping[str, float]], bool] | None = None) -> None:
        """``stored``: the values a parameter file holds (already applied to hull and params);
        ``param_store``: called with every stored value after each accepted PARAM_SET, False on failure."""
        if not 1 <= sysid <= 255:
            raise SimValueError(f"VehicleServer: sysid must be in [1, 255], got {sysid!r}")
        params = ServerParams() if params is None else params
        params.check()
        self.sysid = sysid
        self.origin = origin
        self.hull = hull
        self.params = params
        self.table = ParamTable(params, hull, sysid, stored)
        self.param_store = param_store
        self.battery = battery.initial(params)
        self.last_command = MOTORS_OFF
        self._gcs_fs = GcsFailsafe()
        self._last_control_s: float | None = None
        self._desired_speed_m_s = params.wp_speed_m_s
        self._param_queue: list[int] = []
        self.mission = mission.Mission(mission.Waypoint(round(origin.lat_deg * 1e7), round(origin.lon_deg * 1e7)))
        self.unix_time_at_boot_s = unix_time_at_boot_s
        self.stats = ServerStats()
        self._warn = RateLimitedLog(log, WARN_INTERVAL_S)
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
            "SET_POSITION_TARGET_LOCAL_NED": lambda msg, now_s: guided.on_set_position_target_local_ned(
                self, msg, now_s),
            "REQUEST_DATA_STREAM": self._on_request_data_stream,
            "PARAM_REQUEST_LIST": lambda msg, now_s: param_protocol.on_param_request_list(self, msg),
            "PARAM_REQUEST_READ": lambda msg, now_s: param_protocol.on_param_request_read(self, msg),
            "PARAM_SET": lambda msg, now_s: param_protocol.on_param_set(self, msg),
            **{name: lambda msg, now_s: mission_protocol.on_message(self, msg, now_s)
               for name in mission_protocol.MESSAGES},
        }
        self._commands: dict[int, commands.Handler] = dict(commands.COMMANDS)
        self._submodes: dict[Submode, Callable[[float, NavSolution], HullCommand]] = {
            Submode.STOP: lambda now_s, nav: STOP,
            Submode.LOITER: self._loiter_update,
            Submode.TURN_RATE_AND_SPEED: self._turn_rate_and_speed_update,
            Submode.HEADING_AND_SPEED: self._heading_and_speed_update,
            Submode.WAYPOINT: self._waypoint_update,
        }
        self.builders: dict[int, telemetry.Builder] = {**telemetry.BUILDERS, **telemetry.ON_REQUEST}
        # Per message id: interval (s, None = off) and next due time (s).
        self._interval_s: dict[int, float | None] = {i: self.default_interval_s(i) for i in self.builders}
        self._next_due_s: dict[int, float] = {i: 0.0 for i in self.builders}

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
            self._warn.warn(now_s, "handler", "sysid %d: handler for %s failed", self.sysid, msg.get_type(),
                            exc_info=True)

    def for_us(self, target_system: int, target_component: int | None = None) -> bool:
        """MAVLink routing: act on messages addressed to us or broadcast (0)."""
        if target_system not in (0, self.sysid):
            self.stats.not_for_us += 1
            return False
        if target_component is not None and target_component not in (0, COMPONENT_ID):
            self.stats.not_for_us += 1
            return False
        return True

    def _on_heartbeat(self, msg: Any, now_s: float) -> None:
        # ArduPilot: only heartbeats from SYSID_MYGCS keep the GCS failsafe off.
        if msg.get_srcSystem() == self.params.sysid_mygcs:
            self.last_gcs_heartbeat_s = now_s

    def _on_command_long(self, msg: Any, now_s: float) -> None:
        if not self.for_us(msg.target_system, msg.target_component):
            return
        params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        self._run_command(CommandArgs(msg.command, params, msg.get_srcSystem(), msg.get_srcComponent()), now_s)

    def _on_command_int(self, msg: Any, now_s: float) -> None:
        if not self.for_us(msg.target_system, msg.target_component):
            return
        params = (msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z)
        self._run_command(CommandArgs(msg.command, params, msg.get_srcSystem(), msg.get_srcComponent(),
                                      is_int=True), now_s)

    def _run_command(self, args: CommandArgs, now_s: float) -> None:
        handler = self._commands.get(args.command)
        if handler is None:
            result = RESULT_UNSUPPORTED
        else:
            try:
                result = handler(self, args, now_s)
            except Exception:  # answer FAILED rather than leave the sender waiting
                self.stats.handler_errors += 1
                self._warn.warn(now_s, "command", "sysid %d: command %d failed", self.sysid, args.command,
                                exc_info=True)
                result = RESULT_FAILED
        self._ack(args.command, result, args.source_system, args.source_component)

    def _ack(self, command: int, result: int, to_system: int, to_component: int) -> None:
        self._outbox.append(mavlink2.MAVLink_command_ack_message(
            command, result, progress=0, result_param2=0,
            target_system=to_system, target_component=to_component))

    def _on_set_mode(self, msg: Any, now_s: float) -> None:
        if not self.for_us(msg.target_system):
            return
        result = self.set_mode_common(msg.base_mode, msg.custom_mode, now_s)
        self._ack(mavlink2.MAVLINK_MSG_ID_SET_MODE, result, msg.get_srcSystem(), msg.get_srcComponent())

    # ------------------------------------------------- what commands change
    def set_mode_common(self, base_mode: int, custom_mode: int, now_s: float) -> int:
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
        if mode == Mode.AUTO and not self.mission.items:
            self.statustext(mavlink2.MAV_SEVERITY_WARNING, "No mission, cannot enter AUTO")
            return False
        self.mode = mode
        self._enter_mode()
        log.info("sysid %d: mode %s at t=%.2f s", self.sysid, mode.name, now_s)
        return True

    def _enter_mode(self) -> None:
        """Fresh targets for the current mode; GUIDED and LOITER hold station, RTL heads home."""
        self._clear_targets()
        self._desired_speed_m_s = self.params.wp_speed_m_s
        if self.mode in (Mode.GUIDED, Mode.LOITER):
            self.start_loiter()
        elif self.mode == Mode.RTL:
            # ArduPilot ModeRTL: wp_nav at RTL_SPEED (0: WP_SPEED), destination home (= the EKF origin).
            self._desired_speed_m_s = self.params.rtl_speed_m_s or self.params.wp_speed_m_s
            self.go_to(0.0, 0.0)
        elif self.mode == Mode.AUTO:
            self.mission_changed(0.0)

    def mission_changed(self, now_s: float) -> None:
        """In AUTO: head for the current mission item (after an upload, a clear or MISSION_SET_CURRENT)."""
        if self.mode != Mode.AUTO:
            return
        m = self.mission
        if not 1 <= m.current <= len(m.items):
            self.submode = Submode.STOP
            return
        wp = m.item(m.current)
        self.go_to(*self.origin.to_local(wp.lat_e7 * 1e-7, wp.lon_e7 * 1e-7))

    def arm(self, armed: bool, now_s: float) -> None:
        if armed == self.armed:
            return
        self.armed = armed
        if armed:
            self._enter_mode()
        else:
            self._clear_targets()
        log.info("sysid %d: %s at t=%.2f s", self.sysid, "armed" if armed else "disarmed", now_s)

    def set_desired_speed(self, speed_m_s: float) -> bool:
        """DO_CHANGE_SPEED / DO_REPOSITION speed for waypoints, RTL and loiter; False where ArduPilot refuses."""
        if speed_m_s < 0.0:
            return False
        if self.mode == Mode.GUIDED and self.submode in (Submode.TURN_RATE_AND_SPEED, Submode.HEADING_AND_SPEED,
                                                         Submode.STOP):
            return False   # ArduPilot: the speed comes with each velocity target
        self._desired_speed_m_s = speed_m_s
        return True

    def go_to(self, north_m: float, east_m: float) -> None:
        """GUIDED: drive to a point of the local frame, then hold station there."""
        self._destination = (north_m, east_m)
        self.submode = Submode.WAYPOINT

    def queue_param_list(self) -> None:
        """PARAM_REQUEST_LIST: every parameter, PARAMS_PER_TICK per :meth:`outgoing`."""
        self._param_queue = list(range(len(self.table)))

    def send(self, msg: Message) -> None:
        """Queue a reply for the next :meth:`outgoing`."""
        self._outbox.append(msg)

    def send_now(self, msg_id: int, now_s: float) -> bool:
        """Queue one message of a type the server can build; False when it cannot."""
        builder = self.builders.get(msg_id)
        if builder is None:
            return False
        self._outbox.append(builder(self, now_s, self._nav))
        return True

    def set_interval(self, msg_id: int, interval_s: float | None, now_s: float) -> None:
        self._interval_s[msg_id] = interval_s
        self._next_due_s[msg_id] = now_s

    def _on_request_data_stream(self, msg: Any, now_s: float) -> None:
        """Deprecated REQUEST_DATA_STREAM, still honoured by ArduPilot: a rate (Hz) per group."""
        if not self.for_us(msg.target_system, msg.target_component):
            return
        if msg.req_stream_id == mavlink2.MAV_DATA_STREAM_ALL:
            ids = [i for group in telemetry.DATA_STREAMS.values() for i in group]
        else:
            ids = list(telemetry.DATA_STREAMS.get(msg.req_stream_id, ()))
        for msg_id in ids:
            on = msg.start_stop != 0 and msg.req_message_rate > 0
            self.set_interval(msg_id, 1.0 / msg.req_message_rate if on else None, now_s)

    def default_interval_s(self, msg_id: int) -> float | None:
        if msg_id in telemetry.ON_REQUEST:
            return None
        return HEARTBEAT_INTERVAL_S if msg_id == MSG_HEARTBEAT else 1.0 / self.params.stream_rate_hz

    # ---------------------------------------------------------- guided input
    def set_turn_rate_and_speed(self, yaw_rate_rad_s: float, speed_m_s: float, now_s: float) -> None:
        self.submode = Submode.TURN_RATE_AND_SPEED
        self._target_time_s = now_s
        self._target_yaw_rate_rad_s = yaw_rate_rad_s
        self._target_speed_m_s = speed_m_s

    def set_heading_and_speed(self, heading_rad: float, speed_m_s: float, now_s: float) -> None:
        self.submode = Submode.HEADING_AND_SPEED
        self._target_time_s = now_s
        self._target_heading_rad = wrap_pi(heading_rad)
        self._target_speed_m_s = speed_m_s

    @property
    def nav(self) -> NavSolution:
        """The newest navigation solution (from :meth:`control` or :meth:`outgoing`)."""
        return self._nav

    def warn(self, now_s: float, fmt: str, *args: object) -> None:
        """A rate-limited warning, limited per format (a flood of bad input must not flood the log)."""
        self._warn.warn(now_s, fmt, fmt, *args)

    def set_destination(self, frame: int, x_m: float, y_m: float, nav: NavSolution) -> None:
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

    def start_loiter(self) -> None:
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
        self._gcs_failsafe_check(now_s)
        cmd = self._mode_command(now_s, nav)
        # The battery feeds the motors' thrust (~ speed squared through the water) since the last tick.
        if self._last_control_s is not None and now_s > self._last_control_s:
            thrust = 0.0 if cmd.motors_off else (max(nav.speed_m_s, 0.0) / self.hull.max_speed_m_s) ** 2
            self.battery = battery.step(self.battery, battery.draw_a(thrust, self.params), self.params,
                                        now_s - self._last_control_s)
        self._last_control_s = now_s
        self.last_command = cmd
        return cmd

    def _mode_command(self, now_s: float, nav: NavSolution) -> HullCommand:
        if not self.armed:
            return MOTORS_OFF  # disarmed: no thrust
        if self.mode in (Mode.GUIDED, Mode.RTL, Mode.AUTO):
            return self._submodes[self.submode](now_s, nav)
        if self.mode == Mode.LOITER:
            return self._loiter_update(now_s, nav)
        return MOTORS_OFF  # HOLD (motors off, the boat drifts); MANUAL with no RC input

    def _gcs_failsafe_check(self, now_s: float) -> None:
        p = self.params
        self._gcs_fs, event = gcs_failsafe_step(self._gcs_fs, now_s, self.last_gcs_heartbeat_s, p.fs_gcs_enable,
                                                p.fs_gcs_timeout_s, p.fs_timeout_s, self.mode)
        if event == "cleared":
            self.statustext(mavlink2.MAV_SEVERITY_INFO, "GCS Failsafe Cleared")
        elif event:
            self.statustext(mavlink2.MAV_SEVERITY_WARNING, "GCS Failsafe")
            if event == "continue_auto":
                self.statustext(mavlink2.MAV_SEVERITY_WARNING, "Failsafe - Continuing Auto Mode")
                return
            action = FailsafeAction(p.fs_action)
            if action == FailsafeAction.TERMINATE:
                self.arm(False, now_s)
            next((m for m in FAILSAFE_MODES[action] if self.set_mode(m, now_s)), None)

    @property
    def failsafe_triggered(self) -> bool:
        return self._gcs_fs.triggered

    def _check_timeout(self, now_s: float) -> bool:
        """ArduPilot's guided timeout; True (and loiter started) when the target is stale."""
        if now_s - self._target_time_s > self.params.guid_timeout_s:
            self.stats.guided_timeouts += 1
            self.statustext(mavlink2.MAV_SEVERITY_WARNING,
                            f"target not received last {self.params.guid_timeout_s:.1f} secs, stopping")
            self.start_loiter()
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
            return self._arrived(now_s, nav)
        # Arrive at a speed the hull can brake from within the remaining distance.
        speed = min(self._desired_speed_m_s, math.sqrt(2.0 * self.hull.max_decel_m_s2 * dist_m))
        return self._drive_toward(math.atan2(de, dn), speed, nav)

    def _arrived(self, now_s: float, nav: NavSolution) -> HullCommand:
        """At the destination: AUTO goes on to the next item; boats loiter (ArduPilot ModeGuided, ModeRTL)."""
        if self.mode == Mode.AUTO:
            m = self.mission
            self._outbox.append(mavlink2.MAVLink_mission_item_reached_message(m.current))
            if m.current < len(m.items):
                m.current += 1
                self._outbox.append(mission_protocol.mission_current(self, now_s, nav))
                self.mission_changed(now_s)
                return self._submodes[self.submode](now_s, nav)
            self.statustext(mavlink2.MAV_SEVERITY_INFO, "Mission Complete")
            if self.params.mis_done_behave == 0:       # MIS_DONE_BEHAVE 0: hold (zero speed), 1: loiter
                self.submode = Submode.STOP
                return STOP
        elif self.mode == Mode.RTL:
            self.statustext(mavlink2.MAV_SEVERITY_INFO, "Reached destination")
        else:
            self._outbox.append(mavlink2.MAVLink_mission_item_reached_message(0))
        self.start_loiter()
        return self._loiter_update(now_s, nav)

    def _loiter_update(self, now_s: float, nav: NavSolution) -> HullCommand:
        cmd, self._loiter_returning = guidance.loiter(self._loiter_point, self._loiter_returning, nav,
                                                      self.params, self.hull, self._desired_speed_m_s)
        return cmd

    def _drive_toward(self, bearing_rad: float, speed_m_s: float, nav: NavSolution) -> HullCommand:
        return guidance.drive_toward(bearing_rad, speed_m_s, nav, self.params, self.hull)

    def _steer_to(self, heading_rad: float, nav: NavSolution) -> float:
        return guidance.steer_to(heading_rad, nav, self.params, self.hull)

    # ---------------------------------------------------------------- output
    def statustext(self, severity: int, text: str) -> None:
        """Queue a STATUSTEXT (MAVLink 2 chunks when longer than one message)."""
        log.debug("sysid %d: STATUSTEXT %s", self.sysid, text)
        msgs, self._statustext_id = telemetry.statustext_chunks(severity, text, self._statustext_id)
        self._outbox.extend(msgs)

    def outgoing(self, now_s: float, nav: NavSolution | None = None) -> list[Message]:
        """Replies queued since the last call, then every telemetry message due at now_s."""
        if nav is not None:
            self._nav = nav
        out, self._outbox = self._outbox, []
        queue, self._param_queue = self._param_queue[:PARAMS_PER_TICK], self._param_queue[PARAMS_PER_TICK:]
        out.extend(param_value(self.table, i) for i in queue)
        for msg_id, interval in self._interval_s.items():
            if interval is None or now_s + _TIME_EPS_S < self._next_due_s[msg_id]:
                continue
            out.append(self.builders[msg_id](self, now_s, self._nav))
            # Drift-free schedule; after a gap (rate change) restart from now.
            nxt = self._next_due_s[msg_id] + interval
            self._next_due_s[msg_id] = nxt if nxt > now_s + _TIME_EPS_S else now_s + interval
        return out

    def message_interval_s(self, msg_id: int) -> float | None:
        """Current interval of a streamed message (s), None when it is off or unknown."""
        return self._interval_s.get(msg_id)

