"""What the message and command handlers may see of the simulated autopilot.

:class:`Autopilot` is the typed context every handler module (:mod:`sim_vehicle.commands`,
:mod:`sim_vehicle.guided`, :mod:`sim_vehicle.mission_protocol`, :mod:`sim_vehicle.param_protocol`,
:mod:`sim_vehicle.telemetry`) takes instead of the server class, so the server imports its handlers and
no handler imports the server (no import circle).  :class:`~sim_vehicle.server.VehicleServer` satisfies it
structurally; a test may pass a smaller double.

Also here, because both the server and the handlers use them: :class:`NavSolution` (the autopilot's
estimate of its state) and :class:`ServerStats` (what it received and refused).

Frames and units: the vehicle's local frame, x north (m), y east (m) from the EKF origin, yaw clockwise
from north (rad), yaw rate positive clockwise.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Protocol

from sim_vehicle.battery import BatteryState
from sim_vehicle.geo import GeoOrigin
from sim_vehicle.hull import HullCommand, HullParams
from sim_vehicle.link import Message
from sim_vehicle.mission import Mission
from sim_vehicle.modes import Mode, Submode
from sim_vehicle.params import ParamTable, ServerParams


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
    params_unknown: int = 0
    params_refused: int = 0


class Autopilot(Protocol):
    """The state and the actions a handler may use; all times are simulated seconds since boot."""

    sysid: int
    origin: GeoOrigin
    params: ServerParams          # replaced (not mutated) when a PARAM_SET is applied
    hull: HullParams
    table: ParamTable
    param_store: Callable[[Mapping[str, float]], bool] | None
    mission: Mission
    battery: BatteryState
    stats: ServerStats
    mode: Mode
    submode: Submode
    armed: bool
    last_command: HullCommand
    unix_time_at_boot_s: float

    @property
    def builders(self) -> Mapping[int, Callable[..., Message]]: ...   # message id -> telemetry builder
    @property
    def nav(self) -> NavSolution: ...
    @property
    def failsafe_triggered(self) -> bool: ...

    # routing and output
    def for_us(self, target_system: int, target_component: int | None = None) -> bool: ...
    def send(self, msg: Message) -> None: ...
    def send_now(self, msg_id: int, now_s: float) -> bool: ...
    def statustext(self, severity: int, text: str) -> None: ...
    def warn(self, now_s: float, fmt: str, *args: object) -> None: ...

    # modes and arming
    def set_mode(self, mode_number: int, now_s: float) -> bool: ...
    def set_mode_common(self, base_mode: int, custom_mode: int, now_s: float) -> int: ...
    def arm(self, armed: bool, now_s: float) -> None: ...

    # guidance targets
    def go_to(self, north_m: float, east_m: float) -> None: ...
    def set_destination(self, frame: int, x_m: float, y_m: float, nav: NavSolution) -> None: ...
    def set_desired_speed(self, speed_m_s: float) -> bool: ...
    def set_turn_rate_and_speed(self, yaw_rate_rad_s: float, speed_m_s: float, now_s: float) -> None: ...
    def set_heading_and_speed(self, heading_rad: float, speed_m_s: float, now_s: float) -> None: ...
    def start_loiter(self) -> None: ...
    def mission_changed(self, now_s: float) -> None: ...

    # streams and parameters
    def default_interval_s(self, msg_id: int) -> float | None: ...
    def set_interval(self, msg_id: int, interval_s: float | None, now_s: float) -> None: ...
    def message_interval_s(self, msg_id: int) -> float | None: ...
    def queue_param_list(self) -> None: ...
