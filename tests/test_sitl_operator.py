"""Issue 5: an operator steers a running mission from another process (usv-gs CLI)."""
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tests.sitl_helpers import UdpTap, assert_no_orphans
from tests.test_sitl_failsafes import SPEEDUP, moving, start_tapped, wait_until, wall

SC = Path(__file__).parent.parent / "config" / "scenarios"
pytestmark = pytest.mark.sitl


def gs_cli(*args: str, timeout: float = 20.0, env: dict | None = None) -> tuple[int, str, float]:
    t0 = time.monotonic()
    p = subprocess.run([sys.executable, "-m", "usv_cli.main", *args], capture_output=True, text=True,
                       timeout=timeout, env=env)
    return p.returncode, p.stdout + p.stderr, time.monotonic() - t0


def pair_errors(status_json: str) -> float:
    rows = json.loads(status_json)["vessels"]
    return max(r["neighbour_error_m"] for r in rows)


def test_no_ground_station_exits_3_quickly(tmp_path, monkeypatch):
    import os
    env = dict(os.environ, XDG_RUNTIME_DIR=str(tmp_path))
    code, out, took = gs_cli("status", env=env)
    assert code == 3 and took < 3.0 + 2.0 and "no ground station" in out


def test_operator_commands_on_a_running_mission(tmp_path):
    text = (SC / "shape_change.yaml").read_text().replace("duration_s: 420", "duration_s: 400")
    text = text[:text.index("schedule:")]
    path = tmp_path / "m.yaml"
    path.write_text(text)
    run, taps = start_tapped(tmp_path, path)
    name = run.gs_name
    try:
        wait_until(lambda: all(moving(t) for t in taps), wall(90), "the fleet to move")
        time.sleep(wall(60))
        code, out, _ = gs_cli("status", "--gs", name, "--json")
        assert code == 0, out
        assert len(json.loads(out)["vessels"]) == 3
        code, out, _ = gs_cli("scale", "0.8", "--gs", name)
        assert code == 0 and "accepted" in out, out
        time.sleep(wall(50))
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
        time.sleep(wall(40))
        code, out, _ = gs_cli("hold", "--gs", name)
        t_hold = time.monotonic()
        assert code == 0, out
        time.sleep(wall(8))
        for tap in taps:
            late = tap.messages("SET_POSITION_TARGET_LOCAL_NED", "up", since=t_hold + wall(1.0))
            assert all(m.vx == 0.0 for _, m in late), "a vessel still commanded to move 1 s after hold"
            hb = [m for _, m in tap.messages("HEARTBEAT", "down", since=t_hold) if m.type == 11]
            assert hb and hb[-1].custom_mode == 5, "vehicle not in LOITER (the failsafe mode)"
        code, out, _ = gs_cli("resume", "--gs", name)
        assert code == 0, out
        wait_until(lambda: all(moving(t) for t in taps), wall(30), "the fleet to move again")
        code, out, _ = gs_cli("abort", "--gs", name)
        assert code == 0, out
        t_abort = time.monotonic()
        time.sleep(wall(8))
        for tap in taps:
            hb = [m for _, m in tap.messages("HEARTBEAT", "down", since=t_abort) if m.type == 11]
            assert hb and hb[-1].custom_mode == 5
        code, out, _ = gs_cli("resume", "--gs", name)
        assert code != 0
    finally:
        for t in taps:
            t.close()
        run.fleet.stop_all()
    assert_no_orphans(run.fleet.pids())
