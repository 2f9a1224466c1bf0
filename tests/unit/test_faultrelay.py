"""The fault-injecting UDP relay: its rates on a few thousand datagrams, both directions, determinism, close()."""
from __future__ import annotations

import math
import random
import socket
import struct
import threading
import time
from typing import Any

import pytest

from tests.helpers.faultrelay import FaultRelay, Faults, decide

N = 3000


def udp(timeout_s: float = 0.05) -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
    s.bind(("127.0.0.1", 0))
    s.settimeout(timeout_s)
    return s


class Collector(threading.Thread):
    """Drains a socket into (arrival time, datagram) until stopped; optionally echoes each datagram back."""

    def __init__(self, sock: socket.socket, echo: bool = False) -> None:
        super().__init__(daemon=True)
        self.sock, self.echo = sock, echo
        self.got: list[tuple[float, bytes]] = []
        self.stop = threading.Event()
        self.start()

    def run(self) -> None:
        while not self.stop.is_set():
            try:
                data, addr = self.sock.recvfrom(65535)
            except TimeoutError:
                continue
            except OSError:
                return
            self.got.append((time.monotonic(), data))
            if self.echo:
                self.sock.sendto(data, addr)

    def finish(self) -> list[tuple[float, bytes]]:
        self.stop.set()
        self.join(2.0)
        return self.got


def send_numbered(sock: socket.socket, dest: tuple[str, int], n: int) -> dict[int, float]:
    """Send n datagrams carrying their number, paced so no socket buffer overflows; send times by number."""
    sent = {}
    for k in range(n):
        sent[k] = time.monotonic()
        sock.sendto(struct.pack("<I", k) + b"x" * 28, dest)
        if k % 50 == 49:
            time.sleep(0.003)
    return sent


