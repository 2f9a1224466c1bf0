"""Receive cost of the radio fleet links: serial (over a pty pair) and IP multicast (on loopback).

Run: .venv/bin/python benchmarks/bench_fleet_transports.py [--frames N]

Signed USV_STATE frames (what every vessel sends at 5 Hz) are pushed into one
link and read back with recv() until all have arrived; the figures are CPU
microseconds per frame of the receiving side (time.process_time around each
recv()), and the CPU time of the longest single recv() call (the flood bound:
MAX_PARSED_PER_POLL frames, MAX_BYTES_PER_POLL bytes, RECV_BUDGET_S checked
every BUDGET_STRIDE frames).  "garbage" interleaves as many random bytes as frame bytes
(noise on the serial line).  For scale: a 57.6 kbaud radio carries at most
5,760 B/s, about 60 such frames per second.
"""
from __future__ import annotations

import argparse
import os
import random
import socket
import sys
import time
import tty
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from usv_common.mavlink import dialect  # noqa: E402
from usv_common.mavlink.codec import FleetCodec  # noqa: E402
from usv_common.mavlink.signing import enable_signing  # noqa: E402
from usv_common.mavlink.transports import open_fleet_link  # noqa: E402
from usv_common.messages import VesselState  # noqa: E402

KEY = bytes(range(1, 33))


def frames(n: int) -> list[bytes]:
    codec = FleetCodec(1, 191, dialect.load())
    enable_signing(codec.mav, KEY)
    return [codec.pack(codec.state(VesselState(0.01 * k, 0, 0, 1.0, 2.0, 0.1, 0.0, 1.0, 2.0, 0.0, 0.5, 0, 1)))
            for k in range(n)]


def serial_case(packets: list[bytes], garbage: bool) -> tuple[float, float, int]:
    """(CPU us per frame, CPU ms of the longest recv, frames received) over a pty pair."""
    master, slave = os.openpty()
    tty.setraw(slave)
    os.set_blocking(master, False)
    link = open_fleet_link(f"serial:{os.ttyname(slave)}:57600", key=KEY)
    rng = random.Random(1)
    stream = bytearray()
    for p in packets:
        if garbage:
            stream += bytes(rng.randrange(256) for _ in range(len(p)))
        stream += p
    got, worst, busy, off = 0, 0.0, 0.0, 0
    deadline = time.monotonic() + 120.0
    try:
        while got < len(packets) and time.monotonic() < deadline:
            if off < len(stream):
                try:
                    off += os.write(master, bytes(stream[off:off + 4096]))
                except BlockingIOError:
                    pass
            c0 = time.process_time()
            got += len(link.recv())
            cpu = time.process_time() - c0
            worst, busy = max(worst, cpu), busy + cpu
    finally:
        link.close()
        os.close(master)
        os.close(slave)
    return 1e6 * busy / max(got, 1), 1e3 * worst, got


def mcast_case(packets: list[bytes]) -> tuple[float, float, int]:
    """(CPU us per datagram, CPU ms of the longest recv, datagrams received by one of two listeners)."""
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
    probe.bind(("", 0))
    port = probe.getsockname()[1]
    text = f"mcast:239.255.{port % 250 + 1}.9:{port}:127.0.0.1"
    tx, rx = open_fleet_link(text, key=KEY), open_fleet_link(text, key=KEY)
    got, worst, busy = 0, 0.0, 0.0
    try:
        for start in range(0, len(packets), 200):     # within the socket buffers
            for p in packets[start:start + 200]:
                tx.send(p)
            tx.recv()                                  # its own echo, dropped
            deadline = time.monotonic() + 5.0
            want = min(len(packets), start + 200)
            while got < want and time.monotonic() < deadline:
                c0 = time.process_time()
                got += len(rx.recv())
                cpu = time.process_time() - c0
                worst, busy = max(worst, cpu), busy + cpu
    finally:
        tx.close()
        rx.close()
        probe.close()
    return 1e6 * busy / max(got, 1), 1e3 * worst, got


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=3000)
    args = ap.parse_args()
    packets = frames(args.frames)
    print(f"{args.frames} signed USV_STATE frames of {len(packets[0])} bytes")
    for name, (us, worst_ms, got) in (("serial", serial_case(packets, False)),
                                      ("serial+garbage", serial_case(packets, True)),
                                      ("mcast", mcast_case(packets))):
        print(f"{name:<15} {us:7.1f} us/frame (CPU)  longest recv {worst_ms:6.2f} ms (CPU)  "
              f"received {got}/{args.frames}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
