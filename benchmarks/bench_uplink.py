"""Issue 4: bytes per second of the ground station's own broadcast, 3 against 24 vessels, at 10 Hz.

Run: .venv/bin/python benchmarks/bench_uplink.py [--seconds 10]

A real groundstation.process.GroundStation (FleetSocket udpin on 127.0.0.1,
tlog) runs against 3 and then 24 fake vessels (benchmarks/_fleet.py), on a
simulated clock: the handshake (origin and shape announced until every vessel
acknowledges, then the slot assignment), then --seconds of the mission
running.  Figures, each per second of simulated time:

- own_broadcast: the ground station's USV_STRUCTURE packets, each counted once
  (what a broadcast radio carries), from its counters over the running window;
  cross-checked by what one fake vessel received of message id 40100;
- forwarded states counted apart: each vessel state once (relayed once on a
  broadcast radio) and all unicast copies (what the UDP star sends: N-1 each);
- shape announcements counted apart (GPS_GLOBAL_ORIGIN + USV_SHAPE chunks,
  each packet once): their total bytes, during the handshake only.
Acceptance: own_broadcast(24) / own_broadcast(3) <= 1.1.
"""
from __future__ import annotations

import argparse
import logging
import sys
import tempfile
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _fleet  # noqa: E402

SIZES = (3, 24)


def run(n: int, seconds: float, tmp: Path) -> dict[str, Any]:
    h = _fleet.StationHarness(n, tmp, path="goal")
    try:
        h.fakes.counting = True
        hs_ticks = h.until_running()
        c = h.gs.counters
        hs = {"announce": c.announce_bytes, "broadcast": c.broadcast_bytes, "s": hs_ticks * h.dt_s}
        b0, f0, fc0 = c.broadcast_bytes, c.forwarded_bytes, c.forwarded
        rx0 = dict(h.fakes.rx_bytes[0])
        tx0 = h.fleet.counters.tx_bytes
        v_tx0 = dict(h.fakes.tx_bytes)
        ticks = int(round(seconds / h.dt_s))
        for _ in range(ticks):
            h.vessels_step()
            h.gs_tick()
        span = ticks * h.dt_s
        state_bytes = h.fakes.tx_bytes[_fleet.MSG_USV_STATE] - v_tx0.get(_fleet.MSG_USV_STATE, 0)
        rx = h.fakes.rx_bytes[0]
        return {
            "n": n, "span_s": span, "handshake": hs, "announce_running": c.announce_bytes - hs["announce"],
            "own_broadcast_B_s": (c.broadcast_bytes - b0) / span,
            "rx0_structure_B_s": (rx[_fleet.MSG_USV_STRUCTURE] - rx0.get(_fleet.MSG_USV_STRUCTURE, 0)) / span,
            "rx0_state_B_s": (rx[_fleet.MSG_USV_STATE] - rx0.get(_fleet.MSG_USV_STATE, 0)) / span,
            "forwarded_once_B_s": state_bytes / span,
            "forwarded_copies_B_s": (c.forwarded_bytes - f0) / span,
            "forwarded_copies_per_s": (c.forwarded - fc0) / span,
            "udp_tx_all_B_s": (h.fleet.counters.tx_bytes - tx0) / span,
            "phase": h.gs.phase,
        }
    finally:
        h.close()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="simulated seconds of the running mission")
    args = ap.parse_args()
    _fleet.print_header()
    logging.disable(logging.INFO)
    with tempfile.TemporaryDirectory(prefix="bench_uplink_") as d:
        rows = {n: run(n, args.seconds, Path(d)) for n in SIZES}
    print(f"rate_Hz: 10 (FormationParams.rate_hz default); running window {args.seconds:.0f} s simulated")
    for n in SIZES:
        r = rows[n]
        hs = r["handshake"]
        print(f"vessels_{n}_own_broadcast_B_s: {r['own_broadcast_B_s']:.1f}")
        print(f"vessels_{n}_own_broadcast_received_by_vessel0_B_s: {r['rx0_structure_B_s']:.1f}")
        print(f"vessels_{n}_forwarded_states_each_once_B_s: {r['forwarded_once_B_s']:.1f}")
        print(f"vessels_{n}_forwarded_states_unicast_copies_B_s: {r['forwarded_copies_B_s']:.1f} "
              f"({r['forwarded_copies_per_s']:.0f} datagrams/s, N-1 per state)")
        print(f"vessels_{n}_shape_announcements_B: {hs['announce']} during the {hs['s']:.1f} s handshake "
              f"({r['announce_running']} B while running)")
        print(f"vessels_{n}_udp_tx_all_B_s: {r['udp_tx_all_B_s']:.1f} (every datagram the ground station sent)")
        print(f"vessels_{n}_check: phase={r['phase']}")
    ratio = rows[24]["own_broadcast_B_s"] / rows[3]["own_broadcast_B_s"]
    print(f"own_broadcast_ratio_24_vs_3: {ratio:.3f}")
    print(f"target_ratio_le_1.1: {'PASS' if ratio <= 1.1 else 'FAIL'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
