"""One MAVLink 2 connection of the simulated vehicle.

:class:`Link` wraps a pymavlink connection (any connection string), forced to
MAVLink 2 without touching pymavlink's module globals; malformed bytes are
counted, never raised.  ``pty`` (PTY_LINK) makes a new pseudo-terminal instead:
the vehicle serves its MAVLink on the master end and a companion computer opens
the slave (``Link.address``, e.g. /dev/pts/7) as it would the autopilot's UART.
"""
from __future__ import annotations

import errno
import logging
import os
import time
import tty
from dataclasses import dataclass
from collections.abc import Callable
from typing import Any, TypeAlias

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from usv_common.mavlink.parser import reset_parser
from usv_common.ratelimit import RateLimitedLog

log = logging.getLogger(__name__)

Message: TypeAlias = mavlink2.MAVLink_message
COMPONENT_ID = mavlink2.MAV_COMP_ID_AUTOPILOT1  # 1, as ArduPilot's autopilot
WARN_INTERVAL_S = 5.0                 # between repeats of one warning (s of the caller's clock)
PTY_LINK = "pty"                      # the connection string of a new pseudo-terminal (POSIX)


@dataclass
class LinkStats:
    """Counters of one link."""

    packets_in: int = 0
    packets_out: int = 0
    bad_packets: int = 0
    unknown_ids: int = 0
    io_errors: int = 0
    tx_dropped: int = 0               # pty: packets not written, the other end not reading (a full UART buffer)


class PtyPort:
    """The master end of a new raw pseudo-terminal, a stand-in for the autopilot's serial port.

    The slave is held open here too, so the master reads nothing (rather than
    EIO) until a companion opens the slave path.  Reads and writes never block:
    what the other end does not read queues up to OUT_BUFFER_BYTES, then whole
    packets are dropped and counted, as a UART's transmit buffer overflows.
    """

    OUT_BUFFER_BYTES = 8192

    def __init__(self, stats: LinkStats) -> None:
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave)            # no echo, no line editing: a byte stream
        os.set_blocking(self.master, False)
        self.slave_path = os.ttyname(self._slave)
        self._stats = stats
        self._out = bytearray()

    def recv(self, n: int = 65536) -> bytes:
        self._flush()
        try:
            return os.read(self.master, n)
        except (BlockingIOError, InterruptedError):
            return b""
        except OSError as exc:
            if exc.errno == errno.EIO:     # no one at the other end
                return b""
            raise

    def write(self, buf: bytes) -> None:
        if len(self._out) + len(buf) > self.OUT_BUFFER_BYTES:
            self._stats.tx_dropped += 1
        else:
            self._out += buf
        self._flush()

    def _flush(self) -> None:
        while self._out:
            try:
                n = os.write(self.master, self._out)
            except (BlockingIOError, InterruptedError):
                return
            except OSError as exc:
                if exc.errno != errno.EIO:
                    raise
                return
            if n <= 0:
                return
            del self._out[:n]

    def close(self) -> None:
        os.close(self.master)
        os.close(self._slave)


class Link:
    """One MAVLink 2 connection from a pymavlink connection string.

    pymavlink picks MAVLink 1 or 2 through a module global set at import; this
    class instead gives its connection its own MAVLink 2 codec and turns off
    the auto-switching, so it works whatever was imported first.
    """

    MAX_READS_PER_POLL = 256         # bounds the work per tick under a flood

    def __init__(self, connection: str, sysid: int, compid: int = COMPONENT_ID,
                 monotonic: Callable[[], float] = time.monotonic) -> None:
        self.connection = connection
        self.stats = LinkStats()
        self._monotonic = monotonic
        self._warn_bad = RateLimitedLog(log, WARN_INTERVAL_S)
        conn: Any = PtyPort(self.stats) if connection == PTY_LINK else \
            mavutil.mavlink_connection(connection, source_system=sysid, source_component=compid)
        conn.mav = mavlink2.MAVLink(conn, srcSystem=sysid, srcComponent=compid)
        conn.mav.robust_parsing = True  # bad bytes come back as BAD_DATA, not exceptions
        conn.WIRE_PROTOCOL_VERSION = "2.0"
        conn.first_byte = False         # no auto-switch (it rewrites pymavlink globals)
        self._conn = conn
        self._datagrams = isinstance(conn, mavutil.mavudp)

    @property
    def address(self) -> str:
        """The connection string with the port actually bound (or aimed at)."""
        conn = self._conn
        scheme = self.connection.split(":", 1)[0]
        if isinstance(conn, mavutil.mavudp):
            host, port = conn.port.getsockname()[:2] if conn.udp_server else conn.destination_addr[:2]
            return f"{scheme}:{host}:{port}"
        if isinstance(conn, mavutil.mavtcpin):
            host, port = conn.listen.getsockname()[:2]
            return f"{scheme}:{host}:{port}"
        if isinstance(conn, PtyPort):
            return conn.slave_path
        return self.connection

    def poll(self) -> list[Message]:
        """Every whole message received since the last poll; bad bytes are counted and dropped."""
        out: list[Message] = []
        for _ in range(self.MAX_READS_PER_POLL):
            try:
                data = self._conn.recv(65536)
            except OSError as exc:
                self.stats.io_errors += 1
                self._warn_bad.warn(self._monotonic(), "recv", "%s: receive failed: %s", self.connection, exc)
                break
            if not data:
                if isinstance(data, bytes) and isinstance(self._conn, mavutil.mavtcpin):
                    self._drop_tcp_peer()  # b"" is end of stream; "" means nothing pending
                break
            try:
                msgs = self._conn.mav.parse_buffer(data) or []
            except Exception as exc:  # the parser must never take the vehicle down
                self.stats.bad_packets += 1
                self._warn_bad.warn(self._monotonic(), "parser", "%s: parser error %r", self.connection, exc)
                msgs = []
                self._reset_parser()
            if self._datagrams:
                self._reset_parser()  # a datagram holds whole packets: drop any partial tail
            for msg in msgs:
                mtype = msg.get_type()
                if mtype == "BAD_DATA":
                    self.stats.bad_packets += 1
                    self._warn_bad.warn(self._monotonic(), "bad", "%s: bad data (%s)", self.connection,
                                        getattr(msg, "reason", "?"))
                elif mtype.startswith("UNKNOWN_"):
                    self.stats.unknown_ids += 1
                else:
                    self.stats.packets_in += 1
                    out.append(msg)
        return out

    def _drop_tcp_peer(self) -> None:
        """The TCP client went away: listen for the next one, as ArduPilot SITL does."""
        conn = self._conn
        if conn.port is not None:
            log.info("%s: client disconnected", self.connection)
            conn.port.close()
            conn.port = None
            conn.fd = conn.listen.fileno()
        self._reset_parser()

    def _reset_parser(self) -> None:
        reset_parser(self._conn.mav)

    def send(self, msg: Message) -> None:
        """Encode and send one message; a socket error is counted, not raised."""
        try:
            self._conn.mav.send(msg)
            self.stats.packets_out += 1
        except OSError as exc:
            self.stats.io_errors += 1
            self._warn_bad.warn(self._monotonic(), "send", "%s: send failed: %s", self.connection, exc)

    def close(self) -> None:
        self._conn.close()

