"""sim_vehicle on the link, in process: the server driven in lockstep through a loopback MAVLink 2 link.

Its SITL counterpart, ``usv-sim`` as a real process on 127.0.0.1, is tests/sitl/test_usv_sim.py.
"""
from __future__ import annotations

import dataclasses
import math
import socket
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sim_vehicle import cli
from sim_vehicle.geo import GeoOrigin
from sim_vehicle.hull import HullCommand, HullParams, HullState, step
from sim_vehicle.link import Link
from sim_vehicle.server import MSG_GLOBAL_POSITION_INT, Mode, ServerParams
from tests.helpers.sim_bench import (GCS_COMPID, GCS_SYSID, ORIGIN, SPEED_TURN_MASK, TIMEOUT_TEXT, VELOCITY_MASK, Bench,
                                     set_target)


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
        b.run(8.0, each=lambda b=b: b.link.gcs_send(set_target(1.0, 0.1)))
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


def test_bench_helpers_are_consistent() -> None:
    # Guards the in-process tier itself: the bench ticks at the server's rate.
    b = Bench(params=dataclasses.replace(ServerParams(), sim_rate_hz=20.0))
    b.run(1.0)
    assert b.k == 20 and len(b.link.of_type("HEARTBEAT")) == 1
