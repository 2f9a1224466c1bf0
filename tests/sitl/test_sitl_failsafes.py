"""SITL failsafes with the real processes: a killed ground station, a killed onboard process.

Simulated time runs SPEEDUP times faster than the wall clock in every process; the
bars are in simulated seconds.  Each test watches vessel links through a UDP tap
between the onboard process and its simulated autopilot.
"""
import os
import signal

import numpy as np

from tests.helpers.scenario import SC, write_scenario
from tests.helpers.sitl import (MODE_LOITER, assert_no_orphans, last_mode, moving, speed_at, start_tapped,
                                wait_exit, wait_sim, wait_sim_all, wait_until)


def test_ground_station_killed_then_restarted(tmp_path):
    path = write_scenario(tmp_path / "m.yaml", SC / "three_line.yaml", duration_s=150)
    run, taps = start_tapped(tmp_path, path)
    clock = taps[0]
    try:
        wait_until(lambda: all(moving(t) for t in taps), "the fleet to move", clock=clock, sim_s=90)
        wait_sim(clock, 50)                        # formed and cruising
        os.kill(run.gs.proc.pid, signal.SIGKILL)
        t_kill = [t.sim_s for t in taps]           # each vehicle's own clock
        wait_sim_all(taps, 6)
        for tap, t0 in zip(taps, t_kill, strict=True):
            # every command from 2 s after the kill is zero (once in LOITER, the failsafe mode, the onboard
            # stops sending) ...
            late = tap.messages("SET_POSITION_TARGET_LOCAL_NED", "up", since=t0 + 2.0)
            assert all(m.vx == 0.0 and m.yaw_rate == 0.0 for _, m in late), "commands not zero after 2 s"
            # ... and within those 2 s either a zero command went out or the vehicle was in LOITER
            early = tap.messages("SET_POSITION_TARGET_LOCAL_NED", "up", since=t0)
            holds = [t for t, m in tap.messages("HEARTBEAT", "down", since=t0)
                     if m.type == 11 and m.custom_mode == MODE_LOITER]
            zero_at = min([t for t, m in early if m.vx == 0.0] + holds)
            assert zero_at - t0 <= 2.0, f"zero after {zero_at - t0:.2f} s"
            print(f"figure: vessel command zero {zero_at - t0:.2f} s (sim) after the ground station died")
            assert last_mode(tap) == MODE_LOITER, "vehicle not in LOITER (the failsafe mode)"
        # restarted: the mission resumes and completes
        gs2 = run.start_gs("groundstation-restarted", resume=True)
        assert wait_exit(gs2.proc, "the resumed mission to end", clock=clock, sim_s=200) == 0
    finally:
        for t in taps:
            t.close()
        run.fleet.stop_all()
    assert_no_orphans(run.fleet.pids())
    m = run.metrics()
    assert m is not None and m["min_separation_m"] >= 2.5
    np.testing.assert_allclose(sorted(m["final_distances_m"].values()), [7.07, 7.07, 10.0], atol=0.2)


def test_onboard_killed_then_restarted(tmp_path):
    path = write_scenario(tmp_path / "m.yaml", SC / "three_line.yaml", duration_s=190)
    run, taps = start_tapped(tmp_path, path)
    victim = 1
    tap = taps[victim]
    try:
        wait_until(lambda: all(moving(t) for t in taps), "the fleet to move", clock=tap, sim_s=90)
        wait_sim(tap, 50)
        onboard = next(c for c in run.fleet.children if c.name == f"onboard-{victim}")
        os.kill(onboard.proc.pid, signal.SIGKILL)
        t_kill = tap.sim_s
        wait_sim(tap, 12)
        v_before = speed_at(tap, t_kill + 2.5)
        v_rest = speed_at(tap, t_kill + 12)
        print(f"figure: killed vessel speed {v_before:.2f} m/s at +2.5 s, {v_rest:.3f} m/s at +12 s (sim)")
        assert v_before > 0.5, "the autopilot stopped before its 3 s guided timeout"
        assert v_rest < 0.05, "the vessel did not come to rest"
        texts = [m.text for _, m in tap.messages("STATUSTEXT", "down", since=t_kill)]
        assert any("target not received" in str(t) for t in texts)
        run.start_onboard(victim, vehicle_port=tap.port, name=f"onboard-{victim}-restarted")
        wait_exit(run.gs.proc, "the mission to end", clock=tap, sim_s=220)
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
