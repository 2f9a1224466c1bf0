"""SITL failsafes with the real processes: a killed ground station, a killed onboard process.

Simulated time runs SPEEDUP times faster than the wall clock in every process; the
bars are in simulated seconds.  Each test watches vessel links through a UDP tap
between the onboard process and its simulated autopilot.
"""
import math
import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from sitl.launcher import SitlRun
from tests.sitl_helpers import UdpTap, assert_no_orphans

SC = Path(__file__).parent.parent / "config" / "scenarios"
SPEEDUP = 5.0
pytestmark = pytest.mark.sitl


def wall(sim_s: float) -> float:
    return sim_s / SPEEDUP


def start_tapped(tmp_path: Path, scenario: Path) -> tuple[SitlRun, list[UdpTap]]:
    run = SitlRun(str(scenario), SPEEDUP, None, None, tmp_path / "run")
    run.start_gs()
    taps = []
    for i in range(run.sc.vessels):
        tap = UdpTap(run.start_sim(i))
        taps.append(tap)
        run.start_onboard(i, vehicle_port=tap.port)
    return run, taps


def wait_until(pred, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if pred():
            return
        time.sleep(0.02)
    raise AssertionError(f"timed out waiting for {what}")


def moving(tap: UdpTap) -> bool:
    cmds = tap.messages("SET_POSITION_TARGET_LOCAL_NED", "up")
    return bool(cmds) and cmds[-1][1].vx > 0.5


def last_mode(tap: UdpTap) -> int | None:
    hb = [m for _, m in tap.messages("HEARTBEAT", "down") if m.type == 11]
    return hb[-1].custom_mode if hb else None


def speed_at(tap: UdpTap, t: float) -> float:
    rows = [(tt, math.hypot(m.vx, m.vy) * 0.01) for tt, m in tap.messages("GLOBAL_POSITION_INT", "down")]
    before = [v for tt, v in rows if tt <= t]
    return before[-1] if before else math.nan


def test_ground_station_killed_then_restarted(tmp_path):
    path = tmp_path / "m.yaml"
    path.write_text((SC / "three_line.yaml").read_text().replace("duration_s: 200", "duration_s: 150"))
    run, taps = start_tapped(tmp_path, path)
    try:
        wait_until(lambda: all(moving(t) for t in taps), wall(90), "the fleet to move")
        time.sleep(wall(50))                       # formed and cruising
        os.kill(run.gs.proc.pid, signal.SIGKILL)
        t_kill = time.monotonic()
        time.sleep(wall(6))
        for tap in taps:
            # every command from 2 s after the kill is zero (once in LOITER, the failsafe mode, the onboard stops sending) ...
            late = tap.messages("SET_POSITION_TARGET_LOCAL_NED", "up", since=t_kill + wall(2.0))
            assert all(m.vx == 0.0 and m.yaw_rate == 0.0 for _, m in late), "commands not zero after 2 s"
            # ... and within those 2 s either a zero command went out or the vehicle was in LOITER
            early = tap.messages("SET_POSITION_TARGET_LOCAL_NED", "up", since=t_kill)
            holds = [t for t, m in tap.messages("HEARTBEAT", "down", since=t_kill) if m.type == 11 and m.custom_mode == 5]
            zero_at = min([t for t, m in early if m.vx == 0.0] + holds)
            assert zero_at - t_kill <= wall(2.0), f"zero after {(zero_at - t_kill) * SPEEDUP:.2f} s"
            print(f"figure: vessel command zero {(zero_at - t_kill) * SPEEDUP:.2f} s (sim) after the ground station died")
            assert last_mode(tap) == 5, "vehicle not in LOITER (the failsafe mode)"
        # restarted: the mission resumes and completes
        gs2 = run.start_gs("groundstation-restarted", resume=True)
        wait_until(lambda: gs2.proc.poll() is not None, wall(200), "the resumed mission to end")
        assert gs2.proc.returncode == 0
    finally:
        for t in taps:
            t.close()
        run.fleet.stop_all()
    assert_no_orphans(run.fleet.pids())
    m = run.metrics()
    assert m is not None and m["min_separation_m"] >= 2.5
    np.testing.assert_allclose(sorted(m["final_distances_m"].values()), [7.07, 7.07, 10.0], atol=0.2)


def test_onboard_killed_then_restarted(tmp_path):
    path = tmp_path / "m.yaml"
    path.write_text((SC / "three_line.yaml").read_text().replace("duration_s: 200", "duration_s: 190"))
    run, taps = start_tapped(tmp_path, path)
    victim = 1
    try:
        wait_until(lambda: all(moving(t) for t in taps), wall(90), "the fleet to move")
        time.sleep(wall(50))
        onboard = next(c for c in run.fleet.children if c.name == f"onboard-{victim}")
        os.kill(onboard.proc.pid, signal.SIGKILL)
        t_kill = time.monotonic()
        time.sleep(wall(12))
        tap = taps[victim]
        v_before = speed_at(tap, t_kill + wall(2.5))
        v_rest = speed_at(tap, t_kill + wall(12))
        print(f"figure: killed vessel speed {v_before:.2f} m/s at +2.5 s, {v_rest:.3f} m/s at +12 s (sim)")
        assert v_before > 0.5, "the autopilot stopped before its 3 s guided timeout"
        assert v_rest < 0.05, "the vessel did not come to rest"
        texts = [m.text for _, m in tap.messages("STATUSTEXT", "down", since=t_kill)]
        assert any("target not received" in str(t) for t in texts)
        run.start_onboard(victim, vehicle_port=tap.port, name=f"onboard-{victim}-restarted")
        wait_until(lambda: run.gs.proc.poll() is not None, wall(220), "the mission to end")
    finally:
        for t in taps:
            t.close()
        run.fleet.stop_all()
    assert_no_orphans(run.fleet.pids())
    log = (run.run_dir / "groundstation.log").read_text()
    assert f"vessel {victim} lost" in log and f"vessel {victim} found again" in log
    m = run.metrics()
    assert m is not None and m["min_separation_m"] >= 2.5
    # rejoined: at the end every pair is back within 0.2 m of its design distance
    np.testing.assert_allclose(sorted(m["final_distances_m"].values()), [7.0711, 7.0711, 10.0], atol=0.2)
