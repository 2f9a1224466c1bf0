"""The planner beyond the paper (issue 14): every acceptance figure, printed.

    python benchmarks/planner_figures.py

- Passages (formation.adapt): time to the goal against the straight line
  through the passage at the DWA's top speed (bar: at most 1.5 x), obstacle
  clearance (>= 1.0 m), smallest hull separation (>= 2.5 m), the decisions.
- Big formations: the twelve-vessel block past two obstacles (no adapt).
- Encounters (COLREGs): clearance (>= 1.0 m), the metrics' encounters, and
  the verdict of the independent judge of analysis/encounter_judge.py on
  the --record CSV (its own classification and geometry); also the same
  scenarios without the rules (colregs.enabled: false), for contrast.
- No regression: the paper's 4.6 figure (obstacle_avoidance) and the
  harder fields.  4.5: `usv-gs simulate config/scenarios/dwa_compare.yaml
  --seeds 0-19`; DWA speed: `python benchmarks/bench_dwa.py`.

Deterministic (lockstep simulator, fixed seeds) but for wall times.
"""
from __future__ import annotations

import math
import sys
import tempfile
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from simulation.lockstep import simulate  # noqa: E402
from analysis.metrics import compute_metrics  # noqa: E402
from analysis.record_csv import write_record  # noqa: E402
from groundstation.reference import GoalPath  # noqa: E402
from groundstation.scenario import load_scenario  # noqa: E402
from analysis.encounter_judge import goal, judge, radii, read_csv  # noqa: E402

SC = ROOT / "config" / "scenarios"
PASSAGES = ("passage_wall_gap", "passage_column", "passage_block12")
ENCOUNTERS = ("colregs_head_on", "colregs_crossing_starboard", "colregs_crossing_port", "colregs_overtaking",
              "colregs_all")


def f(v: object, nd: int = 2) -> str:
    return "n/a" if v is None else f"{v:.{nd}f}" if isinstance(v, float) else str(v)


def passages() -> None:
    print("Passages (formation.adapt); straight line = |start -> goal| through the passage at dwa.v_max_m_s")
    for name in PASSAGES + ("block12_two_obstacles",):
        sc = load_scenario(SC / f"{name}.yaml")
        if not isinstance(sc.path, GoalPath):
            raise SystemExit(f"{name}: a passage scenario needs a goal path")
        m = compute_metrics(simulate(sc))
        straight = math.dist(sc.path.start_xy, sc.path.goal_xy) / sc.params.dwa.v_max_m_s
        t = m["time_to_goal_s"]
        ratio = t / straight if t is not None else None
        print(f"  {name:24s} goal {f(t, 1)} s / straight {straight:.1f} s = {f(ratio)} x (bar 1.5); "
              f"clearance {f(m['min_obstacle_clearance_m'])} m; min separation {f(m['min_separation_m'])} m")
        for d in m["decisions"]:
            print(f"      {d}")


def encounters() -> None:
    print("Encounters (COLREGs); judge = analysis/encounter_judge.py on the --record CSV")
    with tempfile.TemporaryDirectory() as tmp:
        for name in ENCOUNTERS:
            for rules in (True, False):
                path = SC / f"{name}.yaml"
                if not rules:
                    doc = yaml.safe_load(path.read_text())
                    doc.setdefault("params", {})["colregs"] = {"enabled": False}
                    path = Path(tmp) / f"{name}_off.yaml"
                    path.write_text(yaml.safe_dump(doc))
                sc = load_scenario(path)
                rec = simulate(sc)
                m = compute_metrics(rec)
                csv_path = Path(tmp) / f"{name}.csv"
                write_record(rec, csv_path)
                rows = read_csv(csv_path)
                label = name if rules else f"{name} (no rules)"
                print(f"  {label:40s} goal {f(m['time_to_goal_s'], 1)} s; clearance "
                      f"{f(m['min_obstacle_clearance_m'])} m; min separation {f(m['min_separation_m'])} m")
                for k, r in enumerate(radii(path)):
                    e = m["encounters"][k]
                    situation, ok, why = judge(rows, k, r, goal(path))
                    print(f"      boat {k}: planner {e['situation']}, passed {e['passed_side']}, closest "
                          f"{e['cpa_m']:.2f} m, metrics {'compliant' if e['compliant'] else 'NOT compliant'}; "
                          f"judge {situation}: {'compliant' if ok else 'NOT compliant: ' + why}")


def no_regression() -> None:
    print("No regression (README 'Measured figures')")
    for name in ("obstacle_avoidance", "obstacle_field", "crossing_vessel", "u_trap"):
        m = compute_metrics(simulate(load_scenario(SC / f"{name}.yaml")))
        av = m["avoidance_formation_error_m"] or {}
        print(f"  {name:24s} goal {f(m['time_to_goal_s'], 1)} s; clearance {f(m['min_obstacle_clearance_m'])} m; "
              f"formation error near obstacles {f(av.get('max'), 3)} m; min separation {f(m['min_separation_m'])} m")


def main() -> int:
    passages()
    encounters()
    no_regression()
    return 0


if __name__ == "__main__":
    sys.exit(main())
