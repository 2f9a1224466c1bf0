"""Onboard loop under a junk flood at every vessel's fleet port (issue 15 item 12).

Run: .venv/bin/python benchmarks/bench_flood.py [--scenario config/scenarios/obstacle_avoidance.yaml]
     [--speedup 1] [--rate 20000] [--skip-baseline]

Two SITL missions of the same scenario and seed (`usv-sitl`: a ground
station, one `usv-onboard` and one `usv-sim` per vessel, signed fleet link,
all on 127.0.0.1): one unflooded, one with a flood process sending --rate
junk datagrams per second to each onboard's fleet-link port for the whole
mission (bounded: it stops when the mission ends or after its duration).
The junk is a mix of random bytes, MAVLink 2 frames with the signed flag and
a random signature, and truncated frames, from a socket of the flooder's own
(the attacker cannot use the ground station's address on loopback).

Printed per run: each onboard's own loop counters (its final stdout line:
ticks, overruns, p99 start lateness on its clock, i.e. simulated ms at
--speedup S), the datagrams the flooder sent, and the mission figures from
the tlog; then the largest difference of the mission figures between the two
runs.  Targets: overruns < 0.5 %, p99 lateness < 5 ms, figures within 0.2 m.
Note the SITL is not deterministic run to run (OS scheduling), so part of the
delta is the noise of two unflooded runs; --noise adds a second unflooded run
to measure it.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import random
import re
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _fleet

ROOT = Path(__file__).resolve().parent.parent
_ONBOARD_LINE = re.compile(r"^usv-onboard vessel (\d+) loop ticks (\d+) overruns (\d+) lateness_p99_ms ([\d.]+)")
FIGURES = (("formation_error_m", "max"), ("formation_error_m", "rms"), ("tracking_error_m", "max"),
           ("tracking_error_m", "rms"), ("min_separation_m", None), ("min_obstacle_clearance_m", None),
           ("avoidance_formation_error_m", "max"), ("avoidance_formation_error_m", "rms"))


def junk_datagrams(n: int, seed: int = 1) -> list[bytes]:
    rng = random.Random(seed)
    out = []
    for k in range(n):
        kind = k % 3
        if kind == 0:
            out.append(rng.randbytes(rng.randint(1, 280)))
        elif kind == 1:   # well-formed MAVLink 2 header, signed flag, random payload and signature
            plen = rng.randint(0, 255)
            out.append(bytes([0xFD, plen, 0x01, 0, rng.randint(0, 255), 250, 190]) + rng.randbytes(3)
                       + rng.randbytes(plen + 2 + 13))
        else:             # a truncated frame
            out.append(bytes([0xFD, 200, 0x01]) + rng.randbytes(rng.randint(0, 60)))
    return out


def flood(ports: list[int], rate_hz: float, duration_s: float, stop_file: Path) -> int:
    """Send rate_hz junk datagrams per second to each port until duration_s or stop_file exists; the count."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.setblocking(False)
    junk = junk_datagrams(997)
    sent, k = 0, 0
    t0 = time.monotonic()
    chunk_s = 0.002
    while True:
        now = time.monotonic() - t0
        if now >= duration_s or (k % 50 == 0 and stop_file.exists()):
            break
        due = int(rate_hz * (now + chunk_s))   # per port, so far
        while sent // max(1, len(ports)) < due:
            for p in ports:
                try:
                    sock.sendto(junk[sent % len(junk)], ("127.0.0.1", p))
                except (BlockingIOError, ConnectionRefusedError):
                    pass
                sent += 1
        k += 1
        time.sleep(max(0.0, chunk_s - (time.monotonic() - t0 - now)))
    sock.close()
    return sent


