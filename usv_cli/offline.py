"""usv-gs subcommands that work on files, not on a running fleet: simulate (one run, a seed sweep or the
DWA comparison), metrics (of a recorded tlog) and plot.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

from analysis.report import aggregate, summary_lines
from analysis.report import format_value as _fmt  # the name the moved bodies use
from usv_cli.common import EXIT_FAIL, EXIT_OK, EXIT_USAGE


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


def _positive_hz(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a rate in Hz, got {text!r}") from None
    if not (math.isfinite(v) and 0.0 < v <= 1000.0):
        raise argparse.ArgumentTypeError(f"rate must be in (0, 1000] Hz, got {text!r}")
    return v


def _simulate_compare(sc: Any, args: argparse.Namespace) -> int:
    """Experiment 4.5: both evaluation functions, side by side, on the scenario and on random fields."""
    import dataclasses

    from simulation.dwa_compare import CompareScenario, FieldSpec, compare_evaluations, format_comparison
    from planner.dwa import DwaState
    from groundstation.goal_guidance import body_radius_m, rim
    from simulation.lockstep import simulate
    from analysis.metrics import compute_metrics

    cfg = sc.gs_config()
    shape = sc.shapes[sc.shape]
    path = sc.path
    r_rim, v_rim = rim(cfg, shape, sc.scale)
    csc = CompareScenario(sc.name, DwaState(path.start_xy[0], path.start_xy[1], path.heading_rad, 0.0, 0.0),
                          path.goal_xy, sc.obstacles, body_radius_m(cfg, shape, sc.scale), r_rim, v_rim,
                          sc.duration_s)
    seeds = args.seeds if args.seeds is not None else list(range(20))
    spec = FieldSpec(sc.compare.field_count, float(max(path.goal_xy)), sc.compare.radius_min_m,
                     sc.compare.radius_max_m)
    report = compare_evaluations(csc, sc.params.dwa, len(seeds), spec, sc.compare.use_route, seeds[0])
    mode = "full navigator" if sc.compare.use_route else "bare DWA, as the paper"
    print(f"DWA evaluation functions compared ({mode}; unicycle rollout of the planned commands)")
    for line in format_comparison(report):
        print(line)
    # the same mission with the fleet in the loop, once per evaluation
    print(f"lockstep mission with the vessels, per evaluation (seed {sc.seed}):")
    fleet: dict[str, Any] = {}
    for e in ("original", "improved"):
        p = dataclasses.replace(sc.params, dwa=dataclasses.replace(sc.params.dwa, evaluation=e))
        m = compute_metrics(simulate(dataclasses.replace(sc, params=p)))
        fleet[e] = m
        print(f"  {e:9s} reached={m['reached_goal']} time_to_goal_s={_fmt(m['time_to_goal_s'], '', 1)} "
              f"path_length_m={m['reference_path_length_m']:.1f} "
              f"min_obstacle_clearance_m={_fmt(m['min_obstacle_clearance_m'], '', 2)}")
    if args.json:
        def run_dict(r: Any) -> dict[str, Any]:
            return {"reached": r.reached, "time_to_goal_s": r.time_to_goal_s, "path_length_m": r.path_length_m,
                    "min_clearance_m": r.min_clearance_m, "turn_reversals": r.reversals, "failure": r.failure}
        doc = {"scenario": sc.name, "mode": mode, "single": {e: run_dict(r) for e, r in report.single.items()},
               "fields": {e: dataclasses.asdict(s) for e, s in report.fields.items()}, "seeds": seeds,
               "both_reached": report.both_reached, "fleet": fleet}
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(doc, fh, indent=2, default=float)
            fh.write("\n")
    if args.plot:
        from pathlib import Path

        from analysis.plots import plot_dwa_runs
        print(f"  wrote {plot_dwa_runs(report.single, csc, Path(args.plot) / f'{sc.name}_dwa_compare.png')}")
    return EXIT_OK


def cmd_simulate(args: argparse.Namespace) -> int:
    from simulation.lockstep import simulate
    from groundstation.scenario import load_scenario
    from analysis.sweep import Job, run_jobs

    sc = load_scenario(args.scenario, args.setting)
    if sc.compare is not None:
        return _simulate_compare(sc, args)
    if args.jobs is not None and args.jobs < 1:
        print(f"usv-gs simulate: --jobs must be >= 1, got {args.jobs}", file=sys.stderr)
        return EXIT_USAGE
    seeds = args.seeds if args.seeds is not None else [args.seed if args.seed is not None else sc.seed]

    def progress(k: int, total: int, m: dict[str, Any]) -> None:
        if total > 1 and not args.quiet:
            print(f"[{k}/{total}] seed {m['seed']}: min separation {_fmt(m['min_separation_m'], 'm', 2)}, "
                  f"formed {_fmt(m['time_to_form_s'], 's', 1)}", file=sys.stderr, flush=True)

    runs = run_jobs([Job(args.scenario, s, args.setting) for s in seeds], args.jobs, progress)
    for m in runs:
        m.pop("tag", None)
    result = runs[0] if len(runs) == 1 else aggregate(runs)
    for line in summary_lines(result):
        print(line)
    # the figures and the time series are of the last seed, run again here (the sweep kept only metrics)
    last_record = simulate(sc, seeds[-1]) if (args.plot or args.record) else None
    if args.plot and last_record is not None:
        from pathlib import Path

        from analysis.plots import plot_run
        for p in plot_run(last_record, Path(args.plot), prefix=f"{sc.name}_"):
            print(f"  wrote {p}")
    if args.record and last_record is not None:
        from analysis.record_csv import write_record
        rows = write_record(last_record, args.record, args.record_rate)
        print(f"  recorded {rows} rows (seed {last_record.seed}) to {args.record}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(result, fh, indent=2)
            fh.write("\n")
    return EXIT_OK


def _simulate_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="scenario YAML file (see config/README.md)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--seed", type=int, default=None, help="seed of the random start (default: the file's seed)")
    g.add_argument("--seeds", type=_parse_seeds, default=None, metavar="A-B",
                   help="sweep seeds A..B inclusive; prints progress, reports the worst case")
    p.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="run a sweep on N processes (default: every core); the same result as one process")
    p.add_argument("--setting", choices=("default", "paper"), default=None,
                   help="override the file's setting: 'paper' follows the text literally (default: the file's)")
    p.add_argument("--json", metavar="FILE", default=None, help="write the metrics as JSON to FILE")
    p.add_argument("--plot", metavar="DIR", default=None,
                   help="write the run's figures (PNG) into DIR (needs the plot extra: matplotlib)")
    p.add_argument("--record", metavar="FILE.csv", default=None,
                   help="write the run's time series (t_s,kind,id,x_m,y_m,yaw_rad,speed_m_s) to FILE.csv "
                        "(with --seeds: the last seed)")
    p.add_argument("--record-rate", metavar="HZ", type=_positive_hz, default=None,
                   help="rows at this rate instead of every ground-station tick")


def _recorded(tlog: Any, scenario_arg: str | None, setting: str | None, what: str) -> Any:
    """(scenario, record) of a tlog, its scenario beside it unless given; or an exit code."""
    from pathlib import Path

    from groundstation.scenario import load_scenario
    from analysis.tlog_metrics import record_from_tlog

    scenario = Path(scenario_arg) if scenario_arg else Path(tlog).parent / "scenario.yaml"
    if not scenario.exists():
        print(f"usv-gs {what}: no scenario beside {tlog}; give it with --scenario", file=sys.stderr)
        return EXIT_USAGE
    sc = load_scenario(scenario, setting)
    try:
        return sc, record_from_tlog(tlog, sc)
    except (OSError, ValueError) as exc:
        print(f"usv-gs {what}: {exc}", file=sys.stderr)
        return EXIT_FAIL


def cmd_metrics(args: argparse.Namespace) -> int:
    from pathlib import Path

    from analysis.tlog_metrics import metrics_of_record

    got = _recorded(Path(args.tlog), args.scenario, args.setting, "metrics")
    if isinstance(got, int):
        return got
    sc, rec = got
    m = metrics_of_record(rec, sc, args.tlog)
    for line in summary_lines(m):
        print(line)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(m, fh, indent=2)
            fh.write("\n")
    return EXIT_OK


def _metrics_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("tlog", help="a mission tlog (from usv-gs run or usv-sitl)")
    p.add_argument("--scenario", default=None, help="the mission file (default: scenario.yaml beside the tlog)")
    p.add_argument("--setting", choices=("default", "paper"), default=None, help="the setting the run used")
    p.add_argument("--json", metavar="FILE", default=None, help="write the metrics as JSON to FILE")


def cmd_plot(args: argparse.Namespace) -> int:
    from pathlib import Path

    from simulation.lockstep import simulate
    from analysis.plots import plot_run
    from groundstation.scenario import load_scenario

    run = Path(args.run)
    if run.suffix == ".csv":
        from analysis.record_csv import RecordError, read_record
        if args.scenario is None:
            print("usv-gs plot: a --record CSV needs --scenario (the scenario it was recorded from)", file=sys.stderr)
            return EXIT_USAGE
        sc = load_scenario(args.scenario, args.setting)
        try:
            rec = read_record(run, sc)
        except (OSError, RecordError) as exc:
            print(f"usv-gs plot: {exc}", file=sys.stderr)
            return EXIT_USAGE
    elif run.suffix == ".tlog" or run.is_dir():
        got = _recorded(run / "mission.tlog" if run.is_dir() else run, args.scenario, args.setting, "plot")
        if isinstance(got, int):
            return got
        sc, rec = got
    else:
        sc = load_scenario(run, args.setting)   # a scenario: run it in the lockstep simulator first
        rec = simulate(sc, args.seed)
    for p in plot_run(rec, Path(args.out), prefix=f"{sc.name}_"):
        print(f"wrote {p}")
    return EXIT_OK


def _plot_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("run", help="a run folder or its mission.tlog (SITL), a --record CSV (with --scenario), "
                               "or a scenario YAML (lockstep run)")
    p.add_argument("--out", required=True, help="folder for the PNG figures")
    p.add_argument("--scenario", default=None, help="the mission file of a tlog (default: scenario.yaml beside it) "
                                                    "or of a CSV (required)")
    p.add_argument("--setting", choices=("default", "paper"), default=None, help="the setting to run or that was run")
    p.add_argument("--seed", type=int, default=None, help="seed of a lockstep run (default: the file's)")
