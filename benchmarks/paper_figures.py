"""The paper's experiments (issues 2 and 3): every acceptance figure, both settings, printed.

    python benchmarks/paper_figures.py [--quick]

--quick skips the 100-seed hull-safety sweeps.  Everything but the realtime
factors is deterministic (lockstep simulator, fixed seeds).
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from simulation.lockstep import simulate  # noqa: E402
from analysis.metrics import compute_metrics  # noqa: E402
from groundstation.scenario import load_scenario  # noqa: E402
from analysis.sweep import Job, apply_overrides, run_jobs  # noqa: E402

SC = ROOT / "config" / "scenarios"


def fmt(v: object, nd: int = 3) -> str:
    if v is None:
        return "null"
    if isinstance(v, float):
        return f"{v:.{nd}f}" if math.isfinite(v) else str(v)
    return str(v)


def run(name: str, setting: str, seed: int | None = None, hull: str | None = None) -> dict:
    sc = load_scenario(SC / f"{name}.yaml", setting)
    if hull is not None:
        sc = apply_overrides(sc, {"hull": {"model": hull}})
    return compute_metrics(simulate(sc, seed))


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="skip the 100-seed sweeps")
    ap.add_argument("--hull", choices=("unicycle", "otter"), default=None,
                    help="run every scenario with this hull model (default: each file's, the unicycle)")
    ap.add_argument("--jobs", type=int, default=None, help="processes for the 100-seed sweeps (default: every core)")
    args = ap.parse_args()
    tag = f"[{args.hull}] " if args.hull else ""
    for name in ("three_line", "three_curve", "four_square", "six_triangle", "shape_change", "scaling",
                 "line_tracking", "circle_tracking", "obstacle_avoidance", "obstacle_field", "crossing_vessel",
                 "u_trap"):
        for setting in ("default", "paper"):
            m = run(name, setting, hull=args.hull)
            fe, te = m["formation_error_m"], m["tracking_error_m"]
            av = m.get("avoidance_formation_error_m") or {}
            dist = ",".join(f"{v:.2f}" for v in sorted(m["final_distances_m"].values()))
            print(f"{tag}{name}.{setting}: time_to_form_s={fmt(m['time_to_form_s'], 1)} "
                  f"formation_error_max_m={fmt(fe['max'])} formation_error_rms_m={fmt(fe['rms'])} "
                  f"tracking_error_max_m={fmt(te['max'])} tracking_error_rms_m={fmt(te['rms'])} "
                  f"min_separation_m={fmt(m['min_separation_m'], 2)} "
                  f"reference_distance_error_m={fmt(m['reference_distance_error_m'])} "
                  f"settle_times_s={[round(x, 1) if x is not None else None for x in m['settle_times_s']]} "
                  f"min_obstacle_clearance_m={fmt(m['min_obstacle_clearance_m'], 2)} "
                  f"avoidance_formation_error_max_m={fmt(av.get('max'))} reached_goal={m['reached_goal']} "
                  f"time_to_goal_s={fmt(m['time_to_goal_s'], 1)} final_distances_m=[{dist}] "
                  f"realtime_factor={fmt(m['realtime_factor'], 0)}", flush=True)
    if not args.quick:
        over = {"hull": {"model": args.hull}} if args.hull else {}
        for setting in ("default", "paper"):
            t0 = time.perf_counter()
            rows = run_jobs([Job(str(SC / "three_line.yaml"), s, setting, over) for s in range(100)], args.jobs)
            worst = min(rows, key=lambda r: r["min_separation_m"])
            unformed = [r["seed"] for r in rows if r["time_to_form_s"] is None]
            fe = max((r["formation_error_m"]["max"] for r in rows if r["formation_error_m"]["max"] is not None),
                     default=None)
            ttf = max((r["time_to_form_s"] for r in rows if r["time_to_form_s"] is not None), default=None)
            print(f"{tag}hull_safety.three_line.{setting}.seeds_0_99: min_separation_m={worst['min_separation_m']:.2f} "
                  f"worst_seed={worst['seed']} seeds_below_2.5m={sum(r['min_separation_m'] < 2.5 for r in rows)} "
                  f"never_formed={unformed} worst_time_to_form_s={fmt(ttf, 1)} worst_formation_error_max_m={fmt(fe)} "
                  f"wall_s={time.perf_counter() - t0:.1f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