def wait_quiet(relay: FaultRelay, timeout_s: float = 3.0) -> None:
    """Until the relay has released everything it accepted (nothing queued or held), bounded."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and (relay._queue or any(relay._held.values())):
        time.sleep(0.02)
    time.sleep(0.05)


def within(count: int, n: int, p: float, sigmas: float = 4.5) -> bool:
    return abs(count - n * p) <= sigmas * math.sqrt(n * p * (1.0 - p)) + 1


def test_decide_is_deterministic_and_has_the_rates() -> None:
    f = Faults(0.2, (0.0, 0.2), 0.05, 0.05)
    rng1, rng2 = random.Random(7), random.Random(7)
    fates1 = [decide(rng1, f) for _ in range(20000)]
    fates2 = [decide(rng2, f) for _ in range(20000)]
    assert fates1 == fates2 and fates1 != [decide(random.Random(8), f) for _ in range(20000)]
    n = len(fates1)
    assert within(sum(x.dropped for x in fates1), n, 0.2)
    assert within(sum(x.duplicated for x in fates1), n, 0.05)
    assert within(sum(x.held for x in fates1), n, 0.05)
    delays = [x.delay_s for x in fates1]
    assert 0.0 <= min(delays) and max(delays) <= 0.2 and abs(sum(delays) / n - 0.1) < 0.005


@pytest.mark.parametrize("bad", [dict(drop=1.5), dict(duplicate=-0.1), dict(delay_s=(0.2, 0.1)),
                                 dict(delay_s=(0.0, math.inf)), dict(directions="sideways"), dict(lifetime_s=0.0)])
def test_bad_parameters_are_refused(bad: dict[str, Any]) -> None:
    with pytest.raises(ValueError):
        FaultRelay(target=("127.0.0.1", 9), **bad)


def test_rates_on_a_few_thousand_datagrams() -> None:
    target, client = udp(), udp()
    sink = Collector(target)
    relay = FaultRelay(target=target.getsockname(), drop=0.2, delay_s=(0.0, 0.2), duplicate=0.05, reorder=0.05,
                       seed=3, lifetime_s=30.0)
    try:
        sent = send_numbered(client, ("127.0.0.1", relay.port), N)
        wait_quiet(relay)
        got = sink.finish()
    finally:
        relay.close()
        target.close()
        client.close()
    up = relay.counters.up
    assert up.received == N
    assert within(up.dropped, N, 0.2)
    kept = N - up.dropped
    assert within(up.duplicated, kept, 0.05) and within(up.reordered, kept, 0.05)
    assert up.sent == kept + up.duplicated
    assert len(got) == up.sent                      # the relay's counters are what arrived
    numbers = [struct.unpack("<I", d[:4])[0] for _, d in got]
    first_arrival: dict[int, float] = {}
    for (t, _), k in zip(got, numbers):
        first_arrival.setdefault(k, t)
    assert len(first_arrival) == kept
    assert len(numbers) - len(set(numbers)) == up.duplicated
    lat = [first_arrival[k] - sent[k] for k in first_arrival]
    assert min(lat) >= -1e-3 and max(lat) < 0.2 + 0.6     # delay range (+ a reorder hold, scheduling)
    assert 0.06 < sum(lat) / len(lat) < 0.16                # uniform 0-0.2 s: mean 0.1 s
    inversions = sum(1 for a, b in zip(numbers, numbers[1:]) if b < a)
    assert inversions > up.reordered                        # delays reorder too


def test_both_directions_and_the_client_is_learned_like_a_nat() -> None:
    target, client = udp(), udp(timeout_s=0.2)
    client_addr = client.getsockname()
    echo = Collector(target, echo=True)
    relay = FaultRelay(target=target.getsockname(), drop=0.1, delay_s=(0.0, 0.01), duplicate=0.0, reorder=0.0,
                       seed=5, lifetime_s=30.0)
    back = Collector(client)
    try:
        send_numbered(client, ("127.0.0.1", relay.port), 1000)
        wait_quiet(relay)
        time.sleep(0.1)
        wait_quiet(relay)
        got_back = back.finish()
        echo.finish()
    finally:
        relay.close()
        target.close()
        client.close()
    up, down = relay.counters.up, relay.counters.down
    assert relay.client == client_addr and relay.counters.client_changes == 0
    assert down.received == up.sent                  # the target echoed everything it got
    assert within(up.dropped, 1000, 0.1) and within(down.dropped, up.sent, 0.1)
    assert len(got_back) == down.sent == down.received - down.dropped


def test_faults_on_one_direction_only() -> None:
    target, client = udp(), udp()
    echo = Collector(target, echo=True)
    relay = FaultRelay(target=target.getsockname(), drop=0.5, delay_s=(0.0, 0.0), duplicate=0.0, reorder=0.0,
                       directions="down", lifetime_s=30.0)
    back = Collector(client)
    try:
        send_numbered(client, ("127.0.0.1", relay.port), 400)
        wait_quiet(relay)
        time.sleep(0.1)
        back.finish()
        echo.finish()
    finally:
        relay.close()
        target.close()
        client.close()
    assert relay.counters.up.dropped == 0 and relay.counters.up.sent == 400
    assert within(relay.counters.down.dropped, 400, 0.5)


def test_same_seed_same_fates() -> None:
    def run(seed: int) -> tuple[list[int], int, int]:
        target, client = udp(), udp()
        sink = Collector(target)
        relay = FaultRelay(target=target.getsockname(), drop=0.2, delay_s=(0.0, 0.02), duplicate=0.05,
                           reorder=0.05, seed=seed, lifetime_s=30.0)
        try:
            send_numbered(client, ("127.0.0.1", relay.port), 500)
            wait_quiet(relay)
            got = sink.finish()
        finally:
            relay.close()
            target.close()
            client.close()
        return sorted(struct.unpack("<I", d[:4])[0] for _, d in got), relay.counters.up.dropped, \
            relay.counters.up.reordered

    a, b, c = run(11), run(11), run(12)
    assert a == b
    assert a != c


def test_close_stops_the_relay_and_frees_its_port() -> None:
    target, client = udp(), udp()
    relay = FaultRelay(target=target.getsockname(), drop=0.0, delay_s=(0.0, 0.0), lifetime_s=30.0)
    port = relay.port
    client.sendto(b"before", ("127.0.0.1", port))
    assert target.recvfrom(100)[0] == b"before"
    t0 = time.monotonic()
    relay.close()
    assert not relay.running and time.monotonic() - t0 < 1.0
    client.sendto(b"after", ("127.0.0.1", port))
    with pytest.raises(socket.timeout):
        target.recvfrom(100)
    again = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    again.bind(("127.0.0.1", port))                  # the port is free again
    for s in (again, target, client):
        s.close()


def test_the_relay_ends_by_itself_after_its_lifetime() -> None:
    target = udp()
    relay = FaultRelay(target=target.getsockname(), lifetime_s=0.2)
    deadline = time.monotonic() + 2.0
    while relay.running and time.monotonic() < deadline:
        time.sleep(0.02)
    assert not relay.running
    relay.close()
    target.close()
