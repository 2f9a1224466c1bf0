"""Telemetry logs in pymavlink's .tlog format: per message, an 8-byte big-endian
timestamp (microseconds since the Unix epoch) followed by the raw packet.
mavlogdump.py and mavutil read them (with the fleet dialect to decode ours)."""
from __future__ import annotations

import struct
import time
from pathlib import Path
from typing import BinaryIO, Iterator

from usv_common.mavlink import dialect

_TS = struct.Struct(">Q")


class TlogWriter:
    """Append packets with a wall-clock timestamp (only for the record, never for control)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._fh: BinaryIO = open(self.path, "ab")

    def write(self, packet: bytes, unix_time_s: float | None = None) -> None:
        t = time.time() if unix_time_s is None else unix_time_s
        self._fh.write(_TS.pack(int(t * 1e6)) + packet)

    def flush(self) -> None:
        self._fh.flush()

    def close(self) -> None:
        self._fh.close()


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
        mav.buf = bytearray()
        mav.buf_index = 0
        mav.expected_length = mod.HEADER_LEN_V1 + 2
        for m in msgs:
            if m.get_type() != "BAD_DATA":
                yield ts * 1e-6, m
