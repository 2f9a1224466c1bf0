"""sim_vehicle on the link: fast in-process tests of the server, then SITL tests of ``usv-sim``.

The in-process tier drives :class:`SimVehicle` in lockstep through a loopback
link that still encodes and decodes every message as MAVLink 2 bytes.  The
SITL tier starts ``usv-sim`` as a real process on 127.0.0.1 with an OS-chosen
port and talks to it with a plain pymavlink client acting as a ground station;
every wait is bounded and keyed to the simulated time the vehicle reports.
"""
from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import re
import selectors
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np
import pytest
from numpy.testing import assert_allclose
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sim_vehicle import cli, params
from sim_vehicle.geo import GeoOrigin
from sim_vehicle.hull import HullCommand, HullParams, HullState, step
from sim_vehicle.link import Link
from sim_vehicle.plant import OtterHull
from sim_vehicle.server import MSG_GLOBAL_POSITION_INT, Mode, ServerParams, VehicleServer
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


# ====================================================== in-process tier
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


def test_heartbeat_like_ardupilot_rover_boat() -> None:
    b = Bench()
    b.run(0.1)
    hb = b.link.of_type("HEARTBEAT")[-1]
    assert (hb.type, hb.autopilot, hb.custom_mode) == (11, 3, Mode.MANUAL)  # boots in MANUAL
    assert hb.base_mode & mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not hb.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
    b.guided_armed()
    b.run(1.0)
    hb = b.link.of_type("HEARTBEAT")[-1]
    assert hb.custom_mode == Mode.GUIDED and hb.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED


@pytest.mark.parametrize("command, params, expect", [
    (mavlink2.MAV_CMD_DO_SET_MODE, (1, Mode.GUIDED), mavlink2.MAV_RESULT_ACCEPTED),
    (mavlink2.MAV_CMD_DO_SET_MODE, (1, Mode.HOLD), mavlink2.MAV_RESULT_ACCEPTED),
    (mavlink2.MAV_CMD_DO_SET_MODE, (1, Mode.LOITER), mavlink2.MAV_RESULT_ACCEPTED),
    (mavlink2.MAV_CMD_DO_SET_MODE, (1, Mode.AUTO), mavlink2.MAV_RESULT_FAILED),     # not simulated
    (mavlink2.MAV_CMD_DO_SET_MODE, (1, 99), mavlink2.MAV_RESULT_FAILED),
    (mavlink2.MAV_CMD_DO_SET_MODE, (0, Mode.GUIDED), mavlink2.MAV_RESULT_UNSUPPORTED),  # no custom flag
    (mavlink2.MAV_CMD_DO_SET_MODE, (1, math.nan), mavlink2.MAV_RESULT_DENIED),
    (mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, (1,), mavlink2.MAV_RESULT_ACCEPTED),
    (mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, (0,), mavlink2.MAV_RESULT_ACCEPTED),
    (mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, (2,), mavlink2.MAV_RESULT_UNSUPPORTED),
    (mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, (MSG_GLOBAL_POSITION_INT, 1e5), mavlink2.MAV_RESULT_ACCEPTED),
    (mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, (MSG_GLOBAL_POSITION_INT, -2), mavlink2.MAV_RESULT_DENIED),
    (mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, (mavlink2.MAVLINK_MSG_ID_RC_CHANNELS, 1e5),
     mavlink2.MAV_RESULT_FAILED),                                                  # not a message it streams
    (mavlink2.MAV_CMD_REQUEST_MESSAGE, (MSG_GLOBAL_POSITION_INT,), mavlink2.MAV_RESULT_ACCEPTED),
    (mavlink2.MAV_CMD_USER_1, (), mavlink2.MAV_RESULT_UNSUPPORTED),                 # unknown command
    (mavlink2.MAV_CMD_NAV_TAKEOFF, (), mavlink2.MAV_RESULT_UNSUPPORTED),
])
def test_every_command_gets_an_ack(command: int, params: tuple[float, ...], expect: int) -> None:
    b = Bench()
    assert b.command(command, *params) == expect
    ack = b.link.of_type("COMMAND_ACK")[-1]
    assert (ack.target_system, ack.target_component) == (GCS_SYSID, GCS_COMPID)


def test_command_for_another_system_is_not_ours() -> None:
    b = Bench()
    assert b.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1, sysid=7) is None
    assert not b.server.armed and b.server.stats.not_for_us == 1


def test_set_mode_message_acked_with_command_11() -> None:
    b = Bench()
    b.link.gcs_send(mavlink2.MAVLink_set_mode_message(1, mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, Mode.GUIDED))
    b.tick()
    ack = b.link.of_type("COMMAND_ACK")[-1]
    assert (ack.command, ack.result) == (mavlink2.MAVLINK_MSG_ID_SET_MODE, mavlink2.MAV_RESULT_ACCEPTED)
    assert b.server.mode == Mode.GUIDED


def test_speed_and_turn_rate_drive_the_hull_like_step() -> None:
    b = Bench()
    b.guided_armed()
    start = b.state
    assert isinstance(start, HullState)             # the unicycle
    b.run(5.0, each=lambda: b.link.gcs_send(set_target(1.2, 0.25)))
    # The same commands applied directly to the physics give the same hull.
    ref = start
    for _ in range(round(5.0 / b.dt_s)):
        ref = step(ref, HullCommand(1.2, 0.25), b.hull, b.dt_s)
    assert_allclose([b.state.x_m, b.state.y_m, b.state.yaw_rad], [ref.x_m, ref.y_m, ref.yaw_rad], atol=1e-9)
    assert b.state.speed_m_s > 1.0 and b.state.yaw_rad > 0.8  # turned clockwise (to the east)
    gpi = b.link.of_type("GLOBAL_POSITION_INT")[-1]
    lat, lon = ORIGIN.to_global(*_nav_xy(b, gpi))
    assert (gpi.lat, gpi.lon) == (round(lat * 1e7), round(lon * 1e7))


def _nav_xy(b: Bench, gpi: Any) -> tuple[float, float]:
    return ORIGIN.to_local(gpi.lat * 1e-7, gpi.lon * 1e-7)


