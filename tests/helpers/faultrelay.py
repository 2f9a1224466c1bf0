"""A fault-injecting UDP relay for tests: drops, delays, duplicates and reorders datagrams.

    relay = FaultRelay(target=("127.0.0.1", gs_port), drop=0.2, delay_s=(0.0, 0.2),
                       duplicate=0.05, reorder=0.05, seed=1)
    # point the client (a vessel's udpout) at ("127.0.0.1", relay.port) instead of gs_port
    ...
    relay.close()

Like a NAT with one mapping: the relay binds ``listen`` (port 0: the OS
chooses; see ``.port``) and forwards what arrives there to ``target`` from a
second socket of its own; what the target sends back to that socket goes to
the client, whose address is learned from the latest datagram it sent (so a
restarted client with a new port is followed).  Faults apply to the
directions named by ``directions``: "up" (client -> target), "down"
(target -> client) or "both".

Fate of each datagram, drawn in a fixed order from a per-direction
``random.Random`` seeded from ``seed`` (:func:`decide`), so the sequence of
fates is the same for the same seed and the same order of arrival:
dropped with probability ``drop``; otherwise delayed by a uniform draw in
``delay_s``; duplicated with probability ``duplicate`` (the copy gets its
own delay); held back with probability ``reorder`` until the next datagram
of that direction goes out, then sent right after it (or after
``reorder_hold_s`` if none comes).  A thread does the work, for at most
``lifetime_s``; ``close()`` stops it and closes the sockets.
"""
from __future__ import annotations

import heapq
import math
import random
import select
import socket
import threading
import time
from dataclasses import dataclass
from collections.abc import Callable

Addr = tuple[str, int]
MAX_DATAGRAM = 65535
MAX_READS_PER_WAKE = 256        # per socket, so one flooding side cannot starve the other
POLL_S = 0.02                   # longest sleep of the loop (bounds close() latency)
DIRECTIONS = {"up": ("up",), "down": ("down",), "both": ("up", "down")}


@dataclass(frozen=True)
class Faults:
    """Rates of one direction: probabilities in [0, 1], delays in s."""

    drop: float = 0.0
    delay_s: tuple[float, float] = (0.0, 0.0)
    duplicate: float = 0.0
    reorder: float = 0.0

    def check(self) -> None:
        for name in ("drop", "duplicate", "reorder"):
            p = getattr(self, name)
            if not (isinstance(p, (int, float)) and 0.0 <= p <= 1.0):
                raise ValueError(f"FaultRelay: {name} must be a probability in [0, 1], got {p!r}")
        lo, hi = self.delay_s
        if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo <= hi <= 10.0):
            raise ValueError(f"FaultRelay: delay_s must be (lo, hi) with 0 <= lo <= hi <= 10 s, got {self.delay_s!r}")


NO_FAULTS = Faults()


@dataclass(frozen=True)
class Fate:
    """What happens to one datagram."""

    dropped: bool
    delay_s: float
    duplicated: bool
    duplicate_delay_s: float
    held: bool            # reordered: sent after the next datagram


def decide(rng: random.Random, f: Faults) -> Fate:
    """One datagram's fate; always five draws, so fates stay aligned whatever the rates."""
    u_drop, u_delay, u_dup, u_dup_delay, u_reorder = (rng.random() for _ in range(5))
    lo, hi = f.delay_s
    return Fate(u_drop < f.drop, lo + (hi - lo) * u_delay, u_dup < f.duplicate, lo + (hi - lo) * u_dup_delay,
                u_reorder < f.reorder)


@dataclass
class DirectionCounters:
    """What one direction of the relay did with its datagrams."""

    received: int = 0
    sent: int = 0          # datagrams sent on (copies included)
    dropped: int = 0
    delayed: int = 0       # not dropped, given a delay > 0 (copies not counted)
    duplicated: int = 0
    reordered: int = 0
    send_errors: int = 0
    no_client: int = 0     # down: arrived before any client was heard
    foreign: int = 0       # down: not from the target (ignored)


@dataclass
class RelayCounters:
    up: DirectionCounters
    down: DirectionCounters
    client_changes: int = 0

    def total(self, name: str) -> int:
        return int(getattr(self.up, name) + getattr(self.down, name))


