"""The shared radio channel of the SITL radio emulator, without I/O: a pure core on an injected clock.

Times are simulated seconds (the I/O shell, ``sitl/radio.py``, multiplies its
wall clock by the speedup), so every figure here holds in simulated time.

- ``MavlinkSplitter`` cuts one node's serial byte stream into whole MAVLink
  packets (v1 0xFE, v2 0xFD with the signature when the signed flag is set),
  as SiK's MAVLink framing does.  It is stricter than SiK: each candidate's
  CRC is checked against the dialect's CRC extras, so random bytes are
  counted and skipped (resync at the next magic byte) instead of being put on
  the air.
- ``Channel`` is the air: per node a serial ingress at baud/10 bytes per
  second, a transmit queue limited to ``queue_limit_b`` (packets that do not
  fit are dropped and counted), one transmitter at a time chosen round robin
  among the nodes with a packet ready (one packet per turn, ``turnaround_s``
  charged when the transmitter changes), air time from
  ``usv_common.radio_model``, loss drawn per frame and receiver, the fixed
  latency, and per receiver a serial egress at baud/10 whose backlog is
  limited too.  Every node but the sender hears each packet.
"""
from __future__ import annotations

import heapq
import random
from collections import deque
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from usv_common.radio_model import (
    RadioPreset,
    frame_air_time_s,
    frames_for_packet,
    serial_capacity_b_s,
)

MAVLINK1_STX = 0xFE
MAVLINK2_STX = 0xFD
V1_HEADER_B = 6                # stx, len, seq, sysid, compid, msgid
V2_HEADER_B = 10               # stx, len, incompat, compat, seq, sysid, compid, msgid (3 bytes)
CRC_B = 2
SIGNATURE_B = 13               # link id, 48-bit timestamp, 48-bit signature
IFLAG_SIGNED = 0x01            # the only MAVLink 2 incompat flag defined
WINDOW_S = 10.0                # utilisation is also reported per window of this many simulated seconds


def x25_crc(data: bytes, crc: int = 0xFFFF) -> int:
    """MAVLink's CRC-16/MCRF4XX (X.25) of data."""
    for b in data:
        tmp = b ^ (crc & 0xFF)
        tmp = (tmp ^ (tmp << 4)) & 0xFF
        crc = ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF
    return crc


@dataclass
class SplitterCounters:
    packets: int = 0
    garbage_b: int = 0         # bytes skipped while looking for a valid packet
    garbage_runs: int = 0      # resyncs: separate stretches of skipped bytes
    bad_crc: int = 0           # candidates whose CRC failed (their magic byte is skipped)
    unknown_id: int = 0        # candidates with a message id the dialect does not know