def test_guided_timeout_then_brake_at_decel_limit_then_hold() -> None:
    hull = HullParams()
    b = Bench(hull)
    b.guided_armed()
    b.run(8.0, each=lambda: b.link.gcs_send(set_target(2.0, 0.0)))
    t_last = b.now_s - b.dt_s
    assert_allclose(b.state.speed_m_s, 2.0, atol=1e-3)  # 3.5 s ramp at 0.5 m/s^2, then the lag
    speeds = []
    b.run(8.0, each=lambda: speeds.append((b.now_s, b.state.speed_m_s)))
    assert b.link.texts() == [TIMEOUT_TEXT]
    t_arr, v_arr = np.array(speeds).T
    keep = t_arr <= t_last + 3.0
    assert np.all(v_arr[keep] > 1.999)                      # keeps the last command until the timeout
    braking = (v_arr < 1.9) & (v_arr > 0.6)
    slope = np.polyfit(t_arr[braking], v_arr[braking], 1)[0]
    assert_allclose(slope, -hull.max_decel_m_s2, rtol=1e-6)  # at the deceleration limit
    first_brake = t_arr[np.argmax(v_arr < 1.999)]
    assert t_last + 3.0 < first_brake <= t_last + 3.0 + 3 * b.dt_s
    assert b.state.speed_m_s < 1e-3
    held = b.state
    b.run(20.0)
    assert math.hypot(b.state.x_m - held.x_m, b.state.y_m - held.y_m) < 0.01  # holds station
    assert b.server.mode == Mode.GUIDED


@pytest.mark.parametrize("model", ["unicycle", "otter"])
@pytest.mark.parametrize("current", [(0.0, 0.3), (-0.4, 0.0), (0.28, -0.28)])
def test_guided_loiter_holds_station_against_current(model: str, current: tuple[float, float]) -> None:
    hull = HullParams(model=model, current_north_m_s=current[0], current_east_m_s=current[1])
    b = Bench(hull)
    b.guided_armed()
    b.run(5.0, each=lambda: b.link.gcs_send(set_target(1.5, 0.0)))
    b.run(5.0)                                   # timeout, brake; the loiter point is fixed
    assert b.link.texts() == [TIMEOUT_TEXT]
    point = b.server._loiter_point
    dists = []
    b.run(120.0, each=lambda: dists.append(math.hypot(b.state.x_m - point[0], b.state.y_m - point[1])))
    # Pushed out while it turns back (the otter turns at ~0.35 rad/s at most), it drives back,
    # then holds the current inside LOIT_RADIUS for good.
    assert max(dists) < ServerParams().loit_radius_m + 2.5
    assert max(dists[1500:]) < ServerParams().loit_radius_m
    assert b.server.mode == Mode.GUIDED


def test_hold_drifts_with_the_current_loiter_does_not() -> None:
    hull = HullParams(model="otter", current_east_m_s=0.4)
    b = Bench(hull)
    b.guided_armed()
    assert b.command(mavlink2.MAV_CMD_DO_SET_MODE, 1, Mode.HOLD) == mavlink2.MAV_RESULT_ACCEPTED
    b.run(20.0)
    assert_allclose(b.state.y_m, 0.4 * 20.0, atol=0.1)       # motors off: drifts at the current
    assert b.command(mavlink2.MAV_CMD_DO_SET_MODE, 1, Mode.LOITER) == mavlink2.MAV_RESULT_ACCEPTED
    point = b.server._loiter_point
    dists = []
    b.run(90.0, each=lambda: dists.append(math.hypot(b.state.x_m - point[0], b.state.y_m - point[1])))
    assert max(dists) < ServerParams().loit_radius_m + 0.5 and max(dists[-2000:]) < ServerParams().loit_radius_m


def test_gps_raw_int_reports_the_receiver() -> None:
    for gnss, fix in [("ideal", 3), ("rtk", 6), ("sbas", 4)]:
        b = Bench(HullParams(gnss=gnss))
        b.run(2.0)
        raw = b.link.of_type("GPS_RAW_INT")
        assert raw and raw[-1].fix_type == fix and raw[-1].satellites_visible >= 10


def test_ground_velocity_and_heading_differ_under_cross_current() -> None:
    b = Bench(HullParams(model="otter", current_east_m_s=0.5))
    b.guided_armed()
    b.run(30.0, each=lambda: b.link.gcs_send(set_target(1.0, 0.0)))   # heading north
    gpi = b.link.of_type("GLOBAL_POSITION_INT")[-1]
    att = b.link.of_type("ATTITUDE")[-1]
    course = math.atan2(gpi.vy, gpi.vx)
    assert abs(att.yaw) < 0.05                                  # bow still points north
    assert_allclose(course, math.atan2(0.5, 1.0), atol=0.05)   # crabbing: ground track east of north
    assert_allclose(gpi.vy / 100.0, 0.5, atol=0.03)


@pytest.mark.parametrize("setup", ["disarmed", "manual", "hold", "loiter"])
def test_target_has_no_effect_outside_guided_or_disarmed(setup: str) -> None:
    b = Bench()
    if setup == "disarmed":
        assert b.command(mavlink2.MAV_CMD_DO_SET_MODE, 1, Mode.GUIDED) == mavlink2.MAV_RESULT_ACCEPTED
    else:
        mode = {"manual": Mode.MANUAL, "hold": Mode.HOLD, "loiter": Mode.LOITER}[setup]
        assert b.command(mavlink2.MAV_CMD_DO_SET_MODE, 1, mode) == mavlink2.MAV_RESULT_ACCEPTED
        assert b.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink2.MAV_RESULT_ACCEPTED
    b.run(3.0, each=lambda: b.link.gcs_send(set_target(1.5, 0.3)))
    assert_allclose([b.state.x_m, b.state.y_m, b.state.yaw_rad, b.state.speed_m_s], 0.0, atol=1e-12)
    assert b.server.stats.targets_ignored >= 140


