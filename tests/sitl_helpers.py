"""Helpers for SITL tests: run the real processes on 127.0.0.1 and check none is left behind."""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from groundstation.sitl import launch


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    # a zombie is dead for our purposes (reaped by its parent soon)
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split()[2] != "Z"
    except OSError:
        return False


def run_sitl(scenario: str | Path, run_dir: Path, speedup: float = 5.0, seed: int | None = None,
             timeout_s: float = 240.0) -> tuple[int, dict[str, Any] | None, list[int]]:
    """Run a mission as separate processes; return (exit code, metrics from the tlog, child pids)."""
    code, metrics, fleet = launch(str(scenario), speedup, seed, None, run_dir, timeout_s, live=False)
    return code, metrics, fleet.pids()


def assert_no_orphans(pids: list[int]) -> None:
    alive = [p for p in pids if pid_alive(p)]
    assert not alive, f"processes left behind: {alive}"
