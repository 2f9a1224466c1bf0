"""Issue 6 with the real processes: lossy links, an attacker against a signed fleet, bad config."""
import os
import subprocess
import sys
import threading
import time

import pytest

from sitl.launcher import SitlRun
from tests.helpers.faultrelay import FaultRelay
from tests.helpers.scenario import SC, scenario_with
from tests.helpers.sitl import SPEEDUP, UdpTap, assert_no_orphans, wait_exit
from usv_common.mavlink.codec import FleetCodec
from usv_common.mavlink.signing import enable_signing
from usv_common.messages import MissionState, StructureBroadcast, VesselState
from usv_common.virtual_structure import StructureFrame


def run_to_end(run: SitlRun, sim_s: float) -> None:
    """Until the ground station ends the mission of sim_s simulated seconds (no vehicle clock at hand here:
    the wait is for the exit, under a wall-clock guard for that long a mission)."""
    assert wait_exit(run.gs.proc, "the mission to end", sim_s=sim_s, speedup=run.speedup) == 0, \
        "the mission did not complete"


def test_lossy_fleet_links_still_meet_the_bars(tmp_path):
    run = SitlRun(str(SC / "obstacle_avoidance.yaml"), SPEEDUP, None, None, tmp_path / "run")
    relays = []
    try:
        run.start_gs()
        for i in range(run.sc.vessels):
            run.start_sim(i)
            # 20 % loss, 0-200 ms delay (simulated time), 5 % duplicates, 5 % reordering, both directions
            relay = FaultRelay(target=("127.0.0.1", run.gs_port), drop=0.2, delay_s=(0.0, 0.2 / SPEEDUP),
                               duplicate=0.05, reorder=0.05, seed=i)
            relays.append(relay)
            run.start_onboard(i, fleet_port=relay.port)
        run_to_end(run, 150)
    finally:
        for r in relays:
            r.close()
        run.fleet.stop_all()
    assert_no_orphans(run.fleet.pids())
    m = run.metrics()
    dropped = sum(r.counters.up.dropped + r.counters.down.dropped for r in relays)
    print(f"figure: lossy run dropped {dropped} datagrams; formation error max {m['formation_error_m']['max']}, "
          f"near obstacles {m['avoidance_formation_error_m']}, clearance {m['min_obstacle_clearance_m']:.2f}, "
          f"separation {m['min_separation_m']:.2f}")
    assert dropped > 100
    assert m["reached_goal"] and m["min_obstacle_clearance_m"] >= 1.0 and m["min_separation_m"] >= 2.5


