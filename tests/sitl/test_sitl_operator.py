"""Issue 5: an operator steers a running mission from another process (usv-gs CLI)."""
import json
import os

import pytest

from tests.helpers.scenario import SC, scenario_with
from tests.helpers.sitl import (MODE_LOITER, assert_no_orphans, gs_cli, moving, start_tapped, wait_sim, wait_sim_all,
                                wait_until)


def pair_errors(status_json: str) -> float:
    rows = json.loads(status_json)["vessels"]
    return max(r["neighbour_error_m"] for r in rows)


def test_no_ground_station_exits_3_quickly(tmp_path, monkeypatch):
    env = dict(os.environ, XDG_RUNTIME_DIR=str(tmp_path))
    code, out, took = gs_cli("status", env=env)
    assert code == 3 and took < 3.0 + 2.0 and "no ground station" in out


def test_operator_commands_on_a_running_mission(tmp_path):
    # no schedule: the operator changes the formation
    path = tmp_path / "m.yaml"
    path.write_text(scenario_with(SC / "shape_change.yaml", duration_s=400, remove=["schedule"]))
    run, taps = start_tapped(tmp_path, path)
    name = run.gs_name
    clock = taps[0]
    try:
        wait_until(lambda: all(moving(t) for t in taps), "the fleet to move", clock=clock, sim_s=90)
        wait_sim(clock, 60)
        code, out, _ = gs_cli("status", "--gs", name, "--json")
        assert code == 0, out
        assert len(json.loads(out)["vessels"]) == 3
        code, out, _ = gs_cli("scale", "0.8", "--gs", name)
        assert code == 0 and "accepted" in out, out
        wait_sim(clock, 50)
        code, out, _ = gs_cli("status", "--gs", name, "--json")
        assert json.loads(out)["mission"]["scale"] == pytest.approx(0.8, abs=1e-3)
        err = pair_errors(out)
        print(f"figure: worst neighbour error 50 s after scale 0.8: {err:.3f} m")
        assert err < 0.1
        for bad in (("shape", "circle"), ("scale", "0.2")):
            code, out, _ = gs_cli(*bad, "--gs", name)
            assert code == 1 and "refused" in out, out
        code, out, _ = gs_cli("shape", "line", "--gs", name)
        assert code == 0, out
        wait_sim(clock, 40)
        code, out, _ = gs_cli("hold", "--gs", name)
        t_hold = [t.sim_s for t in taps]              # each vehicle's own clock, once the hold was accepted
        assert code == 0, out
        wait_sim_all(taps, 8)
        for tap, t0 in zip(taps, t_hold, strict=True):
            late = tap.messages("SET_POSITION_TARGET_LOCAL_NED", "up", since=t0 + 1.0)
            assert all(m.vx == 0.0 for _, m in late), "a vessel still commanded to move 1 s after hold"
            hb = [m for _, m in tap.messages("HEARTBEAT", "down", since=t0) if m.type == 11]
            assert hb and hb[-1].custom_mode == MODE_LOITER, "vehicle not in LOITER (the failsafe mode)"
        code, out, _ = gs_cli("resume", "--gs", name)
        assert code == 0, out
        wait_until(lambda: all(moving(t) for t in taps), "the fleet to move again", clock=clock, sim_s=30)
        code, out, _ = gs_cli("abort", "--gs", name)
        assert code == 0, out
        t_abort = [t.sim_s for t in taps]
        wait_sim_all(taps, 8)
        for tap, t0 in zip(taps, t_abort, strict=True):
            hb = [m for _, m in tap.messages("HEARTBEAT", "down", since=t0) if m.type == 11]
            assert hb and hb[-1].custom_mode == MODE_LOITER
        code, out, _ = gs_cli("resume", "--gs", name)
        assert code != 0
    finally:
        for t in taps:
            t.close()
        run.fleet.stop_all()
    assert_no_orphans(run.fleet.pids())
