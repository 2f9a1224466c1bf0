"""The ground control station (GCS) link: QGroundControl or MAVProxy beside the fleet.

Out: every vessel's autopilot telemetry (HEARTBEAT, position, attitude,
status, text, acks), as a GCS expects to see it.  In: a GCS's requests to one
vessel (COMMAND_LONG/INT, SET_MODE, PARAM_*, REQUEST_DATA_STREAM), which the
ground station relays on the signed fleet link.  Because the relay signs
them, what is taken in is guarded here:

- from the GCS endpoint only: for ``udpout:HOST:PORT`` exactly that address
  and port; for a listening ``udpin`` port, the first GCS heard (with an
  allowed system id), locked for the run.  Telemetry goes there and nowhere
  else;
- from allowed GCS system ids only (default 255 and 254);
- optionally MAVLink 2 signed with the GCS link's own key (not the fleet's):
  then unsigned or wrongly signed input is refused and the telemetry sent to
  the GCS is re-signed with that key.

Everything else is dropped and counted per reason (``rejected``, plus the
socket's signing and malformed-frame counters); messages from the GCS itself
that are not requests (its heartbeat) or name no known vessel are counted in
``ignored``.  Nothing raises out of recv() or forward().
"""
from __future__ import annotations

import logging
import socket
import struct
from collections import Counter
from typing import Any
from collections.abc import Iterable

from usv_common.errors import ConfigError
from usv_common.mavlink.codec import PackCounters, pack_fitted, pack_with_seq
from usv_common.mavlink.fleet_link import Addr, FleetSocket
from usv_common.mavlink.ids import DEFAULT_GCS_SYSIDS, GCS_TO_VEHICLE
from usv_common.mavlink.signing import enable_signing
from usv_common.ratelimit import RateLimitedLog

log = logging.getLogger(__name__)

MAX_SIGNERS = 64                                      # re-signing streams (vessel autopilots) kept
REJECT_ADDRESS = "not from the GCS endpoint"
REJECT_SYSID = "system id not allowed"


def parse_sysids(text: str) -> tuple[int, ...]:
    """'255,254' -> (255, 254); ConfigError unless each is 1..255."""
    out = []
    for part in text.split(","):
        part = part.strip()
        if not part.isdigit() or not 1 <= int(part) <= 255:
            raise ConfigError("--gcs-sysids", "", f"expected system ids 1..255 separated by commas, got {text!r}")
        out.append(int(part))
    return tuple(out)


def gcs_verdict(addr: Addr, src_sysid: int, endpoint: Addr | None, allowed: Iterable[int]) -> str | None:
    """Why a message from addr / src_sysid is refused on the GCS link, or None to take it.

    endpoint: the GCS's address, None while a listening port has heard no GCS yet.
    """
    if endpoint is not None and addr != endpoint:
        return REJECT_ADDRESS
    if src_sysid not in allowed:
        return REJECT_SYSID
    return None


def _resolved(addr: Addr) -> Addr:
    """The numeric address recvfrom() will report for a configured host (e.g. localhost -> 127.0.0.1)."""
    try:
        return socket.gethostbyname(addr[0]), addr[1]
    except OSError:
        return addr


class GcsLink:
    """The GCS endpoint with its admission rules; wraps one FleetSocket (keyed if signing)."""

    def __init__(self, sock: FleetSocket, sysids: Iterable[int] = DEFAULT_GCS_SYSIDS,
                 key: bytes | None = None) -> None:
        if key is not None and not sock.signed:
            raise ConfigError("--gcs-key", "", "the GCS socket must be opened with the GCS key")
        self.sock = sock
        self.sysids = frozenset(sysids)
        self._key = key
        # udpout: the configured address; udpin: locked on the first GCS heard
        self.endpoint: Addr | None = _resolved(sock.remote) if sock.remote is not None else None
        self.rejected: Counter[str] = Counter()
        self.ignored = 0
        self.accepted = 0
        self.forwarded = 0
        self.tx_errors = 0
        self._signers: dict[tuple[int, int], Any] = {}
        self._renumbered: dict[tuple[int, int], Any] = {}
        self._pack_counters = PackCounters()
        self._warn = RateLimitedLog(log)

    @property
    def signed(self) -> bool:
        return self._key is not None

    @property
    def rejected_total(self) -> int:
        """Every message or frame refused: address, system id, signing, malformed."""
        c = self.sock.counters
        return sum(self.rejected.values()) + c.rx_rejected_signing + c.rx_bad

    def counters(self) -> dict[str, int]:
        c = self.sock.counters
        out = dict(self.rejected)
        out.update({k: v for k, v in (("unsigned", c.rx_unsigned), ("bad signature", c.rx_bad_signature),
                                      ("replayed", c.rx_replayed), ("stale", c.rx_stale),
                                      ("unknown id", c.rx_unknown_id), ("malformed", c.rx_bad)) if v})
        return out

    def recv(self, now_s: float, vessel_sysids: Iterable[int]) -> list[Any]:
        """The GCS's requests to known vessels; everything else is counted and dropped."""
        known = set(vessel_sysids)
        out = []
        for msg, addr in self.sock.recv():
            why = gcs_verdict(addr, msg.get_srcSystem(), self.endpoint, self.sysids)
            if why is not None:
                self.rejected[why] += 1
                self._warn.warn(now_s, why, "GCS input dropped (%s): %s from %s, system id %d", why,
                                msg.get_type(), addr, msg.get_srcSystem())
                continue
            if self.endpoint is None:
                self.endpoint = addr
                self.sock.remote = addr
                log.info("GCS heard at %s (system id %d): locked to it for this run", addr, msg.get_srcSystem())
            if msg.get_type() not in GCS_TO_VEHICLE or getattr(msg, "target_system", None) not in known:
                self.ignored += 1
                continue
            self.accepted += 1
            out.append(msg)
        return out

    def forward(self, msg: Any, raw: bytes) -> None:
        """A vessel autopilot's message to the GCS: as received, or re-signed with the GCS key.

        Either way it keeps its source's sequence number, so the GCS counts that source's losses.
        """
        if self.sock.remote is None:
            return
        data = raw
        if self._key is not None:
            try:
                data = pack_with_seq(msg, self._signer(self._signers, msg), msg.get_seq())
            except (struct.error, ValueError, TypeError, OverflowError) as exc:
                self.tx_errors += 1
                log.debug("GCS re-signing %s: %r", msg.get_type(), exc)
                return
        self.sock.send(data)
        self.forwarded += 1

    def forward_subset(self, msg: Any) -> None:
        """One message of a source whose other messages do not go to the GCS (an onboard computer's STATUSTEXT).

        Re-numbered in a stream of its own per source: with the source's own sequence the GCS would count
        every packet it was never meant to see (the vessel's fleet traffic) as lost.
        """
        if self.sock.remote is None:
            return
        data = pack_fitted(msg, self._signer(self._renumbered, msg), self._pack_counters)
        if not data:
            self.tx_errors += 1
            return
        self.sock.send(data)
        self.forwarded += 1

    def _signer(self, table: dict[tuple[int, int], Any], msg: Any) -> Any:
        # one MAVLink object per source (signing with the GCS key if there is one)
        key = (msg.get_srcSystem(), msg.get_srcComponent())
        mav = table.get(key)
        if mav is None:
            if len(table) >= MAX_SIGNERS:
                table.pop(next(iter(table)))
            mav = self.sock.mod.MAVLink(None, srcSystem=key[0], srcComponent=key[1])
            if self._key is not None:
                enable_signing(mav, self._key, self.sock.link_id)
            table[key] = mav
        return mav

    def close(self) -> None:
        self.sock.close()