def udp_sockets(pid: int) -> list[tuple[int, str, int, int]]:
    """(inode, local ip hex, local port, remote port) of the UDP sockets of a process."""
    inodes = set()
    try:
        for fd in os.listdir(f"/proc/{pid}/fd"):
            try:
                t = os.readlink(f"/proc/{pid}/fd/{fd}")
            except OSError:
                continue
            if t.startswith("socket:["):
                inodes.add(int(t[8:-1]))
    except OSError:
        return []
    out = []
    with open("/proc/net/udp") as fh:
        next(fh)
        for line in fh:
            f = line.split()
            ip, port = f[1].split(":")
            rport = int(f[2].split(":")[1], 16)
            inode = int(f[9])
            if inode in inodes:
                out.append((inode, ip, int(port, 16), rport))
    return out


def onboard_pids(run_dir: Path) -> list[int]:
    pids = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/cmdline", "rb") as fh:
                cmd = fh.read().split(b"\0")
        except OSError:
            continue
        if b"onboard.cli" in cmd and any(str(run_dir).encode() in c for c in cmd):
            pids.append(int(d))
    return pids


def fleet_port(pid: int, gs_port: int) -> int | None:
    """The onboard's fleet-link port: connected to the ground station, else its first loopback-bound socket."""
    socks = udp_sockets(pid)
    for _inode, _ip, port, rport in socks:
        if rport == gs_port:
            return port
    lo = sorted(s for s in socks if s[1] == "0100007F" and s[3] == 0)
    return lo[0][2] if lo else None


