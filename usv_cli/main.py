"""`usv-gs`: the ground station's command line (a table of subcommands).

Exit codes: 0 done, 1 failed or refused, 2 bad usage or bad config.
"""
from __future__ import annotations

import argparse
import json
import logging
import math
import os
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


def _positive_hz(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a rate in Hz, got {text!r}") from None
    if not (math.isfinite(v) and 0.0 < v <= 1000.0):
        raise argparse.ArgumentTypeError(f"rate must be in (0, 1000] Hz, got {text!r}")
    return v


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
        av = m.get("avoidance_formation_error_m")
        if av:
            lines.append(f"  formation error near obstacles  max {_fmt(av['max'], 'm')}  rms {_fmt(av['rms'], 'm')}")
    if m.get("reached_goal") is not None:
        lines.append(f"  reached goal       {_fmt(m['reached_goal'])}  after {_fmt(m['time_to_goal_s'], 's', 1)}")
    if "runs" not in m:
        if m["settle_times_s"]:
            lines.append("  settle after changes " + ", ".join(_fmt(x, "s", 1) for x in m["settle_times_s"]))
        if m["final_distances_m"]:
            lines.append("  final distances    " + ", ".join(f"{k}: {v:.2f} m" for k, v in m["final_distances_m"].items()))
        for e in m.get("schedule_refusals", []):
            lines.append(f"  refused: {e}")
        for e in m.get("encounters", []):
            lines.append(f"  encounter          obstacle {e['obstacle']}: {e['situation']}, passed on the "
                         f"{e['passed_side']} side, closest {e['cpa_m']:.2f} m, "
                         f"{'compliant' if e['compliant'] else 'NOT compliant'}")
    elif m.get("settle_times_s_max") is not None:
        lines.append(f"  settle after changes (worst) {_fmt(m['settle_times_s_max'], 's', 1)}")
    lines.append(f"  saturated commands {_fmt(m['commands_saturated_fraction'] * 100.0, '%', 1)}")
    rx, rxp, late = m.get("receiver_error_m"), m.get("receiver_pair_error_m"), m.get("late_formation_error_m")
    if rx and rx.get("rms") and late:
        # with a real receiver the formation error is read beside what the receivers cause
        lines.append(f"  late formation err max {_fmt(late['max'], 'm')}  rms {_fmt(late['rms'], 'm')}  "
                     f"(last half; receivers: fix error rms {_fmt(rx['rms'], 'm')}, "
                     f"pair distance error rms {_fmt(rxp['rms'] if rxp else None, 'm')})")
    return lines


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


def cmd_run(args: argparse.Namespace) -> int:
    import os
    import signal
    from pathlib import Path

    from groundstation.process import GroundStation
    from groundstation.scenario import load_scenario
    from usv_common.clock import MonotonicClock, ScaledClock
    from usv_common.mavlink.fleet_link import FleetSocket
    from usv_common.mavlink.tlog import TlogWriter
    from usv_common.mavlink.transports import open_fleet_link

    from groundstation import control as ctl
    from usv_common.connection import check_connection, check_fleet_connection

    sc = load_scenario(args.mission, args.setting)
    if not args.speedup > 0:
        print("usv-gs run: --speedup must be > 0", file=sys.stderr)
        return EXIT_USAGE
    # every link checked before anything opens (ConfigError: exit 2); the control link is for local users only
    check_fleet_connection(args.fleet, "--fleet", "", allow_port_0=True)
    check_connection(args.control, "--control", "", ("udpin",), allow_port_0=True, loopback_only=True)
    if args.gcs != "none":
        check_connection(args.gcs, "--gcs", "", ("udpin", "udpout"), allow_port_0=True)
    if args.link_capacity is not None:
        from usv_common.airtime import parse_capacity
        parse_capacity(args.link_capacity, "--link-capacity", "")   # ConfigError (exit 2) before anything opens
    try:
        ctl.secure_registry(create=True)
    except ctl.RegistryRefused as exc:
        print(f"usv-gs run: refused: {exc}", file=sys.stderr)
        return EXIT_FAIL
    run_dir = Path(args.run_dir)
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
        _file_log(run_dir / "groundstation.log")
    except OSError as exc:   # read-only, full or not a folder: say so before anything starts
        print(f"usv-gs run: cannot write to the run folder {run_dir}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_FAIL
    key = None
    if args.key:
        from usv_common.mavlink.signing import load_key
        key = load_key(args.key)      # ConfigError (exit 2) for a missing, malformed or readable key file
    # before the links: a radio's RADIO_STATUS is stamped on the process's clock
    clock = ScaledClock(args.speedup) if args.speedup != 1.0 else MonotonicClock()
    try:
        fleet = open_fleet_link(args.fleet, key=key, clock=clock.now)
    except OSError as exc:
        print(f"usv-gs run: cannot open the fleet link {args.fleet}: {exc}", file=sys.stderr)
        return EXIT_FAIL
    gcs = None
    if args.gcs != "none":
        from groundstation.gcs_link import GcsLink, parse_sysids
        from usv_common.mavlink.signing import load_key
        try:
            gcs_key = load_key(args.gcs_key) if args.gcs_key else None   # the GCS link's own key, not the fleet's
            gcs = GcsLink(FleetSocket(args.gcs, key=gcs_key), parse_sysids(args.gcs_sysids), gcs_key)
        except (OSError, ConfigError) as exc:
            print(f"usv-gs run: cannot open the GCS output {args.gcs}: {exc}", file=sys.stderr)
            return EXIT_USAGE
    # operator commands must be signed with this run's key, kept in the 0600 registry entry (README: Security)
    control_key = ctl.new_control_key()
    try:
        control = FleetSocket(args.control, key=control_key)
    except OSError as exc:
        print(f"usv-gs run: cannot open the control link {args.control}: {exc}", file=sys.stderr)
        return EXIT_FAIL
    name = args.name or sc.name
    try:
        if any(g["name"] == name for g in ctl.running()):
            name = f"{name}-{os.getpid()}"
        reg = ctl.register(name, int(control.address.rsplit(":", 1)[1]), run_dir, control_key)
    except (ctl.RegistryRefused, OSError) as exc:
        print(f"usv-gs run: refused: cannot register the control link: {exc}", file=sys.stderr)
        control.close()
        fleet.close()
        return EXIT_FAIL
    try:
        tlog = TlogWriter(args.tlog or run_dir / "mission.tlog")
        # the mission beside its record, so `usv-gs metrics RUN/mission.tlog` can judge it alone
        (run_dir / "scenario.yaml").write_text(Path(args.mission).read_text())
    except OSError as exc:
        ctl.unregister(reg)
        print(f"usv-gs run: cannot write the mission record in {run_dir}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_FAIL
    print(f"usv-gs fleet {fleet.address}", flush=True)
    print(f"usv-gs control {name} {control.address}", flush=True)
    if gcs is not None:
        print(f"usv-gs gcs {gcs.sock.address}", flush=True)
    stop = {"flag": False}

    def on_signal(signum: int, frame: object) -> None:
        stop["flag"] = True

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    status = (lambda line: print(line, flush=True)) if not args.quiet else None
    gs = GroundStation(sc, fleet, clock, sc.origin, tlog, args.wait_timeout, status,
                       checkpoint=run_dir / "checkpoint.json", resume=args.resume, control=control, gcs=gcs,
                       link_capacity=args.link_capacity)
    if key is not None:
        fleet.sign_outgoing(gs.codec.mav)
        log.info("fleet link signed (MAVLink 2 signing)")
    try:
        result = gs.run(lambda: stop["flag"])
    finally:
        ctl.unregister(reg)
        tlog.close()
        fleet.close()
        control.close()
        if gcs is not None:
            gcs.close()
    c = gs.counters
    fc = fleet.counters
    cc = control.counters
    (log.warning if cc.rx_rejected_signing else log.info)(
        "control link: %d operator commands refused (unsigned %d, bad signature %d, replayed %d, stale %d)",
        cc.rx_rejected_signing, cc.rx_unsigned, cc.rx_bad_signature, cc.rx_replayed, cc.rx_stale)
    print(f"usv-gs result {result or 'stopped'} broadcasts {c.broadcasts} broadcast_bytes {c.broadcast_bytes} "
          f"forwarded_bytes {c.forwarded_bytes} announce_bytes {c.announce_bytes} rejected {sum(c.rejected.values())} "
          f"signing_rejected {getattr(fc, 'rx_rejected_signing', 0)} unsigned {getattr(fc, 'rx_unsigned', 0)} "
          f"bad_signature {getattr(fc, 'rx_bad_signature', 0)} replayed {getattr(fc, 'rx_replayed', 0)} "
          f"gcs_rejected {gs.link_rejections().get('gcs', 0)} control_rejected {gs.link_rejections()['control']} "
          f"fleet_shared {int(fleet.shared)} rx_duplicate {fc.rx_duplicate} tx_dropped {fc.tx_dropped}",
          flush=True)
    if gs.recording_failed:
        # stdout: usv-sitl reads it; the mission itself went on
        print(f"usv-gs recording FAILED: {gs.recording_failed} ({tlog.dropped} packets not recorded)", flush=True)
    return EXIT_OK if result == "completed" else EXIT_FAIL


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


def cmd_tlogdump(args: argparse.Namespace) -> int:
    """pymavlink's mavlogdump.py with the fleet dialect registered (nothing written to site-packages)."""
    import os
    import runpy

    from usv_common.mavlink.dialect import register_with_pymavlink

    os.environ["MAVLINK20"] = "1"
    name = register_with_pymavlink()
    argv = ["mavlogdump.py", "--dialect", name] + list(args.mavlogdump_args) + [args.tlog]
    old = sys.argv
    sys.argv = argv
    try:
        runpy.run_module("pymavlink.tools.mavlogdump", run_name="__main__")
    except SystemExit as exc:
        return int(exc.code or 0)
    finally:
        sys.argv = old
    return EXIT_OK


def _tlogdump_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("tlog", help="a tlog to print")
    p.add_argument("mavlogdump_args", nargs=argparse.REMAINDER,
                   help="options passed to mavlogdump.py, e.g. --types USV_STATE (put them after the file)")


def cmd_dialect(args: argparse.Namespace) -> int:
    """The fleet dialect for pymavlink's own tools: installed beside pymavlink's dialects, or its XML to a folder."""
    from pathlib import Path

    from usv_common.mavlink import dialect

    if args.action == "install":
        module, written = dialect.install(Path(args.target) if args.target else None)
        print(f"{'installed' if written else 'already installed'}: {module} "
              f"(mavlogdump.py --dialect {dialect.NAME}; mavgraph.py needs MAVLINK20=1 in its environment)")
    else:
        if not args.target:
            print("usv-gs dialect xml: give the folder to write the XML into", file=sys.stderr)
            return EXIT_USAGE
        for p in dialect.write_xml(Path(args.target)):
            print(f"wrote {p}")
        print(f"mavgen: mavgen.py --lang Python3 --wire-protocol 2.0 -o {dialect.NAME} "
              f"{Path(args.target) / dialect.XML.name}   (writes {dialect.NAME}.py)")
    return EXIT_OK


def _dialect_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("action", choices=("install", "xml"),
                   help="install: the generated module into the installed pymavlink's dialects/v20 (idempotent); "
                        "xml: usvfleet.xml with the pymavlink XML it includes, into TARGET")
    p.add_argument("target", nargs="?", default=None,
                   help="xml: the folder to write; install: another dialects/v20 folder (default: pymavlink's)")


EXIT_NO_GS = 3


def _number(lo: float, hi: float, what: str, lo_open: bool = False) -> Callable[[str], float]:
    """An argparse type: a finite number in [lo, hi] (or (lo, hi] with lo_open), else a usage error (exit 2)."""
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{what}: expected a number, got {text[:40]!r}") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"{what}: expected a finite number, got {text[:40]!r}")
        if v < lo or v > hi or (lo_open and v == lo):
            raise argparse.ArgumentTypeError(f"{what}: {v:g} is out of range {'(' if lo_open else '['}{lo:g}, {hi:g}]")
        return v
    return parse


def _scale_range() -> tuple[float, float]:
    """The widest scale any mission can allow: the declared bounds of formation.scale_min and scale_max."""
    import dataclasses

    from groundstation.config import FormationParams
    meta = {f.name: f.metadata for f in dataclasses.fields(FormationParams)}
    return float(meta["scale_min"]["min"]), float(meta["scale_max"]["max"])


def check_goto(x: float, y: float, latlon: bool) -> str | None:
    """Why a goto's numbers cannot be a goal (before anything is sent), or None."""
    from groundstation.control import GOAL_MAX_M
    if latlon:
        if not (-90.0 <= x <= 90.0 and -180.0 <= y <= 180.0):
            return f"latitude {x:g} must be in [-90, 90] and longitude {y:g} in [-180, 180] degrees"
    elif max(abs(x), abs(y)) > GOAL_MAX_M:
        return f"goal ({x:g}, {y:g}) m is farther than {GOAL_MAX_M:g} m from the formation origin"
    return None


def _gs_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--gs", default=None, metavar="NAME", help="which running ground station (needed when several run)")
    p.add_argument("--timeout", type=_number(0.0, 600.0, "--timeout", lo_open=True), default=3.0,
                   help="seconds to wait for the answer, (0, 600]")


def _release_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("sysid", type=int, choices=range(1, 250), metavar="SYSID",
                   help="the vessel's system id, as usv-gs status shows it (1-249)")
    _gs_arg(p)


def _shape_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("name", help="a shape of the mission file")
    _gs_arg(p)


def _scale_args(p: argparse.ArgumentParser) -> None:
    lo, hi = _scale_range()
    p.add_argument("l", type=_number(lo, hi, "scale"),
                   help=f"the new scale l of eq. 6, in [{lo:g}, {hi:g}] (refused outside what eq. 11 and the mission allow)")
    _gs_arg(p)


def _goto_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("x", type=_number(-math.inf, math.inf, "X"), help="goal north of the formation origin (m), or latitude with --latlon (deg)")
    p.add_argument("y", type=_number(-math.inf, math.inf, "Y"), help="goal east of the formation origin (m), or longitude with --latlon (deg)")
    p.add_argument("--latlon", action="store_true", help="X Y are latitude and longitude in degrees")
    _gs_arg(p)


def _status_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="print JSON instead of the table")
    p.add_argument("--watch", type=_number(0.1, 3600.0, "--watch"), default=None, metavar="S",
                   help="refresh every S seconds until Ctrl-C, [0.1, 3600]")
    _gs_arg(p)


def _command_of(args: argparse.Namespace) -> tuple[int, dict[str, Any]]:
    from groundstation import control as c
    name = args.command
    if name == "shape":
        return c.CMD_SHAPE, {"text": args.name}
    if name == "scale":
        return c.CMD_SCALE, {"param1": args.l}
    if name == "goto":
        if args.latlon:
            return c.CMD_GOTO_LATLON, {"lat": args.x, "lon": args.y}
        return c.CMD_GOTO, {"param1": args.x, "param2": args.y}
    if name == "release":
        return c.CMD_RELEASE, {"param1": float(args.sysid)}
    return {"hold": c.CMD_HOLD, "resume": c.CMD_RESUME, "abort": c.CMD_ABORT}[name], {}


def _ask(args: argparse.Namespace, cmd: int, **kw: Any) -> Any:
    """(ground station, reply) for one command, or the exit code of why there is none."""
    from groundstation import control as c
    try:
        gs = c.find(args.gs)
        return gs, c.send_command(int(gs["port"]), cmd, timeout_s=args.timeout, key=bytes.fromhex(gs["key"]), **kw)
    except c.RegistryRefused as exc:
        print(f"usv-gs {args.command}: refused: {exc}", file=sys.stderr)
        return EXIT_FAIL
    except c.Ambiguous as exc:
        print(f"usv-gs {args.command}: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except c.NoGroundStation as exc:
        print(f"usv-gs {args.command}: {exc}", file=sys.stderr)
        return EXIT_NO_GS


def cmd_operator(args: argparse.Namespace) -> int:
    if args.command == "goto":
        why = check_goto(args.x, args.y, args.latlon)
        if why is not None:
            print(f"usv-gs goto: {why}", file=sys.stderr)
            return EXIT_USAGE
    cmd, kw = _command_of(args)
    got = _ask(args, cmd, **kw)
    if isinstance(got, int):
        return got
    gs, reply = got
    print(f"{gs['name']}: {'accepted' if reply.ok else 'refused'}: {reply.text}")
    return EXIT_OK if reply.ok else EXIT_FAIL


def status_rows(status: dict[str, Any]) -> list[dict[str, Any]]:
    """One row per vessel from a status answer."""
    import dataclasses
    from usv_common.mavlink.codec import ShapeAssembler
    asm = ShapeAssembler()
    ann = None
    for m in status.get("shape_chunks", []):
        ann = asm.add(m) or ann
    links = status["links"]
    # bring every vessel's last state to the same instant (states arrive at their own times)
    vessels = {}
    for v, s in status["vessels"].items():
        age = links.get(v, {}).get("state_age_s", 0.0)
        if s is not None and math.isfinite(age) and 0.0 < age < 5.0 and math.isfinite(s.yaw_rad):
            if math.isfinite(s.hull_vx_m_s) and math.isfinite(s.hull_vy_m_s):
                dx, dy = s.hull_vx_m_s * age, s.hull_vy_m_s * age
            else:
                dx, dy = s.speed_m_s * math.cos(s.yaw_rad) * age, s.speed_m_s * math.sin(s.yaw_rad) * age
            s = dataclasses.replace(s, hull_x_m=s.hull_x_m + dx, hull_y_m=s.hull_y_m + dy,
                                    target_x_m=s.target_x_m + dx, target_y_m=s.target_y_m + dy)
        vessels[v] = s
    scale = status.get("mission", {}).get("scale", 1.0)
    rows = []
    for v in sorted(set(vessels) | set(links)):
        s, ln = vessels.get(v), links.get(v, {})
        row: dict[str, Any] = {"vessel": v, "sysid": v + 1, "slot": s.slot if s else None,
                               "mode": ln.get("mode"), "armed": ln.get("armed"), "link_age_s": ln.get("age_s"),
                               "lost": ln.get("lost"), "x_m": s.hull_x_m if s else None,
                               "y_m": s.hull_y_m if s else None, "speed_m_s": s.speed_m_s if s else None,
                               "tracking_error_m": None, "neighbour_error_m": None,
                               "drift_x_m_s": s.drift_x_m_s if s else None,
                               "drift_y_m_s": s.drift_y_m_s if s else None,
                               "override": bool(s.health & 64) if s else False,
                               "health": s.health if s else None}
        if s is not None and math.isfinite(s.target_x_m):
            row["tracking_error_m"] = math.hypot(s.hull_x_m - s.target_x_m, s.hull_y_m - s.target_y_m)
        if s is not None and ann is not None and 0 <= s.slot < len(ann.shape.slots):
            worst = 0.0
            for u, o in vessels.items():
                if u == v or not (0 <= o.slot < len(ann.shape.slots)):
                    continue
                a, b = ann.shape.slots[s.slot], ann.shape.slots[o.slot]
                design = scale * math.hypot(a[0] - b[0], a[1] - b[1])
                worst = max(worst, abs(math.hypot(s.hull_x_m - o.hull_x_m, s.hull_y_m - o.hull_y_m) - design))
            row["neighbour_error_m"] = worst
        rows.append(row)
    return rows


def _drift_text(r: dict[str, Any]) -> str:
    """The drift estimate as speed and the direction it sets toward (degrees from north)."""
    x, y = r.get("drift_x_m_s"), r.get("drift_y_m_s")
    if x is None or y is None:
        return f"{'-':>9} {'-':>4}"
    return f"{math.hypot(x, y):>9.2f} {math.degrees(math.atan2(y, x)) % 360.0:>4.0f}"


def airtime_lines(doc: dict[str, Any] | None) -> list[str]:
    """The status table's airtime lines from the ground station's airtime document."""
    if not doc:
        return []
    def pct(x: Any) -> str:
        return f"{100 * x:.0f} %" if isinstance(x, (int, float)) else "-"
    cap = doc.get("capacity")
    out = [f"airtime: sent {doc.get('sent_b_s') or 0:.0f} B/s, heard {doc.get('heard_b_s') or 0:.0f} B/s"
           + (f", measured {pct(doc.get('measured'))} of {cap} (planned {pct(doc.get('planned'))}, target "
              f"{pct(doc.get('target'))}, {doc.get('verdict')})" if cap else " (no link capacity declared)")]
    cut = doc.get("cut") or {}
    if cut:
        out.append(("airtime OVERLOAD, at the floors: " if doc.get("verdict") == "overload" else "airtime cut: ")
                   + ", ".join(f"{k} {v[0]:g} -> {v[1]:g} Hz" for k, v in cut.items()))
    if doc.get("over_plan"):
        out.append("airtime ABOVE PLAN: does every vessel declare the same params.link.capacity?")
    return out


def cmd_status(args: argparse.Namespace) -> int:
    import time as _time

    from groundstation import control as c
    from usv_common.mavlink.ids import MODE_NAMES
    while True:
        got = _ask(args, c.CMD_STATUS)
        if isinstance(got, int):
            return got
        gs, reply = got
        st = reply.status or {}
        rows = status_rows(st)
        mission = st.get("mission", {})
        if args.json:
            print(json.dumps({"ground_station": gs["name"], "answer": reply.text, "mission": mission, "vessels": rows,
                              "airtime": st.get("airtime")}, default=str))
        else:
            gd = mission.get("goal_distance_m")
            print(f"{gs['name']}: {reply.text}; t = {mission.get('time_s', 0.0):.1f} s; shape "
                  f"{mission.get('shape')} (v{mission.get('shape_version')}) scale {mission.get('scale', 1.0):.2f}"
                  + (f"; {gd:.1f} m to the goal" if gd is not None else ""))
            print(f"{'slot':>4} {'sysid':>5} {'mode':>8} {'armed':>5} {'link s':>6} {'north m':>8} {'east m':>8} "
                  f"{'speed':>6} {'track m':>7} {'nbr err m':>9} {'drift m/s':>9} {'from':>4}")
            for r in rows:
                def f(key: str, fmt: str) -> str:
                    v = r[key]
                    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, fmt)
                mode = MODE_NAMES.get(r["mode"], str(r["mode"])) if r["mode"] is not None else "-"
                print(f"{f('slot', 'd'):>4} {r['sysid']:>5} {mode:>8} {('yes' if r['armed'] else 'no'):>5} "
                      f"{f('link_age_s', '.1f'):>6} {f('x_m', '.1f'):>8} {f('y_m', '.1f'):>8} {f('speed_m_s', '.2f'):>6} "
                      f"{f('tracking_error_m', '.2f'):>7} {f('neighbour_error_m', '.2f'):>9} {_drift_text(r)}"
                      + ("  LOST" if r["lost"] else "") + ("  OUTSIDE FENCE" if (r["health"] or 0) & 32 else "")
                      + ("  OPERATOR OVERRIDE" if r["override"] else ""))
            for line in airtime_lines(st.get("airtime")):
                print(line)
        if args.watch is None:
            return EXIT_OK
        sys.stdout.flush()
        _time.sleep(args.watch)


def cmd_keygen(args: argparse.Namespace) -> int:
    from usv_common.mavlink.signing import keygen
    keygen(args.file)
    print(f"wrote a new 32-byte fleet key to {args.file} (mode 0600); copy it to every vessel over a secure channel")
    return EXIT_OK


def _keygen_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", help="the key file to create (refused if it exists)")


def _file_log(path: object) -> None:
    fh = logging.FileHandler(str(path))
    fh.setLevel(logging.INFO)
    fh.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
    root = logging.getLogger()
    root.addHandler(fh)
    if root.level > logging.INFO:
        for h in root.handlers:
            if h is not fh and h.level == logging.NOTSET:
                h.setLevel(root.level)
        root.setLevel(logging.INFO)


def _run_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("mission", help="mission or scenario YAML (its mission part is used)")
    p.add_argument("--fleet", default="udpin:127.0.0.1:14600",
                   help="fleet link: udpin:HOST:PORT to bind (port 0 lets the OS choose and prints it); on a "
                        "radio serial:DEVICE:BAUD, udpbcast:ADDR:PORT, mcast:GROUP:PORT[:IFACE_ADDR] or "
                        "udpmesh:HOST:PORT (shared media: each packet sent once, no forwarding)")
    p.add_argument("--setting", choices=("default", "paper"), default=None, help="override the file's setting")
    p.add_argument("--speedup", type=_number(0.0, 1000.0, "--speedup", lo_open=True), default=1.0, help="SITL only: run the clock S times faster (same S for every process)")
    p.add_argument("--run-dir", default="runs/gs", help="folder for the log and the tlog")
    p.add_argument("--tlog", default=None, help="tlog path (default RUN_DIR/mission.tlog)")
    p.add_argument("--wait-timeout", type=_number(0.0, 1e6, "--wait-timeout", lo_open=True), default=60.0, help="seconds (simulated) to wait for every vessel before giving up")
    p.add_argument("--key", default=None, metavar="FILE",
                   help="fleet signing key (usv-gs keygen FILE): sign everything sent, drop unsigned/forged/replayed")
    p.add_argument("--gcs", default="udpout:127.0.0.1:14550",
                   help="ground control station output (QGroundControl/MAVProxy): every vessel's heartbeat, "
                        "position, attitude, status and text; its requests to one vessel reach it, taken only from this "
                        "endpoint (udpin: the first GCS heard) and --gcs-sysids; 'none' = off")
    p.add_argument("--gcs-sysids", default="255,254", metavar="IDS",
                   help="GCS system ids whose requests are taken (comma-separated); others are dropped and counted")
    p.add_argument("--gcs-key", default=None, metavar="FILE",
                   help="MAVLink 2 signing on the GCS link with this key (not the fleet's): telemetry to the GCS "
                        "signed, unsigned or forged GCS input refused")
    p.add_argument("--control", default="udpin:127.0.0.1:0",
                   help="local control link for the operator's commands (udpin on 127.0.0.1 only; port 0: the "
                        "OS chooses); commands must be signed with the run's key from the registry")
    p.add_argument("--name", default=None, help="name the operator's commands use (--gs NAME); default the mission's")
    p.add_argument("--resume", action="store_true",
                   help="resume the mission of RUN_DIR/checkpoint.json (after a ground-station restart)")
    p.add_argument("--link-capacity", default=None, metavar="CAP",
                   help="the fleet link's capacity for the airtime allocation: none, bytes per second (5760) or a "
                        "radio preset (sik57, sik250, mesh); default the scenario's params.link.capacity; every "
                        "vessel must declare the same (README: Airtime)")


Command = tuple[str, Callable[[argparse.ArgumentParser], None], Callable[[argparse.Namespace], int]]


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


COMMANDS: list[Command] = [
    ("simulate", _simulate_args, cmd_simulate),
    ("params", lambda p: None, cmd_params),
    ("run", _run_args, cmd_run),
    ("metrics", _metrics_args, cmd_metrics),
    ("tlogdump", _tlogdump_args, cmd_tlogdump),
    ("dialect", _dialect_args, cmd_dialect),
    ("plot", _plot_args, cmd_plot),
    ("keygen", _keygen_args, cmd_keygen),
    ("status", _status_args, cmd_status),
    ("shape", _shape_args, cmd_operator),
    ("scale", _scale_args, cmd_operator),
    ("goto", _goto_args, cmd_operator),
    ("hold", _gs_arg, cmd_operator),
    ("resume", _gs_arg, cmd_operator),
    ("abort", _gs_arg, cmd_operator),
    ("release", _release_args, cmd_operator),
]
HELP = {
    "simulate": "run a scenario in the lockstep simulator and report its metrics",
    "params": "print every parameter with its unit, range, default and meaning (Markdown)",
    "run": "run a mission over the fleet link (MAVLink over UDP), recording a tlog",
    "metrics": "compute the metrics of a recorded mission from its tlog",
    "tlogdump": "print a tlog with pymavlink's mavlogdump.py, decoding the fleet's own messages",
    "dialect": "the fleet dialect for pymavlink's tools: install the module where --dialect usvfleet looks, or "
               "write its XML (with the MAVLink XML it includes) for mavgen",
    "status": "the running mission: one row per vessel (--json for scripts, --watch to refresh)",
    "shape": "switch the running formation to a named shape",
    "scale": "ramp the running formation to a scale",
    "goto": "send the running formation to a goal (fleet-frame metres, or --latlon)",
    "hold": "hold the fleet: every vessel to zero speed and its failsafe mode (LOITER)",
    "resume": "resume a held mission",
    "abort": "abort the mission: every vessel to its failsafe mode (LOITER) at once, for good",
    "release": "hand a vessel an operator took (mode change, disarm) back to the formation",
    "keygen": "write a new per-fleet MAVLink 2 signing key, readable by its owner only",
    "plot": "write a run's figures (trajectories, neighbour, reference and obstacle distances) as PNG",
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="usv-gs", description="USV formation ground station",
                                     formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    parser.add_argument("-q", "--quiet", action="store_true", help="only warnings and the result")
    # the same two options after the subcommand too (usv-gs run -v ...)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("-v", "--verbose", action="count", default=argparse.SUPPRESS, help="more log output")
    common.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS,
                        help="only warnings and the result")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, add_args, handler in COMMANDS:
        sp = sub.add_parser(name, help=HELP[name], description=HELP[name], parents=[common],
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
    except BrokenPipeError:
        # the reader went away (usv-gs ... | head): not an error of ours
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except ConfigError as exc:
        print(f"usv-gs: config refused: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except UsvError as exc:
        from analysis.plots import PlotUnavailable
        print(f"usv-gs: {exc}", file=sys.stderr)
        return EXIT_USAGE if isinstance(exc, PlotUnavailable) else EXIT_FAIL


if __name__ == "__main__":
    sys.exit(main())
