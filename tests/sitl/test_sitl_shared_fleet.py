"""Issue 12, item 1 with the real processes: a signed mission over IP multicast, as on an IP mesh radio.

usv-gs run and one usv-onboard per vessel all open ``mcast:GROUP:PORT:127.0.0.1``
(the group joined on loopback; one datagram reaches every process, each drops
its own echo); the autopilots are usv-sim on UDP as in every SITL run.  The
ground station sends each packet once and forwards nothing; the vessels hear
each other's states directly, and the mission meets its bars.  The port is the
OS's choice, held by the test for the run; every wait is bounded.
"""
from __future__ import annotations

import random
import re
import socket
import sys
import time
from pathlib import Path

import pytest
import yaml

from sitl.launcher import SitlRun
from tests.helpers.sitl import assert_no_orphans

SC = Path(__file__).resolve().parents[2] / "config" / "scenarios"
SPEEDUP = 5.0
pytestmark = pytest.mark.sitl
_CONTROL = re.compile(r"^usv-gs control (\S+) udpin:127\.0\.0\.1:(\d+)")


def fields(line: str) -> dict[str, str]:
    """The ``key value`` pairs of a result line after its prefix."""
    words = line.split()
    return {words[k]: words[k + 1] for k in range(0, len(words) - 1)}


def test_signed_mission_over_multicast_without_forwarding(tmp_path: Path) -> None:
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)   # holds the OS's port for the run
    probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
    probe.bind(("", 0))
    port = probe.getsockname()[1]
    rng = random.Random(port)
    fleet_link = f"mcast:239.255.{rng.randrange(1, 255)}.{rng.randrange(1, 255)}:{port}:127.0.0.1"
    run = SitlRun(str(SC / "obstacle_avoidance.yaml"), SPEEDUP, None, None, tmp_path / "run", gcs="none")
    assert run.key_file is not None
    try:
        gs = run.fleet.start("groundstation", [
            sys.executable, "-m", "usv_cli.main", "run", run.scenario_path, "--fleet", fleet_link,
            "--speedup", str(SPEEDUP), "--run-dir", str(run.run_dir), "--gcs", "none", "--key", str(run.key_file)])
        run.gs = gs
        gs.wait_line(_CONTROL, 30.0)
        for i in range(run.sc.vessels):
            sim_port = run.start_sim(i)
            doc = run.sc.onboard_document(i, f"udpout:127.0.0.1:{sim_port}", fleet_link, str(run.key_file))
            cfg = run.run_dir / f"onboard-{i}.yaml"
            cfg.write_text(yaml.safe_dump(doc, sort_keys=False))
            run.fleet.start(f"onboard-{i}", [sys.executable, "-m", "onboard.cli", str(cfg), "--speedup",
                                             str(SPEEDUP), "--log-dir", str(run.run_dir), "-q"])
        deadline = time.monotonic() + run.sc.duration_s / SPEEDUP + 90.0
        while time.monotonic() < deadline and gs.proc.poll() is None:
            time.sleep(0.2)
        assert gs.proc.poll() == 0, (gs.err_path.read_text(errors="replace")[-2000:])
    finally:
        run.fleet.stop_all()
        probe.close()
    assert_no_orphans(run.fleet.pids())
    gs_out = (run.run_dir / "groundstation.out").read_text().splitlines()
    result = fields(next(x for x in gs_out if x.startswith("usv-gs result")))
    assert result["result"] == "completed"
    assert result["fleet_shared"] == "1" and result["forwarded_bytes"] == "0"
    assert result["signing_rejected"] == "0"
    vessels = []
    for i in range(run.sc.vessels):
        out = (run.run_dir / f"onboard-{i}.out").read_text().splitlines()
        vessels.append(fields(next(x for x in out if x.startswith("usv-onboard vessel"))))
    assert all(v["fleet_shared"] == "1" and v["signing_rejected"] == "0" and v["inbox_rejected"] == "0"
               for v in vessels), vessels
    m = run.metrics()
    assert m is not None, run.metrics_error
    print(f"figure: multicast SITL run: broadcasts {result['broadcasts']} ({result['broadcast_bytes']} bytes, "
          f"once each), formation error max {m['formation_error_m']['max']:.3f} m, separation "
          f"{m['min_separation_m']:.2f} m, clearance {m['min_obstacle_clearance_m']:.2f} m")
    # the vessels kept clear of each other on states they heard directly: none was forwarded
    assert m["reached_goal"] and m["min_separation_m"] >= 2.5 and m["min_obstacle_clearance_m"] >= 1.0
