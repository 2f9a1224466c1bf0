"""Ground-station CPU per tick at 10 Hz with the goal/DWA path, for 3, 12 and 50 vessels.

Run: .venv/bin/python benchmarks/bench_groundstation.py [--ticks 300] [--paced-ticks 100]

The real loop code: a groundstation.process.GroundStation with its FleetSocket
(udpin on 127.0.0.1) and a tlog, as `usv-gs run` builds it, against N fake
vessels (benchmarks/_fleet.py: USV_STATE at 5 Hz each, HEARTBEAT at 1 Hz,
shape acks) on a grid 6 m apart, on a goal path past two obstacles, so
every tick runs gs_step with the navigator and the improved DWA (plan period
0.1 s = every tick), encodes and sends the USV_STRUCTURE broadcast, and
receives, decodes, records and forwards the vessels' states (MAVLink routing
over UDP: every state to the N-1 other vessels).  Only GroundStation.tick is
timed (time.thread_time_ns), from the first RUNNING tick on; its parts are
timed by wrapping, in this process only: gs_step (the pure step: guidance +
DWA), the broadcast (encode + tlog + N sendto), the forwarding (N-1 sendto per
state) and the receive (recvfrom + parse); "other" is the rest (decode_state,
tlog of received packets, link bookkeeping).
"hot" ticks run back to back; "paced" ticks at 10 Hz of wall time (idle
between ticks as in the real loop: on this VM that costs more per tick).
"""
from __future__ import annotations

import argparse
import gc
import logging
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path
from typing import Any
from collections.abc import Callable

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _fleet  # noqa: E402

import groundstation.mission as gs_mission  # noqa: E402  (the mission step calls gs_step)
from groundstation.mission import Broadcast  # noqa: E402

SIZES = (3, 12, 50)
PARTS = ("gs_step", "broadcast", "forward", "receive")


class Timers:
    """CPU time (thread_time_ns) accumulated per part within the current tick."""

    def __init__(self) -> None:
        self.now: dict[str, int] = defaultdict(int)

    def wrap(self, name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        acc = self.now

        def timed(*a: Any, **k: Any) -> Any:
            c0 = time.thread_time_ns()
            try:
                return fn(*a, **k)
            finally:
                acc[name] += time.thread_time_ns() - c0
        return timed


def run(n: int, ticks: int, paced: bool, tmp: Path) -> dict[str, Any]:
    h = _fleet.StationHarness(n, tmp)
    timers = Timers()
    real_gs_step = gs_mission.gs_step
    gs_mission.gs_step = timers.wrap("gs_step", real_gs_step)
    try:
        g = h.gs
        # the mission step's broadcast action, performed through the shell's table of performers
        g._performers[Broadcast] = timers.wrap("broadcast", g._performers[Broadcast])
        g._send_all_forward = timers.wrap("forward", g._send_all_forward)  # type: ignore[method-assign]
        h.fleet.recv = timers.wrap("receive", h.fleet.recv)              # type: ignore[method-assign]
        h.until_running()
        rows: list[dict[str, float]] = []
        plans0 = g.gs.goal.nav if g.gs.goal is not None else None
        gc.collect()
        w0 = time.monotonic()
        for k in range(ticks):
            if paced:
                d = w0 + (k + 0.5) * h.dt_s - time.monotonic()
                if d > 0:
                    time.sleep(d)
            h.vessels_step()
            if paced:
                d = w0 + (k + 1) * h.dt_s - time.monotonic()
                if d > 0:
                    time.sleep(d)
            timers.now.clear()
            c0 = time.thread_time_ns()
            h.gs_tick()
            total = time.thread_time_ns() - c0
            row = {p: timers.now.get(p, 0) / 1e3 for p in PARTS}
            row["total"] = total / 1e3
            row["other"] = row["total"] - sum(row[p] for p in PARTS)
            rows.append(row)
        out = {"rows": rows, "phase": g.phase, "status": g.gs.status, "forwarded": g.counters.forwarded,
               "rejected": dict(g.counters.rejected), "moved_m": g.gs.ref.path_length_m,
               "planned": plans0 is not None}
    finally:
        gs_mission.gs_step = real_gs_step
        h.close()
    return out


def pct(values: list[float], q: float) -> float:
    v = sorted(values)
    return v[min(len(v) - 1, int(q * len(v)))]


def report(prefix: str, r: dict[str, Any], rate_hz: float) -> None:
    rows = r["rows"]
    tot = [x["total"] for x in rows]
    mean = sum(tot) / len(tot)
    print(f"{prefix}_tick_cpu_mean_us: {mean:.0f}")
    print(f"{prefix}_tick_cpu_p99_us: {pct(tot, 0.99):.0f}")
    print(f"{prefix}_core_fraction_at_10Hz_pct: {100 * mean * 1e-6 * rate_hz:.2f}")
    parts = ", ".join(f"{p} {sum(x[p] for x in rows) / len(rows):.0f}" for p in PARTS + ("other",))
    print(f"{prefix}_parts_mean_us: {parts}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=300, help="back-to-back running ticks per fleet size")
    ap.add_argument("--paced-ticks", type=int, default=100,
                    help="10 Hz wall-clock running ticks per fleet size (0: skip)")
    args = ap.parse_args()
    _fleet.print_header()
    logging.disable(logging.INFO)
    with tempfile.TemporaryDirectory(prefix="bench_gs_") as d:
        tmp = Path(d)
        run(3, 20, False, tmp)   # warm-up
        rate = 10.0
        hot = {n: run(n, args.ticks, False, tmp) for n in SIZES}
        print(f"hot_ticks_measured_per_size: {args.ticks} (back to back)")
        for n in SIZES:
            r = hot[n]
            report(f"hot_vessels_{n}", r, rate)
            print(f"hot_vessels_{n}_check: phase={r['phase']} status={r['status']} "
                  f"reference_moved_m={r['moved_m']:.1f} "
                  f"states_forwarded={r['forwarded']} rejected={r['rejected'] or 0}")
        if args.paced_ticks > 0:
            print(f"paced_ticks_measured_per_size: {args.paced_ticks} (10 Hz wall clock)")
            for n in SIZES:
                report(f"paced_vessels_{n}", run(n, args.paced_ticks, True, tmp), rate)
    return 0


if __name__ == "__main__":
    sys.exit(main())
