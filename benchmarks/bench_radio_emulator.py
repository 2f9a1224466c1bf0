"""The radio emulator against its own prediction: fleet-shaped traffic through `python -m sitl.radio`.

Run: .venv/bin/python benchmarks/bench_radio_emulator.py [--quick] [--speedup S] [--sim-s T]

For each case (preset, fleet size) the emulator is started as in `usv-sitl --radio`
(a node for the ground station and one per vessel) and every node's pty (or UDP
port, for mesh) is driven by this script with the fleet's periodic traffic at
the code's default rates, signed: the ground station's USV_STRUCTURE at 10 Hz
and a HEARTBEAT at 1 Hz; per vessel USV_STATE at 2 Hz and HEARTBEAT at 1 Hz
(no GCS relay, no announcements: the steady state of a direct-topology
mission).  The packets are the fleet codec's real encodings, so their sizes are
the real ones.  Each node starts at a random phase (seeded).

Printed per case: the prediction (usv_common.radio_model.predict_utilisation
over the same flows), the emulator's measured utilisation (radio.json: busy air
seconds = utilisation x interval_s, divided by the simulated seconds the
traffic ran, so the idle tail before the emulator is stopped does not dilute
it; the emulator's own 10 s windows are printed beside), their relative difference,
frames, drops, the largest queue high-water mark, and the emulator's CPU
(user + system, percent of one core over the wall time of the case).  The traffic here is
synthetic; the figure for the real processes comes from a SITL run's
radio.json.  In overload (prediction > 1) the queues fill and drop, and what
is queued at the end still goes on the air after the traffic stops, so
"measured" can read above 1 there; the windows show the saturation.
"""
from __future__ import annotations

import argparse
import heapq
import json
import os
import random
import select
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from usv_common.mavlink.codec import FleetCodec  # noqa: E402
from usv_common.messages import MissionState, StructureBroadcast, VesselState  # noqa: E402
from usv_common.radio_model import PRESETS, Flow, predict_utilisation  # noqa: E402
from usv_common.virtual_structure import StructureFrame  # noqa: E402

GS_SYSID, GS_COMPID, ONBOARD_COMPID = 255, 190, 191
STRUCTURE_HZ, GS_HEARTBEAT_HZ, STATE_HZ, HEARTBEAT_HZ = 10.0, 1.0, 2.0, 1.0


def signed_codec(sysid: int, compid: int) -> FleetCodec:
    c = FleetCodec(sysid, compid)
    c.mav.signing.secret_key = bytes(range(32))
    c.mav.signing.link_id = 1
    c.mav.signing.timestamp = 1
    c.mav.signing.sign_outgoing = True
    return c


def fleet_traffic(n: int) -> dict[str, list[tuple[float, bytes]]]:
    """node -> [(rate_hz, one encoded packet)] for a ground station and n vessels."""
    gs = signed_codec(GS_SYSID, GS_COMPID)
    frame = StructureFrame(123.456, -78.9, 0.71, 0.69, 0.01, -0.02, 0.785, 0.012, -0.001, 1.0, 0.0, 0.0)
    traffic = {"groundstation": [
        (STRUCTURE_HZ, gs.pack(gs.structure(StructureBroadcast(321.5, MissionState.RUNNING, 3, frame)))),
        (GS_HEARTBEAT_HZ, gs.pack(gs.mod.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)))]}
    for i in range(n):
        v = signed_codec(i + 1, ONBOARD_COMPID)
        x, y = 123.4 + 6.0 * i, -78.9
        vs = VesselState(321.45, i, i, x + 0.03, y - 0.02, 0.71, 0.69, x, y, 0.79, 0.99, 0, 3, x + 0.01, y, 1.0, 0.01)
        traffic[f"onboard-{i}"] = [(STATE_HZ, v.pack(v.state(vs))),
                                   (HEARTBEAT_HZ, v.pack(v.mod.MAVLink_heartbeat_message(11, 8, 0, 15, 4, 3)))]
    return traffic


