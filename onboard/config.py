"""The onboard process's configuration file, validated before anything moves.

    vessel: 0                         # index in the fleet; system id = vessel + 1
    vehicle: /dev/serial0,921600      # pymavlink connection string to the autopilot
    fleet: udpout:10.0.0.1:14600      # UDP to the ground station
    setting: default                  # or paper
    params: {vessel: {...}, leader: {...}, tracking: {...}, node: {...}, safety: {...}, link: {...}}

Unknown keys, wrong types and out-of-range values are refused naming the
file, the key and the allowed range (ConfigError; the CLI exits 2).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from collections.abc import Mapping

from onboard.drift import DriftParams
from onboard.fix_filter import FixFilterParams
from onboard.hull_safety import SafetyParams
from onboard.node import NodeConfig, NodeParams
from usv_common.mavlink.ids import GS_SYSID
from onboard.tracking import TrackingParams
from onboard.virtual_leader import LeaderParams
from usv_common.connection import check_connection, check_fleet_connection
from usv_common.errors import ConfigError
from usv_common.params import brief, build, param, read_yaml
from usv_common.vessel import VesselLimits

SETTINGS = ("default", "paper")
# Vessel v is MAVLink system v + 1 (a uint8); the ground station is GS_SYSID and the operator's
# tools 254/255 are above it, so vessels are 0 .. GS_SYSID - 2 and a fleet has at most GS_SYSID - 1.
MAX_VESSELS = GS_SYSID - 1
MAX_VESSEL_INDEX = MAX_VESSELS - 1
# The links the onboard process can open: the autopilot through pymavlink, the fleet through FleetSocket.
VEHICLE_MODES = ("udpin", "udpout", "udp", "tcp", "tcpin")
FLEET_MODES = ("udpout", "udpin")   # point to point; radios too: usv_common.connection.check_fleet_connection


@dataclass(frozen=True)
class LinkParams:
    """Rates of the onboard process's links."""

    state_rate_hz: float = param(2.0, "Hz", 0.2, 50.0,
                                 "rate of this vessel's USV_STATE on the fleet link (2 Hz fits 12 signed vessels on "
                                 "one 57.6 kbaud radio; see benchmarks/bench_link_budget.py)")
    telemetry_rate_hz: float = param(20.0, "Hz", 1.0, 50.0,
                                     "GLOBAL_POSITION_INT and ATTITUDE rate asked of the autopilot")
    gcs_rate_hz: float = param(2.0, "Hz", 0.0, 10.0,
                               "rate of the vehicle's position and attitude relayed for the ground control station "
                               "(its heartbeats, STATUSTEXT and answers always; see benchmarks/bench_link_budget.py); "
                               "0 = no relay")
    gcs_status_rate_hz: float = param(0.5, "Hz", 0.0, 10.0,
                                      "rate of the vehicle's SYS_STATUS, VFR_HUD, GPS_RAW_INT and BATTERY_STATUS "
                                      "relayed for the ground control station; 0 = not relayed")
    capacity: str = param("none", "-", None, None,
                          "the fleet link's capacity for the airtime allocation: none (the rates above, as "
                          "configured), bytes per second (e.g. '5760'), or a radio preset (sik57, sik250, mesh); "
                          "the same on every vessel and the ground station (README: Airtime)")
    airtime_target: float = param(0.8, "-", 0.1, 1.0,
                                  "fraction of the link's air time the allocation plans to use")
    broadcast_rate_hz: float = param(10.0, "Hz", 1.0, 100.0,
                                     "the ground station's structure broadcast rate (its formation.rate_hz) that "
                                     "the airtime allocation counts")

    def check(self) -> None:
        from usv_common.airtime import parse_capacity
        try:
            parse_capacity(self.capacity)
        except ConfigError as exc:
            raise ValueError(f"capacity: {exc.reason}") from None


# What the paper setting changes in the onboard groups: the text read literally.
PAPER_OVERRIDES: Mapping[str, Mapping[str, Any]] = {
    "leader": {"accel_feedforward": False, "hull_repulsion": False, "leash_m": 0.0, "vortex": 0.0},
    "tracking": {"velocity_feedforward": False, "yaw_rate_feedforward": False},
    "safety": {"enabled": False},
    "drift": {"enabled": False},
    "fix_filter": {"enabled": False},
}

