"""`usv-gs`: the ground station's command line (a table of subcommands).

Exit codes: 0 done, 1 failed or refused, 2 bad usage or bad config.

This module is the parser and the dispatch; the subcommands live by job: run.py (run, keygen),
operator_commands.py (status, shape, scale, goto, hold, resume, abort, release), offline.py (simulate,
metrics, plot), docs.py (params, dialect, tlogdump); common.py holds the exit codes and argument types.
"""
from __future__ import annotations

import argparse
import logging
import os
import sys
from collections.abc import Callable, Sequence

from analysis.report import aggregate, summary_lines
from usv_common.errors import ConfigError, UsvError
from usv_cli.common import EXIT_FAIL, EXIT_NO_GS, EXIT_OK, EXIT_USAGE
from usv_cli.docs import _dialect_args, _tlogdump_args, cmd_dialect, cmd_params, cmd_tlogdump, params_markdown
from usv_cli.offline import _metrics_args, _plot_args, _simulate_args, cmd_metrics, cmd_plot, cmd_simulate
from usv_cli.operator_commands import (_gs_arg, _goto_args, _release_args, _scale_args, _shape_args, _status_args,
                                       check_goto, cmd_operator, cmd_status, status_rows)
from usv_cli.run import _keygen_args, _run_args, cmd_keygen, cmd_run

# what other packages import from here (the entry point, the summary, the parameter reference)
__all__ = ["COMMANDS", "EXIT_FAIL", "EXIT_NO_GS", "EXIT_OK", "EXIT_USAGE", "HELP", "aggregate", "build_parser",
           "check_goto", "cmd_dialect", "cmd_keygen", "cmd_metrics", "cmd_operator", "cmd_params", "cmd_plot",
           "cmd_run", "cmd_simulate", "cmd_status", "cmd_tlogdump", "main", "params_markdown", "status_rows",
           "summary_lines"]


Command = tuple[str, Callable[[argparse.ArgumentParser], None], Callable[[argparse.Namespace], int]]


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
    level = (logging.WARNING if args.quiet else logging.DEBUG if args.verbose > 1
             else logging.INFO if args.verbose else logging.WARNING)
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
