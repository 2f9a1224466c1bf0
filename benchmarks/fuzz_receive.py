"""Fuzz every process's receive path with malformed and hostile MAVLink. Prints; run:

    python benchmarks/fuzz_receive.py [--n 100000] [--seed 0] [--paths onboard,vehicle,gs,sim,signed]

Paths (each gets --n hostile inputs, interleaved with the valid traffic that
keeps it in a realistic state, which is not counted as hostile):

a. onboard: datagram -> ``FleetCodec.parse`` -> ``FleetInbox.handle``, then
   ``node_step`` each input with the inbox's state and a hull driven by the
   command; every command must be finite, 0 <= speed <= max_speed_m_s,
   |yaw_rate| <= max_yaw_rate_rad_s; the state message must pack.
b. vehicle: datagrams over UDP on 127.0.0.1 into a real ``VehicleLink``
   (``poll``: pymavlink parser + handler table), then the hull fix it yields
   through ``node_step`` (limits as in a).
c. gs: datagrams over UDP on 127.0.0.1 from three vessel sockets and an
   attacker into a real ``FleetSocket``, ``GroundStation._receive`` (and its
   ``tick`` every 4th batch); every broadcast it sends must decode.
d. sim: datagram -> an ArduPilot-dialect parser -> ``VehicleServer.handle``,
   then ``control`` (finite, within the hull's limits), ``outgoing`` and the
   packing of every reply (what ``Link.send`` does next).

Categories (every path): random bytes, a random MAVLink 2 header, truncated
frames, bit flips, valid frames (good CRC) of the handled types with NaN /
inf / 1e30 / extreme integers / any of those in random fields, short
payloads (MAVLink 2 zero-extension), unknown message ids, other message
types, MAVLink 1 frames, bad incompat flags, garbage signature blocks,
spoofed source ids, several frames in one datagram; and per path: wrong
target ids, unknown vessels and slots, garbage in shape chunks.

An "escaped" exception is one raised out of the function the process's loop
calls (or out of the packing that follows); handlers' own contained errors
are counted apart.
"""
from __future__ import annotations

import argparse
import logging
import math
import random
import re
import select
import socket
import struct
import sys
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from collections.abc import Callable

from pymavlink.dialects.v20 import common as mavlink

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from onboard.inbox import FleetInbox  # noqa: E402
from onboard.node import HullFix, NodeConfig, NodeState, node_step  # noqa: E402
from usv_common.geo import Origin  # noqa: E402
from usv_common.mavlink import dialect  # noqa: E402
from usv_common.mavlink.codec import FleetCodec, decode_structure  # noqa: E402
from usv_common.mavlink.ids import (COMPANION_COMPONENT, GCS_HEARTBEAT, GS_COMPONENT, GS_SYSID,  # noqa: E402
                                    HEARTBEAT_MAVLINK_VERSION, MODE_GUIDED, MODE_MANUAL)
from usv_common.mavlink.parser import reset_parser  # noqa: E402
from usv_common.messages import MissionState, ShapeAnnouncement, StructureBroadcast, VesselState  # noqa: E402
from usv_common.virtual_structure import Shape, StructureFrame  # noqa: E402

# a vessel's HEARTBEAT on the fleet link: a boat, no autopilot of its own there, MANUAL
VESSEL_HEARTBEAT_MANUAL = (mavlink.MAV_TYPE_SURFACE_BOAT, mavlink.MAV_AUTOPILOT_INVALID, 0, MODE_MANUAL,
                           mavlink.MAV_STATE_ACTIVE, HEARTBEAT_MAVLINK_VERSION)