ONBOARD_GROUPS: Mapping[str, type] = {
    "vessel": VesselLimits,
    "leader": LeaderParams,
    "tracking": TrackingParams,
    "node": NodeParams,
    "safety": SafetyParams,
    "drift": DriftParams,
    "fix_filter": FixFilterParams,
    "link": LinkParams,
}


def build_group(name: str, cls: type, raw: Any, setting: str, source: str) -> Any:
    """One parameter group: defaults, the setting's overrides, then the file's."""
    base = build(cls, PAPER_OVERRIDES.get(name, {}), "<paper setting>", name) if setting == "paper" else None
    return build(cls, raw, source, f"params.{name}", base=base)


@dataclass(frozen=True)
class OnboardConfig:
    """A validated onboard configuration."""

    source: str
    vessel: int
    vehicle: str
    fleet: str
    setting: str
    node: NodeConfig
    link: LinkParams = field(default_factory=LinkParams)
    key_file: str | None = None


def parse_onboard(data: Any, source: str) -> OnboardConfig:
    if not isinstance(data, Mapping):
        raise ConfigError(source, "", f"expected a mapping, got {type(data).__name__}")
    allowed = ("vessel", "vehicle", "fleet", "setting", "params", "key_file", "geofence")
    for k in data:
        if k not in allowed:
            raise ConfigError(source, str(k), f"unknown key (allowed: {', '.join(allowed)})")
    vessel = data.get("vessel")
    if isinstance(vessel, bool) or not isinstance(vessel, int) or not 0 <= vessel <= MAX_VESSEL_INDEX:
        raise ConfigError(source, "vessel", f"expected an integer in [0, {MAX_VESSEL_INDEX}] (system id = vessel + 1; "
                          f"{GS_SYSID} is the ground station's), got {brief(vessel)}")
    conns = {"vehicle": check_connection(data.get("vehicle"), source, "vehicle", VEHICLE_MODES, serial=True).text,
             "fleet": check_fleet_connection(data.get("fleet"), source, "fleet").text}
    key_file = data.get("key_file")
    if key_file is not None and (not isinstance(key_file, str) or not key_file):
        raise ConfigError(source, "key_file", f"expected the path of the fleet key file, got {brief(key_file)}")
    setting = data.get("setting", "default")
    if setting not in SETTINGS:
        raise ConfigError(source, "setting", f"expected one of {', '.join(SETTINGS)}, got {brief(setting)}")
    raw = data.get("params") or {}
    if not isinstance(raw, Mapping):
        raise ConfigError(source, "params", "expected a mapping of parameter groups")
    for k in raw:
        if k not in ONBOARD_GROUPS:
            raise ConfigError(source, f"params.{k}", f"unknown parameter group (allowed: {', '.join(ONBOARD_GROUPS)})")
    g = {name: build_group(name, cls, raw.get(name), setting, source) for name, cls in ONBOARD_GROUPS.items()}
    node = NodeConfig(vessel, g["vessel"], g["leader"], g["tracking"], g["node"], g["safety"], g["drift"],
                      g["fix_filter"],
                      parse_geofence(data.get("geofence"), source))
    return OnboardConfig(source, vessel, conns["vehicle"], conns["fleet"], setting, node, g["link"], key_file)


def parse_geofence(raw: Any, source: str) -> tuple[tuple[float, float], ...] | None:
    """A polygon of at least 3 [x_m, y_m] vertices in the fleet frame, or None."""
    if raw is None:
        return None
    if not isinstance(raw, list) or len(raw) < 3:
        raise ConfigError(source, "geofence", "expected a polygon: a list of at least 3 [x_m, y_m] vertices")
    pts = []
    for i, p in enumerate(raw):
        if (not isinstance(p, (list, tuple)) or len(p) != 2
                or any(isinstance(c, bool) or not isinstance(c, (int, float)) or not math.isfinite(c) for c in p)):
            raise ConfigError(source, f"geofence[{i}]", f"expected [x_m, y_m] finite numbers, got {brief(p)}")
        pts.append((float(p[0]), float(p[1])))
    return tuple(pts)


def load_onboard(path: str | Path) -> OnboardConfig:
    return parse_onboard(read_yaml(path), str(path))

