"""One simulated vehicle (sim_vehicle) ticked in lockstep behind a loopback link, for in-process tests.

The loopback link still encodes and decodes every message as MAVLink 2 bytes, both ways, without
sockets; ``Bench`` ticks one hull at the server's rate with a GCS on that link.
"""
from __future__ import annotations

from typing import Any
from collections.abc import Callable

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sim_vehicle.geo import GeoOrigin
from sim_vehicle.hull import HullParams, HullState
from sim_vehicle.plant import OtterHull
from sim_vehicle.server import Mode, ServerParams, VehicleServer
from sim_vehicle.vehicle import SimVehicle

GCS_SYSID, GCS_COMPID = 255, mavlink2.MAV_COMP_ID_MISSIONPLANNER
ORIGIN = GeoOrigin(-35.363261, 149.165230, 584.0)
SPEED_TURN_MASK = 1511          # BODY_NED: vx forward, yaw_rate
VELOCITY_MASK = 3559            # LOCAL_NED: vx, vy
TIMEOUT_TEXT = "target not received last 3.0 secs, stopping"


def set_target(speed_m_s: float, yaw_rate_rad_s: float, *, sysid: int = 1, mask: int = SPEED_TURN_MASK,
               frame: int = mavlink2.MAV_FRAME_BODY_NED, vy: float = 0.0) -> Any:
    return mavlink2.MAVLink_set_position_target_local_ned_message(
        0, sysid, 1, frame, mask, 0.0, 0.0, 0.0, speed_m_s, vy, 0.0, 0.0, 0.0, 0.0, 0.0, yaw_rate_rad_s)


def command_long(command: int, *params: float, sysid: int = 1) -> Any:
    p = list(params) + [0.0] * (7 - len(params))
    return mavlink2.MAVLink_command_long_message(sysid, 1, command, 0, *p)


class LoopbackLink:
    """A MessageLink whose both directions go through MAVLink 2 bytes, without sockets."""

    def __init__(self, sysid: int) -> None:
        self.gcs_codec = mavlink2.MAVLink(None, srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)
        self.vehicle_codec = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=1)
        self.vehicle_rx = mavlink2.MAVLink(None)
        self.gcs_rx = mavlink2.MAVLink(None)
        self.vehicle_rx.robust_parsing = self.gcs_rx.robust_parsing = True
        self.pending = bytearray()
        self.received: list[Any] = []          # what the GCS got, in order
        self.wire: bytearray = bytearray()     # every byte the vehicle sent

    def gcs_send(self, msg: Any) -> None:
        self.pending += msg.pack(self.gcs_codec)
        self.gcs_codec.seq = (self.gcs_codec.seq + 1) % 256

    def poll(self) -> list[Any]:
        data, self.pending = bytes(self.pending), bytearray()
        return [m for m in (self.vehicle_rx.parse_buffer(data) or []) if m.get_type() != "BAD_DATA"]

    def send(self, msg: Any) -> None:
        buf = msg.pack(self.vehicle_codec)
        self.vehicle_codec.seq = (self.vehicle_codec.seq + 1) % 256
        self.wire += buf
        self.received.extend(self.gcs_rx.parse_buffer(buf) or [])

    def of_type(self, mtype: str) -> list[Any]:
        return [m for m in self.received if m.get_type() == mtype]

    def texts(self) -> list[str]:
        return statustexts(self.of_type("STATUSTEXT"))


def statustexts(msgs: list[Any]) -> list[str]:
    """STATUSTEXT texts, MAVLink 2 chunks (same non-zero id) joined in order."""
    out: list[str] = []
    chunks: dict[int, list[str]] = {}
    for m in msgs:
        if m.id == 0:
            out.append(m.text)
            continue
        chunks.setdefault(m.id, []).append(m.text)
        if len(m.text) < 50:  # the chunk that holds the NUL ends the text
            out.append("".join(chunks.pop(m.id)))
    return out


class Bench:
    """One hull ticked in lockstep, with a loopback GCS."""

    def __init__(self, hull: HullParams = HullParams(), params: ServerParams = ServerParams(),
                 seed: int = 0, yaw_rad: float = 0.0) -> None:
        self.hull = hull
        self.server = VehicleServer(1, ORIGIN, hull, params, unix_time_at_boot_s=1.7e9)
        self.link = LoopbackLink(1)
        self.vehicle = SimVehicle(self.server, hull, self.link, np.random.default_rng(seed),
                                  HullState(0.0, 0.0, yaw_rad))
        self.dt_s = 1.0 / params.sim_rate_hz
        self.k = 0

    @property
    def now_s(self) -> float:
        return self.k * self.dt_s

    def tick(self) -> None:
        self.vehicle.tick(self.now_s, self.dt_s)
        self.k += 1

    def run(self, duration_s: float, each: Callable[[], None] | None = None) -> None:
        for _ in range(round(duration_s / self.dt_s)):
            if each is not None:
                each()
            self.tick()

    def command(self, command: int, *params: float, sysid: int = 1) -> int | None:
        """Send one COMMAND_LONG, tick once, return the result of its ACK (None if none)."""
        n = len(self.link.of_type("COMMAND_ACK"))
        self.link.gcs_send(command_long(command, *params, sysid=sysid))
        self.tick()
        acks = [a for a in self.link.of_type("COMMAND_ACK")[n:] if a.command == command]
        return acks[-1].result if acks else None

    def guided_armed(self) -> None:
        assert self.command(mavlink2.MAV_CMD_DO_SET_MODE, 1, Mode.GUIDED) == mavlink2.MAV_RESULT_ACCEPTED
        assert self.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink2.MAV_RESULT_ACCEPTED

    @property
    def state(self) -> HullState | OtterHull:
        return self.vehicle.state