ORIGIN = Origin(-35.363261, 149.165230, 584.0)
SHAPE = ShapeAnnouncement(1, Shape("line", ((0.0, 0.0), (0.0, -5.0), (0.0, 5.0))), (0, 1, 2))
BIG_SHAPE = ShapeAnnouncement(2, Shape("grid", tuple((float(i % 6) * 4.0, float(i // 6) * 4.0) for i in range(30))),
                              tuple(range(30)))
NAN, INF = math.nan, math.inf
FLOAT_HOSTILE = (NAN, INF, -INF, 1e30, -1e30, 3.4e38, -3.4e38, 1e-40, -0.0, 1e6, -1e6, 1e9)
HUGE = (1e30, -1e30, 3.4e38, -3.4e38, 1e20, 1e9)
INT_RANGE = {"b": (-128, 127), "B": (0, 255), "h": (-32768, 32767), "H": (0, 65535), "i": (-2**31, 2**31 - 1),
             "I": (0, 2**32 - 1), "q": (-2**63, 2**63 - 1), "Q": (0, 2**64 - 1)}
_TOKEN = re.compile(r"(\d*)([a-zA-Z?])")
DT_S = 0.05
EPS = 1e-9


# =================================================================== frames
@dataclass(frozen=True)
class Template:
    """A valid message reduced to what the mutators need: class, flat element values, source ids."""

    cls: Any
    values: tuple[Any, ...]
    src: int
    comp: int

    @property
    def name(self) -> str:
        return str(self.cls.msgname)


def _elements(cls: Any) -> list[tuple[str, str, int]]:
    """(field name, struct char, length of a char array or 0) per flat element, in wire order."""
    fmt = cls.unpacker.format
    fmt = fmt.decode() if isinstance(fmt, bytes) else fmt
    tokens = _TOKEN.findall(fmt.lstrip("<>=!@"))
    out: list[tuple[str, str, int]] = []
    for (count, ch), name in zip(tokens, cls.ordered_fieldnames, strict=True):
        n = int(count) if count else 1
        if ch == "s":
            out.append((name, "s", n))
        else:
            out += [(name, ch, 0)] * n
    return out


_ELEMS: dict[Any, list[tuple[str, str, int]]] = {}


def elements(cls: Any) -> list[tuple[str, str, int]]:
    e = _ELEMS.get(cls)
    if e is None:
        e = _ELEMS[cls] = _elements(cls)
    return e


def template(mav: Any, msg: Any) -> Template:
    """The template of msg as packed by mav (whose ids become the source ids)."""
    raw = bytes(msg.pack(mav))
    cls = type(msg)
    plen = raw[1]
    payload = raw[10:10 + plen] + bytes(cls.unpacker.size - plen)
    return Template(cls, tuple(cls.unpacker.unpack(payload)), mav.srcSystem, mav.srcComponent)


def frame(mod: Any, cls: Any, values: tuple[Any, ...] | list[Any], src: int, comp: int, seq: int = 0,
          payload_len: int | None = None, incompat: int = 0, v1: bool = False) -> bytes:
    """A frame with a correct CRC; payload trimmed of trailing zeros (MAVLink 2) or to payload_len."""
    payload = cls.unpacker.pack(*values)
    if v1:
        if cls.id > 255:
            return b""
        body = struct.pack("<BBBBBB", 0xFE, len(payload), seq & 0xFF, src, comp, cls.id) + payload
        crc = mod.x25crc(body[1:] + bytes([cls.crc_extra])).crc
        return body + struct.pack("<H", crc)
    if payload_len is None:
        n = len(payload)
        while n > 1 and payload[n - 1] == 0:
            n -= 1
    else:
        n = max(1, min(payload_len, len(payload)))
    payload = payload[:n]
    head = struct.pack("<BBBBBBBHB", 0xFD, n, incompat, 0, seq & 0xFF, src, comp, cls.id & 0xFFFF, cls.id >> 16)
    crc = mod.x25crc(head[1:] + payload + bytes([cls.crc_extra])).crc
    return head + payload + struct.pack("<H", crc)


def raw_frame(mod: Any, msgid: int, payload: bytes, src: int, comp: int, crc_extra: int = 0) -> bytes:
    head = struct.pack("<BBBBBBBHB", 0xFD, len(payload), 0, 0, 0, src, comp, msgid & 0xFFFF, msgid >> 16)
    return head + payload + struct.pack("<H", mod.x25crc(head[1:] + payload + bytes([crc_extra])).crc)


# =================================================================== hostile values
class Hostile:
    """Makes hostile datagrams from a path's templates, deterministically from one seed."""

    def __init__(self, mod: Any, rng: random.Random, templates: Callable[[], list[Template]],
                 extra: dict[str, Callable[[], bytes]] | None = None) -> None:
        self.mod = mod
        self.rng = rng
        self.templates = templates
        self.seq = 0
        self.known_ids = sorted(mod.mavlink_map)
        self.other_classes = [mod.mavlink_map[i] for i in self.known_ids]
        self.categories: dict[str, Callable[[], bytes]] = {
            "random_bytes": self.random_bytes,
            "random_v2_header": self.random_v2_header,
            "truncated": self.truncated,
            "bit_flipped": self.bit_flipped,
            "nan_fields": lambda: self.mutated(lambda t: NAN if t in "fd" else None),
            "inf_fields": lambda: self.mutated(lambda t: self.rng.choice((INF, -INF)) if t in "fd" else None),
            "huge_fields_1e30": lambda: self.mutated(lambda t: self.rng.choice(HUGE) if t in "fd" else None),
            "extreme_ints": lambda: self.mutated(lambda t: self.extreme_int(t) if t in INT_RANGE else None),
            "mixed_hostile": lambda: self.mutated(self.any_hostile),
            "short_payload": self.short_payload,
            "unknown_msgid": self.unknown_msgid,
            "other_type": self.other_type,
            "mavlink1": self.mavlink1,
            "bad_incompat_flags": self.bad_incompat,
            "garbage_signature": self.garbage_signature,
            "spoofed_source": self.spoofed_source,
            "multi_frame": self.multi_frame,
        }
        self.categories.update(extra or {})
        self.names = list(self.categories)

    # ------------------------------------------------------------ values
    def extreme_int(self, t: str) -> int:
        lo, hi = INT_RANGE[t]
        return self.rng.choice((lo, hi, hi - 1, 0, 1, lo + 1, self.rng.randint(lo, hi)))

    def any_hostile(self, t: str) -> Any:
        r = self.rng
        if t in "fd":
            return r.choice(FLOAT_HOSTILE) if r.random() < 0.8 else r.uniform(-1e7, 1e7)
        if t in INT_RANGE:
            return self.extreme_int(t)
        return None

    def pick(self) -> Template:
        return self.rng.choice(self.templates())

    def emit(self, t: Template, values: Any, **kw: Any) -> bytes:
        self.seq += 1
        return frame(self.mod, t.cls, values, kw.pop("src", t.src), kw.pop("comp", t.comp), self.seq, **kw)

    def valid(self, t: Template) -> bytes:
        return self.emit(t, t.values)

    def mutated(self, value_for: Callable[[str], Any], t: Template | None = None, p: float = 0.5) -> bytes:
        """Template with each numeric element replaced (probability p, at least one) by value_for(type)."""
        t = t or self.pick()
        vals = list(t.values)
        elems = elements(t.cls)
        changed = False
        for i, (_name, ch, n) in enumerate(elems):
            if self.rng.random() < p:
                if ch == "s":
                    vals[i] = bytes(self.rng.randrange(256) for _ in range(n))
                    changed = True
                    continue
                v = value_for(ch)
                if v is not None:
                    vals[i] = v
                    changed = True
        if not changed:
            i = self.rng.randrange(len(elems))
            v = value_for(elems[i][1])
            if v is not None:
                vals[i] = v
        return self.emit(t, vals)

    def set_fields(self, t: Template, **named: Any) -> bytes:
        vals = list(t.values)
        for i, (name, _ch, _n) in enumerate(elements(t.cls)):
            if name in named:
                v = named[name]
                vals[i] = v() if callable(v) else v
        return self.emit(t, vals)

    # ------------------------------------------------------------ categories
    def random_bytes(self) -> bytes:
        return self.rng.randbytes(self.rng.choice((0, 1, 2, 5, 10, 11, 12, 30, 100, 280, 600)))

    def random_v2_header(self) -> bytes:
        r = self.rng
        n = r.randrange(256)
        head = bytes([0xFD, n, r.choice((0, 1, 0, r.randrange(256))), r.randrange(256), r.randrange(256),
                      r.randrange(256), r.randrange(256)]) + r.randbytes(3)
        return head + r.randbytes(r.choice((0, n, n + 2, n + 15, r.randrange(300))))

    def truncated(self) -> bytes:
        data = self.valid(self.pick())
        return data[:self.rng.randrange(len(data))]

    def bit_flipped(self) -> bytes:
        b = bytearray(self.valid(self.pick()))
        for _ in range(self.rng.choice((1, 1, 2, 3, 8))):
            i = self.rng.randrange(len(b))
            b[i] ^= 1 << self.rng.randrange(8)
        return bytes(b)

    def short_payload(self) -> bytes:
        t = self.pick()
        vals = [self.any_hostile(ch) if ch in "fd" and self.rng.random() < 0.3 else v
                for v, (_n, ch, _l) in zip(t.values, elements(t.cls), strict=True)]
        self.seq += 1
        return frame(self.mod, t.cls, vals, t.src, t.comp, self.seq,
                     payload_len=self.rng.randrange(1, t.cls.unpacker.size))

    def unknown_msgid(self) -> bytes:
        while True:
            msgid = self.rng.randrange(1 << 24)
            if msgid not in self.mod.mavlink_map:
                break
        t = self.pick()
        return raw_frame(self.mod, msgid, self.rng.randbytes(self.rng.randrange(1, 255)), t.src, t.comp)

    def other_type(self) -> bytes:
        cls = self.rng.choice(self.other_classes)
        t = self.pick()
        payload = self.rng.randbytes(cls.unpacker.size)
        vals = list(cls.unpacker.unpack(payload))
        return frame(self.mod, cls, vals, t.src, t.comp, self.seq)

    def mavlink1(self) -> bytes:
        t = self.pick()
        data = frame(self.mod, t.cls, t.values if self.rng.random() < 0.5 else
                     [self.any_hostile(ch) if ch in "fd" else v for v, (_n, ch, _l) in zip(t.values,
                                                                                         elements(t.cls), strict=True)],
                     t.src, t.comp, self.seq, v1=True)
        return data or self.random_bytes()

    def bad_incompat(self) -> bytes:
        t = self.pick()
        return self.emit(t, t.values, incompat=self.rng.choice((2, 4, 0x80, 0xFF, 0xFE)))

    def garbage_signature(self) -> bytes:
        t = self.pick()
        b = bytearray(self.emit(t, t.values, incompat=1))
        return bytes(b) + self.rng.randbytes(13)

    def spoofed_source(self) -> bytes:
        t = self.pick()
        r = self.rng
        vals = t.values if r.random() < 0.5 else [self.any_hostile(ch) if ch in "fd" and r.random() < 0.3 else v
                                                  for v, (_n, ch, _l) in zip(t.values, elements(t.cls), strict=True)]
        return self.emit(t, vals, src=r.choice((0, 255, 250, 1, 2, 3, 4, r.randrange(256))),
                         comp=r.choice((0, 1, 190, 191, 255, r.randrange(256))))

    def multi_frame(self) -> bytes:
        parts = []
        for _ in range(self.rng.randrange(2, 6)):
            name = self.rng.choice(self.names)
            if name == "multi_frame":
                name = "truncated"
            parts.append(self.categories[name]())
        return b"".join(parts)

    def next(self) -> tuple[str, bytes]:
        name = self.rng.choice(self.names)
        return name, self.categories[name]()


# =================================================================== results
@dataclass
class PathResult:
    """What one receive path did with its inputs."""

    name: str
    hostile: int = 0
    valid: int = 0
    categories: Counter[str] = field(default_factory=Counter)
    escaped: Counter[str] = field(default_factory=Counter)
    contained: int = 0                 # errors the code under test caught itself (handler errors)
    rejected: int = 0                  # what the code under test counted as rejected / bad
    commands: int = 0
    active_commands: int = 0
    max_speed_m_s: float = 0.0
    max_abs_yaw_rate_rad_s: float = 0.0
    violations: int = 0
    warnings_logged: int = 0
    seconds: float = 0.0
    notes: list[str] = field(default_factory=list)
    first_failures: list[str] = field(default_factory=list)

    def fail(self, where: str, category: str, data: bytes, exc: BaseException | str) -> None:
        self.escaped[f"{where}: {exc if isinstance(exc, str) else type(exc).__name__}"] += 1
        if len(self.first_failures) < 5:
            self.first_failures.append(f"{where} [{category}] {exc!r} input={data.hex()}")

    def command(self, speed: float, yaw_rate: float, max_speed: float, max_yaw: float, active: bool,
                category: str, data: bytes) -> None:
        self.commands += 1
        self.active_commands += int(active)
        if not (math.isfinite(speed) and math.isfinite(yaw_rate)):
            self.violations += 1
            self.fail("command", category, data, f"non-finite command {speed!r}, {yaw_rate!r}")
            return
        self.max_speed_m_s = max(self.max_speed_m_s, abs(speed))
        self.max_abs_yaw_rate_rad_s = max(self.max_abs_yaw_rate_rad_s, abs(yaw_rate))
        if not (-EPS <= speed <= max_speed + EPS and abs(yaw_rate) <= max_yaw + EPS):
            self.violations += 1
            self.fail("command", category, data, f"command out of limits {speed!r}, {yaw_rate!r}")

    @property
    def escaped_total(self) -> int:
        return sum(self.escaped.values())


class _CountWarnings(logging.Handler):
    """Counts WARNING+ records by logger and format string (a flood shows as one big count)."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.count = 0
        self.by_source: Counter[str] = Counter()

    def emit(self, record: logging.LogRecord) -> None:
        self.count += 1
        self.by_source[f"{record.name}: {str(record.msg)[:60]}"] += 1


def _call(res: PathResult, where: str, category: str, data: bytes, fn: Callable[..., Any], *args: Any) -> Any:
    try:
        return fn(*args)
    except Exception as exc:  # what we are looking for: anything escaping the code under test
        res.fail(where, category, data, exc)
        return None


def _fleet_templates(mod: Any, now_s: float) -> list[Template]:
    gs = FleetCodec(GS_SYSID, GS_COMPONENT, mod)
    v1, v2 = FleetCodec(2, COMPANION_COMPONENT, mod), FleetCodec(3, COMPANION_COMPONENT, mod)
    frame_now = StructureFrame(now_s, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0)
    out = [template(gs.mav, gs.structure(StructureBroadcast(now_s, MissionState.RUNNING, 1, frame_now))),
           template(gs.mav, gs.origin(ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_m)),
           template(gs.mav, gs.shape_ack(1, 0)),
           template(gs.mav, mod.MAVLink_heartbeat_message(*GCS_HEARTBEAT))]
    out += [template(gs.mav, m) for m in gs.shape(SHAPE) + gs.shape(BIG_SHAPE)]
    for k, c in ((1, v1), (2, v2)):
        vs = VesselState(now_s, k, k, now_s, 5.0 * k - 7.5, 1.0, 0.0, now_s, 5.0 * k - 7.5, 0.0, 1.0, 0, 1,
                         now_s, 5.0 * k - 7.5, 1.0, 0.0)
        out.append(template(c.mav, c.state(vs)))
        out.append(template(c.mav, c.shape_ack(1, k)))
    return out


# =================================================================== (a) onboard
def fuzz_onboard(n: int, seed: int) -> PathResult:
    """Datagrams -> FleetCodec.parse -> FleetInbox.handle, node_step every input, commands checked."""
    res = PathResult("onboard (FleetInbox.handle + node_step)")
    mod = dialect.load()
    rng = random.Random(f"onboard:{seed}")
    cfg = NodeConfig(0)
    lim = cfg.limits
    parser = FleetCodec(1, COMPANION_COMPONENT, mod)
    inbox_codec = FleetCodec(1, COMPANION_COMPONENT, mod)
    inbox = FleetInbox(0, inbox_codec)
    gs = FleetCodec(GS_SYSID, GS_COMPONENT, mod)
    nb = [FleetCodec(2, COMPANION_COMPONENT, mod), FleetCodec(3, COMPANION_COMPONENT, mod)]
    cache: dict[str, Any] = {"t": -1e9, "tpl": []}
    clock = {"now": 0.0}

    def templates() -> list[Template]:
        if clock["now"] - cache["t"] > 2.0:
            cache["t"], cache["tpl"] = clock["now"], _fleet_templates(mod, clock["now"])
        return cache["tpl"]

    def unknown_vessel_slot() -> bytes:
        c = rng.choice(nb)
        now = clock["now"]
        vessel = rng.choice((0, 1, 2, 3, 200, 253, 254, 255, rng.randrange(256)))
        slot = rng.choice((0, 1, 2, 3, 29, 254, 255, rng.randrange(256)))
        vs = VesselState(now, 0, 0, now, 0.0, 1.0, 0.0, now, 0.0, 0.0, 1.0, 0, rng.randrange(65536))
        t = template(c.mav, c.state(vs))
        if rng.random() < 0.5:   # a broadcast naming a shape version nobody announced
            t = templates()[0]
            return hostile.set_fields(t, shape_version=rng.randrange(3, 65536))
        return hostile.set_fields(t, vessel=vessel, slot=slot)

    def shape_garbage() -> bytes:
        t = rng.choice([x for x in templates() if x.name == "USV_SHAPE"])
        r = rng
        return hostile.set_fields(
            t, version=lambda: r.choice((1, 2, r.randrange(65536))), count=lambda: r.randrange(256),
            offset=lambda: r.choice((0, 12, 24, r.randrange(256))), n=lambda: r.randrange(256),
            slot_x=lambda: r.choice(FLOAT_HOSTILE + (r.uniform(-50, 50),)),
            slot_y=lambda: r.choice(FLOAT_HOSTILE + (r.uniform(-50, 50),)),
            assignment=lambda: r.randrange(256), name=lambda: r.randbytes(16))

    hostile = Hostile(mod, rng, templates, {"unknown_vessel_slot": unknown_vessel_slot,
                                            "shape_garbage": shape_garbage})
    x, y, yaw = 0.0, 0.0, 0.0
    speed = 0.0
    state = NodeState()
    t0 = time.perf_counter()

    def feed(data: bytes, category: str, now: float) -> None:
        msgs = _call(res, "FleetCodec.parse", category, data, parser.parse, data) or []
        for m in msgs:
            if m.get_type() == "BAD_DATA":
                continue
            _call(res, "FleetInbox.handle", category, data, inbox.handle, m, now)
        inbox.outbox.clear()

    def valid_traffic(k: int, now: float) -> None:
        packets: list[bytes] = []
        if k % 20 == 0:   # the ground station repeats its announcements (here: always, to stay active)
            packets.append(gs.pack(gs.origin(ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_m)))
            packets += [gs.pack(m) for m in gs.shape(SHAPE)]
        if k % 4 == 0:
            fr = StructureFrame(now, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0)
            packets.append(gs.pack(gs.structure(StructureBroadcast(now, MissionState.RUNNING, 1, fr))))
        if k % 10 == 0:
            for j, c in enumerate(nb, start=1):
                vs = VesselState(now, j, j, now, 5.0 * j - 7.5, 1.0, 0.0, now, 5.0 * j - 7.5, 0.0, 1.0, 0, 1)
                packets.append(c.pack(c.state(vs)))
        for p in packets:
            res.valid += 1
            feed(p, "valid", now)

    for k in range(n):
        now = k * DT_S
        clock["now"] = now
        valid_traffic(k, now)
        category, data = hostile.next()
        res.categories[category] += 1
        res.hostile += 1
        feed(data, category, now)
        states, rx = inbox.neighbour_lists()
        fix = HullFix(now, x, y, yaw, speed)
        out = _call(res, "node_step", category, data, node_step, state, cfg, now, DT_S, fix, inbox.broadcast,
                    inbox.broadcast_rx_s, inbox.formations, states, rx)
        if out is None:
            continue
        state, o = out
        cmd = o.command
        res.command(cmd.speed_m_s, cmd.yaw_rate_rad_s, lim.max_speed_m_s, lim.max_yaw_rate_rad_s, o.active,
                    category, data)
        _call(res, "FleetCodec.pack(state)", category, data,
              lambda msg=o.state_msg: inbox_codec.pack(inbox_codec.state(msg)))
        if math.isfinite(cmd.speed_m_s) and math.isfinite(cmd.yaw_rate_rad_s):
            speed = max(0.0, min(cmd.speed_m_s, lim.max_speed_m_s))
            yaw += max(-lim.max_yaw_rate_rad_s, min(cmd.yaw_rate_rad_s, lim.max_yaw_rate_rad_s)) * DT_S
            x += speed * math.cos(yaw) * DT_S
            y += speed * math.sin(yaw) * DT_S
    res.seconds = time.perf_counter() - t0
    res.rejected = sum(inbox.rejected.values()) + sum(inbox.unknown.values())
    res.contained = sum(v for k_, v in inbox.rejected.items() if "handler error" in k_)
    if res.contained:
        res.notes.append("contained handler errors: " + ", ".join(
            f"{k_} x{v}" for k_, v in inbox.rejected.items() if "handler error" in k_))
    top = inbox.rejected.most_common(6)
    res.notes.append("inbox rejections: " + ", ".join(f"{k_} x{v}" for k_, v in top))
    return res


# =================================================================== (b) vehicle link
def _drain_udp(sock: socket.socket) -> int:
    n = 0
    while True:
        try:
            sock.recv(65535)
            n += 1
        except (BlockingIOError, InterruptedError):
            return n
        except OSError:
            continue


def fuzz_vehicle(n: int, seed: int, batch: int = 32) -> PathResult:
    """Datagrams over UDP into a real VehicleLink; its fix through node_step; commands checked."""
    from onboard.vehicle import VehicleLink

    res = PathResult("vehicle (VehicleLink.poll + handlers, fix -> node_step)")
    mod = dialect.load()
    rng = random.Random(f"vehicle:{seed}")
    link = VehicleLink("udpin:127.0.0.1:0", sysid=1)
    port = link.conn.port.getsockname()[1]
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    tx.bind(("127.0.0.1", 0))
    tx.setblocking(False)
    ap = mod.MAVLink(None, srcSystem=1, srcComponent=1)      # the autopilot
    other = mod.MAVLink(None, srcSystem=7, srcComponent=1)
    gpi_ok = mod.MAVLink_global_position_int_message(0, int(ORIGIN.lat_deg * 1e7), int(ORIGIN.lon_deg * 1e7),
                                                     584000, 0, 100, 0, 0, 0)
    att_ok = mod.MAVLink_attitude_message(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    hb_ok = mod.MAVLink_heartbeat_message(
        mod.MAV_TYPE_SURFACE_BOAT, mod.MAV_AUTOPILOT_ARDUPILOTMEGA,
        mod.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mod.MAV_MODE_FLAG_SAFETY_ARMED, MODE_GUIDED, mod.MAV_STATE_ACTIVE,
        HEARTBEAT_MAVLINK_VERSION)
    tpls = [template(ap, hb_ok), template(ap, gpi_ok), template(ap, att_ok),
            template(ap, mod.MAVLink_gps_raw_int_message(0, 3, 0, 0, 0, 0, 0, 0, 0, 10)),
            template(ap, mod.MAVLink_command_ack_message(511, 0)),
            template(ap, mod.MAVLink_statustext_message(4, b"target not received last 3.0 secs, stopping")),
            template(other, mod.MAVLink_heartbeat_message(*GCS_HEARTBEAT))]

    def wrong_target() -> bytes:
        t = rng.choice(tpls)
        return hostile.emit(t, t.values, src=rng.choice((0, 2, 7, 255, rng.randrange(256))),
                            comp=rng.choice((0, 1, 191, 250, rng.randrange(256))))

    hostile = Hostile(mod, rng, lambda: tpls, {"wrong_target": wrong_target})
    # a valid fleet picture so node_step is active whenever the fix is good
    cfg = NodeConfig(0)
    lim = cfg.limits
    gs = FleetCodec(GS_SYSID, GS_COMPONENT, mod)
    inbox = FleetInbox(0, FleetCodec(1, COMPANION_COMPONENT, mod))
    for p in [gs.origin(ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_m)] + gs.shape(SHAPE):
        for m in gs.parse(gs.pack(p)):
            inbox.handle(m, 0.0)
    state = NodeState()
    t0 = time.perf_counter()
    sent = 0
    polls = 0
    undrained = 0
    k = 0
    last = ("none", b"")

    def send(data: bytes) -> None:
        try:
            tx.sendto(data, ("127.0.0.1", port))
        except OSError:
            pass

    send(hb_ok.pack(ap))
    res.valid += 1
    while sent < n:
        now = k * DT_S
        for j in range(batch):
            if j % 4 == 0:
                send(bytes((gpi_ok if j % 8 == 0 else att_ok).pack(ap)))
                res.valid += 1
            if j % 16 == 0:
                send(bytes(hb_ok.pack(ap)))
                res.valid += 1
            category, data = hostile.next()
            res.categories[category] += 1
            res.hostile += 1
            sent += 1
            last = (category, data)
            send(data)
        # poll as the onboard loop does (once a tick), then again until the socket is drained (bounded)
        for i in range(4 * batch):
            polls += 1
            _call(res, "VehicleLink.poll", last[0], last[1], link.poll, now)
            r, _, _ = select.select([link.conn.port], [], [], 0)
            if not r:
                break
            if i == 0:
                undrained += 1
        fr = StructureFrame(now, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0)
        for m in gs.parse(gs.pack(gs.structure(StructureBroadcast(now, MissionState.RUNNING, 1, fr)))):
            inbox.handle(m, now)
        fix = _call(res, "VehicleView.fix", last[0], last[1], link.view.fix, inbox.origin, now)
        if fix is not None and not all(math.isfinite(v) for v in (fix.x_m, fix.y_m, fix.yaw_rad, fix.speed_m_s)):
            res.fail("VehicleView.fix", last[0], last[1], f"non-finite fix {fix}")
        states, rx = inbox.neighbour_lists()
        out = _call(res, "node_step", last[0], last[1], node_step, state, cfg, now, DT_S, fix, inbox.broadcast,
                    inbox.broadcast_rx_s, inbox.formations, states, rx)
        if out is not None:
            state, o = out
            res.command(o.command.speed_m_s, o.command.yaw_rate_rad_s, lim.max_speed_m_s, lim.max_yaw_rate_rad_s,
                        o.active, last[0], last[1])
        k += 1
    res.seconds = time.perf_counter() - t0
    res.rejected = link.bad
    res.notes.append(f"vehicle sysid locked to {link.view.sysid}; {polls} poll calls for {k} batches of {batch} "
                     f"datagrams (+ valid telemetry); one poll left datagrams unread in {undrained} batches; "
                     f"pymavlink udpin clients learned: {len(getattr(link.conn, 'clients', ()))}")
    link.close()
    tx.close()
    return res


# =================================================================== (c) ground station
class _FakeClock:
    def __init__(self) -> None:
        self.t = 0.0

    def now(self) -> float:
        return self.t

    def sleep(self, seconds: float) -> None:
        self.t += max(0.0, seconds)


def fuzz_groundstation(n: int, seed: int, batch: int = 32) -> PathResult:
    """Datagrams over UDP from vessel sockets and an attacker into GroundStation._receive (and tick)."""
    from groundstation.process import GroundStation
    from groundstation.scenario import load_scenario
    from usv_common.mavlink.fleet_link import FleetSocket

    res = PathResult("ground station (FleetSocket.recv + GroundStation._receive / tick)")
    mod = dialect.load()
    rng = random.Random(f"gs:{seed}")
    sc = load_scenario(ROOT / "config" / "scenarios" / "three_line.yaml")
    fleet = FleetSocket("udpin:127.0.0.1:0")
    clock = _FakeClock()
    gs = GroundStation(sc, fleet, clock, sc.origin, None, wait_timeout_s=1e9)
    port = fleet.sock.getsockname()[1]
    socks = []
    for _ in range(sc.vessels + 1):   # the vessels, then an attacker
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        s.setblocking(False)
        socks.append(s)
    vcodecs = [FleetCodec(v + 1, COMPANION_COMPONENT, mod) for v in range(sc.vessels)]
    starts = [(-10.0 + 4.0 * v, 3.0 * v, 0.0) for v in range(sc.vessels)]
    parser = FleetCodec(1, COMPANION_COMPONENT, mod)

    def vstate(v: int, now: float) -> VesselState:
        x, y, yaw = starts[v]
        return VesselState(now, v, v, x, y, 0.0, 0.0, x, y, yaw, 0.0, 0, gs.gs.shape_version)

    cache: dict[str, Any] = {"t": -1e9, "tpl": []}

    def templates() -> list[Template]:
        if clock.t - cache["t"] > 2.0:
            out = []
            for v, c in enumerate(vcodecs):
                out.append(template(c.mav, c.state(vstate(v, clock.t))))
                out.append(template(c.mav, c.shape_ack(max(0, gs.gs.shape_version), v)))
                out.append(template(c.mav, mod.MAVLink_heartbeat_message(*VESSEL_HEARTBEAT_MANUAL)))
            cache["t"], cache["tpl"] = clock.t, out
        return cache["tpl"]

    def unknown_vessel_slot() -> bytes:
        t = rng.choice([x for x in templates() if x.name == "USV_STATE"])
        return hostile.emit(t, t.values, src=rng.choice((0, 4, 5, 200, 250, 255, rng.randrange(256)))) \
            if rng.random() < 0.5 else hostile.set_fields(
                t, vessel=rng.choice((0, 1, 2, 3, 200, 254, 255)), slot=rng.choice((0, 2, 3, 254, 255)))

    hostile = Hostile(mod, rng, templates, {"unknown_vessel_slot": unknown_vessel_slot})
    bad_broadcasts = 0
    broadcasts = 0
    t0 = time.perf_counter()
    sent = 0
    b = 0
    last = ("none", b"")
    while sent < n:
        now = b * 0.1
        clock.t = now
        for v, c in enumerate(vcodecs):   # the genuine vessels
            socks[v].sendto(c.pack(c.state(vstate(v, now))), ("127.0.0.1", port))
            socks[v].sendto(c.pack(c.shape_ack(max(0, gs.gs.shape_version), v)), ("127.0.0.1", port))
            res.valid += 2
        for _ in range(batch):
            category, data = hostile.next()
            res.categories[category] += 1
            res.hostile += 1
            sent += 1
            last = (category, data)
            try:
                rng.choice(socks).sendto(data, ("127.0.0.1", port))
            except OSError:
                pass
        if b % 4 == 3:
            _call(res, "GroundStation.tick", last[0], last[1], gs.tick, now)
        else:
            _call(res, "GroundStation._receive", last[0], last[1], gs._receive, now)
        # what the ground station sent the vessels must be well formed
        for s in socks[:sc.vessels]:
            while True:
                try:
                    data = s.recv(65535)
                except (BlockingIOError, InterruptedError):
                    break
                for m in parser.parse(data):
                    if m.get_type() == "USV_STRUCTURE":
                        broadcasts += 1
                        if decode_structure(m) is None:
                            bad_broadcasts += 1
                            res.fail("GroundStation broadcast", last[0], last[1], "broadcast does not decode")
        _drain_udp(socks[-1])
        b += 1
    res.seconds = time.perf_counter() - t0
    res.rejected = sum(gs.counters.rejected.values()) + fleet.counters.rx_bad
    res.notes.append(f"phase {gs.phase}; {broadcasts} broadcasts received by the vessels, {bad_broadcasts} bad; "
                     f"fleet rx_bad {fleet.counters.rx_bad}; rejected: " + ", ".join(
                         f"{k_} x{v}" for k_, v in sorted(gs.counters.rejected.items(), key=lambda kv: -kv[1])[:4]))
    fleet.close()
    for s in socks:
        s.close()
    return res


# =================================================================== (d) simulator
def fuzz_sim(n: int, seed: int) -> PathResult:
    """Datagrams -> ArduPilot-dialect parser -> VehicleServer.handle, control, outgoing + packing."""
    from pymavlink.dialects.v20 import ardupilotmega as apm

    from sim_vehicle.geo import GeoOrigin
    from sim_vehicle.hull import HullParams, HullState, step
    from sim_vehicle.server import NavSolution, ServerParams, VehicleServer

    res = PathResult("sim (VehicleServer.handle / control / outgoing)")
    rng = random.Random(f"sim:{seed}")
    hull = HullParams()
    sp = ServerParams()
    server = VehicleServer(1, GeoOrigin(ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_m), hull, sp)
    parser = apm.MAVLink(None)
    parser.robust_parsing = True
    txmav = apm.MAVLink(None, srcSystem=1, srcComponent=1)
    onboard = apm.MAVLink(None, srcSystem=1, srcComponent=COMPANION_COMPONENT)
    gcs = apm.MAVLink(None, srcSystem=255, srcComponent=GS_COMPONENT)
    guided = apm.MAVLink_command_long_message(1, 1, 176, 0, 1, 15, 0, 0, 0, 0, 0)
    arm = apm.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
    setpoint = apm.MAVLink_set_position_target_local_ned_message(0, 1, 1, 8, 1511, 0, 0, 0, 1.0, 0, 0, 0, 0, 0, 0,
                                                                 0.2)
    tpls = [template(onboard, guided), template(onboard, arm), template(onboard, setpoint),
            template(onboard, apm.MAVLink_set_position_target_local_ned_message(0, 1, 1, 1, 3580, 5, 5, 0, 0, 0,
                                                                                0, 0, 0, 0, 0, 0)),
            template(onboard, apm.MAVLink_set_position_target_local_ned_message(0, 1, 1, 1, 3559, 0, 0, 0, 1, 1,
                                                                                0, 0, 0, 0, 0, 0)),
            template(onboard, apm.MAVLink_command_long_message(1, 1, 511, 0, 33, 50000, 0, 0, 0, 0, 0)),
            template(onboard, apm.MAVLink_command_long_message(1, 1, 510, 0, 33, 0, 0, 0, 0, 0, 0)),
            template(onboard, apm.MAVLink_command_long_message(1, 1, 512, 0, 30, 0, 0, 0, 0, 0, 0)),
            template(onboard, apm.MAVLink_command_int_message(1, 1, 0, 176, 0, 0, 1, 15, 0, 0, 0, 0, 0)),
            template(onboard, apm.MAVLink_set_mode_message(1, 1, 15)),
            template(onboard, apm.MAVLink_request_data_stream_message(1, 1, 0, 10, 1)),
            template(gcs, apm.MAVLink_heartbeat_message(*GCS_HEARTBEAT))]

    def wrong_target() -> bytes:
        t = rng.choice(tpls)
        return hostile.set_fields(t, target_system=rng.choice((2, 3, 200, 255, rng.randrange(2, 256))),
                                  target_component=rng.choice((0, 1, 2, 190, 255)))

    hostile = Hostile(apm, rng, lambda: tpls, {"wrong_target": wrong_target})
    hs = HullState(0.0, 0.0, 0.0)
    dt = 1.0 / sp.sim_rate_hz
    t0 = time.perf_counter()
    replies = 0
    max_state_speed = 0.0

    def feed(data: bytes, category: str, now: float) -> None:
        try:
            msgs = parser.parse_buffer(data) or []
        except Exception as exc:   # Link.poll contains this one; count it apart
            res.contained += 1
            msgs = []
            res.notes.append(f"parser raised {exc!r}") if len(res.notes) < 3 else None
        reset_parser(parser)
        for m in msgs:
            t = m.get_type()
            if t == "BAD_DATA" or t.startswith("UNKNOWN_"):
                continue
            _call(res, "VehicleServer.handle", category, data, server.handle, m, now)

    for k in range(n):
        now = k * dt
        if k % 100 == 0:
            for m in (guided, arm):
                res.valid += 1
                feed(bytes(m.pack(onboard)), "valid", now)
        if k % 5 == 0:
            res.valid += 1
            feed(bytes(setpoint.pack(onboard)), "valid", now)
        category, data = hostile.next()
        res.categories[category] += 1
        res.hostile += 1
        feed(data, category, now)
        nav = NavSolution(hs.x_m, hs.y_m, hs.yaw_rad, hs.speed_m_s, hs.yaw_rate_rad_s)
        cmd = _call(res, "VehicleServer.control", category, data, server.control, now, nav)
        if cmd is not None:
            # the server's command before the hull clamps it (reverse and large turn rates are the hull's
            # to clamp, as ArduPilot's motors library does): finite only; limits are checked on the hull
            res.commands += 1
            res.active_commands += int(server.armed and server.mode == 15)   # armed in GUIDED
            if not (math.isfinite(cmd.speed_m_s) and math.isfinite(cmd.yaw_rate_rad_s)):
                res.violations += 1
                res.fail("VehicleServer.control", category, data, f"non-finite command {cmd}")
            else:
                res.max_speed_m_s = max(res.max_speed_m_s, abs(cmd.speed_m_s))
                res.max_abs_yaw_rate_rad_s = max(res.max_abs_yaw_rate_rad_s, abs(cmd.yaw_rate_rad_s))
            hs = _call(res, "hull.step", category, data, step, hs, cmd, hull, dt) or hs
            if not all(math.isfinite(v) for v in (hs.x_m, hs.y_m, hs.yaw_rad, hs.speed_m_s, hs.yaw_rate_rad_s)):
                res.fail("hull.step", category, data, "non-finite hull state")
                hs = HullState(0.0, 0.0, 0.0)
            if hs.speed_m_s > hull.max_speed_m_s + EPS or abs(hs.yaw_rate_rad_s) > hull.max_yaw_rate_rad_s + EPS:
                res.violations += 1
                res.fail("hull.step", category, data, f"hull beyond its limits {hs}")
            max_state_speed = max(max_state_speed, hs.speed_m_s)
        out = _call(res, "VehicleServer.outgoing", category, data, server.outgoing, now, nav) or []
        for m in out:
            replies += 1
            _call(res, "reply pack (Link.send)", category, data, m.pack, txmav)
    res.seconds = time.perf_counter() - t0
    st = server.stats
    res.contained += st.handler_errors
    res.rejected = st.unknown_type + st.not_for_us + st.targets_ignored + st.targets_dropped
    res.notes.append(f"server stats {st}; {replies} replies packed; hull max speed {max_state_speed:.2f} m/s "
                     f"(limit {hull.max_speed_m_s})")
    return res


# =================================================================== (e) signed fleet link
def fuzz_signed(n: int, seed: int, batch: int = 32) -> PathResult:
    """Hostile datagrams into a keyed FleetSocket: none may be accepted, every genuine one must be."""
    from usv_common.mavlink.fleet_link import FleetSocket
    from usv_common.mavlink.signing import enable_signing

    res = PathResult("signed fleet link (FleetSocket with a key)")
    mod = dialect.load()
    rng = random.Random(f"signed:{seed}")
    key, wrong_key = bytes(range(1, 33)), bytes(range(2, 34))
    sock = FleetSocket("udpin:127.0.0.1:0", key=key)
    port = sock.sock.getsockname()[1]
    genuine = FleetCodec(2, COMPANION_COMPONENT, mod)
    sock.sign_outgoing(genuine.mav)
    attacker = FleetCodec(2, COMPANION_COMPONENT, mod)
    enable_signing(attacker.mav, wrong_key)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    tx.bind(("127.0.0.1", 0))
    captured: list[bytes] = []
    tpls = _fleet_templates(mod, 0.0)

    def state(now: float, codec: FleetCodec) -> bytes:
        return codec.pack(codec.state(VesselState(now, 1, 1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 1)))

    def replayed() -> bytes:
        return rng.choice(captured) if captured else state(0.0, attacker)

    def altered() -> bytes:   # a genuine packet, payload changed and CRC fixed, signature kept
        b = bytearray(replayed())
        if len(b) > 30 and b[2] & 1:
            b[10 + rng.randrange(b[1])] ^= 1 << rng.randrange(8)
            crc_extra = mod.mavlink_map[b[7] | b[8] << 8 | b[9] << 16].crc_extra
            b[10 + b[1]:12 + b[1]] = struct.pack("<H", mod.x25crc(bytes(b[1:10 + b[1]]) + bytes([crc_extra])).crc)
        return bytes(b)

    def future_timestamp() -> bytes:   # a genuine packet with its timestamp pushed ahead (signature stale)
        b = bytearray(replayed())
        if b[2] & 1:
            b[-12:-6] = struct.pack("<Q", rng.choice(((1 << 48) - 1, rng.randrange(1 << 48))))[:6]
        return bytes(b)

    hostile = Hostile(mod, rng, lambda: tpls, {
        "wrong_key": lambda: state(time.monotonic(), attacker), "replayed": replayed, "altered": altered,
        "future_timestamp": future_timestamp})
    sent_genuine = 0
    accepted = 0
    kinds: Counter[str] = Counter()
    t0 = time.perf_counter()
    while res.hostile < n:
        now = res.hostile * 0.01
        for _ in range(2):
            p = state(now, genuine)
            captured.append(p)
            if len(captured) > 64:
                captured.pop(0)
            tx.sendto(p, ("127.0.0.1", port))
            sent_genuine += 1
            res.valid += 1
        for _ in range(batch):
            category, data = hostile.next()
            res.categories[category] += 1
            res.hostile += 1
            try:
                tx.sendto(data, ("127.0.0.1", port))
            except OSError:
                pass
        deadline = time.monotonic() + 1.0
        target = sock.counters.rx_datagrams + batch + 2
        while sock.counters.rx_datagrams < target and time.monotonic() < deadline:
            got = _call(res, "FleetSocket.recv", category, data, sock.recv) or []
            accepted += len(got)
            kinds.update(m.get_type() for m, _ in got)
    res.seconds = time.perf_counter() - t0
    c = sock.counters
    if accepted != sent_genuine:
        res.fail("FleetSocket.recv", "all", b"", f"accepted {accepted} messages, sent {sent_genuine} genuine")
    res.rejected = c.rx_rejected_signing + c.rx_bad
    res.notes.append(f"accepted {accepted} ({dict(kinds)}) of {sent_genuine} genuine; dropped: unsigned "
                     f"{c.rx_unsigned}, bad signature {c.rx_bad_signature}, replayed {c.rx_replayed}, stale "
                     f"{c.rx_stale}, unknown id {c.rx_unknown_id}, malformed {c.rx_bad}")
    sock.close()
    tx.close()
    return res


# =================================================================== main
PATHS: dict[str, Callable[[int, int], PathResult]] = {
    "onboard": fuzz_onboard,
    "vehicle": fuzz_vehicle,
    "gs": fuzz_groundstation,
    "sim": fuzz_sim,
    "signed": fuzz_signed,
}


def run(n: int, seed: int = 0, paths: list[str] | None = None) -> list[PathResult]:
    """Fuzz each path with n hostile inputs; logging at WARNING and above is counted, not shown."""
    counter = _CountWarnings()
    root = logging.getLogger()
    saved = root.level, root.handlers[:]
    root.handlers = [counter]
    root.setLevel(logging.WARNING)
    out = []
    try:
        for name in paths or list(PATHS):
            before = counter.count
            counter.by_source.clear()
            r = PATHS[name](n, seed)
            r.warnings_logged = counter.count - before
            if counter.by_source:
                r.notes.append("warnings by source: " + "; ".join(
                    f"{k} x{v}" for k, v in counter.by_source.most_common(4)))
            out.append(r)
    finally:
        root.setLevel(saved[0])
        root.handlers = saved[1]
    return out


def report(results: list[PathResult]) -> str:
    lines = []
    for r in results:
        lines.append(f"== {r.name}: {r.hostile} hostile + {r.valid} valid inputs in {r.seconds:.1f} s")
        lines.append("   per category: " + ", ".join(f"{k} {v}" for k, v in sorted(r.categories.items())))
        lines.append(f"   exceptions escaped: {r.escaped_total}" + (
            " (" + "; ".join(f"{k} x{v}" for k, v in r.escaped.items()) + ")" if r.escaped else ""))
        lines.append(f"   contained handler errors: {r.contained}; rejected/bad counted by the code: {r.rejected}; "
                     f"warnings logged: {r.warnings_logged}")
        if r.commands:
            lines.append(f"   commands checked: {r.commands} ({r.active_commands} active); max |speed| "
                         f"{r.max_speed_m_s:.3f} m/s, max |yaw rate| {r.max_abs_yaw_rate_rad_s:.3g} rad/s; "
                         f"limit violations: {r.violations}")
        lines += [f"   note: {x}" for x in r.notes]
        lines += [f"   FAIL: {x}" for x in r.first_failures]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=100_000, help="hostile inputs per path")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--paths", default=",".join(PATHS), help=f"comma-separated subset of {','.join(PATHS)}")
    args = ap.parse_args(argv)
    paths = [p for p in args.paths.split(",") if p]
    unknown = [p for p in paths if p not in PATHS]
    if unknown or args.n <= 0:
        print(f"fuzz_receive: unknown paths {unknown} or bad --n", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    results = run(args.n, args.seed, paths)
    print(report(results))
    escaped = sum(r.escaped_total for r in results)
    violations = sum(r.violations for r in results)
    print(f"== total: {sum(r.hostile for r in results)} hostile inputs, {escaped} exceptions escaped, "
          f"{violations} limit violations, {time.perf_counter() - t0:.1f} s")
    return 0 if escaped == 0 and violations == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