def test_attacker_gets_nothing_accepted_by_a_signed_fleet(tmp_path):
    run = SitlRun(str(SC / "obstacle_avoidance.yaml"), SPEEDUP, None, None, tmp_path / "run")
    assert run.key_file is not None
    taps = []
    stop = threading.Event()
    sent = {"n": 0, "gs": 0}
    try:
        run.start_gs()
        for i in range(run.sc.vessels):
            run.start_sim(i)
            tap = UdpTap(run.gs_port)   # the attacker "captures" vessel i's fleet traffic here
            taps.append(tap)
            run.start_onboard(i, fleet_port=tap.port)

        def attack() -> None:
            import socket
            forger = FleetCodec(250, 190)            # claims to be the ground station, has no key
            impostor = FleetCodec(2, 191)            # claims to be vessel 1, signs with a key of its own
            enable_signing(impostor.mav, bytes(range(1, 33)), 0)
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            frame = StructureFrame(0, 0, 0, 0, 0, 0, 0, 0, 0, 1.0, 0)
            k = 0
            while not stop.is_set():
                k += 1
                abort = forger.pack(forger.structure(StructureBroadcast(1e6 + k, MissionState.ABORTED, 0, frame)))
                fake = impostor.pack(impostor.state(VesselState(1e6 + k, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)))
                targets = [("127.0.0.1", run.gs_port)] + [t.client for t in taps if t.client]
                for addr in targets:
                    s.sendto(abort, addr)
                    s.sendto(fake, addr)
                    sent["n"] += 2
                    sent["gs"] += 2 if addr[1] == run.gs_port else 0
                # replays of genuine signed packets captured on the vessels' links
                for t in taps:
                    for e in list(t.events)[-5:]:
                        data = bytes(e.msg.get_msgbuf())
                        up = e.direction == "up"
                        s.sendto(data, ("127.0.0.1", run.gs_port) if up else t.client or ("127.0.0.1", 9))
                        sent["n"] += 1
                        sent["gs"] += 1 if up else 0
                time.sleep(0.02)
            s.close()

        attacker = threading.Thread(target=attack, daemon=True)
        attacker.start()
        run_to_end(run, 150)
    finally:
        stop.set()
        for t in taps:
            t.close()
        run.fleet.stop_all()
    assert_no_orphans(run.fleet.pids())
    def counter(name: str, key: str) -> int:
        text = (run.run_dir / name).read_text().splitlines()
        fields = next(line for line in text if line.startswith(("usv-gs result", "usv-onboard vessel"))).split()
        return int(fields[fields.index(key) + 1])
    gs_rej = counter("groundstation.out", "signing_rejected")
    ob_rej = [counter(f"onboard-{i}.out", "signing_rejected") for i in range(run.sc.vessels)]
    speeds = [float((run.run_dir / f"onboard-{i}.out").read_text().split("max_cmd_speed ")[1].split()[0])
              for i in range(run.sc.vessels)]
    print(f"figure: attacker sent {sent['n']} packets; rejected by signature: ground station {gs_rej}, "
          f"onboard {ob_rej} (total {gs_rej + sum(ob_rej)}); max commanded speed {max(speeds):.2f} m/s")
    # an onboard's fleet socket is connected to its ground station: the kernel drops what the attacker sends
    # it from another address, uncounted; what reaches a signature check is what went to the ground station
    assert gs_rej + sum(ob_rej) >= 0.95 * sent["gs"]
    assert max(speeds) <= 2.0
    m = run.metrics()
    assert m["reached_goal"] and m["min_obstacle_clearance_m"] >= 1.0 and m["min_separation_m"] >= 2.5


BAD = {   # case: (edits of three_line.yaml, what the refusal says)
    "yaml_syntax": (None, "YAML syntax error"),
    "unknown_key": ({"add": {"colour": "red"}}, "unknown key"),
    "wrong_type": ({"duration_s": "soon"}, "duration_s: expected a number in [0.1, 1000000.0], got 'soon'"),
    "out_of_range": ({"remove": ["params"], "add": {"params": {"leader": {"c1": 99}}}}, "out of range"),
    "eq11": ({"remove": ["params"], "add": {"params": {"leader": {"r0_m": 8}}}}, "eq. 11"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_config_exits_2_and_starts_nothing(tmp_path, case):
    edits, words = BAD[case]
    source = SC / "three_line.yaml"
    if edits is None:   # not YAML at all: a broken line before the file
        text = "formation: [unclosed\n" + source.read_text()
    else:
        text = scenario_with(source, **edits)
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    out = subprocess.run([sys.executable, "-m", "sitl.launcher", str(p), "--run-dir", str(tmp_path / "run")],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2, out.stdout + out.stderr
    assert words in out.stderr
    assert not (tmp_path / "run").exists(), "something was started"


@pytest.mark.parametrize("case", ["missing", "world_readable"])
def test_bad_key_file_exits_2_and_starts_nothing(tmp_path, case):
    key = tmp_path / "fleet.key"
    if case == "world_readable":
        key.write_text("ab" * 32 + "\n")
        os.chmod(key, 0o644)
    out = subprocess.run([sys.executable, "-m", "sitl.launcher", str(SC / "three_line.yaml"), "--key", str(key),
                          "--run-dir", str(tmp_path / "run")], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2, out.stdout + out.stderr
    assert "key" in out.stderr
    assert not (tmp_path / "run").exists()
