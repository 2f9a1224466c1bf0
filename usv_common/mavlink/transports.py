"""Fleet links on real radios: a telemetry radio on a serial port, and IP mesh radios.

``open_fleet_link(connection, key=...)`` opens any fleet link string checked
by :func:`usv_common.connection.check_fleet_connection`:

- ``udpin``/``udpout``: point to point (loopback SITL), :class:`FleetSocket` as before.
- ``serial:DEVICE:BAUD``: a SiK/RFD900x radio (:class:`SerialFleetLink`).
- ``udpbcast:ADDR:PORT``, ``mcast:GROUP:PORT[:IFACE_ADDR]``: an IP mesh radio, where one
  datagram reaches every node (:class:`SharedUdpLink`).
- ``udpmesh:HOST:PORT``: a hub (a radio emulator) that repeats each datagram to every
  other node; locked to the hub like udpout, but a shared medium.

Every link here has ``shared = True``: each packet is sent once and heard by
every node, so the ground station does not forward states (the vessels hear
each other), and ``send(data, addr)`` ignores addr.  What a shared link adds
to FleetSocket's checks (signing, flood budgets, counters; see fleet_link):

- duplicates: a mesh may deliver a packet twice.  The exact bytes of every
  packet accepted (and of every packet sent) are remembered for DUP_WINDOW_S;
  a copy is dropped before parsing, counted in rx_duplicate (rx_own_echo for
  our own packets heard back), so a signed copy is never counted as a replay.
- serial is a byte stream: one framer keeps its buffer across reads (a packet
  split over reads is joined), finds each frame by its magic byte, length and
  CRC (a false start or noise costs one byte, counted in rx_garbage_bytes) and
  hands whole frames to the same checks as a datagram.  A poll reads at most
  MAX_BYTES_PER_POLL and parses at most MAX_PARSED_PER_POLL frames.  Writes
  never block: packets queue in a bounded output buffer (TX_BUFFER_BYTES) that
  each send and recv drains without blocking; a packet that does not fit is
  dropped whole (a partial frame would corrupt the stream), counted in
  tx_dropped.
- RADIO_STATUS: SiK radios inject it unsigned (system 51, component 68) into
  the serial stream.  On a serial link only, that message from those ids is
  taken unsigned (ArduPilot's accept_unsigned_callback does the same), kept
  as ``link.radio_status`` (a RadioStatus with its arrival time) and counted in
  rx_radio_status; recv() never returns a RADIO_STATUS: it only informs flow
  control.

Identity on a shared medium: the receivers' source checks hold as on a
point-to-point link (onboard.inbox: structure, shape, origin and commands only
from the ground station's system id, a GCS's requests only from 250 and above,
a state only when its system id matches its vessel; a state under the
vessel's own id is ignored).  What a shared medium loses is the ground
station between the vessels: the fleet key is shared, so a vessel that holds
it (a compromised boat) can sign packets under the ground station's or a GCS's
system id and every other vessel hears them, where on udpin the ground station
would have forwarded only its USV_STATE.  Closing that needs per-node keys.
"""
from __future__ import annotations

import errno
import logging
import os
import socket
import time
from dataclasses import dataclass
from typing import Any
from collections.abc import Callable

from pymavlink.generator.mavcrc import x25crc

from usv_common.connection import check_fleet_connection
from usv_common.errors import ConfigError
from usv_common.mavlink.fleet_link import (CRC_LEN, MAVLINK1_STX, V1_HEADER_LEN, V2_HEADER_LEN, Addr,
                                           FleetSocket)
from usv_common.mavlink.signing import IFLAG_SIGNED, MAVLINK2_STX, SIGNATURE_BLOCK_LEN

log = logging.getLogger(__name__)

MSG_ID_RADIO_STATUS = 109
RADIO_SYSID, RADIO_COMPID = 51, 68     # what SiK firmware puts in its RADIO_STATUS ('3', 'D')
DUP_WINDOW_S = 2.0                     # a copy later than this is no longer a mesh's duplicate
DUP_MAX_ENTRIES = 4096                 # packets remembered (oldest forgotten first)
MAX_FRAME_BYTES = V2_HEADER_LEN + 255 + CRC_LEN + SIGNATURE_BLOCK_LEN


@dataclass(frozen=True)
class RadioStatus:
    """The latest RADIO_STATUS a serial radio injected: txbuf is the free transmit buffer, in %."""

    txbuf_pct: int
    rssi: int
    remrssi: int
    rxerrors: int
    fixed: int
    noise: int
    remnoise: int
    rx_s: float          # arrival, on the link's clock