def test_acceleration_not_ignored_is_dropped_with_statustext() -> None:
    b = Bench()
    b.guided_armed()
    b.run(1.0, each=lambda: b.link.gcs_send(set_target(1.5, 0.0, mask=SPEED_TURN_MASK & ~0x1C0)))
    assert b.state.speed_m_s == 0.0
    texts = b.link.texts()
    assert texts and set(texts) == {"Ignoring SET_POSITION_TARGET_LOCAL_NED; set ACC_IGNORE in mask"}


def test_velocity_vector_in_local_ned_turns_toward_it() -> None:
    b = Bench()
    b.guided_armed()
    # 1 m/s due east: the heading controller turns the hull to +90 deg.
    b.run(20.0, each=lambda: b.link.gcs_send(
        set_target(0.0, 0.0, vy=1.0, mask=VELOCITY_MASK, frame=mavlink2.MAV_FRAME_LOCAL_NED)))
    assert_allclose(b.state.yaw_rad, math.pi / 2, atol=0.01)
    assert_allclose(b.state.speed_m_s, 1.0, atol=1e-3)
    assert b.state.y_m > 10.0


def test_non_finite_target_holds_station() -> None:
    b = Bench()
    b.guided_armed()
    b.run(3.0, each=lambda: b.link.gcs_send(set_target(1.5, 0.0)))
    b.link.gcs_send(set_target(math.nan, 0.0))
    b.run(6.0)
    assert b.state.speed_m_s < 1e-3 and b.server.stats.targets_dropped == 1


def test_set_message_interval_changes_the_rate() -> None:
    b = Bench()

    def count(duration_s: float) -> int:
        n = len(b.link.of_type("GLOBAL_POSITION_INT"))
        b.run(duration_s)
        return len(b.link.of_type("GLOBAL_POSITION_INT")) - n

    assert count(10.0) == 10                                           # 1 Hz default
    assert b.command(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, MSG_GLOBAL_POSITION_INT, 100_000) == 0
    assert count(10.0) in (99, 100, 101)                               # 10 Hz
    assert b.command(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, MSG_GLOBAL_POSITION_INT, -1) == 0
    assert count(5.0) == 0                                             # off
    assert b.command(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, MSG_GLOBAL_POSITION_INT, 0) == 0
    assert count(10.0) in (10, 11)                                     # default again


def test_telemetry_units() -> None:
    b = Bench(yaw_rad=math.radians(30.0))
    b.guided_armed()
    b.command(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, MSG_GLOBAL_POSITION_INT, 50_000)
    b.run(6.0, each=lambda: b.link.gcs_send(set_target(1.0, 0.0)))
    gpi = b.link.of_type("GLOBAL_POSITION_INT")[-1]
    att = b.link.of_type("ATTITUDE")[-1]
    hud = b.link.of_type("VFR_HUD")[-1]
    sys_status = b.link.of_type("SYS_STATUS")[-1]
    st = b.link.of_type("SYSTEM_TIME")[-1]
    north, east = _nav_xy(b, gpi)
    assert_allclose(math.hypot(north, east), 5.0, atol=0.5)            # m, from degE7
    assert_allclose(math.degrees(math.atan2(east, north)), 30.0, atol=0.5)
    assert gpi.alt == 584_000 and gpi.relative_alt == 0                # mm
    assert_allclose([gpi.vx, gpi.vy], [100 * math.cos(math.radians(30)), 100 * math.sin(math.radians(30))],
                    atol=1.0)                                          # cm/s
    assert gpi.hdg == 3000                                             # cdeg
    assert_allclose(att.yaw, math.radians(30.0), atol=1e-6)            # rad
    assert hud.heading == 30 and abs(hud.groundspeed - 1.0) < 0.01     # deg, m/s
    bat = b.link.of_type("BATTERY_STATUS")[-1]
    assert 11500 < sys_status.voltage_battery < 12600                  # mV: the battery model, sagging under load
    assert abs(sys_status.voltage_battery - bat.voltages[0]) < 100
    assert abs(st.time_boot_ms - 1000 * (b.now_s - b.dt_s)) <= 1000    # ms of simulated time
    assert st.time_unix_usec >= 1.7e15


