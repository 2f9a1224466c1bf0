"""The fleet link: MAVLink 2 over UDP between the ground station and the vessels, point to point.

(Radios, serial or IP mesh, are shared media: usv_common.mavlink.transports,
whose ``open_fleet_link`` opens every fleet link string, these two included.)

``udpin:HOST:PORT`` binds (the ground station; port 0 lets the OS choose)
and answers each peer at the address it was heard from; ``udpout:HOST:PORT``
sends to a fixed address (a vessel).  One datagram carries whole packets, so
the parser is reset after each; bad bytes never raise out of recv(), they
are counted.  Raw bytes of each received message are kept for forwarding
and for the tlog.

Signing (MAVLink 2, see usv_common.mavlink.signing): with ``key=`` the
socket's parser accepts only packets signed with that key and newer than
the last accepted of their stream; unsigned, wrongly signed, replayed and
stale packets, and message ids the dialect does not know (pymavlink would
pass those on unchecked), are dropped and counted in ``counters``
(rx_unsigned, rx_bad_signature, rx_replayed, rx_stale, rx_unknown_id).
The socket only checks.  Packets are packed elsewhere, by
``FleetCodec.pack`` with the codec's own MAVLink object, so the sending
codec needs the key too; both sides of every process need it::

    fleet = FleetSocket("udpout:127.0.0.1:14600", key=key)   # incoming: checked
    codec = FleetCodec(sysid, compid)
    fleet.sign_outgoing(codec.mav)    # outgoing: signed (= enable_signing(codec.mav, key, link_id))

Floods (bounded receive work): recv() reads at most MAX_DATAGRAMS_PER_POLL
datagrams, hands at most MAX_PARSED_PER_POLL of them to pymavlink's parser,
and stops after RECV_BUDGET_S of work; the rest wait for the next call, so a
flood costs a loop a bounded slice of each tick.  Before parsing, each datagram
is checked cheaply: a ``udpout`` socket is connected to its remote (the kernel
drops datagrams from elsewhere; where connect is refused, they are dropped
here, counted in rx_refused_address); the first frame must start with a
MAVLink magic byte and fit in the datagram (else rx_bad); with a key it must
carry the signed flag (else rx_unsigned) and its signature must match (else
rx_bad_signature; one SHA-256, no parsing).  rx_prefiltered counts what these
checks dropped, rx_deferred the polls that stopped on the budget.

Raw packets forwarded unchanged (the ground station relaying vessel states)
keep their sender's signature, which the final receiver checks.  A keyed
socket counts in tx_unsigned the datagrams it is asked to send unsigned (a
codec left without the key), warns once, and sends them anyway.
"""
from __future__ import annotations

import hashlib
import hmac
import logging
import re
import socket
import time
from dataclasses import dataclass
from typing import Any
from collections.abc import Callable

from usv_common.errors import ConfigError
from usv_common.mavlink import dialect
from usv_common.mavlink.parser import reset_parser
from usv_common.mavlink.signing import (IFLAG_SIGNED, MAVLINK2_STX, SIGNATURE_BLOCK_LEN, SigningState,
                                        enable_signing, is_signed_frame)

log = logging.getLogger(__name__)
_CONN = re.compile(r"^(?P<mode>udpin|udpout):(?P<host>[^:]+):(?P<port>\d{1,5})$")
Addr = tuple[str, int]
MAVLINK1_STX = 0xFE
V2_HEADER_LEN, V1_HEADER_LEN, CRC_LEN = 10, 6, 2


@dataclass
class LinkCounters:
    """What went through one endpoint."""

    rx_datagrams: int = 0
    rx_bytes: int = 0
    rx_messages: int = 0
    rx_bad: int = 0            # malformed frames (bad CRC, length, prefix); not signature rejects
    rx_unsigned: int = 0       # with a key: dropped, no signature
    rx_bad_signature: int = 0  # with a key: dropped, signed with another key or altered
    rx_replayed: int = 0       # with a key: dropped, timestamp not newer than the stream's last
    rx_stale: int = 0          # with a key: dropped, a new stream more than a minute behind our clock
    rx_unknown_id: int = 0     # with a key: dropped, a message id not in the dialect (cannot be verified)
    tx_datagrams: int = 0
    tx_bytes: int = 0
    tx_errors: int = 0
    tx_unsigned: int = 0       # with a key: datagrams sent that were not signed (a codec without the key)
    rx_refused_address: int = 0   # udpout: datagrams from an address other than the remote, dropped unparsed
    rx_prefiltered: int = 0    # datagrams dropped by the cheap checks before parsing (also counted by reason)
    rx_deferred: int = 0       # polls that stopped on their budget with datagrams possibly still queued
    # shared media (usv_common.mavlink.transports): serial radios, broadcast, multicast, a mesh hub
    rx_duplicate: int = 0      # exact copies of a packet accepted within the duplicate window, dropped unparsed
    rx_own_echo: int = 0       # our own packets heard back (multicast loop, broadcast), dropped unparsed
    rx_radio_status: int = 0   # serial: RADIO_STATUS frames taken by the link (flow control only, not returned)
    rx_garbage_bytes: int = 0  # serial: bytes skipped between frames (noise, bad CRC, unknown ids)
    tx_dropped: int = 0        # packets not sent: the output buffer was full (a radio's buffer is finite)
    tx_dropped_bytes: int = 0

    @property
    def rx_rejected_signing(self) -> int:
        """Every message dropped by the signature check."""
        return self.rx_unsigned + self.rx_bad_signature + self.rx_replayed + self.rx_stale + self.rx_unknown_id