class MavlinkSplitter:
    """Whole MAVLink packets out of a byte stream; garbage counted and skipped, never raised."""

    def __init__(self, crc_extra: Mapping[int, int]) -> None:
        self._crc_extra = crc_extra
        self._buf = bytearray()
        self._skipping = False
        self.counters = SplitterCounters()

    def _skip(self, n: int) -> None:
        del self._buf[:n]
        self.counters.garbage_b += n
        if not self._skipping:
            self.counters.garbage_runs += 1
            self._skipping = True

    def _check(self, i: int) -> int | None:
        """At buf[i] (a magic byte): the length of a complete valid packet, 0 if not one, None if incomplete.

        Counts why a candidate is refused only when it is at the front (i == 0).
        """
        buf = self._buf
        v2 = buf[i] == MAVLINK2_STX
        header_b = V2_HEADER_B if v2 else V1_HEADER_B
        if len(buf) - i < header_b:
            return None
        payload_b = buf[i + 1]
        sig_b = 0
        if v2:
            if buf[i + 2] & ~IFLAG_SIGNED:
                if i == 0:
                    self.counters.bad_crc += 1   # an incompat flag we cannot honour: not a packet
                return 0
            sig_b = SIGNATURE_B if buf[i + 2] & IFLAG_SIGNED else 0
            msgid = buf[i + 7] | (buf[i + 8] << 8) | (buf[i + 9] << 16)
        else:
            msgid = buf[i + 5]
        total = header_b + payload_b + CRC_B + sig_b
        if len(buf) - i < total:
            return None
        extra = self._crc_extra.get(msgid)
        if extra is None:
            if i == 0:
                self.counters.unknown_id += 1
            return 0
        end = i + header_b + payload_b
        crc = x25_crc(bytes((extra,)), x25_crc(bytes(buf[i + 1:end])))
        if crc != buf[end] | (buf[end + 1] << 8):
            if i == 0:
                self.counters.bad_crc += 1
            return 0
        return total

    def _next_magic(self, after: int) -> int:
        found = [i for i in (self._buf.find(MAVLINK1_STX, after), self._buf.find(MAVLINK2_STX, after)) if i >= 0]
        return min(found) if found else -1

    def feed(self, data: bytes) -> list[bytes]:
        """The packets completed by data, in order (a partial packet waits for the next call)."""
        self._buf += data
        out: list[bytes] = []
        buf = self._buf
        while buf:
            if buf[0] not in (MAVLINK1_STX, MAVLINK2_STX):
                i = self._next_magic(1)
                self._skip(i if i > 0 else len(buf))
                continue
            n = self._check(0)
            if n is None:
                # incomplete: genuine, or a stray magic byte whose length swallows what follows.  If a
                # complete valid packet starts further on, the stray is garbage (a real packet cannot
                # contain one with a matching CRC but by chance), so that packet is not held up.
                i = self._next_magic(1)
                while i > 0 and not self._check(i):
                    i = self._next_magic(i + 1)
                if i > 0:
                    self._skip(i)
                    continue
                break
            if n == 0:
                self._skip(1)
                continue
            out.append(bytes(buf[:n]))
            del buf[:n]
            self._skipping = False
            self.counters.packets += 1
        return out


@dataclass
class NodeStats:
    packets_sent: int = 0
    frames_sent: int = 0
    bytes_sent: int = 0            # payload bytes this node put on the air
    packets_heard: int = 0
    frames_heard: int = 0
    bytes_heard: int = 0
    packets_lost: int = 0          # packets this node missed because a frame was lost on the air
    dropped_packets: int = 0       # its transmit queue was full
    dropped_b: int = 0
    egress_dropped_packets: int = 0   # its serial output was too far behind
    queue_hwm_b: int = 0
    injected: int = 0              # RADIO_STATUS and other radio-made packets written to it


@dataclass(order=True)
class _Delivery:
    due_s: float
    seq: int
    node: str = field(compare=False)
    data: bytes = field(compare=False)


class _Node:
    def __init__(self, name: str) -> None:
        self.name = name
        self.stats = NodeStats()
        self.ingress_free_s = 0.0           # when its serial line into the radio is next idle
        self.pending: deque[tuple[float, bytes]] = deque()   # (arrival at the radio, packet), in order
        self.queue: deque[bytes] = deque()
        self.queued_b = 0
        self.egress_free_s = 0.0            # when the radio's serial line out to it is next idle