def test_handler_exception_is_contained(monkeypatch: pytest.MonkeyPatch) -> None:
    b = Bench()

    def boom(msg: Any, now_s: float) -> None:
        raise RuntimeError("boom")

    monkeypatch.setitem(b.server._handlers, "HEARTBEAT", boom)
    b.link.gcs_send(mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
    b.tick()
    assert b.server.stats.handler_errors == 1
    assert b.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink2.MAV_RESULT_ACCEPTED


def test_same_seed_same_bytes() -> None:
    noisy = HullParams(position_noise_m=0.3, heading_noise_rad=0.02, current_east_m_s=0.2)
    wires = []
    for _ in range(2):
        b = Bench(noisy, seed=42)
        b.guided_armed()
        b.run(8.0, each=lambda: b.link.gcs_send(set_target(1.0, 0.1)))
        b.run(6.0)
        wires.append(bytes(b.link.wire))
    assert wires[0] == wires[1] and len(wires[0]) > 1000


def test_link_counts_garbage_and_keeps_parsing() -> None:
    link = Link("udpin:127.0.0.1:0", sysid=1)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        port = int(link.address.rsplit(":", 1)[1])
        gcs = mavlink2.MAVLink(None, srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)
        hb = mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(gcs)
        rng = np.random.default_rng(1)
        for payload in (bytes(rng.integers(0, 256, 300, dtype=np.uint8)), b"\xfd\xff\x00", hb,
                        b"\xfe\x09" + bytes(40), hb):
            tx.sendto(payload, ("127.0.0.1", port))
        msgs: list[Any] = []
        deadline = time.monotonic() + 2.0
        while len(msgs) < 2 and time.monotonic() < deadline:
            msgs += link.poll()
            time.sleep(0.01)
        assert [m.get_type() for m in msgs] == ["HEARTBEAT", "HEARTBEAT"]
        assert link.stats.bad_packets >= 2
    finally:
        tx.close()
        link.close()


# ------------------------------------------------------------- config, CLI
@pytest.mark.parametrize("text, match", [
    ("max_speed_m_s: 3.0\nautopilot:\n  guid_timeout_s: 5\n", None),
    ("", None),
    ("max_sped_m_s: 3.0\n", r"cfg\.yaml: max_sped_m_s: unknown key"),
    ("max_speed_m_s: 99\n", r"max_speed_m_s: 99 is out of range, allowed \[0\.1, 20\.0\] m/s"),
    ("tau_speed_s: fast\n", r"tau_speed_s: expected a number in \[0\.0, 30\.0\] s, got 'fast'"),
    ("autopilot:\n  guid_timeout_s: 0\n", r"autopilot\.guid_timeout_s: 0 is out of range"),
    ("current_north_m_s: 1.5\nwind_drift_north_m_s: 0.6\n", r"total drift"),
    ("- 1\n- 2\n", r"expected a mapping"),
])
def test_config_validation(tmp_path: Path, text: str, match: str | None) -> None:
    path = tmp_path / "cfg.yaml"
    path.write_text(text)
    if match is None:
        hull, autopilot = cli.load_config(str(path))
        assert hull.max_speed_m_s == (3.0 if text else 2.0)
        return
    with pytest.raises(cli.SimConfigError, match=match):
        cli.load_config(str(path))
    assert cli.main(["--config", str(path), "--link", "udpin:127.0.0.1:0"]) == 2


@pytest.mark.parametrize("argv, expect", [
    ([], [(0, 1, "tcpin:127.0.0.1:5760")]),
    (["--instance", "2"], [(2, 3, "tcpin:127.0.0.1:5780")]),
    (["--instance", "1", "--count", "2", "--link", "udpin:127.0.0.1:14550"],
     [(1, 2, "udpin:127.0.0.1:14560"), (2, 3, "udpin:127.0.0.1:14570")]),
    (["--count", "2", "--link", "udpin:127.0.0.1:0"], [(0, 1, "udpin:127.0.0.1:0"), (1, 2, "udpin:127.0.0.1:0")]),
    (["--count", "2", "--link", "udpout:127.0.0.1:9000", "--link", "udpout:127.0.0.1:9005"],
     [(0, 1, "udpout:127.0.0.1:9000"), (1, 2, "udpout:127.0.0.1:9005")]),
])
def test_plan_hulls(argv: list[str], expect: list[tuple[int, int, str]]) -> None:
    specs = cli.plan_hulls(cli.make_parser().parse_args(argv))
    assert [(s.instance, s.sysid, s.link) for s in specs] == expect


def test_auto_offset_line_places_instances() -> None:
    args = cli.make_parser().parse_args(["--count", "3", "--auto-offset-line", "90,5", "--home", "10,20,0,0"])
    homes = [GeoOrigin(s.home.lat_deg, s.home.lon_deg) for s in cli.plan_hulls(args)]
    assert_allclose([homes[0].to_local(h.lat_deg, h.lon_deg) for h in homes], [[0, 0], [0, 5], [0, 10]],
                    atol=1e-6)


@pytest.mark.parametrize("argv", [["--home", "1,2,3"], ["--speedup", "0"], ["--count", "0"],
                                  ["--duration", "-1"], ["--bogus"]])
def test_bad_usage_exits_2(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(argv) == 2


@pytest.mark.parametrize("north_m, east_m", [(0.0, 0.0), (100.0, -50.0), (-2000.0, 3000.0)])
def test_geo_round_trip(north_m: float, east_m: float) -> None:
    lat, lon = ORIGIN.to_global(north_m, east_m)
    assert_allclose(ORIGIN.to_local(lat, lon), [north_m, east_m], atol=1e-6)
    # 1 deg of latitude is about 110.9 km at 35 deg S.
    assert_allclose((lat - ORIGIN.lat_deg) * 110_950.0, north_m, rtol=2e-3, atol=1e-9)


# ============================================================== SITL tier
SPEEDUP = 5.0
WALL_LIMIT_S = 40.0              # a hung process fails the test instead of hanging it


def _mavlink2_client(connection: str) -> Any:
    """A pymavlink connection speaking MAVLink 2 whatever pymavlink's globals say."""
    conn = mavutil.mavlink_connection(connection, source_system=GCS_SYSID, source_component=GCS_COMPID)
    conn.mav = mavlink2.MAVLink(conn, srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)
    conn.mav.robust_parsing = True
    conn.WIRE_PROTOCOL_VERSION = "2.0"
    conn.first_byte = False
    return conn


class Gcs:
    """A plain pymavlink ground station with named, bounded waits on simulated time."""

    def __init__(self, port: int) -> None:
        self.conn = _mavlink2_client(f"udpout:127.0.0.1:{port}")
        self.port = port
        self.sim_ms = 0                  # newest time_boot_ms seen
        self.gpi: list[Any] = []         # GLOBAL_POSITION_INT in arrival order
        self.texts: list[tuple[int, str]] = []
        self.acks: list[Any] = []
        self.heartbeats: list[Any] = []
        self.by_type: dict[str, list[Any]] = {}
        self.wall_deadline = time.monotonic() + WALL_LIMIT_S

    def close(self) -> None:
        self.conn.close()

    def pump(self, wall_s: float = 0.02) -> None:
        end = time.monotonic() + wall_s
        while True:
            assert time.monotonic() < self.wall_deadline, "SITL test exceeded its wall-clock budget"
            msg = self.conn.recv_match(blocking=True, timeout=max(end - time.monotonic(), 0.001))
            if msg is None:
                if time.monotonic() >= end:
                    return
                continue
            mtype = msg.get_type()
            self.by_type.setdefault(mtype, []).append(msg)
            if hasattr(msg, "time_boot_ms"):
                self.sim_ms = max(self.sim_ms, msg.time_boot_ms)
            if mtype == "GLOBAL_POSITION_INT":
                self.gpi.append(msg)
            elif mtype == "STATUSTEXT":
                self.texts.append((self.sim_ms, msg.text))
            elif mtype == "COMMAND_ACK":
                self.acks.append(msg)
            elif mtype == "HEARTBEAT":
                self.heartbeats.append(msg)

    def wait_heartbeat(self, wall_s: float = 10.0) -> Any:
        end = time.monotonic() + wall_s
        while time.monotonic() < end:
            self.conn.mav.heartbeat_send(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            self.pump(0.1)
            if self.heartbeats:
                return self.heartbeats[-1]
        raise AssertionError("no HEARTBEAT from usv-sim")

    def wait_sim(self, seconds: float, each: Callable[[], None] | None = None) -> None:
        """Pump until the vehicle's clock has advanced by seconds (simulated)."""
        target = self.sim_ms + 1000.0 * seconds
        while self.sim_ms < target:
            if each is not None:
                each()
            self.pump(0.02)

    def command(self, command: int, *params: float) -> int:
        n = len(self.acks)
        p = list(params) + [0.0] * (7 - len(params))
        self.conn.mav.command_long_send(1, 1, command, 0, *p)
        for _ in range(100):
            self.pump(0.02)
            for ack in self.acks[n:]:
                if ack.command == command:
                    return int(ack.result)
        raise AssertionError(f"no COMMAND_ACK for command {command}")

    def send_speed_turn(self, speed_m_s: float, yaw_rate_rad_s: float) -> None:
        self.conn.mav.send(set_target(speed_m_s, yaw_rate_rad_s))

    def pose(self) -> tuple[float, float, float, float]:
        """(north_m, east_m, heading_rad, ground speed m/s) from the newest GLOBAL_POSITION_INT."""
        g = self.gpi[-1]
        north, east = ORIGIN.to_local(g.lat * 1e-7, g.lon * 1e-7)
        return north, east, math.radians(g.hdg / 100.0), math.hypot(g.vx, g.vy) / 100.0


@contextlib.contextmanager
def running_usv_sim(tmp_path: Path, *extra: str, name: str = "usv-sim") -> Iterator[tuple[subprocess.Popen[str], int]]:
    """usv-sim as a real process on an OS-chosen UDP port; killed (and reaped) afterwards."""
    errlog = open(tmp_path / f"{name}.stderr", "w")
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [sys.executable, "-m", "sim_vehicle.cli", "--link", "udpin:127.0.0.1:0", "--speedup", str(SPEEDUP),
         f"--home={ORIGIN.lat_deg},{ORIGIN.lon_deg},{ORIGIN.alt_m},0", "--seed", "3", *extra],
        stdout=subprocess.PIPE, stderr=errlog, text=True, env=env)
    try:
        assert proc.stdout is not None
        sel = selectors.DefaultSelector()
        sel.register(proc.stdout, selectors.EVENT_READ)
        ready = sel.select(timeout=15.0)
        sel.close()
        line = proc.stdout.readline() if ready else ""
        errlog.flush()
        assert line.startswith("usv-sim instance 0 sysid 1 link udpin:127.0.0.1:"), \
            (line, (tmp_path / f"{name}.stderr").read_text())
        yield proc, int(line.rsplit(":", 1)[1])
    finally:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=10)
        if proc.stdout is not None:
            proc.stdout.close()
        errlog.close()


@pytest.fixture()
def usv_sim(tmp_path: Path) -> Iterator[tuple[subprocess.Popen[str], int]]:
    with running_usv_sim(tmp_path) as sim:
        yield sim


@pytest.mark.sitl
def test_usv_sim_acts_like_ardupilot_rover(usv_sim: tuple[subprocess.Popen[str], int]) -> None:
    proc, port = usv_sim
    gcs = Gcs(port)
    try:
        hb = gcs.wait_heartbeat()
        assert (hb.type, hb.autopilot, hb.custom_mode, hb.get_srcSystem()) == (11, 3, Mode.MANUAL, 1)
        ok = mavlink2.MAV_RESULT_ACCEPTED
        assert gcs.command(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, MSG_GLOBAL_POSITION_INT, 100_000) == ok
        gcs.wait_sim(1.0)
        # SET_MESSAGE_INTERVAL changes the observed rate: 10 per simulated second.
        n0, t0 = len(gcs.gpi), gcs.sim_ms
        gcs.wait_sim(2.0)
        rate_hz = (len(gcs.gpi) - n0) / ((gcs.sim_ms - t0) / 1000.0)
        assert 8.0 <= rate_hz <= 12.0, rate_hz

        # Disarmed in MANUAL, then disarmed in GUIDED: commands have no effect.
        x0, y0, _, _ = gcs.pose()
        gcs.wait_sim(1.0, each=lambda: gcs.send_speed_turn(1.5, 0.3))
        assert gcs.command(mavlink2.MAV_CMD_DO_SET_MODE, 1, Mode.GUIDED) == ok
        gcs.wait_sim(1.0, each=lambda: gcs.send_speed_turn(1.5, 0.3))
        x1, y1, yaw1, v1 = gcs.pose()
        assert math.hypot(x1 - x0, y1 - y0) < 0.05 and v1 < 0.02 and abs(yaw1) < 1e-3

        # Armed in GUIDED: speed and turn rate move and turn the vessel.
        assert gcs.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ok
        gcs.wait_sim(1.0)
        assert gcs.heartbeats[-1].base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
        assert gcs.heartbeats[-1].custom_mode == Mode.GUIDED
        gcs.wait_sim(6.0, each=lambda: gcs.send_speed_turn(1.5, 0.2))
        x2, y2, yaw2, v2 = gcs.pose()
        assert math.hypot(x2 - x1, y2 - y1) > 5.0 and abs(v2 - 1.5) < 0.05
        assert 0.8 < yaw2 < 1.3  # about 0.2 rad/s for 6 s, clockwise, less the lags

        # Commands stop: the last one holds until the 3 s timeout, then braking at 1 m/s^2.
        gcs.send_speed_turn(1.5, 0.2)
        t_last_ms = gcs.sim_ms
        n_stop = len(gcs.gpi)
        gcs.wait_sim(8.0)
        assert any(text == TIMEOUT_TEXT for _, text in gcs.texts), gcs.texts
        t_text_ms = next(t for t, text in gcs.texts if text == TIMEOUT_TEXT)
        assert 2800 <= t_text_ms - t_last_ms <= 3400, t_text_ms - t_last_ms
        samples = [(g.time_boot_ms / 1000.0, math.hypot(g.vx, g.vy) / 100.0) for g in gcs.gpi[n_stop:]]
        t_arr, v_arr = np.array(samples).T
        assert np.all(v_arr[t_arr < t_last_ms / 1000.0 + 2.8] > 1.4)
        braking = (v_arr < 1.3) & (v_arr > 0.6)
        assert braking.sum() >= 4
        assert_allclose(np.polyfit(t_arr[braking], v_arr[braking], 1)[0], -1.0, atol=0.15)
        x3, y3, _, v3 = gcs.pose()
        assert v3 < 0.05
        gcs.wait_sim(3.0)
        x4, y4, _, _ = gcs.pose()
        assert math.hypot(x4 - x3, y4 - y3) < 0.1            # holds station

        # HOLD: armed but outside GUIDED, commands have no effect.
        assert gcs.command(mavlink2.MAV_CMD_DO_SET_MODE, 1, Mode.HOLD) == ok
        gcs.wait_sim(2.0, each=lambda: gcs.send_speed_turn(1.5, 0.3))
        x5, y5, _, v5 = gcs.pose()
        assert math.hypot(x5 - x4, y5 - y4) < 0.05 and v5 < 0.02

        # An unknown command is answered; garbage does not kill the server.
        assert gcs.command(mavlink2.MAV_CMD_USER_1) == mavlink2.MAV_RESULT_UNSUPPORTED
        junk = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            rng = np.random.default_rng(0)
            for n in (1, 7, 280, 1400):
                junk.sendto(bytes(rng.integers(0, 256, n, dtype=np.uint8)), ("127.0.0.1", port))
            junk.sendto(b"\xfd\x09\x00\x00\x00\x01\x01\x00\x00\x00", ("127.0.0.1", port))
        finally:
            junk.close()
        gcs.wait_sim(1.0)
        assert proc.poll() is None
        assert gcs.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 0) == ok
        n_hb = len(gcs.heartbeats)
        gcs.wait_sim(1.5)
        assert len(gcs.heartbeats) > n_hb
        assert not gcs.heartbeats[-1].base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
    finally:
        gcs.close()
    proc.terminate()
    assert proc.wait(timeout=10) == 0                        # SIGTERM is a clean stop
    with pytest.raises(ProcessLookupError):
        os.kill(proc.pid, 0)                                 # reaped: no orphan


