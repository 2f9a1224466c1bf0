"""Helpers for SITL tests: the real processes on 127.0.0.1, taps on their links, waits on simulated time.

Simulated time is what the tests' bars are in.  Each simulated vehicle (usv-sim) stamps its
telemetry with its own clock (``time_boot_ms``); a :class:`UdpTap` between a vehicle and its
onboard process keeps the newest of those stamps as ``sim_s`` and stamps every message it relays
with it.  The ``wait_*`` helpers wait for a condition, or for simulated time to pass, on such a
clock: the deadline is in simulated seconds, and a wall-clock guard (generous, for a loaded
machine whose simulators fall behind) keeps a hung process from hanging the test.
"""
from __future__ import annotations

import bisect
import math
import os
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NamedTuple, Protocol

from groundstation.control import pid_alive as control_pid_alive
from sitl.launcher import SitlRun, launch
from usv_common.mavlink import dialect
from usv_common.mavlink.parser import reset_parser

ROOT = Path(__file__).resolve().parents[2]
SC = ROOT / "config" / "scenarios"
SPEEDUP = 5.0                 # simulated seconds per wall second in every process of a SITL test
GUARD_FACTOR = 4.0            # the wall-clock guard allows the simulators to run this much slower ...
GUARD_PAD_S = 30.0            # ... plus this (start-up, a loaded machine)
POLL_S = 0.02                 # wall seconds between looks at a condition
MODE_HOLD, MODE_LOITER, MODE_GUIDED = 4, 5, 15   # ArduPilot Rover custom modes
MAV_TYPE_SURFACE_BOAT = 11


class SimClock(Protocol):
    """Anything that knows a vehicle's simulated time (s since its boot)."""

    @property
    def sim_s(self) -> float: ...


def guard_s(sim_s: float, speedup: float = SPEEDUP) -> float:
    """The wall-clock guard of a wait of sim_s simulated seconds."""
    return GUARD_FACTOR * sim_s / speedup + GUARD_PAD_S


def wait_until(pred: Callable[[], bool], what: str, *, clock: SimClock, sim_s: float,
               each: Callable[[], None] | None = None) -> None:
    """Until pred() holds; fails if clock's simulated time advances more than sim_s first.

    each, if given, is called before every look (a pump that also paces the loop); otherwise the
    loop sleeps POLL_S between looks.
    """
    start = clock.sim_s
    guard = time.monotonic() + guard_s(sim_s)
    while True:
        if each is not None:
            each()
        if pred():
            return
        waited = clock.sim_s - start
        if waited > sim_s:
            raise AssertionError(f"timed out waiting for {what}: not within {sim_s:g} s (simulated)")
        if time.monotonic() > guard:
            raise AssertionError(f"timed out waiting for {what}: the wall-clock guard ran out after "
                                 f"{waited:.1f} of {sim_s:g} s (simulated)")
        if each is None:
            time.sleep(POLL_S)


def wait_sim(clock: SimClock, seconds: float, each: Callable[[], None] | None = None) -> float:
    """Until clock's simulated time has advanced by seconds; returns the simulated time then."""
    target = clock.sim_s + seconds
    wait_until(lambda: clock.sim_s >= target, f"{seconds:g} s of simulated time", clock=clock,
               sim_s=seconds, each=each)
    return clock.sim_s


def wait_sim_all(clocks: Sequence[SimClock], seconds: float) -> None:
    """Until every clock has advanced by seconds (vehicles' clocks started at different moments)."""
    targets = [c.sim_s + seconds for c in clocks]
    wait_until(lambda: all(c.sim_s >= t for c, t in zip(clocks, targets, strict=True)),
               f"{seconds:g} s of simulated time on every vehicle", clock=clocks[0], sim_s=seconds + 10.0)


def wait_exit(proc: subprocess.Popen[Any], what: str, *, clock: SimClock | None = None, sim_s: float,
              speedup: float = SPEEDUP) -> int:
    """Until a process ends (within sim_s on clock, or without a clock within the guard of sim_s); its code."""
    if clock is None:
        guard = time.monotonic() + guard_s(sim_s, speedup)
        while proc.poll() is None:
            if time.monotonic() > guard:
                raise AssertionError(f"timed out waiting for {what} (guard of {sim_s:g} s simulated)")
            time.sleep(0.1)
    else:
        wait_until(lambda: proc.poll() is not None, what, clock=clock, sim_s=sim_s)
    return int(proc.returncode)


# ------------------------------------------------------------------ processes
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


def start_tapped(tmp_path: Path, scenario: Path, **run_args: Any) -> tuple[SitlRun, list[UdpTap]]:
    """A SITL run with a UdpTap between each vehicle and its onboard process."""
    run = SitlRun(str(scenario), SPEEDUP, None, None, tmp_path / "run", **run_args)
    taps = []
    try:
        run.start_gs()
        for i in range(run.sc.vessels):
            tap = UdpTap(run.start_sim(i))
            taps.append(tap)
            run.start_onboard(i, vehicle_port=tap.port)
    except BaseException:
        for t in taps:
            t.close()
        run.fleet.stop_all()
        raise
    return run, taps


