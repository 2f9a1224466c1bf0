"""The formation in real water: current direction x magnitude x hull x receiver (issue 10).

    python benchmarks/field_sweep.py [--seeds N] [--jobs J] [--quick]

Lockstep runs of the three_line geometry (paper 4.2.1, random starts) under
a constant current from each of 8 directions at each magnitude, for both
hull models and the three receivers, and prints one row per cell: how many
starts formed, the worst separation, the worst steady tracking rms, the
worst saturated share, and (with a real receiver) the formation error of the
run's last half beside the receivers' own pair-distance error.  Every figure
is deterministic (seeded); only the wall time varies.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from analysis.sweep import Job, default_jobs, run_jobs  # noqa: E402

SC = str(ROOT / "config" / "scenarios" / "three_line.yaml")
DIRECTIONS_DEG = tuple(45.0 * k for k in range(8))


def _cell_jobs(mag: float, hull: str, gnss: str, seeds: int) -> list[Job]:
    jobs = []
    for d in DIRECTIONS_DEG if mag > 0 else (0.0,):
        a = math.radians(d)
        over = {"hull": {"model": hull, "gnss": gnss, "current_north_m_s": mag * math.cos(a),
                         "current_east_m_s": mag * math.sin(a)}}
        jobs += [Job(SC, s, overrides=over, tag=(mag, hull, gnss, d, s)) for s in range(seeds)]
    return jobs


def _worst(vals: list, fn=max):
    present = [v for v in vals if v is not None]
    return fn(present) if present else None


def _f(v: object, nd: int = 3) -> str:
    return "null" if v is None else f"{v:.{nd}f}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20, help="random starts per direction (default 20)")
    ap.add_argument("--jobs", type=int, default=None, help="worker processes (default: every core)")
    ap.add_argument("--quick", action="store_true", help="3 starts per direction, 0 and 0.5 m/s, ideal and sbas")
    ap.add_argument("--hulls", default="unicycle,otter", help="comma-separated hull models (default both)")
    ap.add_argument("--receivers", default="ideal,rtk,sbas", help="comma-separated receiver presets")
    ap.add_argument("--currents", default="0,0.25,0.5", help="comma-separated current magnitudes (m/s)")
    args = ap.parse_args()
    seeds = 3 if args.quick else args.seeds
    hulls, receivers = args.hulls.split(","), args.receivers.split(",")
    mags = [float(v) for v in args.currents.split(",")]
    if args.quick:
        receivers, mags = [r for r in receivers if r != "rtk"], [m for m in mags if m != 0.25]
    cells = [(mag, hull, gnss) for hull in hulls for gnss in receivers for mag in mags]
    t0 = time.perf_counter()
    workers = default_jobs() if args.jobs is None else args.jobs
    print(f"three_line, {seeds} random starts per direction, 8 directions ({workers} workers)")
    print("| current m/s | hull | receiver | formed | min separation m | tracking rms m (worst) | saturated (worst) "
          "| late formation err rms m (worst) | receivers' pair err rms m (worst) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for mag, hull, gnss in cells:
        res = run_jobs(_cell_jobs(mag, hull, gnss, seeds), args.jobs)
        formed = sum(1 for m in res if m["time_to_form_s"] is not None)
        sep = _worst([m["min_separation_m"] for m in res], min)
        trk = _worst([m["tracking_error_m"]["rms"] for m in res]) if formed == len(res) else None
        sat = _worst([m["commands_saturated_fraction"] for m in res])
        late = _worst([(m["late_formation_error_m"] or {}).get("rms") for m in res])
        rxp = _worst([(m["receiver_pair_error_m"] or {}).get("rms") for m in res])
        print(f"| {mag:.2f} | {hull} | {gnss} | {formed}/{len(res)} | {_f(sep, 2)} | {_f(trk)} | {_f(sat * 100, 1)} % "
              f"| {_f(late)} | {_f(rxp)} |", flush=True)
    print(f"wall {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