@pytest.mark.sitl
def test_usv_sim_exits_after_duration(tmp_path: Path) -> None:
    started = time.monotonic()
    result = subprocess.run(
        [sys.executable, "-m", "sim_vehicle.cli", "--link", "udpin:127.0.0.1:0", "--count", "2",
         "--instance", "3", "--speedup", "20", "--duration", "4", "-q"],
        capture_output=True, text=True, timeout=30)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert [ln.split()[:5] for ln in lines] == [["usv-sim", "instance", "3", "sysid", "4"],
                                               ["usv-sim", "instance", "4", "sysid", "5"]]
    assert time.monotonic() - started < 10.0


def _wait_for(gcs: Gcs, what: Callable[[], Any], sim_s: float, each: Callable[[], None] | None = None) -> Any:
    """Pump until what() is truthy, at most sim_s simulated seconds; its value (AssertionError if never)."""
    target = gcs.sim_ms + 1000.0 * sim_s
    while gcs.sim_ms < target:
        got = what()
        if got:
            return got
        if each is not None:
            each()
        gcs.pump(0.02)
    got = what()
    assert got, f"not within {sim_s} s simulated"
    return got


def _param_list(gcs: Gcs) -> dict[str, Any]:
    """PARAM_REQUEST_LIST as MAVProxy sends it, then every PARAM_VALUE until param_count are in."""
    n0 = len(gcs.by_type.get("PARAM_VALUE", []))
    gcs.conn.mav.param_request_list_send(1, 1)

    def complete() -> dict[str, Any] | None:
        got = gcs.by_type.get("PARAM_VALUE", [])[n0:]
        if got and len({m.param_index for m in got}) == got[0].param_count:
            return {m.param_id: m for m in got}
        return None
    return _wait_for(gcs, complete, 5.0)