def parse_connection(text: str, what: str = "--fleet") -> tuple[str, str, int]:
    """('udpin'|'udpout', host, port) from a connection string; ConfigError if malformed."""
    m = _CONN.match(text)
    if not m or int(m["port"]) > 65535:
        raise ConfigError(what, "", f"expected udpin:HOST:PORT or udpout:HOST:PORT, got {text!r}")
    return m["mode"], m["host"], int(m["port"])


class FleetSocket:
    """A non-blocking UDP MAVLink endpoint with its own parser.

    key: the fleet's 32-byte signing key, or None for no signing (then
    everything well formed is accepted).  link_id: the link id given to
    codecs by :meth:`sign_outgoing`.  stream_state_path: keep the signing
    stream table in this file across restarts (replays to a restarted receiver).
    """

    MAX_DATAGRAMS_PER_POLL = 4096     # read per recv(); the cheap checks cost ~1 us each
    MAX_PARSED_PER_POLL = 256         # handed to pymavlink's parser per recv() (tens of us each)
    RECV_BUDGET_S = 0.003             # CPU time one recv() may spend (checked every BUDGET_STRIDE datagrams)
    BUDGET_STRIDE = 32

    shared = False            # a point-to-point link: one peer per address (see transports for shared media)
    radio_status: Any = None  # serial radios only (transports.RadioStatus)
    reports_radio_status = False   # True where a radio may inject RADIO_STATUS (serial links)

    def __init__(self, connection: str, mod: Any = None, *, key: bytes | None = None, link_id: int = 0,
                 stream_state_path: str | None = None) -> None:
        self.mode, host, port = parse_connection(connection)
        self._init_common(mod, key, link_id, stream_state_path)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        self.remote: Addr | None = None
        if self.mode == "udpin":
            self.sock.bind((host, port))
        else:
            self.remote = (host, port)
            self.sock.bind(("127.0.0.1" if host.startswith("127.") else "0.0.0.0", 0))
            try:
                # only the remote is heard: the kernel drops everyone else's datagrams, at no cost to us
                self.sock.connect(self.remote)
                self.remote = self.sock.getpeername()[:2]
            except OSError as exc:   # e.g. no route yet: filter by address in recv() instead
                log.info("fleet link %s: not connected (%s); filtering by address", connection, exc)

    def _init_common(self, mod: Any, key: bytes | None, link_id: int, stream_state_path: str | None,
                     allow_unsigned: Callable[[int], bool] | None = None) -> None:
        """The parser, the counters and the signature check, shared by every transport."""
        self.mod = mod if mod is not None else dialect.load()
        self.rx = self.mod.MAVLink(None)
        self.rx.robust_parsing = True
        self.counters = LinkCounters()
        self._key = key
        self.link_id = link_id
        # checks only: this parser never packs
        self.signing: SigningState | None = (enable_signing(self.rx, key, link_id, sign_outgoing=False,
                                                            state_path=stream_state_path,
                                                            allow_unsigned=allow_unsigned)
                                             if key is not None else None)
        self._warned_tx_unsigned = False

    def _accepted(self, data: bytes) -> None:
        """A datagram that gave at least one message (shared media remember it, to drop copies)."""

    @property
    def address(self) -> str:
        """The connection string with the bound port (udpin) or the remote (udpout)."""
        if self.mode == "udpin":
            host, port = self.sock.getsockname()[:2]
        else:
            assert self.remote is not None
            host, port = self.remote
        return f"{self.mode}:{host}:{port}"

    @property
    def signed(self) -> bool:
        """True when a key is configured (incoming packets are checked)."""
        return self.signing is not None

    def sign_outgoing(self, mav: Any) -> SigningState:
        """Sign what a MAVLink object (e.g. a FleetCodec's ``codec.mav``) packs with this socket's key."""
        if self._key is None:
            raise ValueError("FleetSocket.sign_outgoing: this socket has no key")
        return enable_signing(mav, self._key, self.link_id)

    def _reset(self) -> None:
        reset_parser(self.rx)

    def _precheck(self, data: bytes, addr: Addr) -> bool:
        """Cheap checks before parsing (see the module doc); False: dropped and counted."""
        c = self.counters
        if self.mode == "udpout" and addr[:2] != self.remote:
            c.rx_refused_address += 1
            return False
        n = len(data)
        stx = data[0] if n else 0
        if stx == MAVLINK2_STX and n >= V2_HEADER_LEN + CRC_LEN:
            signed = bool(data[2] & IFLAG_SIGNED)
            end = V2_HEADER_LEN + data[1] + CRC_LEN + (SIGNATURE_BLOCK_LEN if signed else 0)
            if end > n:
                c.rx_bad += 1
                return False
        elif stx == MAVLINK1_STX and n >= V1_HEADER_LEN + CRC_LEN:
            signed, end = False, V1_HEADER_LEN + data[1] + CRC_LEN
            if end > n:
                c.rx_bad += 1
                return False
        else:
            c.rx_bad += 1
            return False
        sg = self.signing
        if sg is None or sg.secret_key is None:
            return True
        if not signed:
            sg.counters.unsigned += 1
            return False
        want = hashlib.sha256(sg.secret_key + data[:end - 6]).digest()[:6]
        if not hmac.compare_digest(want, data[end - 6:end]):
            sg.counters.bad_signature += 1
            return False
        return True

    def recv(self) -> list[tuple[Any, Addr]]:
        """Messages that arrived, with their senders' addresses; BAD_DATA is counted, not returned.

        With a key, only messages whose signature was verified are returned.
        Bounded work per call (see the module doc): what is left stays queued.
        """
        out: list[tuple[Any, Addr]] = []
        c = self.counters
        parsed = 0
        t0 = time.perf_counter()
        for k in range(self.MAX_DATAGRAMS_PER_POLL):
            if k % self.BUDGET_STRIDE == self.BUDGET_STRIDE - 1 and time.perf_counter() - t0 > self.RECV_BUDGET_S:
                c.rx_deferred += 1
                break
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError as exc:  # e.g. ICMP port unreachable surfacing on Linux
                log.debug("fleet recv: %s", exc)
                continue
            c.rx_datagrams += 1
            c.rx_bytes += len(data)
            if not self._precheck(data, addr):
                c.rx_prefiltered += 1
                continue
            try:
                msgs = self.rx.parse_buffer(data) or []
            except Exception as exc:  # a malformed frame must never take the loop down
                log.debug("fleet parser error: %r", exc)
                c.rx_bad += 1
                msgs = []
            self._reset()
            good = 0
            for m in msgs:
                if m.get_type() == "BAD_DATA":
                    if getattr(m, "reason", "") != "Invalid signature":
                        c.rx_bad += 1
                    continue
                c.rx_messages += 1
                good += 1
                out.append((m, addr))
            if good:
                self._accepted(data)
            parsed += 1
            if parsed >= self.MAX_PARSED_PER_POLL:
                c.rx_deferred += 1
                break
        self._sync_signing_counters()
        return out

    def _sync_signing_counters(self) -> None:
        if self.signing is not None:
            c, sc = self.counters, self.signing.counters
            c.rx_unsigned, c.rx_bad_signature, c.rx_replayed, c.rx_stale, c.rx_unknown_id = (
                sc.unsigned, sc.bad_signature, sc.replayed, sc.stale, sc.unknown_id)

    def send(self, data: bytes, addr: Addr | None = None) -> None:
        """Send one datagram to addr (or the fixed remote); errors are counted, not raised."""
        target = addr if addr is not None else self.remote
        if target is None or not data:   # b"": a message the codec could not pack (counted there)
            return
        self._check_tx_signed(data)
        try:
            self.sock.sendto(data, target)
            self.counters.tx_datagrams += 1
            self.counters.tx_bytes += len(data)
        except OSError as exc:
            self.counters.tx_errors += 1
            log.debug("fleet send to %s: %s", target, exc)

    def _check_tx_signed(self, data: bytes) -> None:
        if self._key is not None and not is_signed_frame(data):
            self.counters.tx_unsigned += 1
            if not self._warned_tx_unsigned:
                self._warned_tx_unsigned = True
                log.warning("fleet link has a key but is sending unsigned packets: sign the codec "
                            "(FleetSocket.sign_outgoing(codec.mav))")

    def close(self) -> None:
        if self.signing is not None:
            self.signing.save_state(force=True)
        self.sock.close()