class DuplicateWindow:
    """The exact packets seen in the last window_s (bounded); own=True marks what we sent."""

    def __init__(self, window_s: float = DUP_WINDOW_S, max_entries: int = DUP_MAX_ENTRIES,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.window_s = window_s
        self.max_entries = max_entries
        self._clock = clock
        self._seen: dict[bytes, tuple[float, bool]] = {}   # insertion order is time order

    def _expire(self, now: float) -> None:
        seen = self._seen
        while seen:
            first = next(iter(seen))
            if len(seen) <= self.max_entries and now - seen[first][0] <= self.window_s:
                break
            del seen[first]

    def lookup(self, frame: bytes) -> bool | None:
        """None if frame is new; True if it is one of ours, False if a copy of one accepted."""
        hit = self._seen.get(frame)
        if hit is None:
            return None
        if self._clock() - hit[0] > self.window_s:
            return None
        return hit[1]

    def remember(self, frame: bytes, own: bool = False) -> None:
        now = self._clock()
        if frame not in self._seen:
            self._seen[frame] = (now, own)
        self._expire(now)

    def __len__(self) -> int:
        return len(self._seen)


class StreamFramer:
    """Whole MAVLink frames out of a byte stream, the buffer kept across reads.

    A frame is taken when its magic byte, length and CRC (with the message's
    CRC extra from the dialect) agree; otherwise one byte is skipped (counted
    in ``garbage_bytes``) and the search goes on, so noise or a false start
    cannot swallow the packet after it.  Message ids the dialect does not know
    cannot be checked, and are skipped the same way.
    """

    MAX_BUFFER = 16384

    def __init__(self, mod: Any) -> None:
        self._map = mod.mavlink_map
        self.buf = bytearray()
        self.garbage_bytes = 0

    def room(self) -> int:
        """Bytes the buffer may still take."""
        return max(0, self.MAX_BUFFER - len(self.buf))

    def feed(self, data: bytes) -> None:
        self.buf += data[:self.room()]

    def _frame_at(self, i: int) -> int:
        """The length of a whole frame with a good CRC at buf[i], 0 if there is none, -1 if it is incomplete."""
        buf, n = self.buf, len(self.buf)
        if buf[i] == MAVLINK2_STX:
            if n - i < V2_HEADER_LEN:
                return -1
            plen, flags = buf[i + 1], buf[i + 2]
            if flags & ~IFLAG_SIGNED:      # an incompat flag we do not know: not a frame of ours
                return 0
            head = V2_HEADER_LEN
            total = head + plen + CRC_LEN + (SIGNATURE_BLOCK_LEN if flags & IFLAG_SIGNED else 0)
            msgid = buf[i + 7] | (buf[i + 8] << 8) | (buf[i + 9] << 16)
        else:
            if n - i < V1_HEADER_LEN:
                return -1
            plen, head = buf[i + 1], V1_HEADER_LEN
            total = head + plen + CRC_LEN
            msgid = buf[i + 5]
        cls = self._map.get(msgid)
        if cls is None:
            return 0
        if n - i < total:
            return -1                      # at most MAX_FRAME_BYTES: the rest is on its way, or this is noise
        end = i + head + plen
        crc = x25crc(bytes(buf[i + 1:end]))
        crc.accumulate(bytes([cls.crc_extra]))
        return total if crc.crc == buf[end] | (buf[end + 1] << 8) else 0

    def _next_start(self, i: int) -> int:
        buf, n = self.buf, len(self.buf)
        return min(x for x in (buf.find(MAVLINK2_STX, i), buf.find(MAVLINK1_STX, i), n) if x >= 0)

    def _whole_frame_after(self, i: int) -> bool:
        """A whole, good frame starts after i: the incomplete 'frame' at i was noise (its length was)."""
        k = self._next_start(i + 1)
        while k < len(self.buf):
            if self._frame_at(k) > 0:
                return True
            k = self._next_start(k + 1)
        return False

    def frames(self, limit: int) -> list[bytes]:
        """At most limit complete frames from the front of the buffer (the rest stays)."""
        buf = self.buf
        out: list[bytes] = []
        i, n = 0, len(buf)
        while len(out) < limit and i < n:
            j = self._next_start(i)
            self.garbage_bytes += j - i
            i = j
            if i >= n:
                break
            total = self._frame_at(i)
            if total > 0:
                out.append(bytes(buf[i:i + total]))
                i += total
                continue
            if total < 0 and not self._whole_frame_after(i):
                break                      # wait for the rest
            # noise, a bad CRC, an unknown id, or a false start with a whole frame behind it: skip one byte
            i += 1
            self.garbage_bytes += 1
        del buf[:i]
        return out


def _frame_ids(frame: bytes) -> tuple[bool, int, int, int]:
    """(signed, msgid, sysid, compid) of a whole frame (checked by the framer or the precheck)."""
    if frame[0] == MAVLINK2_STX:
        return bool(frame[2] & IFLAG_SIGNED), frame[7] | (frame[8] << 8) | (frame[9] << 16), frame[5], frame[6]
    return False, frame[5], frame[3], frame[4]


class _SharedMixin:
    """Duplicate and own-echo suppression of a shared medium (state set by _init_shared)."""

    shared = True
    counters: Any

    def _init_shared(self, clock: Callable[[], float]) -> None:
        self.dups = DuplicateWindow()
        self.clock = clock

    def _is_copy(self, frame: bytes) -> bool:
        hit = self.dups.lookup(frame)
        if hit is None:
            return False
        if hit:
            self.counters.rx_own_echo += 1
        else:
            self.counters.rx_duplicate += 1
        return True

    def _accepted(self, data: bytes) -> None:
        self.dups.remember(data)


class SharedUdpLink(_SharedMixin, FleetSocket):
    """UDP broadcast (``udpbcast``), multicast (``mcast``) or a mesh hub (``udpmesh``): a shared medium.

    Broadcast and multicast bind PORT with SO_REUSEADDR and SO_REUSEPORT, so
    several processes on one host share it; one datagram reaches every node,
    our own echo is dropped.  Multicast joins GROUP on IFACE_ADDR (if given; the
    same interface is used for sending, with IP_MULTICAST_LOOP on and TTL 1).
    udpmesh is connected to the hub (the kernel drops everyone else's datagrams).
    """

    MULTICAST_TTL = 1        # one radio hop: the mesh radios bridge the segment

    def __init__(self, connection: str, mod: Any = None, *, key: bytes | None = None, link_id: int = 0,
                 stream_state_path: str | None = None, clock: Callable[[], float] = time.monotonic) -> None:
        ep = check_fleet_connection(connection, "--fleet", "")
        if ep.mode not in ("udpbcast", "mcast", "udpmesh"):
            raise ConfigError("--fleet", "", f"SharedUdpLink: not a broadcast, multicast or mesh link: {connection!r}")
        self.mode = ep.mode
        self._init_common(mod, key, link_id, stream_state_path)
        self._init_shared(clock)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._open(ep)
        except OSError:
            self.sock.close()
            raise
        self.sock.setblocking(False)

    def _open(self, ep: Any) -> None:
        s = self.sock
        if ep.mode == "udpmesh":
            s.bind(("127.0.0.1" if ep.host.startswith("127.") else "0.0.0.0", 0))
            s.connect((ep.host, ep.port))
            self.remote: Addr | None = s.getpeername()[:2]
            return
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        if hasattr(socket, "SO_REUSEPORT"):
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
        if ep.mode == "udpbcast":
            s.setsockopt(socket.SOL_SOCKET, socket.SO_BROADCAST, 1)
            s.bind(("", ep.port))
        else:
            s.bind(("", ep.port))
            iface = socket.inet_aton(ep.iface or "0.0.0.0")
            s.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, socket.inet_aton(ep.host) + iface)
            if ep.iface:
                s.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, iface)
            s.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
            s.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, self.MULTICAST_TTL)
        self.remote = (ep.host, ep.port)
        self._endpoint = ep

    @property
    def address(self) -> str:
        assert self.remote is not None
        host, port = self.remote
        iface = getattr(self, "_endpoint", None)
        suffix = f":{iface.iface}" if iface is not None and iface.iface else ""
        return f"{self.mode}:{host}:{port}{suffix}"

    def _precheck(self, data: bytes, addr: Addr) -> bool:
        if self._is_copy(data):
            return False
        if self.mode == "udpmesh" and addr[:2] != self.remote:
            self.counters.rx_refused_address += 1
            return False
        return super()._precheck(data, addr)

    def send(self, data: bytes, addr: Addr | None = None) -> None:
        """Send one datagram to every node (addr is ignored: a shared medium); errors are counted."""
        if not data:
            return
        self._check_tx_signed(data)
        self.dups.remember(bytes(data), own=True)
        try:
            if self.mode == "udpmesh":
                self.sock.send(data)
            else:
                assert self.remote is not None
                self.sock.sendto(data, self.remote)
            self.counters.tx_datagrams += 1
            self.counters.tx_bytes += len(data)
        except OSError as exc:
            self.counters.tx_errors += 1
            log.debug("fleet send (%s): %s", self.mode, exc)