def run_case(preset: str, n: int, speedup: float, sim_s: float, seed: int) -> dict[str, Any]:
    traffic = fleet_traffic(n)
    with tempfile.TemporaryDirectory(prefix="bench-radio-") as tmp:
        argv = [sys.executable, "-m", "sitl.radio", "--preset", preset, "--speedup", str(speedup), "--run-dir", tmp]
        for node in traffic:
            argv += ["--node", node]
        proc = subprocess.Popen(argv, stdout=subprocess.PIPE, text=True, env=dict(os.environ, PYTHONPATH=str(ROOT)))
        assert proc.stdout is not None
        conns: dict[str, str] = {}
        for line in proc.stdout:
            words = line.split()
            if words[1] == "ready":
                break
            conns[words[2]] = words[3]
        fds: dict[str, int] = {}
        socks: dict[str, tuple[socket.socket, tuple[str, int]]] = {}
        for node, conn in conns.items():
            mode, a, b = conn.split(":")
            if mode == "serial":
                fds[node] = os.open(a, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
            else:
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                s.bind(("127.0.0.1", 0))
                s.setblocking(False)
                socks[node] = (s, (a, int(b)))
                fds[node] = s.fileno()
        rng = random.Random(seed)
        t0 = time.monotonic() + 0.2
        due: list[tuple[float, int, str, float, bytes]] = []
        k = 0
        for node, flows in traffic.items():
            for rate, pkt in flows:
                k += 1
                heapq.heappush(due, (t0 + rng.uniform(0, 1.0 / rate) / speedup, k, node, rate, pkt))
        end = t0 + sim_s / speedup
        received = 0
        while True:
            now = time.monotonic()
            while due and due[0][0] <= now:
                t, kk, node, rate, pkt = heapq.heappop(due)
                if node in socks:
                    s, target = socks[node]
                    s.sendto(pkt, target)
                else:
                    os.write(fds[node], pkt)
                if t + 1.0 / rate / speedup < end:
                    heapq.heappush(due, (t + 1.0 / rate / speedup, kk, node, rate, pkt))
            if not due and now > end + 0.5:
                break
            wait = max(0.0, min(0.05, (due[0][0] if due else end + 0.5) - now))
            ready, _, _ = select.select(list(fds.values()), [], [], wait)
            for fd in ready:
                try:
                    received += len(os.read(fd, 65536))
                except (BlockingIOError, OSError):
                    pass
        proc.terminate()
        _, status, usage = os.wait4(proc.pid, 0)     # the emulator's own CPU time
        proc.returncode = os.waitstatus_to_exitcode(status)
        proc.stdout.close()
        for node, fd in fds.items():
            if node in socks:
                socks[node][0].close()
            else:
                os.close(fd)
        rep = json.loads(Path(tmp, "radio.json").read_text())
    flows_: list[Flow] = [Flow(node, len(pkt), rate) for node, fl in traffic.items() for rate, pkt in fl]
    predicted = predict_utilisation(PRESETS[preset], flows_)
    windows = rep["utilisation_windows"]
    busy_s = rep["utilisation"] * rep["interval_s"]
    return {"preset": preset, "vessels": n, "predicted": predicted, "measured": busy_s / sim_s,
            "measured_windows": windows, "frames": rep["frames"], "dropped": rep["dropped_frames"],
            "hwm_b": max(x["queue_hwm_b"] for x in rep["nodes"]), "interval_s": rep["interval_s"],
            "bytes_received": received, "cpu_s": usage.ru_utime + usage.ru_stime}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="two cases, 20 simulated seconds")
    ap.add_argument("--speedup", type=float, default=2.0)
    ap.add_argument("--sim-s", type=float, default=40.0, help="simulated seconds of traffic per case")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    cases = [("sik57", 3), ("sik57", 12)] if args.quick else \
        [("sik57", 3), ("sik57", 12), ("sik57", 16), ("sik57", 30), ("sik250", 12), ("sik250", 24), ("mesh", 30)]
    sim_s = 20.0 if args.quick else args.sim_s
    print(f"speedup: {args.speedup:g}, simulated_s_per_case: {sim_s:g}, seed: {args.seed}")
    print("traffic: signed; gs USV_STRUCTURE 10 Hz + HEARTBEAT 1 Hz; per vessel USV_STATE 2 Hz + HEARTBEAT 1 Hz")
    print(f"  {'preset':>7} {'N':>3} {'predicted':>9} {'measured':>8} {'diff_pct':>8} {'frames':>7} "
          f"{'dropped':>7} {'hwm_B':>6} {'interval_s':>10} {'cpu_pct':>7}  windows")
    for preset, n in cases:
        r = run_case(preset, n, args.speedup, sim_s, args.seed)
        diff = 100.0 * (r["measured"] - r["predicted"]) / r["predicted"]
        print(f"  {preset:>7} {n:>3} {r['predicted']:>9.4f} {r['measured']:>8.4f} {diff:>8.1f} {r['frames']:>7} "
              f"{r['dropped']:>7} {r['hwm_b']:>6} {r['interval_s']:>10.1f} "
              f"{100 * r['cpu_s'] * args.speedup / r['interval_s']:>7.1f}  {r['measured_windows']}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
