"""The fleet link: MAVLink 2 over UDP between the ground station and the vessels.

``udpin:HOST:PORT`` binds (the ground station; port 0 lets the OS choose)
and answers each peer at the address it was heard from; ``udpout:HOST:PORT``
sends to a fixed address (a vessel).  One datagram carries whole packets, so
the parser is reset after each; bad bytes never raise out of recv(), they
are counted.  Raw bytes of each received message are kept for forwarding
and for the tlog.
"""
from __future__ import annotations

import logging
import re
import socket
from dataclasses import dataclass
from typing import Any

from usv_common.errors import ConfigError
from usv_common.mavlink import dialect

log = logging.getLogger(__name__)
_CONN = re.compile(r"^(?P<mode>udpin|udpout):(?P<host>[^:]+):(?P<port>\d{1,5})$")
Addr = tuple[str, int]


@dataclass
class LinkCounters:
    """What went through one endpoint."""

    rx_datagrams: int = 0
    rx_bytes: int = 0
    rx_messages: int = 0
    rx_bad: int = 0
    tx_datagrams: int = 0
    tx_bytes: int = 0
    tx_errors: int = 0


def parse_connection(text: str, what: str = "--fleet") -> tuple[str, str, int]:
    """('udpin'|'udpout', host, port) from a connection string; ConfigError if malformed."""
    m = _CONN.match(text)
    if not m or int(m["port"]) > 65535:
        raise ConfigError(what, "", f"expected udpin:HOST:PORT or udpout:HOST:PORT, got {text!r}")
    return m["mode"], m["host"], int(m["port"])


class FleetSocket:
    """A non-blocking UDP MAVLink endpoint with its own parser."""

    MAX_DATAGRAMS_PER_POLL = 512

    def __init__(self, connection: str, mod: Any = None) -> None:
        self.mode, host, port = parse_connection(connection)
        self.mod = mod if mod is not None else dialect.load()
        self.rx = self.mod.MAVLink(None)
        self.rx.robust_parsing = True
        self.counters = LinkCounters()
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        self.remote: Addr | None = None
        if self.mode == "udpin":
            self.sock.bind((host, port))
        else:
            self.remote = (host, port)
            self.sock.bind(("127.0.0.1" if host.startswith("127.") else "0.0.0.0", 0))

    @property
    def address(self) -> str:
        """The connection string with the bound port (udpin) or the remote (udpout)."""
        if self.mode == "udpin":
            host, port = self.sock.getsockname()[:2]
        else:
            assert self.remote is not None
            host, port = self.remote
        return f"{self.mode}:{host}:{port}"

    def _reset(self) -> None:
        self.rx.buf = bytearray()
        self.rx.buf_index = 0
        self.rx.expected_length = self.mod.HEADER_LEN_V1 + 2

    def recv(self) -> list[tuple[Any, Addr]]:
        """Every message that arrived, with its sender's address; BAD_DATA is counted, not returned."""
        out: list[tuple[Any, Addr]] = []
        for _ in range(self.MAX_DATAGRAMS_PER_POLL):
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError as exc:  # e.g. ICMP port unreachable surfacing on Linux
                log.debug("fleet recv: %s", exc)
                continue
            self.counters.rx_datagrams += 1
            self.counters.rx_bytes += len(data)
            try:
                msgs = self.rx.parse_buffer(data) or []
            except Exception as exc:  # a malformed frame must never take the loop down
                log.debug("fleet parser error: %r", exc)
                self.counters.rx_bad += 1
                msgs = []
            self._reset()
            for m in msgs:
                if m.get_type() == "BAD_DATA":
                    self.counters.rx_bad += 1
                    continue
                self.counters.rx_messages += 1
                out.append((m, addr))
        return out

    def send(self, data: bytes, addr: Addr | None = None) -> None:
        """Send one datagram to addr (or the fixed remote); errors are counted, not raised."""
        target = addr if addr is not None else self.remote
        if target is None:
            return
        try:
            self.sock.sendto(data, target)
            self.counters.tx_datagrams += 1
            self.counters.tx_bytes += len(data)
        except OSError as exc:
            self.counters.tx_errors += 1
            log.debug("fleet send to %s: %s", target, exc)

    def close(self) -> None:
        self.sock.close()