class FaultRelay:
    """A UDP relay between one client and a target, injecting faults; runs in a thread until close()."""

    def __init__(self, listen: Addr = ("127.0.0.1", 0), target: Addr = ("127.0.0.1", 0), drop: float = 0.2,
                 delay_s: tuple[float, float] = (0.0, 0.2), duplicate: float = 0.05, reorder: float = 0.05,
                 seed: int = 0, directions: str = "both", lifetime_s: float = 300.0,
                 reorder_hold_s: float = 0.5, clock: Callable[[], float] = time.monotonic) -> None:
        if directions not in DIRECTIONS:
            raise ValueError(f"FaultRelay: directions must be one of {', '.join(DIRECTIONS)}, got {directions!r}")
        if not (target[1] > 0 and 0.0 < lifetime_s <= 3600.0 and 0.0 < reorder_hold_s <= 10.0):
            raise ValueError("FaultRelay: need a target port, 0 < lifetime_s <= 3600 and 0 < reorder_hold_s <= 10")
        faults = Faults(drop, (float(delay_s[0]), float(delay_s[1])), duplicate, reorder)
        faults.check()
        self.target = target
        self.faults = {d: (faults if d in DIRECTIONS[directions] else NO_FAULTS) for d in ("up", "down")}
        self._rng = {d: random.Random(f"faultrelay:{seed}:{d}") for d in ("up", "down")}
        self.counters = RelayCounters(DirectionCounters(), DirectionCounters())
        self.client: Addr | None = None
        self.reorder_hold_s = reorder_hold_s
        self._clock = clock
        self._queue: list[tuple[float, int, str, bytes]] = []   # (due, seq, direction, data)
        self._seq = 0
        self._held: dict[str, tuple[float, bytes] | None] = {"up": None, "down": None}   # (deadline, data)
        self._stop = threading.Event()
        self._lock = threading.Lock()   # counters and client, read by the test thread
        self.listen = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.upstream = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.listen.bind(listen)
            self.upstream.bind((target[0] if target[0].startswith("127.") else "0.0.0.0", 0))
        except OSError:
            self.listen.close()
            self.upstream.close()
            raise
        for s in (self.listen, self.upstream):
            s.setblocking(False)
        self._end_s = clock() + lifetime_s
        self._thread = threading.Thread(target=self._run, name=f"faultrelay:{self.port}", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------ api
    @property
    def port(self) -> int:
        """The port the client should send to."""
        return int(self.listen.getsockname()[1])

    @property
    def address(self) -> Addr:
        host, port = self.listen.getsockname()[:2]
        return str(host), int(port)

    @property
    def upstream_port(self) -> int:
        """The port the target sees the client's datagrams come from."""
        return int(self.upstream.getsockname()[1])

    @property
    def running(self) -> bool:
        return self._thread.is_alive()

    def close(self, timeout_s: float = 2.0) -> None:
        """Stop the thread (pending datagrams are discarded) and close both sockets."""
        self._stop.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout_s)
        self.listen.close()
        self.upstream.close()

    def __enter__(self) -> FaultRelay:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------ loop
    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                now = self._clock()
                if now >= self._end_s:
                    break
                self._release_due(now)
                timeout = min(POLL_S, self._end_s - now, self._next_event_s() - now)
                try:
                    ready, _, _ = select.select([self.listen, self.upstream], [], [], max(0.0, timeout))
                except (OSError, ValueError):   # sockets closed under us
                    break
                for sock in ready:
                    self._read(sock)
        finally:
            self._stop.set()

    def _next_event_s(self) -> float:
        t = self._queue[0][0] if self._queue else math.inf
        for held in self._held.values():
            if held is not None:
                t = min(t, held[0])
        return t

    def _read(self, sock: socket.socket) -> None:
        direction = "up" if sock is self.listen else "down"
        c = getattr(self.counters, direction)
        for _ in range(MAX_READS_PER_WAKE):
            try:
                data, addr = sock.recvfrom(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:   # ICMP port unreachable from a previous send, or closed
                continue
            with self._lock:
                if direction == "up":
                    if self.client != addr:
                        if self.client is not None:
                            self.counters.client_changes += 1
                        self.client = (str(addr[0]), int(addr[1]))
                elif (addr[0], addr[1]) != self.target:
                    c.foreign += 1
                    continue
                c.received += 1
            self._admit(direction, data, self._clock())

    def _admit(self, direction: str, data: bytes, now: float) -> None:
        fate = decide(self._rng[direction], self.faults[direction])
        c = getattr(self.counters, direction)
        with self._lock:
            if fate.dropped:
                c.dropped += 1
                return
            if fate.duplicated:
                c.duplicated += 1
            if fate.delay_s > 0.0:
                c.delayed += 1
        held = self._held[direction]
        if held is not None:
            # the held datagram goes right after this one
            self._push(now + fate.delay_s, direction, data)
            self._push(now + fate.delay_s, direction, held[1])
            self._held[direction] = None
        elif fate.held:
            with self._lock:
                c.reordered += 1
            self._held[direction] = (now + self.reorder_hold_s, data)
        else:
            self._push(now + fate.delay_s, direction, data)
        if fate.duplicated:
            self._push(now + fate.duplicate_delay_s, direction, data)

    def _push(self, due: float, direction: str, data: bytes) -> None:
        self._seq += 1
        heapq.heappush(self._queue, (due, self._seq, direction, data))

    def _release_due(self, now: float) -> None:
        for direction, held in self._held.items():
            if held is not None and held[0] <= now:   # no successor came in time
                self._held[direction] = None
                self._push(now, direction, held[1])
        while self._queue and self._queue[0][0] <= now:
            due, seq, direction, data = heapq.heappop(self._queue)
            self._send(direction, data)

    def _send(self, direction: str, data: bytes) -> None:
        c = getattr(self.counters, direction)
        if direction == "up":
            sock, dest = self.upstream, self.target
        else:
            sock, dest = self.listen, self.client   # type: ignore[assignment]
        if dest is None:
            with self._lock:
                c.no_client += 1
            return
        try:
            sock.sendto(data, dest)
        except OSError:
            with self._lock:
                c.send_errors += 1
            return
        with self._lock:
            c.sent += 1
