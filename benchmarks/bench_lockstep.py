"""Lockstep simulator speed with the DWA on, and how it grows with the fleet.

Run: .venv/bin/python benchmarks/bench_lockstep.py [--duration-s 60] [--profile-s 15]

For 3, 12 and 50 vessels on a grid of slots 6 m apart (>= r0 = 5 m), starting
in formation, on a goal path past two obstacles (the improved DWA plans every
ground-station tick), simulation.lockstep.simulate is run to the same
simulated duration.  Figures:

- realtime_factor (simulated s / wall s, as analysis/metrics.py defines
  it), the best of --repeats runs for the small fleets (one run for 50), and
  the same per CPU second of this process (less sensitive to a shared machine);
- us_per_vessel_tick: wall time per (vessel x 20 Hz tick); flat means linear
  in N, and growth_50_vs_12 is its ratio (1.0 = linear, 4.2 = quadratic);
- a cProfile of the 50-vessel case (a shorter run): top 10 by cumulative time,
  and the share of the O(N^2) parts (every inbox decoding every state, every
  node scanning every neighbour).
Targets (issue 7): realtime_factor >= 100 for 3 vessels with the DWA, >= 10 for 50.
"""
from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _fleet  # noqa: E402

from simulation.lockstep import simulate  # noqa: E402
from analysis.metrics import compute_metrics  # noqa: E402

SIZES = (3, 12, 50)


def one_run(n: int, duration_s: float) -> dict:
    sc = _fleet.fleet_scenario(n, "goal", duration_s)
    c0 = time.process_time()
    rec = simulate(sc)
    cpu = time.process_time() - c0
    m = compute_metrics(rec)
    ticks = len(rec.t_s)
    return {"n": n, "wall_s": rec.wall_time_s, "cpu_s": cpu, "rtf": m["realtime_factor"], "ticks": ticks,
            "rtf_cpu": m["duration_s"] / cpu,
            "us_per_vessel_tick": 1e6 * rec.wall_time_s / (ticks * n), "reached": m["reached_goal"],
            "min_sep": m["min_separation_m"], "clearance": m["min_obstacle_clearance_m"], "status": rec.status}


def profile_run(n: int, duration_s: float) -> None:
    sc = _fleet.fleet_scenario(n, "goal", duration_s)
    simulate(_fleet.fleet_scenario(n, "goal", 0.5))   # warm: the dialect is loaded, imports done
    pr = cProfile.Profile()
    pr.enable()
    simulate(sc)
    pr.disable()
    # pstats keeps its table in .stats, which typeshed does not declare: (file, line, name) -> (.., .., .., cum, ..)
    stats: dict[tuple[str, int, str], tuple[Any, ...]] = pstats.Stats(pr).stats  # type: ignore[attr-defined]
    total = max(v[3] for k, v in stats.items() if k[2] == "simulate")   # cumulative of simulate()

    def cum(fn_name: str, file_part: str) -> float:
        return sum(v[3] for k, v in stats.items() if k[2] == fn_name and file_part in k[0])

    buf = io.StringIO()
    pstats.Stats(pr, stream=buf).sort_stats("cumulative").print_stats(11)
    print(f"profile_50_vessels_simulated_s: {duration_s:.0f}")
    print(f"profile_50_vessels_total_s: {total:.2f}")
    print("profile_top10_cumulative:")
    lines = buf.getvalue().splitlines()
    start = next(i for i, line in enumerate(lines) if line.lstrip().startswith("ncalls"))
    for line in lines[start:start + 12]:
        if line.strip():
            print("  " + line.replace(str(_fleet.ROOT) + "/", ""))
    for label, fn, where in (("node_step", "node_step", "onboard/node.py"),
                             ("inbox_handle", "handle", "onboard/inbox.py"),
                             ("decode_state", "decode_state", "usv_common/mavlink/codec.py"),
                             ("geometry_finite", "finite", "usv_common/geometry.py"),
                             ("gs_step_with_dwa", "gs_step", "groundstation/station.py"),
                             ("hull_step", "step", "sim_vehicle/hull.py")):
        print(f"profile_share_{label}: {cum(fn, where) / total:.3f}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration-s", type=float, default=60.0, help="simulated seconds per run")
    ap.add_argument("--repeats", type=int, default=3, help="runs of the 3- and 12-vessel cases (best is kept)")
    ap.add_argument("--profile-s", type=float, default=15.0, help="simulated seconds of the profiled 50-vessel run")
    args = ap.parse_args()
    _fleet.print_header()
    simulate(_fleet.fleet_scenario(3, "goal", 1.0))   # warm-up: dialect generated and loaded
    rows = {}
    for n in SIZES:
        reps = args.repeats if n < 50 else 1
        runs = [one_run(n, args.duration_s) for _ in range(reps)]
        rows[n] = max(runs, key=lambda r: r["rtf"])
    print(f"simulated_s_per_run: {args.duration_s:.0f}")
    for n in SIZES:
        r = rows[n]
        print(f"vessels_{n}_realtime_factor: {r['rtf']:.1f}")
        print(f"vessels_{n}_realtime_factor_cpu: {r['rtf_cpu']:.1f} (simulated s per CPU s of this process)")
        print(f"vessels_{n}_wall_s: {r['wall_s']:.2f}")
        print(f"vessels_{n}_us_per_vessel_tick: {r['us_per_vessel_tick']:.0f}")
        print(f"vessels_{n}_check: reached_goal={r['reached']} status={r['status']} "
              f"min_separation_m={r['min_sep']:.2f} min_obstacle_clearance_m={r['clearance']:.2f}")
    g = rows[50]["us_per_vessel_tick"] / rows[12]["us_per_vessel_tick"]
    print(f"growth_us_per_vessel_tick_50_vs_12: {g:.2f} (1.0 linear, {50 / 12:.2f} quadratic)")
    print(f"growth_us_per_vessel_tick_12_vs_3: {rows[12]['us_per_vessel_tick'] / rows[3]['us_per_vessel_tick']:.2f}")
    print(f"target_rtf_3_ge_100: {'PASS' if rows[3]['rtf'] >= 100 else 'FAIL'}")
    print(f"target_rtf_50_ge_10: {'PASS' if rows[50]['rtf'] >= 10 else 'FAIL'}")
    profile_run(50, args.profile_s)
    return 0


if __name__ == "__main__":
    sys.exit(main())
