"""usv-sim as a GCS sees it: parameters, requested messages, status bits, battery, RTL, reposition, failsafe.

In-process tier: one hull ticked in lockstep behind a loopback link that still
encodes and decodes every message as MAVLink 2 bytes (the Bench of
test_sim_vehicle_link), talking to it as MAVProxy or QGroundControl would.
The SITL tier (starting usv-sim on 127.0.0.1) is in test_sim_vehicle_link.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any
from collections.abc import Mapping

import pytest
from numpy.testing import assert_allclose
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sim_vehicle import battery, cli, params, telemetry
from sim_vehicle.hull import HullParams
from sim_vehicle.modes import GcsFailsafe, gcs_failsafe_step
from sim_vehicle.server import Mode, ServerParams
from tests.helpers.sim_bench import GCS_SYSID, ORIGIN, Bench, set_target

OK = mavlink2.MAV_RESULT_ACCEPTED


def param_set(b: Bench, name: str, value: float) -> Any:
    """PARAM_SET, a tick, and the PARAM_VALUE that answered it."""
    n = len(b.link.of_type("PARAM_VALUE"))
    b.link.gcs_send(mavlink2.MAVLink_param_set_message(1, 1, name.encode(), value, mavlink2.MAV_PARAM_TYPE_REAL32))
    b.tick()
    answers = [m for m in b.link.of_type("PARAM_VALUE")[n:] if m.param_id == name]
    assert len(answers) == 1, answers
    return answers[0]


def heartbeat_from(b: Bench, sysid: int) -> None:
    codec = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=190)
    b.link.pending += mavlink2.MAVLink_heartbeat_message(mavlink2.MAV_TYPE_GCS, 8, 0, 0, 0, 3).pack(codec)


def command_int(command: int, p1: float = 0, p2: float = 0, x: int = 0, y: int = 0) -> Any:
    return mavlink2.MAVLink_command_int_message(1, 1, mavlink2.MAV_FRAME_GLOBAL, command, 0, 0,
                                                p1, p2, 0, 0, x, y, 0)


def send_int(b: Bench, msg: Any) -> int:
    n = len(b.link.of_type("COMMAND_ACK"))
    b.link.gcs_send(msg)
    b.tick()
    return int(b.link.of_type("COMMAND_ACK")[n:][-1].result)


def xy(b: Bench) -> tuple[float, float]:
    return b.state.x_m, b.state.y_m


# ------------------------------------------------------------- parameters
def test_param_request_list_gives_every_parameter_once_with_count_and_index() -> None:
    b = Bench()
    b.link.gcs_send(mavlink2.MAVLink_param_request_list_message(1, 1))
    b.run(1.0)
    values = b.link.of_type("PARAM_VALUE")
    assert len(values) == len(params.TABLE) >= 20
    assert sorted(v.param_index for v in values) == list(range(len(values)))
    assert {v.param_count for v in values} == {len(values)}
    by_name = {v.param_id: v for v in values}
    assert len(by_name) == len(values) and all(len(name) <= 16 for name in by_name)
    for name in ("GUID_TIMEOUT", "LOIT_RADIUS", "FS_GCS_ENABLE", "FS_GCS_TIMEOUT", "SYSID_THISMAV", "SYSID_MYGCS",
                 "CRUISE_SPEED", "WP_SPEED", "ATC_STR_RAT_P", "SIM_CURR_N"):
        assert name in by_name
    assert by_name["GUID_TIMEOUT"].param_value == pytest.approx(3.0)
    assert by_name["CRUISE_THROTTLE"].param_value == pytest.approx(65.0)          # percent, as ArduPilot
    assert (by_name["SYSID_THISMAV"].param_value, by_name["SYSID_THISMAV"].param_type) == \
        (1.0, mavlink2.MAV_PARAM_TYPE_INT16)
    assert by_name["FS_GCS_ENABLE"].param_type == mavlink2.MAV_PARAM_TYPE_INT8
    assert by_name["WP_SPEED"].param_type == mavlink2.MAV_PARAM_TYPE_REAL32


def test_param_request_read_by_name_and_by_index() -> None:
    b = Bench()
    b.link.gcs_send(mavlink2.MAVLink_param_request_read_message(1, 1, b"LOIT_RADIUS", -1))
    b.link.gcs_send(mavlink2.MAVLink_param_request_read_message(1, 1, b"", 0))
    b.link.gcs_send(mavlink2.MAVLink_param_request_read_message(1, 1, b"NO_SUCH_PARAM", -1))
    b.link.gcs_send(mavlink2.MAVLink_param_request_read_message(1, 1, b"", 999))
    b.tick()
    got = [(v.param_id, v.param_index, v.param_value) for v in b.link.of_type("PARAM_VALUE")]
    assert got == [("LOIT_RADIUS", params.BY_NAME["LOIT_RADIUS"], 2.0), ("SYSID_THISMAV", 0, 1.0)]
    assert b.server.stats.params_unknown == 2


def test_param_set_guid_timeout_changes_the_timeout() -> None:
    b = Bench()
    assert param_set(b, "GUID_TIMEOUT", 1.0).param_value == 1.0
    b.guided_armed()
    b.run(8.0, each=lambda: b.link.gcs_send(set_target(1.5, 0.0)))
    t_last = b.now_s - b.dt_s
    speeds = []
    b.run(3.0, each=lambda: speeds.append((b.now_s, b.state.speed_m_s)))
    assert "target not received last 1.0 secs, stopping" in b.link.texts()
    first_brake = next(t for t, v in speeds if v < 1.499)
    assert t_last + 1.0 < first_brake <= t_last + 1.0 + 3 * b.dt_s


@pytest.mark.parametrize("name, value, reason", [
    ("GUID_TIMEOUT", 0.0, "outside [0.1, 60]"),
    ("WP_SPEED", math.nan, "not a number"),
    ("FS_GCS_ENABLE", 1.5, "not an integer"),
    ("SIM_CURR_N", 2.5, "must be below"),            # a current the hull cannot hold against
])
def test_param_set_refused_answers_the_old_value_and_says_why(name: str, value: float, reason: str) -> None:
    b = Bench()
    old = b.server.table.value(params.BY_NAME[name])
    answer = param_set(b, name, value)
    assert answer.param_value == pytest.approx(old)
    texts = b.link.texts()
    assert texts and texts[-1].startswith(f"Param write denied ({name})") and reason in texts[-1]
    assert b.server.params == ServerParams() and b.server.hull == HullParams()


def test_param_set_applies_live_to_the_hull_and_the_loops() -> None:
    b = Bench(HullParams(model="otter"))
    param_set(b, "SIM_SPEED_MAX", 1.0)
    assert b.vehicle.hull.max_speed_m_s == 1.0 == b.server.hull.max_speed_m_s
    b.guided_armed()
    b.run(20.0, each=lambda: b.link.gcs_send(set_target(2.0, 0.0)))
    assert_allclose(b.state.speed_m_s, 1.0, atol=0.05)          # the target is capped at the new top speed
    assert b.command(mavlink2.MAV_CMD_DO_SET_MODE, 1, Mode.HOLD) == OK
    param_set(b, "SIM_CURR_E", 0.4)
    b.run(10.0)                                                  # drifting: the speed through water decays
    y0 = b.state.y_m
    b.run(10.0)
    assert_allclose((b.state.y_m - y0) / 10.0, 0.4, atol=0.05)   # the new current carries the hull east


def test_param_set_reports_cruise_throttle_in_percent_and_stores_it() -> None:
    saved: list[dict[str, float]] = []

    def store(stored: Mapping[str, float]) -> bool:
        saved.append(dict(stored))
        return True
    b = Bench()
    b.server.param_store = store
    assert param_set(b, "CRUISE_THROTTLE", 50.0).param_value == 50.0
    assert b.server.hull.cruise_throttle == pytest.approx(0.5)
    assert param_set(b, "SYSID_THISMAV", 7).param_value == 7.0
    assert b.server.sysid == 1                                   # applies at the next start, as ArduPilot
    assert saved[-1] == {"CRUISE_THROTTLE": 50.0, "SYSID_THISMAV": 7.0}
    assert "SYSID_THISMAV takes effect at the next start" in b.link.texts()


def test_param_file_round_trip_and_refusals(tmp_path: Path) -> None:
    path = tmp_path / "usv.parm"
    params.write_param_file(path, {"GUID_TIMEOUT": 1.5, "SYSID_THISMAV": 9, "SIM_CURR_SEED": 4})
    args = cli.make_parser().parse_args(["--params-file", str(path)])
    spec = cli.plan_hulls(args)[0]
    table, store = cli.boot_params(str(path), spec, HullParams(), ServerParams(), 1)
    assert (table.server.guid_timeout_s, table.sysid, table.hull.current_seed) == (1.5, 9, 4)
    assert store is not None and store({"GUID_TIMEOUT": 2.0})
    assert params.read_param_file(path) == {"GUID_TIMEOUT": 2.0}
    for text, match in [("GUID_TIMEOUT 99\n", "outside"), ("NOPE 1\n", "unknown parameter"),
                        ("GUID_TIMEOUT\n", "expected NAME VALUE")]:
        path.write_text(text)
        with pytest.raises(cli.SimConfigError, match=match):
            cli.boot_params(str(path), spec, HullParams(), ServerParams(), 1)
        assert cli.main(["--params-file", str(path), "--link", "udpin:127.0.0.1:0"]) == 2
    with pytest.raises(cli.SimConfigError, match="instance"):
        cli.boot_params(str(path), spec, HullParams(), ServerParams(), 2)


def test_a_failed_param_save_is_reported_not_fatal(tmp_path: Path) -> None:
    b = Bench()
    b.server.param_store = cli.ParamFileStore(tmp_path / "missing-dir" / "usv.parm")
    assert param_set(b, "WP_SPEED", 1.5).param_value == 1.5      # applied all the same
    assert "Parameter save failed" in b.link.texts()


# --------------------------------------------------- requested messages
@pytest.mark.parametrize("command, p1", [(mavlink2.MAV_CMD_REQUEST_MESSAGE, mavlink2.MAVLINK_MSG_ID_HOME_POSITION),
                                         (mavlink2.MAV_CMD_GET_HOME_POSITION, 0)])
def test_home_position_on_request(command: int, p1: float) -> None:
    b = Bench()
    b.run(2.0)
    assert not b.link.of_type("HOME_POSITION")                   # not streamed
    assert b.command(command, p1) == OK
    home = b.link.of_type("HOME_POSITION")
    assert len(home) == 1
    assert (home[0].latitude, home[0].longitude, home[0].altitude) == \
        (round(ORIGIN.lat_deg * 1e7), round(ORIGIN.lon_deg * 1e7), 584_000)


@pytest.mark.parametrize("command, p1, expect", [
    (mavlink2.MAV_CMD_REQUEST_MESSAGE, mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION, OK),
    (mavlink2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1, OK),
    (mavlink2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 0, mavlink2.MAV_RESULT_FAILED),
])
def test_autopilot_version_on_request(command: int, p1: float, expect: int) -> None:
    b = Bench()
    assert b.command(command, p1) == expect
    versions = b.link.of_type("AUTOPILOT_VERSION")
    assert len(versions) == (1 if expect == OK else 0)
    if versions:
        caps = versions[0].capabilities
        for bit in (mavlink2.MAV_PROTOCOL_CAPABILITY_MAVLINK2, mavlink2.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT,
                    mavlink2.MAV_PROTOCOL_CAPABILITY_COMMAND_INT,
                    mavlink2.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED):
            assert caps & bit
        assert caps & mavlink2.MAV_PROTOCOL_CAPABILITY_MISSION_INT
        assert not caps & mavlink2.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE   # no fence protocol here
        assert versions[0].flight_sw_version >> 24 == 4


# ------------------------------------------------------- status, battery
def test_sys_status_bits_follow_mode_and_arming() -> None:
    b = Bench()
    b.run(1.0)
    s = b.link.of_type("SYS_STATUS")[-1]
    sensors = (mavlink2.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink2.MAV_SYS_STATUS_SENSOR_3D_ACCEL
               | mavlink2.MAV_SYS_STATUS_SENSOR_3D_MAG | mavlink2.MAV_SYS_STATUS_SENSOR_GPS
               | mavlink2.MAV_SYS_STATUS_AHRS | mavlink2.MAV_SYS_STATUS_SENSOR_BATTERY)
    for word in (s.onboard_control_sensors_present, s.onboard_control_sensors_enabled,
                 s.onboard_control_sensors_health):
        assert word & sensors == sensors
    fence = mavlink2.MAV_SYS_STATUS_GEOFENCE
    assert s.onboard_control_sensors_health & fence and not s.onboard_control_sensors_present & fence
    xy_control = mavlink2.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    motors = mavlink2.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    assert not s.onboard_control_sensors_enabled & (xy_control | motors)      # MANUAL, disarmed
    b.guided_armed()
    b.run(1.0)
    s = b.link.of_type("SYS_STATUS")[-1]
    assert s.onboard_control_sensors_enabled & xy_control and s.onboard_control_sensors_enabled & motors
    assert s.battery_remaining == 100


def test_battery_drains_with_thrust_and_sags_under_load() -> None:
    p = ServerParams(batt_capacity_mah=1000)                   # a small pack, to see it move within a minute
    b = Bench(params=p)
    b.run(10.0)
    rest = b.link.of_type("BATTERY_STATUS")[-1]
    idle_mah = b.server.battery.consumed_mah
    assert_allclose(idle_mah, battery.IDLE_CURRENT_A * 10.0 / 3.6, rtol=0.02)  # idle draw only, disarmed
    assert rest.battery_remaining == 100 and rest.current_battery == 50        # cA
    b.guided_armed()
    b.run(60.0, each=lambda: b.link.gcs_send(set_target(2.0, 0.0)))
    full = b.link.of_type("BATTERY_STATUS")[-1]
    top_a = battery.IDLE_CURRENT_A + p.batt_max_current_a
    assert full.current_battery > 100 * 0.99 * top_a                         # at top speed: full thrust
    most_mah = idle_mah + top_a * 60.0 / 3.6
    assert 0.9 * most_mah < full.current_consumed <= most_mah                 # less while it sped up
    assert full.battery_remaining == round(100 * (1 - b.server.battery.consumed_mah / 1000))
    assert 60 < full.battery_remaining < 70
    assert full.voltages[0] < rest.voltages[0] - 500              # charge used and sag: more than 0.5 V lower
    assert b.link.of_type("SYS_STATUS")[-1].battery_remaining == full.battery_remaining
    assert b.link.of_type("SYS_STATUS")[-1].onboard_control_sensors_health & mavlink2.MAV_SYS_STATUS_SENSOR_BATTERY
    param_set(b, "BATT_CAPACITY", 400)                            # the monitor told of a smaller pack
    b.run(1.0, each=lambda: b.link.gcs_send(set_target(2.0, 0.0)))
    s = b.link.of_type("SYS_STATUS")[-1]
    assert s.battery_remaining < 100 * telemetry.BATTERY_LOW_FRACTION
    assert not s.onboard_control_sensors_health & mavlink2.MAV_SYS_STATUS_SENSOR_BATTERY


# ---------------------------------------------------------- navigation
def drive_away(b: Bench, seconds: float = 20.0) -> None:
    b.guided_armed()
    b.run(seconds, each=lambda: b.link.gcs_send(set_target(2.0, 0.0)))


@pytest.mark.parametrize("model", ["unicycle", "otter"])
def test_rtl_drives_home_then_loiters(model: str) -> None:
    b = Bench(HullParams(model=model, current_east_m_s=0.2))
    drive_away(b)
    assert math.hypot(*xy(b)) > 30.0
    assert b.command(mavlink2.MAV_CMD_DO_SET_MODE, 1, Mode.RTL) == OK
    b.run(60.0)
    assert "Reached destination" in b.link.texts()
    assert math.hypot(*xy(b)) < ServerParams().wp_radius_m + ServerParams().loit_radius_m
    dists = []
    b.run(60.0, each=lambda: dists.append(math.hypot(*xy(b))))
    assert max(dists) < ServerParams().wp_radius_m + ServerParams().loit_radius_m + 1.0   # holds near home
    assert b.server.mode == Mode.RTL and b.link.of_type("HEARTBEAT")[-1].custom_mode == Mode.RTL


def test_rtl_speed_and_nav_return_to_launch() -> None:
    b = Bench(params=ServerParams(rtl_speed_m_s=1.0))
    drive_away(b)
    assert b.command(mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH) == OK
    speeds = []
    b.run(30.0, each=lambda: speeds.append(b.state.speed_m_s))
    assert b.server.mode == Mode.RTL and max(speeds[-500:]) <= 1.0 + 1e-9 and max(speeds[-500:]) > 0.9


def test_do_reposition_drives_there_and_holds() -> None:
    b = Bench()
    lat, lon = ORIGIN.to_global(30.0, 40.0)
    target = command_int(mavlink2.MAV_CMD_DO_REPOSITION, -1, 0, round(lat * 1e7), round(lon * 1e7))
    assert send_int(b, target) == mavlink2.MAV_RESULT_DENIED          # not in GUIDED, no change-mode flag
    b.guided_armed()
    assert send_int(b, target) == OK
    b.run(60.0)
    assert math.hypot(b.state.x_m - 30.0, b.state.y_m - 40.0) < ServerParams().wp_radius_m + 0.5
    assert b.link.of_type("MISSION_ITEM_REACHED")
    held = xy(b)
    b.run(30.0)
    assert math.hypot(b.state.x_m - held[0], b.state.y_m - held[1]) < ServerParams().loit_radius_m
    assert send_int(b, command_int(mavlink2.MAV_CMD_DO_REPOSITION, -1, 0, 0, 0)) == mavlink2.MAV_RESULT_DENIED


def test_do_reposition_may_change_mode_and_takes_a_speed() -> None:
    b = Bench()
    assert b.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1) == OK        # armed in MANUAL
    lat, lon = ORIGIN.to_global(0.0, 60.0)
    flag = mavlink2.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE
    assert send_int(b, command_int(mavlink2.MAV_CMD_DO_REPOSITION, 1.0, flag, round(lat * 1e7),
                                   round(lon * 1e7))) == OK
    assert b.server.mode == Mode.GUIDED
    speeds = []
    b.run(30.0, each=lambda: speeds.append(b.state.speed_m_s))
    assert 0.9 < max(speeds) <= 1.0 + 1e-9 and b.state.y_m > 20.0


def test_do_change_speed() -> None:
    b = Bench()
    b.guided_armed()
    assert b.command(mavlink2.MAV_CMD_DO_CHANGE_SPEED, 1, 0.8) == OK       # ground speed, in loiter
    lat, lon = ORIGIN.to_global(50.0, 0.0)
    assert send_int(b, command_int(mavlink2.MAV_CMD_DO_REPOSITION, -1, 0, round(lat * 1e7), round(lon * 1e7))) == OK
    speeds = []
    b.run(20.0, each=lambda: speeds.append(b.state.speed_m_s))
    assert_allclose(max(speeds), 0.8, atol=1e-6)
    assert b.command(mavlink2.MAV_CMD_DO_CHANGE_SPEED, 1, 1.6) == OK       # while driving there
    b.run(10.0, each=lambda: speeds.append(b.state.speed_m_s))
    assert_allclose(max(speeds), 1.6, atol=1e-6)
    assert b.command(mavlink2.MAV_CMD_DO_CHANGE_SPEED, mavlink2.SPEED_TYPE_CLIMB_SPEED, 1.0) == \
        mavlink2.MAV_RESULT_DENIED
    assert b.command(mavlink2.MAV_CMD_DO_CHANGE_SPEED, 1, -1.0) == mavlink2.MAV_RESULT_FAILED
    b.link.gcs_send(set_target(1.0, 0.0))
    b.tick()
    # ArduPilot: velocity targets carry their own speed, a speed change is refused.
    assert b.command(mavlink2.MAV_CMD_DO_CHANGE_SPEED, 1, 1.0) == mavlink2.MAV_RESULT_FAILED


# ------------------------------------------------------------ failsafe
@pytest.mark.parametrize("action, mode", [(2, Mode.HOLD), (6, Mode.LOITER), (1, Mode.RTL)])
def test_gcs_failsafe_after_timeout_only_for_the_gcs_sysid(action: int, mode: Mode) -> None:
    p = ServerParams(fs_gcs_enable=1, fs_gcs_timeout_s=2.0, fs_action=action)
    b = Bench(params=p)
    b.guided_armed()
    b.run(5.0, each=lambda: heartbeat_from(b, GCS_SYSID) if b.k % 50 == 0 else None)
    t_last = b.now_s
    # Heartbeats from another system (an onboard computer) do not keep the failsafe off.
    b.run(3.4, each=lambda: heartbeat_from(b, 42) if b.k % 50 == 0 else None)
    assert b.server.mode == Mode.GUIDED                           # 2 s timeout + 1.5 s FS_TIMEOUT not yet over
    b.run(0.3)
    assert b.server.mode == mode and "GCS Failsafe" in b.link.texts()
    assert b.now_s - t_last < p.fs_gcs_timeout_s + p.fs_timeout_s + 0.4
    b.run(1.0)
    assert b.link.of_type("HEARTBEAT")[-1].system_status == mavlink2.MAV_STATE_CRITICAL
    heartbeat_from(b, GCS_SYSID)
    b.run(1.1)
    assert "GCS Failsafe Cleared" in b.link.texts() and b.server.mode == mode   # the mode is not switched back


def test_gcs_failsafe_off_by_default_and_never_before_the_gcs_is_heard() -> None:
    for p, beat in [(ServerParams(), True), (ServerParams(fs_gcs_enable=1, fs_gcs_timeout_s=2.0), False)]:
        b = Bench(params=p)
        b.guided_armed()
        if beat:
            heartbeat_from(b, GCS_SYSID)
        b.run(20.0)
        assert b.server.mode == Mode.GUIDED and not b.server.failsafe_triggered


# -------------------------------------------------------------- mission
def upload(b: Bench, points_ne: list[tuple[float, float]], command: int = mavlink2.MAV_CMD_NAV_WAYPOINT) -> Any:
    """The GCS side of a mission upload (home + points), answering each MISSION_REQUEST_INT; the MISSION_ACK."""
    items = [ORIGIN.to_global(0.0, 0.0)] + [ORIGIN.to_global(n, e) for n, e in points_ne]
    n_ack = len(b.link.of_type("MISSION_ACK"))
    b.link.gcs_send(mavlink2.MAVLink_mission_count_message(1, 1, len(items), 0))
    for _ in range(3 * len(items)):
        b.tick()
        if len(b.link.of_type("MISSION_ACK")) > n_ack:
            return b.link.of_type("MISSION_ACK")[-1]
        seq = b.link.of_type("MISSION_REQUEST_INT")[-1].seq
        lat, lon = items[seq]
        b.link.gcs_send(mavlink2.MAVLink_mission_item_int_message(
            1, 1, seq, mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command if seq else mavlink2.MAV_CMD_NAV_WAYPOINT,
            0, 1, 0, 0, 0, 0, round(lat * 1e7), round(lon * 1e7), 0.0, 0))
    raise AssertionError("no MISSION_ACK")


def test_mission_upload_download_and_auto() -> None:
    b = Bench()
    assert b.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1) == OK
    assert b.command(mavlink2.MAV_CMD_DO_SET_MODE, 1, Mode.AUTO) == mavlink2.MAV_RESULT_FAILED   # no mission
    assert "No mission, cannot enter AUTO" in b.link.texts()
    points = [(20.0, 0.0), (20.0, 20.0), (0.0, 20.0)]
    assert upload(b, points).type == mavlink2.MAV_MISSION_ACCEPTED
    b.link.gcs_send(mavlink2.MAVLink_mission_request_list_message(1, 1, 0))
    b.link.gcs_send(mavlink2.MAVLink_mission_request_int_message(1, 1, 2, 0))
    b.tick()
    assert b.link.of_type("MISSION_COUNT")[-1].count == 4                      # home + 3, as ArduPilot
    item = b.link.of_type("MISSION_ITEM_INT")[-1]
    lat, lon = ORIGIN.to_global(20.0, 20.0)
    assert (item.seq, item.x, item.y, item.command) == (2, round(lat * 1e7), round(lon * 1e7), 16)
    assert b.command(mavlink2.MAV_CMD_DO_SET_MODE, 1, Mode.AUTO) == OK
    visited: list[tuple[int, tuple[float, float]]] = []

    def watch() -> None:
        reached = b.link.of_type("MISSION_ITEM_REACHED")
        if reached and (not visited or visited[-1][0] != reached[-1].seq):
            visited.append((reached[-1].seq, xy(b)))
    b.run(120.0, each=watch)
    assert [seq for seq, _ in visited] == [1, 2, 3]
    for (_seq, (x, y)), (n, e) in zip(visited, points):
        assert math.hypot(x - n, y - e) <= ServerParams().wp_radius_m + 0.1
    assert "Mission Complete" in b.link.texts() and b.server.mode == Mode.AUTO
    assert b.state.speed_m_s < 0.01                                             # MIS_DONE_BEHAVE 0: stopped
    assert [m.seq for m in b.link.of_type("MISSION_CURRENT")][-1] == 3


def test_mission_refusals_keep_the_old_mission() -> None:
    b = Bench()
    assert upload(b, [(10.0, 0.0)]).type == mavlink2.MAV_MISSION_ACCEPTED
    assert upload(b, [(5.0, 5.0)], command=mavlink2.MAV_CMD_NAV_LOITER_UNLIM).type == \
        mavlink2.MAV_MISSION_UNSUPPORTED
    assert b.server.mission.count == 2
    b.link.gcs_send(mavlink2.MAVLink_mission_count_message(1, 1, 2, 0))
    b.tick()
    b.link.gcs_send(mavlink2.MAVLink_mission_item_message(1, 1, 0, 0, 16, 0, 1, 0, 0, 0, 0, math.nan, 0.0, 0.0, 0))
    b.tick()
    assert b.link.of_type("MISSION_ACK")[-1].type == mavlink2.MAV_MISSION_INVALID_PARAM5_X
    assert b.server.mission.count == 2 and b.server.stats.handler_errors == 0
    b.link.gcs_send(mavlink2.MAVLink_mission_request_list_message(1, 1, mavlink2.MAV_MISSION_TYPE_FENCE))
    b.link.gcs_send(mavlink2.MAVLink_mission_request_int_message(1, 1, 9, 0))
    b.tick()
    assert [a.type for a in b.link.of_type("MISSION_ACK")[-2:]] == [mavlink2.MAV_MISSION_UNSUPPORTED,
                                                                   mavlink2.MAV_MISSION_INVALID_SEQUENCE]
    b.link.gcs_send(mavlink2.MAVLink_mission_clear_all_message(1, 1, 0))
    b.tick()
    assert b.server.mission.count == 1 and b.link.of_type("MISSION_ACK")[-1].type == mavlink2.MAV_MISSION_ACCEPTED


# ------------------------------------------------- the failsafe decision
@pytest.mark.parametrize("fs, now, last_hb, enable, mode, expect", [
    (GcsFailsafe(), 10.0, None, 1, Mode.GUIDED, (GcsFailsafe(), "")),               # never heard: never
    (GcsFailsafe(), 10.0, 0.0, 0, Mode.GUIDED, (GcsFailsafe(), "")),                # disabled
    (GcsFailsafe(), 4.0, 0.0, 1, Mode.GUIDED, (GcsFailsafe(), "")),                 # within FS_GCS_TIMEOUT
    (GcsFailsafe(), 5.0, 0.0, 1, Mode.GUIDED, (GcsFailsafe(5.0), "")),              # lost, FS_TIMEOUT running
    (GcsFailsafe(5.0), 6.5, 0.0, 1, Mode.GUIDED, (GcsFailsafe(5.0), "")),
    (GcsFailsafe(5.0), 6.6, 0.0, 1, Mode.GUIDED, (GcsFailsafe(5.0, True), "triggered")),
    (GcsFailsafe(5.0), 6.6, 0.0, 1, Mode.HOLD, (GcsFailsafe(5.0), "")),             # not in HOLD or RTL
    (GcsFailsafe(5.0), 6.6, 0.0, 1, Mode.RTL, (GcsFailsafe(5.0), "")),
    (GcsFailsafe(5.0), 6.6, 0.0, 2, Mode.AUTO, (GcsFailsafe(5.0, True), "continue_auto")),
    (GcsFailsafe(5.0, True), 9.0, 0.0, 1, Mode.HOLD, (GcsFailsafe(5.0, True), "")),  # once
    (GcsFailsafe(5.0, True), 9.0, 8.5, 1, Mode.HOLD, (GcsFailsafe(), "cleared")),
])
def test_gcs_failsafe_step(fs: GcsFailsafe, now: float, last_hb: float | None, enable: int, mode: Mode,
                           expect: tuple[GcsFailsafe, str]) -> None:
    assert gcs_failsafe_step(fs, now, last_hb, enable, 5.0, 1.5, mode) == expect
