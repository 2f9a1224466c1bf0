"""usv-sim as a real process on 127.0.0.1 (an OS-chosen port), driven by a plain pymavlink client acting as
a ground station; every wait is bounded and keyed to the simulated time the vehicle reports.

Its in-process counterpart is tests/unit/test_sim_vehicle_link.py.
"""
from __future__ import annotations

import contextlib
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
from typing import Any
from collections.abc import Callable, Iterator

import numpy as np
import pytest
from numpy.testing import assert_allclose
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sim_vehicle import params
from sim_vehicle.server import MSG_GLOBAL_POSITION_INT, Mode
from tests.helpers.sim_bench import GCS_COMPID, GCS_SYSID, ORIGIN, TIMEOUT_TEXT, set_target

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
