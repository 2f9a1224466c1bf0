"""What every usv-gs subcommand shares: the exit codes and the bounded-number argument type.

Exit codes: 0 done, 1 failed or refused, 2 bad usage or bad config, 3 no ground station running (the
operator's commands).  Names with an underscore are the usv_cli package's own, not for other packages.
"""
from __future__ import annotations

import argparse
import math
from collections.abc import Callable

EXIT_OK, EXIT_FAIL, EXIT_USAGE = 0, 1, 2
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