def run_mission(scenario: str, speedup: float, run_dir: Path, rate_hz: float, n_vessels: int) -> dict[str, Any]:
    argv = [sys.executable, "-m", "sitl.launcher", scenario, "--speedup", str(speedup), "--run-dir",
            str(run_dir), "--json", str(run_dir / "m.json"), "-q"]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen(argv, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    flooder = None
    sent = 0
    stop_file = run_dir / "stop-flood"
    try:
        if rate_hz > 0:
            deadline = time.monotonic() + 60.0
            ports: list[int] = []
            while time.monotonic() < deadline and proc.poll() is None:
                docs = sorted(run_dir.glob("onboard-*.yaml"))
                pids = onboard_pids(run_dir)
                if len(docs) == n_vessels and len(pids) == n_vessels:
                    found = re.search(r"fleet: udpout:127\.0\.0\.1:(\d+)", docs[0].read_text())
                    if found is None:
                        raise RuntimeError(f"{docs[0]}: no fleet address (udpout:127.0.0.1:PORT)")
                    gs_port = int(found[1])
                    ports = [p for p in (fleet_port(pid, gs_port) for pid in pids) if p is not None]
                    if len(ports) == n_vessels:
                        break
                time.sleep(0.1)
            if len(ports) != n_vessels:
                raise RuntimeError(f"found {len(ports)} of {n_vessels} onboard fleet ports")
            flooder = subprocess.Popen([sys.executable, __file__, "--flood-worker", ",".join(map(str, ports)),
                                        str(rate_hz), "3600", str(stop_file)], stdout=subprocess.PIPE, text=True)
        out, _ = proc.communicate(timeout=3600)
    finally:
        stop_file.write_text("")
        if flooder is not None:
            fo, _ = flooder.communicate(timeout=30)
            sent = int(fo.strip() or 0)
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    loops = []
    for f in sorted(run_dir.glob("onboard-*.out")):
        for line in f.read_text().splitlines():
            m = _ONBOARD_LINE.match(line)
            if m:
                loops.append((int(m[1]), int(m[2]), int(m[3]), float(m[4])))
    metrics = json.loads((run_dir / "m.json").read_text()) if (run_dir / "m.json").exists() else None
    return {"exit": proc.returncode, "tail": out.strip().splitlines()[-1:] if out else [], "loops": loops,
            "metrics": metrics, "sent": sent, "vessels": n_vessels}


def figure(m: dict[str, Any] | None, key: str, sub: str | None) -> float | None:
    if m is None:
        return None
    v = m.get(key)
    if isinstance(v, dict):
        v = v.get(sub)
    return float(v) if isinstance(v, (int, float)) else None


def report(name: str, r: dict[str, Any], wall_s: float) -> None:
    print(f"{name}: exit {r['exit']} ({' '.join(r['tail'])}), wall {wall_s:.0f} s")
    if r["sent"]:
        print(f"  flood: {r['sent']} junk datagrams sent in total ({r['vessels']} fleet ports)")
    for vessel, ticks, overruns, p99 in r["loops"]:
        print(f"  onboard {vessel}: ticks {ticks} overruns {overruns} ({100.0 * overruns / max(1, ticks):.2f} %) "
              f"lateness p99 {p99:.2f} ms")
    if r["loops"]:
        worst_o = max(100.0 * o / max(1, t) for _, t, o, _ in r["loops"])
        worst_l = max(p for *_, p in r["loops"])
        print(f"  worst: overruns {worst_o:.2f} % (target < 0.5 %), lateness p99 {worst_l:.2f} ms (target < 5 ms)")
    for key, sub in FIGURES:
        v = figure(r["metrics"], key, sub)
        if v is not None:
            print(f"  {key}{'.' + sub if sub else ''}: {v:.3f}")


def delta(a: dict[str, Any], b: dict[str, Any]) -> float:
    """The largest |a - b| over the mission figures (printing each)."""
    worst = 0.0
    parts = []
    for key, sub in FIGURES:
        x, y = figure(a["metrics"], key, sub), figure(b["metrics"], key, sub)
        if x is not None and y is not None and not (math.isnan(x) or math.isnan(y)):
            worst = max(worst, abs(x - y))
            parts.append(f"{key}{'.' + sub if sub else ''} {x - y:+.3f}")
    print("  differences: " + ", ".join(parts))
    return worst


def main() -> int:
    if len(sys.argv) > 1 and sys.argv[1] == "--flood-worker":
        ports = [int(p) for p in sys.argv[2].split(",")]
        print(flood(ports, float(sys.argv[3]), float(sys.argv[4]), Path(sys.argv[5])), flush=True)
        return 0
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(ROOT / "config" / "scenarios" / "obstacle_avoidance.yaml"))
    ap.add_argument("--speedup", type=float, default=1.0)
    ap.add_argument("--rate", type=float, default=20000.0, help="junk datagrams per second at each fleet port")
    ap.add_argument("--skip-baseline", action="store_true", help="only the flooded run")
    ap.add_argument("--noise", action="store_true", help="also a second unflooded run (run-to-run noise)")
    args = ap.parse_args()
    from groundstation.scenario import load_scenario
    n_vessels = load_scenario(args.scenario).vessels
    _fleet.print_header()
    print(f"scenario {Path(args.scenario).name}, speedup {args.speedup:g}, flood {args.rate:g} datagrams/s per port")
    with tempfile.TemporaryDirectory(prefix="bench-flood-") as tmp:
        runs: dict[str, dict[str, Any]] = {}
        plan = ([] if args.skip_baseline else [("unflooded", 0.0)]) + [("flooded", args.rate)]
        if args.noise:
            plan.append(("unflooded again", 0.0))
        for name, rate in plan:
            d = Path(tmp) / name.replace(" ", "-")
            d.mkdir()
            t0 = time.monotonic()
            runs[name] = run_mission(args.scenario, args.speedup, d, rate, n_vessels)
            report(name, runs[name], time.monotonic() - t0)
        if "unflooded" in runs:
            print(f"mission figures, largest |flooded - unflooded|: {delta(runs['flooded'], runs['unflooded']):.3f} m "
                  "(target <= 0.2 m)")
        if "unflooded again" in runs:
            print(f"run-to-run noise, largest |unflooded - unflooded again|: "
                  f"{delta(runs['unflooded again'], runs['unflooded']):.3f} m")
    return 0


if __name__ == "__main__":
    sys.exit(main())