def _param(gcs: Gcs, name: str, value: float | None = None) -> float:
    """PARAM_REQUEST_READ by name (or PARAM_SET when value is given); the value of the answering PARAM_VALUE."""
    n0 = len(gcs.by_type.get("PARAM_VALUE", []))
    if value is None:
        gcs.conn.mav.param_request_read_send(1, 1, name.encode(), -1)
    else:
        gcs.conn.mav.param_set_send(1, 1, name.encode(), value, mavlink2.MAV_PARAM_TYPE_REAL32)
    answer = _wait_for(gcs, lambda: [m for m in gcs.by_type.get("PARAM_VALUE", [])[n0:] if m.param_id == name], 3.0)
    return float(answer[-1].param_value)


@pytest.mark.sitl
def test_usv_sim_parameters_home_version_gps_over_udp(tmp_path: Path) -> None:
    """A pymavlink GCS as MAVProxy: the parameter list, a GUID_TIMEOUT that changes the timeout and survives a
    restart, HOME_POSITION, AUTOPILOT_VERSION and a 3D fix."""
    parm = tmp_path / "usv-sim.parm"
    ok = mavlink2.MAV_RESULT_ACCEPTED
    with running_usv_sim(tmp_path, "--params-file", str(parm)) as (proc, port):
        gcs = Gcs(port)
        try:
            gcs.wait_heartbeat()
            values = _param_list(gcs)
            assert len(values) >= 20
            assert sorted(m.param_index for m in values.values()) == list(range(len(values)))
            assert values["GUID_TIMEOUT"].param_value == pytest.approx(3.0)
            assert _param(gcs, "LOIT_RADIUS") == pytest.approx(2.0)
            assert _param(gcs, "GUID_TIMEOUT", 1.0) == pytest.approx(1.0)
            assert _param(gcs, "GUID_TIMEOUT", 500.0) == pytest.approx(1.0)      # refused: out of range
            assert any("Param write denied (GUID_TIMEOUT)" in text for _, text in gcs.texts)

            assert gcs.command(mavlink2.MAV_CMD_REQUEST_MESSAGE, mavlink2.MAVLINK_MSG_ID_HOME_POSITION) == ok
            home = _wait_for(gcs, lambda: gcs.by_type.get("HOME_POSITION"), 2.0)[-1]
            assert (home.latitude, home.longitude) == (round(ORIGIN.lat_deg * 1e7), round(ORIGIN.lon_deg * 1e7))
            assert gcs.command(mavlink2.MAV_CMD_GET_HOME_POSITION) == ok
            assert gcs.command(mavlink2.MAV_CMD_REQUEST_MESSAGE, mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == ok
            version = _wait_for(gcs, lambda: gcs.by_type.get("AUTOPILOT_VERSION"), 2.0)[-1]
            assert version.capabilities & mavlink2.MAV_PROTOCOL_CAPABILITY_MAVLINK2
            assert gcs.command(mavlink2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1) == ok
            _wait_for(gcs, lambda: len(gcs.by_type.get("AUTOPILOT_VERSION", [])) >= 2, 2.0)
            gps = _wait_for(gcs, lambda: gcs.by_type.get("GPS_RAW_INT"), 3.0)[-1]
            assert gps.fix_type >= 3 and gps.satellites_visible >= 6

            # The new GUID_TIMEOUT at work: targets stop, the vehicle stops commanding after 1 s, not 3 s.
            assert gcs.command(mavlink2.MAV_CMD_DO_SET_MODE, 1, Mode.GUIDED) == ok
            assert gcs.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ok
            gcs.wait_sim(3.0, each=lambda: gcs.send_speed_turn(1.5, 0.0))
            gcs.send_speed_turn(1.5, 0.0)
            t_last_ms = gcs.sim_ms
            text = "target not received last 1.0 secs, stopping"
            t_text_ms = _wait_for(gcs, lambda: next((t for t, x in gcs.texts if x == text), None), 3.0)
            assert 800 <= t_text_ms - t_last_ms <= 1400, t_text_ms - t_last_ms
        finally:
            gcs.close()
    assert params.read_param_file(parm) == {"GUID_TIMEOUT": 1.0}
    # Restarted on the same file: the set survived.
    with running_usv_sim(tmp_path, "--params-file", str(parm), name="usv-sim-2") as (proc, port):
        gcs = Gcs(port)
        try:
            gcs.wait_heartbeat()
            assert _param(gcs, "GUID_TIMEOUT") == pytest.approx(1.0)
        finally:
            gcs.close()


@pytest.mark.sitl
def test_usv_sim_reposition_change_speed_rtl_battery_status_over_udp(tmp_path: Path) -> None:
    ok = mavlink2.MAV_RESULT_ACCEPTED
    with running_usv_sim(tmp_path) as (proc, port):
        gcs = Gcs(port)
        try:
            gcs.wait_heartbeat()
            assert gcs.command(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, MSG_GLOBAL_POSITION_INT, 200_000) == ok
            status = _wait_for(gcs, lambda: gcs.by_type.get("SYS_STATUS"), 3.0)[-1]
            fence, gps = mavlink2.MAV_SYS_STATUS_GEOFENCE, mavlink2.MAV_SYS_STATUS_SENSOR_GPS
            assert status.onboard_control_sensors_health & fence                 # no "fence breach" in MAVProxy
            assert status.onboard_control_sensors_present & status.onboard_control_sensors_enabled \
                & status.onboard_control_sensors_health & gps
            battery0 = _wait_for(gcs, lambda: gcs.by_type.get("BATTERY_STATUS"), 3.0)[-1]

            assert gcs.command(mavlink2.MAV_CMD_DO_SET_MODE, 1, Mode.GUIDED) == ok
            assert gcs.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ok
            assert gcs.command(mavlink2.MAV_CMD_DO_CHANGE_SPEED, 1, 1.0) == ok
            lat, lon = ORIGIN.to_global(25.0, 10.0)
            n_acks = len(gcs.acks)
            gcs.conn.mav.command_int_send(1, 1, mavlink2.MAV_FRAME_GLOBAL, mavlink2.MAV_CMD_DO_REPOSITION, 0, 0,
                                          -1, 0, 0, 0, round(lat * 1e7), round(lon * 1e7), 0)
            ack = _wait_for(gcs, lambda: [a for a in gcs.acks[n_acks:] if a.command == mavlink2.MAV_CMD_DO_REPOSITION],
                            2.0)[-1]
            assert ack.result == ok
            n0 = len(gcs.gpi)

            def near(north: float, east: float, within_m: float) -> bool:
                x, y, _, _ = gcs.pose()
                return math.hypot(x - north, y - east) < within_m
            _wait_for(gcs, lambda: near(25.0, 10.0, 2.5), 45.0)
            speeds = [math.hypot(g.vx, g.vy) / 100.0 for g in gcs.gpi[n0:]]
            assert 0.9 < max(speeds) < 1.1                                       # DO_CHANGE_SPEED's 1.0 m/s
            gcs.wait_sim(5.0)
            # Holds there: the loiter point is where it stopped (WP_RADIUS + braking from 1 m/s), held within
            # LOIT_RADIUS.
            assert near(25.0, 10.0, 2.0 + 0.5 + 2.0)

            assert gcs.command(mavlink2.MAV_CMD_DO_SET_MODE, 1, Mode.RTL) == ok
            _wait_for(gcs, lambda: any(text == "Reached destination" for _, text in gcs.texts), 40.0)
            assert near(0.0, 0.0, 3.5) and gcs.heartbeats[-1].custom_mode == Mode.RTL
            gcs.wait_sim(5.0)
            assert near(0.0, 0.0, 2.0 + 2.0 + 2.0)     # loitering at home: WP_RADIUS + braking from 2 m/s + LOIT_RADIUS
            battery1 = gcs.by_type["BATTERY_STATUS"][-1]
            assert battery1.current_consumed > battery0.current_consumed + 10     # mAh drawn by the trip
            assert battery1.voltages[0] < battery0.voltages[0]
        finally:
            gcs.close()


@pytest.mark.sitl
def test_usv_sim_flies_an_uploaded_mission_in_auto_over_udp(tmp_path: Path) -> None:
    """Upload two waypoints as a GCS does (answering MISSION_REQUEST_INT), download them back, drive them in AUTO."""
    ok = mavlink2.MAV_RESULT_ACCEPTED
    points = [(15.0, 0.0), (15.0, 15.0)]
    items = [ORIGIN.to_global(0.0, 0.0)] + [ORIGIN.to_global(n, e) for n, e in points]
    with running_usv_sim(tmp_path) as (proc, port):
        gcs = Gcs(port)
        try:
            gcs.wait_heartbeat()
            assert gcs.command(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, MSG_GLOBAL_POSITION_INT, 200_000) == ok
            gcs.conn.mav.mission_count_send(1, 1, len(items), 0)
            sent: set[int] = set()

            def upload_step() -> Any:
                for req in gcs.by_type.get("MISSION_REQUEST_INT", []):
                    if req.seq not in sent:
                        lat, lon = items[req.seq]
                        gcs.conn.mav.mission_item_int_send(1, 1, req.seq, mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                                           mavlink2.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0,
                                                           round(lat * 1e7), round(lon * 1e7), 0.0, 0)
                        sent.add(req.seq)
                return gcs.by_type.get("MISSION_ACK")
            assert _wait_for(gcs, upload_step, 5.0)[-1].type == mavlink2.MAV_MISSION_ACCEPTED
            gcs.conn.mav.mission_request_list_send(1, 1, 0)
            assert _wait_for(gcs, lambda: gcs.by_type.get("MISSION_COUNT"), 2.0)[-1].count == len(items)
            assert gcs.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ok
            assert gcs.command(mavlink2.MAV_CMD_DO_SET_MODE, 1, Mode.AUTO) == ok
            reached = _wait_for(gcs, lambda: [m.seq for m in gcs.by_type.get("MISSION_ITEM_REACHED", [])][:2] == [1, 2]
                                and gcs.by_type["MISSION_ITEM_REACHED"], 60.0)
            assert [m.seq for m in reached][:2] == [1, 2]
            _wait_for(gcs, lambda: any(text == "Mission Complete" for _, text in gcs.texts), 3.0)
            gcs.wait_sim(4.0)
            # Stopped (MIS_DONE_BEHAVE 0) within WP_RADIUS plus the braking distance from at most 2 m/s.
            x, y, _, v = gcs.pose()
            assert math.hypot(x - 15.0, y - 15.0) < 2.0 + 2.0 ** 2 / 2.0 and v < 0.1
            assert gcs.heartbeats[-1].custom_mode == Mode.AUTO
        finally:
            gcs.close()


MAVPROXY = shutil.which("mavproxy.py", path=str(Path(sys.executable).parent)) or shutil.which("mavproxy.py")


@pytest.mark.sitl
@pytest.mark.skipif(MAVPROXY is None, reason="MAVProxy is not installed (pip install MAVProxy): this interop "
                                             "test needs the real mavproxy.py as the client")
def test_mavproxy_fetches_and_sets_usv_sim_parameters(tmp_path: Path) -> None:
    """MAVProxy itself as the GCS: it detects the boat, downloads every parameter, sets one (which usv-sim
    stores), reads it back, and never reports a fence breach."""
    assert MAVPROXY is not None
    parm = tmp_path / "usv-sim.parm"
    log_path = tmp_path / "mavproxy.out"

    def wait_text(needle: str, wall_s: float) -> bool:
        end = time.monotonic() + wall_s
        while time.monotonic() < end:
            if needle in log_path.read_text(errors="replace"):
                return True
            time.sleep(0.2)
        return False

    with running_usv_sim(tmp_path, "--params-file", str(parm)) as (proc, port), open(log_path, "w") as out:
        mpx = subprocess.Popen([MAVPROXY, f"--master=udpout:127.0.0.1:{port}", f"--state-basedir={tmp_path}",
                                "--cmd=set param_ftp 0"], stdin=subprocess.PIPE, stdout=out,
                               stderr=subprocess.STDOUT, text=True, cwd=tmp_path)
        try:
            assert mpx.stdin is not None
            assert wait_text("Received", 30.0), log_path.read_text()
            mpx.stdin.write("param set GUID_TIMEOUT 2.5\n")
            mpx.stdin.flush()
            end = time.monotonic() + 10.0
            while params.read_param_file(parm).get("GUID_TIMEOUT") != 2.5 and time.monotonic() < end:
                time.sleep(0.1)
            mpx.stdin.write("param show GUID_TIMEOUT\n")
            mpx.stdin.flush()
            assert wait_text("GUID_TIMEOUT     2.5", 10.0), log_path.read_text()
        finally:
            if mpx.stdin is not None:
                mpx.stdin.close()
            mpx.terminate()
            try:
                mpx.wait(timeout=15)
            except subprocess.TimeoutExpired:
                mpx.kill()
                mpx.wait(timeout=10)
    text = log_path.read_text(errors="replace")
    assert "Detected vehicle 1:1" in text
    received = re.search(r"Received (\d+) parameters", text)
    assert received and int(received.group(1)) >= 20, text
    assert "fence breach" not in text
    assert params.read_param_file(parm) == {"GUID_TIMEOUT": 2.5}


def test_bench_helpers_are_consistent() -> None:
    # Guards the in-process tier itself: the bench ticks at the server's rate.
    b = Bench(params=dataclasses.replace(ServerParams(), sim_rate_hz=20.0))
    b.run(1.0)
    assert b.k == 20 and len(b.link.of_type("HEARTBEAT")) == 1
