"""`usv-gs`: the ground station's command line (a table of subcommands).

Exit codes: 0 done, 1 failed or refused, 2 bad usage or bad config.
"""
from __future__ import annotations

import argparse
import json
import logging
import math
import sys
from typing import Any, Callable, Sequence

from usv_common.errors import ConfigError, UsvError

log = logging.getLogger(__name__)

EXIT_OK, EXIT_FAIL, EXIT_USAGE = 0, 1, 2

# How a sweep reduces each metric to its worst case.
_WORST_MIN = {"min_separation_m", "min_obstacle_clearance_m", "realtime_factor"}
_WORST_MAX = {"time_to_form_s", "time_to_goal_s", "commands_saturated_fraction", "reference_distance_error_m",
              "wall_time_s", "reference_path_length_m"}


def _parse_seeds(text: str) -> list[int]:
    try:
        if "-" in text:
            a, b = text.split("-", 1)
            lo, hi = int(a), int(b)
        else:
            lo = hi = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected A-B (e.g. 0-99), got {text!r}") from None
    if lo < 0 or hi < lo:
        raise argparse.ArgumentTypeError(f"expected 0 <= A <= B, got {text!r}")
    return list(range(lo, hi + 1))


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
    for key in ("formation_error_m", "tracking_error_m"):
        stats: dict[str, float | None] = {}
        for s in ("max", "rms"):
            present = [r[key][s] for r in runs if r[key][s] is not None]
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


def _fmt(v: Any, unit: str = "", nd: int = 3) -> str:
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
        f"  time to form       {_fmt(m['time_to_form_s'], 's', 1)}",
        f"  formation error    max {_fmt(fe['max'], 'm')}  rms {_fmt(fe['rms'], 'm')}  (steady window)",
        f"  tracking error     max {_fmt(te['max'], 'm')}  rms {_fmt(te['rms'], 'm')}  (steady window)",
        f"  min separation     {_fmt(m['min_separation_m'], 'm', 2)}"
        + (f"  (worst seed {m['worst_separation_seed']})" if "runs" in m else ""),
    ]
    if m.get("min_obstacle_clearance_m") is not None:
        lines.append(f"  obstacle clearance {_fmt(m['min_obstacle_clearance_m'], 'm', 2)} (hull centre to obstacle edge)")
    if m.get("reached_goal") is not None:
        lines.append(f"  reached goal       {_fmt(m['reached_goal'])}  after {_fmt(m['time_to_goal_s'], 's', 1)}")
    if "runs" not in m:
        if m["settle_times_s"]:
            lines.append("  settle after changes " + ", ".join(_fmt(x, "s", 1) for x in m["settle_times_s"]))
        if m["final_distances_m"]:
            lines.append("  final distances    " + ", ".join(f"{k}: {v:.2f} m" for k, v in m["final_distances_m"].items()))
        for e in m.get("schedule_refusals", []):
            lines.append(f"  refused: {e}")
    elif m.get("settle_times_s_max") is not None:
        lines.append(f"  settle after changes (worst) {_fmt(m['settle_times_s_max'], 's', 1)}")
    lines.append(f"  saturated commands {_fmt(m['commands_saturated_fraction'] * 100.0, '%', 1)}")
    return lines


def cmd_simulate(args: argparse.Namespace) -> int:
    from groundstation.lockstep import simulate
    from groundstation.metrics import compute_metrics
    from groundstation.scenario import load_scenario

    sc = load_scenario(args.scenario, args.setting)
    seeds = args.seeds if args.seeds is not None else [args.seed if args.seed is not None else sc.seed]
    runs = []
    for k, seed in enumerate(seeds):
        m = compute_metrics(simulate(sc, seed))
        runs.append(m)
        if len(seeds) > 1 and not args.quiet:
            print(f"[{k + 1}/{len(seeds)}] seed {seed}: min separation {_fmt(m['min_separation_m'], 'm', 2)}, "
                  f"formed {_fmt(m['time_to_form_s'], 's', 1)}", file=sys.stderr, flush=True)
    result = runs[0] if len(runs) == 1 else aggregate(runs)
    for line in summary_lines(result):
        print(line)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(result, fh, indent=2)
            fh.write("\n")
    return EXIT_OK


def params_markdown() -> str:
    """Every parameter group as Markdown tables (the reference in config/README.md)."""
    from groundstation.scenario import PARAM_GROUPS, PAPER_OVERRIDES
    from usv_common.params import describe

    out = []
    for group, cls in PARAM_GROUPS.items():
        out.append(f"### `params.{group}`\n")
        doc = (cls.__doc__ or "").strip().splitlines()[0]
        out.append(f"{doc}\n")
        out.append("| key | unit | range | default | paper | meaning |")
        out.append("|---|---|---|---|---|---|")
        paper = PAPER_OVERRIDES.get(group, {})
        for name, unit, rng, default, meaning in describe(cls):
            p = repr(paper[name]) if name in paper else ""
            out.append(f"| `{name}` | {unit} | {rng} | {default} | {p} | {meaning} |")
        out.append("")
    return "\n".join(out)


def cmd_params(args: argparse.Namespace) -> int:
    print(params_markdown())
    return EXIT_OK


Command = tuple[str, Callable[[argparse.ArgumentParser], None], Callable[[argparse.Namespace], int]]


def _simulate_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="scenario YAML file (see config/README.md)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--seed", type=int, default=None, help="seed of the random start (default: the file's seed)")
    g.add_argument("--seeds", type=_parse_seeds, default=None, metavar="A-B",
                   help="sweep seeds A..B inclusive; prints progress, reports the worst case")
    p.add_argument("--setting", choices=("default", "paper"), default=None,
                   help="override the file's setting: 'paper' follows the text literally (default: the file's)")
    p.add_argument("--json", metavar="FILE", default=None, help="write the metrics as JSON to FILE")


COMMANDS: list[Command] = [
    ("simulate", _simulate_args, cmd_simulate),
    ("params", lambda p: None, cmd_params),
]
HELP = {
    "simulate": "run a scenario in the lockstep simulator and report its metrics",
    "params": "print every parameter with its unit, range, default and meaning (Markdown)",
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="usv-gs", description="USV formation ground station",
                                     formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    parser.add_argument("-q", "--quiet", action="store_true", help="only warnings and the result")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, add_args, handler in COMMANDS:
        sp = sub.add_parser(name, help=HELP[name], description=HELP[name],
                            formatter_class=argparse.ArgumentDefaultsHelpFormatter)
        add_args(sp)
        sp.set_defaults(handler=handler)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: 2 for bad usage, 0 for --help
        return int(exc.code or 0)
    level = logging.WARNING if args.quiet else logging.DEBUG if args.verbose > 1 else logging.INFO if args.verbose else logging.WARNING
    logging.basicConfig(level=level, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    if not getattr(args, "handler", None):
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    try:
        return int(args.handler(args))
    except ConfigError as exc:
        print(f"usv-gs: config refused: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except UsvError as exc:
        print(f"usv-gs: {exc}", file=sys.stderr)
        return EXIT_FAIL


if __name__ == "__main__":
    sys.exit(main())
