"""Reports of runs: one run's metrics, or a seed sweep's worst case, as a short human summary.

The metrics are the dicts of analysis.metrics (lockstep) and analysis.tlog_metrics (a recorded mission).
Used by the usv-gs and usv-sitl command lines, which print the lines.
"""
from __future__ import annotations

import math
from typing import Any

# How a sweep reduces each metric to its worst case.
_WORST_MIN = {"min_separation_m", "min_obstacle_clearance_m", "realtime_factor"}
_WORST_MAX = {"time_to_form_s", "time_to_goal_s", "commands_saturated_fraction", "reference_distance_error_m",
              "wall_time_s", "reference_path_length_m"}


def aggregate(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Worst case over a sweep at top level, per-seed rows under `runs`."""
    out: dict[str, Any] = {"scenario": runs[0]["scenario"], "setting": runs[0]["setting"],
                           "seeds": [r["seed"] for r in runs], "vessels": runs[0]["vessels"],
                           "duration_s": runs[0]["duration_s"]}
    def vals(key: str) -> list[Any]:
        return [r[key] for r in runs]
    for key in _WORST_MIN | _WORST_MAX:
        v = vals(key)
        if key == "time_to_form_s" or key == "time_to_goal_s":
            out[key] = None if any(x is None for x in v) else max(v)
            continue
        present = [x for x in v if x is not None]
        out[key] = (min(present) if key in _WORST_MIN else max(present)) if present else None
    for key in ("formation_error_m", "tracking_error_m", "avoidance_formation_error_m"):
        stats: dict[str, float | None] = {}
        for s in ("max", "rms"):
            present = [r[key][s] for r in runs if r[key] and r[key][s] is not None]
            stats[s] = max(present) if len(present) == len(runs) else None
        out[key] = stats
    rg = vals("reached_goal")
    out["reached_goal"] = None if all(x is None for x in rg) else all(bool(x) for x in rg)
    settle = [x for r in runs for x in r["settle_times_s"]]
    out["settle_times_s_max"] = None if any(x is None for x in settle) else (max(settle) if settle else None)
    worst_sep = min(runs, key=lambda r: math.inf if r["min_separation_m"] is None else r["min_separation_m"])
    out["worst_separation_seed"] = worst_sep["seed"]
    out["runs"] = runs
    return out


def format_value(v: Any, unit: str = "", nd: int = 3) -> str:
    """v with nd decimals and its unit; "n/a" for None, "yes"/"no" for a bool."""
    if v is None:
        return "n/a"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.{nd}f}{(' ' + unit) if unit else ''}"
    return f"{v}{(' ' + unit) if unit else ''}"


def summary_lines(m: dict[str, Any]) -> list[str]:
    """A short human summary of a run or a sweep's worst case."""
    head = f"{m['scenario']} ({m['setting']} setting"
    head += f", seeds {m['seeds'][0]}-{m['seeds'][-1]}, worst case)" if "runs" in m else f", seed {m['seed']})"
    lines = [head + f": {m['vessels']} vessels, {m['duration_s']:.1f} s simulated"
             + (f" in {m['wall_time_s']:.2f} s, realtime x{m['realtime_factor']:.0f}" if "runs" not in m
                else f", slowest realtime x{m['realtime_factor']:.0f}")]
    fe, te = m["formation_error_m"], m["tracking_error_m"]
    lines += [
        f"  time to form       {format_value(m['time_to_form_s'], 's', 1)}",
        f"  formation error    max {format_value(fe['max'], 'm')}  rms {format_value(fe['rms'], 'm')}  (steady window)",
        f"  tracking error     max {format_value(te['max'], 'm')}  rms {format_value(te['rms'], 'm')}  (steady window)",
        f"  min separation     {format_value(m['min_separation_m'], 'm', 2)}"
        + (f"  (worst seed {m['worst_separation_seed']})" if "runs" in m else ""),
    ]
    if m.get("min_obstacle_clearance_m") is not None:
        clearance = format_value(m["min_obstacle_clearance_m"], "m", 2)
        lines.append(f"  obstacle clearance {clearance} (hull centre to obstacle edge)")
        av = m.get("avoidance_formation_error_m")
        if av:
            lines.append(f"  formation error near obstacles  max {format_value(av['max'], 'm')}  "
                         f"rms {format_value(av['rms'], 'm')}")
    if m.get("reached_goal") is not None:
        lines.append(f"  reached goal       {format_value(m['reached_goal'])}  "
                     f"after {format_value(m['time_to_goal_s'], 's', 1)}")
    if "runs" not in m:
        if m["settle_times_s"]:
            lines.append("  settle after changes " + ", ".join(format_value(x, "s", 1) for x in m["settle_times_s"]))
        if m["final_distances_m"]:
            lines.append("  final distances    "
                         + ", ".join(f"{k}: {v:.2f} m" for k, v in m["final_distances_m"].items()))
        for e in m.get("schedule_refusals", []):
            lines.append(f"  refused: {e}")
        for e in m.get("encounters", []):
            lines.append(f"  encounter          obstacle {e['obstacle']}: {e['situation']}, passed on the "
                         f"{e['passed_side']} side, closest {e['cpa_m']:.2f} m, "
                         f"{'compliant' if e['compliant'] else 'NOT compliant'}")
    elif m.get("settle_times_s_max") is not None:
        lines.append(f"  settle after changes (worst) {format_value(m['settle_times_s_max'], 's', 1)}")
    lines.append(f"  saturated commands {format_value(m['commands_saturated_fraction'] * 100.0, '%', 1)}")
    rx, rxp, late = m.get("receiver_error_m"), m.get("receiver_pair_error_m"), m.get("late_formation_error_m")
    if rx and rx.get("rms") and late:
        # with a real receiver the formation error is read beside what the receivers cause
        lines.append(f"  late formation err max {format_value(late['max'], 'm')}  "
                     f"rms {format_value(late['rms'], 'm')}  "
                     f"(last half; receivers: fix error rms {format_value(rx['rms'], 'm')}, "
                     f"pair distance error rms {format_value(rxp['rms'] if rxp else None, 'm')})")
    return lines
