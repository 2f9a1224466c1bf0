"""Telemetry logs in pymavlink's .tlog format: per message, an 8-byte big-endian
timestamp (microseconds since the Unix epoch) followed by the raw packet.
mavlogdump.py and mavutil read them (with the fleet dialect to decode ours).

Recording is not flight-critical: a write that fails (disk full, a read-only
or removed folder) stops the recording, logged once, and never raises; the
writer says so in ``failed`` and counts what it dropped after that.
"""
from __future__ import annotations

import logging
import struct
import time
from pathlib import Path
from typing import BinaryIO
from collections.abc import Iterator

from usv_common.mavlink import dialect
from usv_common.mavlink.parser import reset_parser

log = logging.getLogger(__name__)
_TS = struct.Struct(">Q")


class TlogWriter:
    """Append packets with a wall-clock timestamp (only for the record, never for control)."""

    def __init__(self, path: str | Path) -> None:
        """Open path for appending (OSError if it cannot be opened: the caller reports it)."""
        self.path = Path(path)
        self._fh: BinaryIO = open(self.path, "ab")
        self.failed: str | None = None      # why the recording stopped, once it has
        self.dropped = 0                    # packets not recorded since

    def write(self, packet: bytes, unix_time_s: float | None = None) -> None:
        if self.failed is not None:
            self.dropped += 1
            return
        t = time.time() if unix_time_s is None else unix_time_s
        try:
            self._fh.write(_TS.pack(int(t * 1e6)) + packet)
        except (OSError, ValueError) as exc:   # ValueError: the file was closed under us
            self._fail(exc)

    def _fail(self, exc: Exception) -> None:
        self.failed = f"cannot write {self.path}: {getattr(exc, 'strerror', None) or exc}"
        self.dropped += 1
        log.error("recording stopped (the mission goes on): %s", self.failed)
        try:
            self._fh.close()
        except (OSError, ValueError):
            pass   # what was buffered is lost with the disk; the tlog keeps what was written before

    def flush(self) -> None:
        if self.failed is None:
            try:
                self._fh.flush()
            except (OSError, ValueError) as exc:
                self._fail(exc)

    def close(self) -> None:
        if self.failed is None:
            try:
                self._fh.close()
            except (OSError, ValueError) as exc:
                self._fail(exc)


def read_tlog(path: str | Path) -> Iterator[tuple[float, object]]:
    """(unix time s, message) for every good packet of a tlog, decoded with the fleet dialect."""
    mod = dialect.load()
    mav = mod.MAVLink(None)
    mav.robust_parsing = True
    data = Path(path).read_bytes()
    i = 0
    n = len(data)
    while i + 8 < n:
        (ts,) = _TS.unpack_from(data, i)
        i += 8
        if data[i] == 0xFD:
            if i + 3 > n:
                break
            length = data[i + 1] + 12 + (13 if data[i + 2] & 1 else 0)
        elif data[i] == 0xFE:
            length = data[i + 1] + 8
        else:
            i += 1
            continue
        pkt = data[i:i + length]
        i += length
        try:
            msgs = mav.parse_buffer(pkt) or []
        except Exception:
            msgs = []
        reset_parser(mav)             # one record is one packet: drop any tail
        for m in msgs:
            if m.get_type() != "BAD_DATA":
                yield ts * 1e-6, m