class Channel:
    """The one shared channel of N nodes (simulated seconds; no clock, no I/O)."""

    def __init__(self, preset: RadioPreset, names: Iterable[str], seed: int = 0,
                 window_s: float = WINDOW_S) -> None:
        self.preset = preset
        self.nodes: dict[str, _Node] = {n: _Node(n) for n in names}
        if len(self.nodes) < 2:
            raise ValueError("a radio channel needs at least two nodes")
        self._order = list(self.nodes)
        self._rr = 0                         # index in _order where the round robin looks first
        self._serial_b_s = serial_capacity_b_s(preset)
        self._rng = random.Random(seed)
        self._due: list[_Delivery] = []
        self._seq = 0
        self.air_free_s = 0.0
        self.last_sender: str | None = None
        self.busy_s = 0.0                    # air time used: frames + turnarounds
        self.turnarounds = 0
        self.frames = 0
        self.packets = 0
        self.bytes = 0
        self.first_s: float | None = None    # start of the first transmission: the measured interval begins
        self.window_s = window_s
        self._windows: dict[int, float] = {}

    # ---- ingress -------------------------------------------------------------------------------
    def ingress_backlog_b(self, name: str, now_s: float) -> float:
        """Bytes still on the node's serial line into its radio (0 for udp)."""
        if self._serial_b_s is None:
            return 0.0
        return max(0.0, self.nodes[name].ingress_free_s - now_s) * self._serial_b_s

    def submit(self, name: str, packet: bytes, now_s: float) -> None:
        """A packet the node wrote to its radio at now_s (serial: it arrives at the serial rate)."""
        node = self.nodes[name]
        if self._serial_b_s is None:
            ready = now_s
        else:
            ready = max(now_s, node.ingress_free_s) + len(packet) / self._serial_b_s
            node.ingress_free_s = ready
        node.pending.append((ready, packet))

    def _admit(self, t_s: float) -> None:
        limit = self.preset.queue_limit_b
        for node in self.nodes.values():
            while node.pending and node.pending[0][0] <= t_s:
                _, pkt = node.pending.popleft()
                if node.queued_b + len(pkt) > limit:
                    node.stats.dropped_packets += 1
                    node.stats.dropped_b += len(pkt)
                    continue
                node.queue.append(pkt)
                node.queued_b += len(pkt)
                node.stats.queue_hwm_b = max(node.stats.queue_hwm_b, node.queued_b)

    def txbuf_free_pct(self, name: str) -> int:
        """Percent of the node's transmit buffer free, as SiK's RADIO_STATUS txbuf (0-100)."""
        node = self.nodes[name]
        free = 1.0 - node.queued_b / self.preset.queue_limit_b
        return max(0, min(100, int(100.0 * free)))

    # ---- the air -------------------------------------------------------------------------------
    def _next_start_s(self) -> float | None:
        """When the next transmission can begin (before any turnaround), or None if nothing waits."""
        earliest: float | None = None
        for node in self.nodes.values():
            t = self.air_free_s if node.queue else (node.pending[0][0] if node.pending else None)
            if t is not None and (earliest is None or t < earliest):
                earliest = t
        return None if earliest is None else max(earliest, self.air_free_s)

    def _pick(self) -> _Node | None:
        n = len(self._order)
        for k in range(n):
            node = self.nodes[self._order[(self._rr + k) % n]]
            if node.queue:
                self._rr = (self._rr + k + 1) % n
                return node
        return None

    def advance(self, now_s: float) -> None:
        """Run the air up to now_s: every transmission that starts by then is decided and scheduled."""
        while True:
            t = self._next_start_s()
            if t is None or t > now_s:
                break
            self._admit(t)
            sender = self._pick()
            if sender is None:          # everything that arrived was dropped
                continue
            self._transmit(sender, t)
        self._admit(now_s)

    def _transmit(self, sender: _Node, t_s: float) -> None:
        pkt = sender.queue.popleft()
        sender.queued_b -= len(pkt)
        start = t_s
        if self.last_sender is not None and self.last_sender != sender.name:
            start += self.preset.turnaround_s
            self.turnarounds += 1
        self.last_sender = sender.name
        frames = frames_for_packet(self.preset, len(pkt))
        end = start + sum(frame_air_time_s(self.preset, p) for p in frames)
        if self.first_s is None:
            self.first_s = t_s
        self._charge(t_s, end)
        self.air_free_s = end
        self.frames += len(frames)
        self.packets += 1
        self.bytes += len(pkt)
        st = sender.stats
        st.packets_sent += 1
        st.frames_sent += len(frames)
        st.bytes_sent += len(pkt)
        arrive = end + self.preset.latency_s
        for node in self.nodes.values():
            if node is sender:
                continue
            if self.preset.loss > 0 and any(self._rng.random() < self.preset.loss for _ in frames):
                node.stats.packets_lost += 1
                continue
            node.stats.packets_heard += 1
            node.stats.frames_heard += len(frames)
            node.stats.bytes_heard += len(pkt)
            self._deliver(node, pkt, arrive)

    def _charge(self, t0: float, t1: float) -> None:
        self.busy_s += t1 - t0
        while t1 > t0:                       # split at window boundaries, so no window exceeds 1
            w = int(t0 // self.window_s)
            cut = min(t1, (w + 1) * self.window_s)
            self._windows[w] = self._windows.get(w, 0.0) + (cut - t0)
            t0 = cut

    # ---- egress --------------------------------------------------------------------------------
    def _deliver(self, node: _Node, data: bytes, arrive_s: float) -> bool:
        if self._serial_b_s is None:
            due = arrive_s
        else:
            backlog_b = max(0.0, node.egress_free_s - arrive_s) * self._serial_b_s
            if backlog_b + len(data) > self.preset.queue_limit_b:
                node.stats.egress_dropped_packets += 1
                return False
            due = max(arrive_s, node.egress_free_s) + len(data) / self._serial_b_s
            node.egress_free_s = due
        self._seq += 1
        heapq.heappush(self._due, _Delivery(due, self._seq, node.name, data))
        return True

    def inject(self, name: str, data: bytes, now_s: float) -> bool:
        """Bytes the radio itself writes to the node's serial side (RADIO_STATUS); False if no room."""
        ok = self._deliver(self.nodes[name], data, now_s)
        if ok:
            self.nodes[name].stats.injected += 1
        return ok

    def pop_due(self, now_s: float) -> list[tuple[str, bytes]]:
        """(node, bytes) whose delivery time has come, in time order."""
        out: list[tuple[str, bytes]] = []
        while self._due and self._due[0].due_s <= now_s:
            d = heapq.heappop(self._due)
            out.append((d.node, d.data))
        return out

    def next_event_s(self) -> float | None:
        """The earliest simulated time at which advance() or pop_due() has something to do."""
        times = [t for t in (self._next_start_s(), self._due[0].due_s if self._due else None) if t is not None]
        return min(times) if times else None

    # ---- report --------------------------------------------------------------------------------
    def interval_s(self, now_s: float) -> float:
        return 0.0 if self.first_s is None else max(0.0, now_s - self.first_s)

    def utilisation(self, now_s: float) -> float:
        """Air time used over the measured interval (the first transmission to now_s), 0-1."""
        span = self.interval_s(now_s)
        if span <= 0.0:
            return 0.0
        # a frame decided before now_s may end after it: count only the air time up to now_s
        overhang = max(0.0, self.air_free_s - now_s)
        return min(1.0, max(0.0, (self.busy_s - overhang) / span))

    def report(self, now_s: float) -> dict[str, Any]:
        windows = []
        if self.first_s is not None:
            for w in range(int(self.first_s // self.window_s), int(now_s // self.window_s) + 1):
                lo = max(w * self.window_s, self.first_s)
                hi = min((w + 1) * self.window_s, now_s)
                if hi - lo >= 0.5 * self.window_s:   # partial windows at either end would mislead
                    windows.append(round(self._windows.get(w, 0.0) / (hi - lo), 4))
        return {
            "preset": self.preset.name,
            "interval_s": round(self.interval_s(now_s), 3),
            "utilisation": round(self.utilisation(now_s), 4),
            "utilisation_window_s": self.window_s,
            "utilisation_windows": windows,
            "utilisation_max_window": max(windows, default=0.0),
            "frames": self.frames,
            "packets": self.packets,
            "bytes": self.bytes,
            "turnarounds": self.turnarounds,
            "dropped_frames": sum(n.stats.dropped_packets for n in self.nodes.values()),
            "lost_packets": sum(n.stats.packets_lost for n in self.nodes.values()),
            "egress_dropped_packets": sum(n.stats.egress_dropped_packets for n in self.nodes.values()),
            "nodes": [{"name": n.name, **vars(n.stats), "queue_b": n.queued_b} for n in self.nodes.values()],
        }
