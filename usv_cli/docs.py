"""usv-gs subcommands that document the fleet for people and other tools: params (every parameter as
Markdown), dialect (the fleet's MAVLink dialect for pymavlink's tools) and tlogdump (mavlogdump.py with it).
"""
from __future__ import annotations

import argparse
import sys

from usv_cli.common import EXIT_OK, EXIT_USAGE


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
