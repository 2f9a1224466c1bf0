"""Helpers for SITL tests: run the real processes on 127.0.0.1 and check none is left behind."""
from __future__ import annotations

import math

from pathlib import Path
from typing import Any

from groundstation.control import pid_alive as control_pid_alive
from sitl.launcher import launch
from usv_common.mavlink.parser import reset_parser


def pid_alive(pid: int) -> bool:
    if not control_pid_alive(pid):
        return False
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


class UdpTap:
    """A UDP relay between a client (learned from its first datagram) and a server, decoding what passes.

    For SITL tests that watch the vehicle link (commands, modes) without touching the processes.
    Runs in a thread; stops on close() or after max_s seconds.
    """

    def __init__(self, server_port: int, max_s: float = 600.0) -> None:
        import socket
        import threading
        import time as _time

        from usv_common.mavlink import dialect

        self._time = _time
        self.mod = dialect.load()
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.port = self.sock.getsockname()[1]
        self.server = ("127.0.0.1", server_port)
        self.client = None
        self.events: list[tuple[float, str, Any]] = []   # (monotonic time, direction, message)
        self._stop = False
        self._deadline = _time.monotonic() + max_s
        self._parsers = {d: self.mod.MAVLink(None) for d in ("up", "down")}
        for p in self._parsers.values():
            p.robust_parsing = True
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop and self._time.monotonic() < self._deadline:
            try:
                data, addr = self.sock.recvfrom(65535)
            except OSError:
                continue
            if addr == self.server:
                direction, dest = "down", self.client
            else:
                self.client = addr
                direction, dest = "up", self.server
            if dest is not None:
                self.sock.sendto(data, dest)
            parser = self._parsers[direction]
            try:
                msgs = parser.parse_buffer(data) or []
            except Exception:
                msgs = []
            reset_parser(parser)
            now = self._time.monotonic()
            for m in msgs:
                if m.get_type() != "BAD_DATA":
                    self.events.append((now, direction, m))

    def messages(self, kind: str, direction: str | None = None, since: float = 0.0) -> list[tuple[float, Any]]:
        return [(t, m) for t, d, m in list(self.events)
                if m.get_type() == kind and (direction is None or d == direction) and t >= since]

    def close(self) -> None:
        self._stop = True
        self._thread.join(timeout=2.0)
        self.sock.close()


def gpi_positions(tap: UdpTap, origin: Any, since: float = 0.0) -> list[tuple[float, float, float]]:
    """(monotonic time, x_m, y_m) of every GLOBAL_POSITION_INT the vehicle sent through the tap, fleet frame."""
    return [(t, *origin.to_local(m.lat * 1e-7, m.lon * 1e-7))
            for t, m in tap.messages("GLOBAL_POSITION_INT", "down", since=since)]


def position_at(rows: list[tuple[float, float, float]], t: float) -> tuple[float, float]:
    """The last position at or before t (NaN before the first)."""
    before = [(x, y) for tt, x, y in rows if tt <= t]
    return before[-1] if before else (math.nan, math.nan)
