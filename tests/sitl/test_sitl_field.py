"""SITL in a current: the ground station killed, every vessel holds station in LOITER.

The real processes (usv-gs run, usv-onboard, usv-sim) under a 0.4 m/s cross current.
Simulated time runs SPEEDUP times faster than the wall clock; bars in simulated seconds.
"""
import itertools
import math
import os
import signal
from pathlib import Path

import pytest
import yaml

from tests.helpers.scenario import SC
from tests.helpers.sitl import (MODE_LOITER, assert_no_orphans, gpi_positions, position_at, start_tapped,
                                wait_sim_all, wait_until)


def _mission(tmp_path: Path, model: str) -> Path:
    doc = yaml.safe_load((SC / "three_line.yaml").read_text())
    doc["duration_s"] = 400
    hull = doc.setdefault("params", {}).setdefault("hull", {})
    hull.update({"model": model, "current_north_m_s": 0.0, "current_east_m_s": 0.4})
    path = tmp_path / "current.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


@pytest.mark.parametrize("model", ["unicycle", "otter"])
def test_ground_station_killed_in_a_current_every_vessel_loiters(tmp_path, model):
    run, taps = start_tapped(tmp_path, _mission(tmp_path, model))
    origin = run.sc.origin
    try:
        wait_until(lambda: all(tap.messages("SET_POSITION_TARGET_LOCAL_NED", "up") for tap in taps),
                   "the fleet to be commanded", clock=taps[0], sim_s=90)
        wait_sim_all(taps, 70)                            # formed and cruising across the current
        os.kill(run.gs.proc.pid, signal.SIGKILL)
        kill_s = [t.sim_s for t in taps]                  # each vehicle's own clock
        wait_sim_all(taps, 62.5)
        end_s = [t.sim_s for t in taps]
        held = []
        for i, tap in enumerate(taps):
            t_kill, t_end = kill_s[i], end_s[i]
            # in LOITER from the autopilot's accepting ACK of the mode change (its heartbeat says so
            # up to 1 s later), and still in LOITER at the end
            acks = [t for t, m in tap.messages("COMMAND_ACK", "down", since=t_kill)
                    if m.command == 176 and m.result == 0]
            hbs = [(t, m.custom_mode) for t, m in tap.messages("HEARTBEAT", "down", since=t_kill) if m.type == 11]
            loiter = sorted(acks + [t for t, mode in hbs if mode == MODE_LOITER])
            assert loiter and hbs and hbs[-1][1] == MODE_LOITER, f"vessel {i} not in LOITER"
            dt = loiter[0] - t_kill
            print(f"figure: {model} vessel {i} in LOITER {dt:.2f} s (sim) after the ground station died")
            assert dt <= 2.0
            rows = gpi_positions(tap, origin, since=t_kill)
            x0, y0 = position_at(rows, loiter[0] + 0.5)
            x1, y1 = position_at(rows, t_end)
            off = math.hypot(x1 - x0, y1 - y0)
            print(f"figure: {model} vessel {i} {off:.2f} m from where it was held after "
                  f"{t_end - loiter[0]:.0f} s (sim)")
            assert off <= 3.0
            # on the wall clock from here: the vehicles' simulated clocks started at different moments
            held.append(gpi_positions(tap, origin, since=t_kill, wall=True))
        # no two closer than 2.5 m while held (GNSS samples at 20 Hz, compared at each of vessel 0's)
        closest = math.inf
        for t, _x, _y in held[0]:
            pts = [position_at(r, t) for r in held]
            for (xa, ya), (xb, yb) in itertools.combinations(pts, 2):
                if math.isfinite(xa) and math.isfinite(xb):
                    closest = min(closest, math.hypot(xa - xb, ya - yb))
        print(f"figure: {model} closest pair while held {closest:.2f} m")
        assert closest >= 2.5
    finally:
        for t in taps:
            t.close()
        run.fleet.stop_all()
    assert_no_orphans(run.fleet.pids())