def gs_cli(*args: str, timeout: float = 20.0, env: dict[str, str] | None = None) -> tuple[int, str, float]:
    """Run the operator CLI (usv-gs); (exit code, stdout + stderr, wall seconds it took)."""
    t0 = time.monotonic()
    p = subprocess.run([sys.executable, "-m", "usv_cli.main", *args], capture_output=True, text=True,
                       timeout=timeout, env=env if env is not None else dict(os.environ))
    return p.returncode, p.stdout + p.stderr, time.monotonic() - t0


# ------------------------------------------------------------------ the tap
class Event(NamedTuple):
    wall_s: float          # monotonic time the tap relayed it
    sim_s: float           # the vehicle's simulated time then (its newest time_boot_ms)
    direction: str         # "up" (to the vehicle) or "down" (from it)
    msg: Any


class UdpTap:
    """A UDP relay between a client (learned from its first datagram) and a server, decoding what passes.

    For SITL tests that watch the vehicle link (commands, modes) without touching the processes.
    Placed in front of a simulated vehicle, its ``sim_s`` is that vehicle's clock.  Runs in a thread;
    stops on close() or after max_s wall seconds.
    """

    def __init__(self, server_port: int, max_s: float = 600.0) -> None:
        self.mod = dialect.load()
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.port = self.sock.getsockname()[1]
        self.server = ("127.0.0.1", server_port)
        self.client: tuple[str, int] | None = None
        self.events: list[Event] = []
        self._sim_s = 0.0
        self._stop = False
        self._deadline = time.monotonic() + max_s
        self._parsers = {d: self.mod.MAVLink(None) for d in ("up", "down")}
        for p in self._parsers.values():
            p.robust_parsing = True
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    @property
    def sim_s(self) -> float:
        """The newest simulated time the server (the vehicle) has reported, s since its boot."""
        return self._sim_s

    def _run(self) -> None:
        while not self._stop and time.monotonic() < self._deadline:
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
            now = time.monotonic()
            for m in msgs:
                if m.get_type() == "BAD_DATA":
                    continue
                if direction == "down" and hasattr(m, "time_boot_ms"):
                    self._sim_s = max(self._sim_s, m.time_boot_ms * 1e-3)
                self.events.append(Event(now, self._sim_s, direction, m))

    def messages(self, kind: str, direction: str | None = None, since: float = -math.inf) -> list[tuple[float, Any]]:
        """(simulated time, message) of every message of a kind, from simulated time since on."""
        return [(e.sim_s, e.msg) for e in list(self.events)
                if e.msg.get_type() == kind and (direction is None or e.direction == direction) and e.sim_s >= since]

    def sim_at(self, wall_s: float) -> float:
        """The vehicle's simulated time at a monotonic time (that of the last message relayed by then)."""
        events = list(self.events)
        k = bisect.bisect_right([e.wall_s for e in events], wall_s)
        return events[k - 1].sim_s if k else 0.0

    def close(self) -> None:
        self._stop = True
        self._thread.join(timeout=2.0)
        self.sock.close()


def moving(tap: UdpTap) -> bool:
    """The onboard process's last command to its vehicle asks for more than 0.5 m/s."""
    cmds = tap.messages("SET_POSITION_TARGET_LOCAL_NED", "up")
    return bool(cmds) and cmds[-1][1].vx > 0.5


def last_mode(tap: UdpTap) -> int | None:
    hb = [m for _, m in tap.messages("HEARTBEAT", "down") if m.type == MAV_TYPE_SURFACE_BOAT]
    return hb[-1].custom_mode if hb else None


def speed_at(tap: UdpTap, t: float) -> float:
    """The vehicle's ground speed (m/s) at simulated time t (its last GLOBAL_POSITION_INT by then)."""
    rows = [(tt, math.hypot(m.vx, m.vy) * 0.01) for tt, m in tap.messages("GLOBAL_POSITION_INT", "down")]
    before = [v for tt, v in rows if tt <= t]
    return before[-1] if before else math.nan


def gpi_positions(tap: UdpTap, origin: Any, since: float = -math.inf,
                  wall: bool = False) -> list[tuple[float, float, float]]:
    """(time, x_m, y_m) of every GLOBAL_POSITION_INT the vehicle sent through the tap, fleet frame.

    since is the tap's simulated time; the times are simulated too, or monotonic with wall=True (to
    compare vehicles, whose simulated clocks started at different moments).
    """
    return [(e.wall_s if wall else e.sim_s, *origin.to_local(e.msg.lat * 1e-7, e.msg.lon * 1e-7))
            for e in list(tap.events)
            if e.direction == "down" and e.msg.get_type() == "GLOBAL_POSITION_INT" and e.sim_s >= since]


def position_at(rows: list[tuple[float, float, float]], t: float) -> tuple[float, float]:
    """The last position at or before t (NaN before the first)."""
    before = [(x, y) for tt, x, y in rows if tt <= t]
    return before[-1] if before else (math.nan, math.nan)