class SerialFleetLink(_SharedMixin, FleetSocket):
    """A telemetry radio on a serial port (``serial:DEVICE:BAUD``), a shared half-duplex channel.

    POSIX: the device is opened and configured by pyserial (raw, BAUD), then
    read and written without blocking on its file descriptor.
    """

    MAX_BYTES_PER_POLL = 8192         # read per recv() (a 250 kbaud radio gives ~1.3 kB per 20 Hz tick)
    TX_BUFFER_BYTES = 4096            # queued for the device at most (0.7 s at 57.6 kbaud)
    reports_radio_status = True       # a SiK radio injects RADIO_STATUS here

    def __init__(self, connection: str, mod: Any = None, *, key: bytes | None = None, link_id: int = 0,
                 stream_state_path: str | None = None, clock: Callable[[], float] = time.monotonic,
                 tx_buffer_bytes: int | None = None) -> None:
        ep = check_fleet_connection(connection, "--fleet", "")
        if ep.mode != "serial":
            raise ConfigError("--fleet", "", f"SerialFleetLink: not a serial link: {connection!r}")
        self.mode = "serial"
        self.device, self.baud = ep.host, ep.port
        self.remote = (self.device, 0)
        self._init_common(mod, key, link_id, stream_state_path, allow_unsigned=self._radio_unsigned)
        self._init_shared(clock)
        if tx_buffer_bytes is not None:
            self.TX_BUFFER_BYTES = int(tx_buffer_bytes)
        self.framer = StreamFramer(self.mod)
        self._out = bytearray()
        self.radio_status: RadioStatus | None = None
        self.rx_errors = 0             # read errors (a vanished device, EIO of a pty without a peer)
        import serial                  # pyserial, a dependency; imported here so UDP users need not load it
        self.port = serial.Serial(self.device, self.baud, timeout=0, write_timeout=0, exclusive=True)
        self.fd = self.port.fileno()
        os.set_blocking(self.fd, False)

    @staticmethod
    def _radio_unsigned(msg_id: int) -> bool:
        # called by the signature check only for frames _take_radio_status let through (the radio's ids)
        return msg_id == MSG_ID_RADIO_STATUS

    @property
    def address(self) -> str:
        return f"serial:{self.device}:{self.baud}"

    @property
    def tx_queued_bytes(self) -> int:
        """Bytes waiting for the device."""
        return len(self._out)

    # ------------------------------------------------------------ receive
    def recv(self) -> list[tuple[Any, Addr]]:
        """Messages that arrived (whole frames, checked as datagrams are); bounded work per call."""
        self._flush()
        c = self.counters
        out: list[tuple[Any, Addr]] = []
        t0 = time.perf_counter()
        want = min(self.MAX_BYTES_PER_POLL, self.framer.room())
        while want > 0:
            try:
                data = os.read(self.fd, want)
            except (BlockingIOError, InterruptedError):
                break
            except OSError as exc:   # EIO: the other end of a pty is closed; a USB radio unplugged
                self.rx_errors += 1
                log.debug("fleet serial read: %s", exc)
                break
            if not data:
                break
            c.rx_bytes += len(data)
            self.framer.feed(data)
            want -= len(data)
        addr: Addr = (self.device, 0)
        parsed = 0
        # framed and parsed BUDGET_STRIDE at a time, the clock checked between: what is left waits in the buffer
        while parsed < self.MAX_PARSED_PER_POLL:
            if parsed and time.perf_counter() - t0 > self.RECV_BUDGET_S:
                c.rx_deferred += 1
                break
            frames = self.framer.frames(min(self.BUDGET_STRIDE, self.MAX_PARSED_PER_POLL - parsed))
            if not frames:
                break
            for frame in frames:
                c.rx_datagrams += 1
                self._take_frame(frame, addr, out)
            parsed += len(frames)
        else:
            c.rx_deferred += 1
        c.rx_garbage_bytes = self.framer.garbage_bytes
        self._sync_signing_counters()
        return out

    def _take_frame(self, frame: bytes, addr: Addr, out: list[tuple[Any, Addr]]) -> None:
        c = self.counters
        signed, msgid, sysid, compid = _frame_ids(frame)
        # the radio's own word: unsigned by design (the parser's signing lets it through), and never a mesh's
        # copy: a status repeated byte for byte is still news that the radio is alive (its age matters)
        radio = msgid == MSG_ID_RADIO_STATUS and not signed and (sysid, compid) == (RADIO_SYSID, RADIO_COMPID)
        if not radio and self._is_copy(frame):
            c.rx_prefiltered += 1
            return
        if not radio and not self._precheck(frame, addr):
            c.rx_prefiltered += 1
            return
        try:
            msgs = self.rx.parse_buffer(frame) or []
        except Exception as exc:  # a malformed frame must never take the loop down
            log.debug("fleet parser error: %r", exc)
            c.rx_bad += 1
            msgs = []
        self._reset()
        good = False
        for m in msgs:
            if m.get_type() == "BAD_DATA":
                if getattr(m, "reason", "") != "Invalid signature":
                    c.rx_bad += 1
                continue
            good = True
            if m.get_msgId() == MSG_ID_RADIO_STATUS:
                self._on_radio_status(m, signed)
                continue
            c.rx_messages += 1
            out.append((m, addr))
        if good and not radio:
            self.dups.remember(frame)

    def _on_radio_status(self, m: Any, signed: bool) -> None:
        """Kept for flow control only; never returned.  A fleet member's signed one informs nothing."""
        self.counters.rx_radio_status += 1
        if signed or (m.get_srcSystem(), m.get_srcComponent()) != (RADIO_SYSID, RADIO_COMPID):
            return
        self.radio_status = RadioStatus(int(m.txbuf), int(m.rssi), int(m.remrssi), int(m.rxerrors), int(m.fixed),
                                        int(m.noise), int(m.remnoise), self.clock())

    # ------------------------------------------------------------ send
    def send(self, data: bytes, addr: Addr | None = None) -> None:
        """Queue one packet for the radio (addr is ignored) and write what the device takes now.

        Never blocks: a packet that does not fit in the output buffer is dropped whole and counted.
        """
        if not data:
            return
        self._check_tx_signed(data)
        c = self.counters
        if len(self._out) + len(data) > self.TX_BUFFER_BYTES:
            c.tx_dropped += 1
            c.tx_dropped_bytes += len(data)
            self._flush()
            return
        self.dups.remember(bytes(data), own=True)
        self._out += data
        c.tx_datagrams += 1
        self._flush()

    def _flush(self) -> None:
        """Write as much of the output buffer as the device takes without blocking (tx_bytes: bytes written)."""
        while self._out:
            try:
                n = os.write(self.fd, self._out)
            except (BlockingIOError, InterruptedError):
                return
            except OSError as exc:
                self.counters.tx_errors += 1
                if exc.errno in (errno.EIO, errno.ENXIO, errno.ENODEV):
                    # nobody at the other end (a pty without a peer, a radio unplugged): what is queued is lost
                    self.counters.tx_dropped_bytes += len(self._out)
                    self._out.clear()
                log.debug("fleet serial write: %s", exc)
                return
            if n <= 0:
                return
            del self._out[:n]
            self.counters.tx_bytes += n

    def close(self) -> None:
        if self.signing is not None:
            self.signing.save_state(force=True)
        try:
            self.port.close()
        except OSError as exc:
            log.debug("fleet serial close: %s", exc)


def open_fleet_link(connection: str, mod: Any = None, *, key: bytes | None = None, link_id: int = 0,
                    stream_state_path: str | None = None,
                    clock: Callable[[], float] = time.monotonic) -> FleetSocket:
    """The fleet link for a connection string (checked: ConfigError); OSError if it cannot be opened.

    pyserial's SerialException is an OSError.  clock: the time base of RadioStatus.rx_s (shared links).
    """
    ep = check_fleet_connection(connection, "--fleet", "", allow_port_0=True)
    if ep.mode == "serial":
        return SerialFleetLink(ep.text, mod, key=key, link_id=link_id, stream_state_path=stream_state_path,
                               clock=clock)
    if ep.shared:
        return SharedUdpLink(ep.text, mod, key=key, link_id=link_id, stream_state_path=stream_state_path,
                             clock=clock)
    return FleetSocket(ep.text, mod, key=key, link_id=link_id, stream_state_path=stream_state_path)


__all__ = ["DuplicateWindow", "RadioStatus", "SerialFleetLink", "SharedUdpLink", "StreamFramer", "open_fleet_link",
           "MSG_ID_RADIO_STATUS", "RADIO_SYSID", "RADIO_COMPID"]
