"""Between the typed messages of usv_common.messages and the fleet dialect.

SI and the fleet frame inside; MAVLink's own units only here.  Decoders
validate every field (finite, in range) and return None for a message to
reject; the caller counts rejections.  One FleetCodec per link endpoint
(its own MAVLink object: sequence numbers, signing), no module globals.

Encoding never raises: :meth:`FleetCodec.pack` brings every field of any
message of the dialect within its wire type's range first (integers clamped
to the type, floats beyond float32 clamped to +-FLT_MAX, arrays padded or cut
to their length; counted in ``clamped``), and a message that still cannot be
packed (NaN in an integer field, a value of the wrong kind) is dropped: b""
and counted in ``dropped``.  PX4 reports custom_mode values above 255, so a
relayed mode must never reach a uint8 field unchecked.
"""
from __future__ import annotations

import logging
import math
import numbers
import struct
import time
from dataclasses import dataclass, field
from typing import Any
from collections.abc import Iterable

from usv_common.errors import UsvError
from usv_common.mavlink import dialect
from usv_common.messages import MissionState, ShapeAnnouncement, StructureBroadcast, VesselState
from usv_common.ratelimit import RateLimitedLog
from usv_common.virtual_structure import Shape, StructureFrame

log = logging.getLogger(__name__)

CHUNK = 12                 # slots per USV_SHAPE message (array size in usvfleet.xml)
NO_SLOT = 255
MAX_ABS_M = 1.0e6          # positions beyond 1000 km of the origin are not ours
MAX_ABS_SPEED = 100.0      # m/s, m/s^2, rad/s: anything larger is corrupt
MAX_SCALE = 100.0


FLT_MAX = 3.4028234663852886e38   # largest finite float32
_INT_RANGES = {"int8_t": (-(1 << 7), (1 << 7) - 1), "uint8_t": (0, (1 << 8) - 1),
               "int16_t": (-(1 << 15), (1 << 15) - 1), "uint16_t": (0, (1 << 16) - 1),
               "int32_t": (-(1 << 31), (1 << 31) - 1), "uint32_t": (0, (1 << 32) - 1),
               "int64_t": (-(1 << 63), (1 << 63) - 1), "uint64_t": (0, (1 << 64) - 1),
               "uint8_t_mavlink_version": (0, (1 << 8) - 1)}
# what struct raises (or an argument list raises) for a value outside its field's type
PACK_ERRORS = (struct.error, OverflowError, TypeError, ValueError, IndexError, AttributeError)


class UnpackableField(UsvError, ValueError):
    """A field value with no encoding in its wire type (NaN or inf in an integer, not a number at all)."""


def _finite(*v: float) -> bool:
    return all(math.isfinite(x) for x in v)


def _fit_scalar(ftype: str, v: Any) -> Any:
    """v within the range of the MAVLink type ftype (clamped); UnpackableField if it has no value there."""
    rng = _INT_RANGES.get(ftype)
    if rng is not None:
        if isinstance(v, numbers.Integral):
            v = int(v)
        elif isinstance(v, numbers.Real):
            if not math.isfinite(v):
                raise UnpackableField(f"{v!r} in an {ftype} field")
            v = math.trunc(float(v))
        else:
            raise UnpackableField(f"{type(v).__name__} in an {ftype} field")
        return min(max(v, rng[0]), rng[1])
    if ftype in ("float", "double"):
        if not isinstance(v, numbers.Real):
            raise UnpackableField(f"{type(v).__name__} in a {ftype} field")
        v = float(v)
        if ftype == "float" and math.isfinite(v):
            return min(max(v, -FLT_MAX), FLT_MAX)
        return v
    return v


def fit_fields(msg: Any) -> int:
    """Bring every field of a pymavlink message within its wire type, in place; the number of fields changed.

    Raises UnpackableField when a value cannot be represented (the message must then be dropped).
    """
    cls = type(msg)
    types = dict(zip(cls.fieldnames, cls.fieldtypes, strict=True))
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))
    changed = 0
    for name in cls.fieldnames:
        ftype, alen = types[name], lengths.get(name, 0)
        if ftype == "char":
            raw_name = f"_{name}_raw"
            raw = getattr(msg, raw_name, getattr(msg, name))
            if isinstance(raw, str):
                setattr(msg, raw_name, raw.encode("ascii", "replace"))
                changed += 1
            elif not isinstance(raw, (bytes, bytearray)):
                raise UnpackableField(f"{type(raw).__name__} in the char field {name}")
            continue
        v = getattr(msg, name)
        if alen:
            seq = list(v) if isinstance(v, (list, tuple, bytes, bytearray)) else [v]
            fitted = [_fit_scalar(ftype, x) for x in seq[:alen]] + [0] * max(0, alen - len(seq))
            if fitted != list(v if isinstance(v, (list, tuple, bytes, bytearray)) else [v]):
                setattr(msg, name, fitted)
                changed += 1
        else:
            fitted = _fit_scalar(ftype, v)
            if fitted != v or type(fitted) is not type(v):
                setattr(msg, name, fitted)
                changed += 1
    return changed


@dataclass
class PackCounters:
    """What encoding had to mend or refuse at one endpoint."""

    clamped: int = 0    # messages sent with at least one field brought within its type's range
    dropped: int = 0    # messages not sent: a field with no value in its type


def pack_fitted(msg: Any, mav: Any, counters: PackCounters, warn: RateLimitedLog | None = None) -> bytes:
    """msg packed by mav; out-of-range fields clamped first if needed; b"" (counted) if it cannot be packed.

    The first attempt packs as is (no cost for ordinary traffic): a failed
    struct pack happens before pymavlink touches the sequence number or the
    signing timestamp, so retrying after clamping is safe.

    Each packet sent advances mav's sequence number, as pymavlink's
    MAVLink.send does (pack alone does not: every packet would carry seq 0
    and a GCS would count the stream as 99 % lost).
    """
    try:
        return _sent(mav, bytes(msg.pack(mav)))
    except PACK_ERRORS:
        pass
    kind = msg.get_type() if hasattr(msg, "get_type") else type(msg).__name__
    try:
        fit_fields(msg)
        buf = _sent(mav, bytes(msg.pack(mav)))
    except PACK_ERRORS as exc:
        counters.dropped += 1
        if warn is not None:
            warn.warn(time.monotonic(), f"drop {kind}", "%s not sent: a field has no value in its type (%s)",
                      kind, exc)
        return b""
    counters.clamped += 1
    if warn is not None:
        warn.warn(time.monotonic(), f"clamp {kind}", "%s sent with fields clamped to their types' ranges", kind)
    return buf


def _sent(mav: Any, buf: bytes) -> bytes:
    """buf, packed by mav, counted as sent: the next packet gets the next sequence number (mod 256)."""
    mav.seq = (mav.seq + 1) % 256
    return buf


def pack_with_seq(msg: Any, mav: Any, seq: int) -> bytes:
    """msg packed by mav (its system/component ids, its signing) with the sequence number seq.

    For a packet forwarded under its source's identity: a router keeps the
    source's sequence, so the final receiver counts the source's losses.
    Raises what pymavlink raises for a field outside its type (the caller drops and counts).
    """
    mav.seq = int(seq) % 256
    return bytes(msg.pack(mav))


@dataclass
class FleetCodec:
    """Encode and decode the fleet's messages for one endpoint (system id, component id)."""

    system_id: int
    component_id: int
    mod: Any = field(default=None, repr=False)
    pack_counters: PackCounters = field(default_factory=PackCounters)

    def __post_init__(self) -> None:
        if self.mod is None:
            self.mod = dialect.load()
        self.mav = self.mod.MAVLink(None, srcSystem=self.system_id, srcComponent=self.component_id)
        self.mav.robust_parsing = True
        self._warn = RateLimitedLog(log)

    # ------------------------------------------------------------ encode
    def structure(self, bc: StructureBroadcast) -> Any:
        f = bc.frame
        return self.mod.MAVLink_usv_structure_message(
            int(max(0.0, bc.time_s) * 1e6), bc.shape_version, int(bc.mission), f.x_m, f.y_m, f.vx_m_s, f.vy_m_s,
            f.ax_m_s2, f.ay_m_s2, f.heading_rad, f.heading_rate_rad_s, f.heading_accel_rad_s2, f.scale,
            f.scale_rate_1_s)

    def shape(self, ann: ShapeAnnouncement) -> list[Any]:
        slots = ann.shape.slots
        name = ann.shape.name.encode("ascii", "replace")[:16]
        out = []
        for off in range(0, len(slots), CHUNK):
            part = slots[off:off + CHUNK]
            n = len(part)
            pad = CHUNK - n
            xs = [float(s[0]) for s in part] + [0.0] * pad
            ys = [float(s[1]) for s in part] + [0.0] * pad
            asg = list(ann.assignment[off:off + CHUNK]) + [0] * pad
            out.append(self.mod.MAVLink_usv_shape_message(ann.version, len(slots), off, n, name, xs, ys, asg))
        return out

    def shape_ack(self, version: int, vessel: int) -> Any:
        return self.mod.MAVLink_usv_shape_ack_message(version, vessel)

    def state(self, vs: VesselState) -> Any:
        return self.mod.MAVLink_usv_state_message(
            int(max(0.0, vs.time_s) * 1e6), max(0, vs.shape_version), int(vs.health) & 0xFFFF, vs.vessel,
            vs.slot if 0 <= vs.slot < NO_SLOT else NO_SLOT, vs.leader_x_m, vs.leader_y_m, vs.leader_vx_m_s,
            vs.leader_vy_m_s, vs.hull_x_m, vs.hull_y_m, vs.yaw_rad, vs.speed_m_s, vs.target_x_m, vs.target_y_m,
            vs.cmd_speed_m_s, vs.cmd_yaw_rate_rad_s, vs.hull_vx_m_s, vs.hull_vy_m_s, vs.drift_x_m_s, vs.drift_y_m_s)

    def origin(self, lat_deg: float, lon_deg: float, alt_m: float, time_s: float = 0.0) -> Any:
        return self.mod.MAVLink_gps_global_origin_message(int(round(lat_deg * 1e7)), int(round(lon_deg * 1e7)),
                                                          int(round(alt_m * 1000.0)), int(time_s * 1e6))

    def pack(self, msg: Any) -> bytes:
        """msg's bytes, every field within its type (clamped, counted); b"" if it cannot be packed (counted).

        Never raises: callers send b"" as nothing (FleetSocket.send skips it).
        """
        return pack_fitted(msg, self.mav, self.pack_counters, self._warn)

    def parse(self, data: bytes) -> list[Any]:
        """Every message in data (robust: bad bytes are returned as BAD_DATA messages)."""
        return self.mav.parse_buffer(data) or []


# ---------------------------------------------------------------- decode
def decode_structure(m: Any) -> StructureBroadcast | None:
    """USV_STRUCTURE -> StructureBroadcast, or None if a field is non-finite or out of range."""
    vals = (m.x, m.y, m.vx, m.vy, m.ax, m.ay, m.heading, m.heading_rate, m.heading_accel, m.scale, m.scale_rate)
    if not _finite(*vals):
        return None
    if abs(m.x) > MAX_ABS_M or abs(m.y) > MAX_ABS_M:
        return None
    if any(abs(v) > MAX_ABS_SPEED for v in vals[2:9]) or abs(m.scale_rate) > MAX_ABS_SPEED:
        return None
    if not 0.0 < m.scale <= MAX_SCALE or abs(m.heading) > 4.0 * math.pi:
        return None
    try:
        mission = MissionState(m.mission)
    except ValueError:
        return None
    frame = StructureFrame(m.x, m.y, m.vx, m.vy, m.ax, m.ay, m.heading, m.heading_rate, m.heading_accel,
                           m.scale, m.scale_rate, 0.0)
    return StructureBroadcast(m.time_usec * 1e-6, mission, m.shape_version, frame)


def decode_state(m: Any, max_vessels: int = 254) -> VesselState | None:
    """USV_STATE -> VesselState, or None if out of range (NaN leader/hull is allowed: 'no fix')."""
    if m.vessel >= max_vessels:
        return None
    core = (m.leader_x, m.leader_y, m.hull_x, m.hull_y, m.yaw)
    rates = (m.leader_vx, m.leader_vy, m.speed, m.cmd_speed, m.cmd_yaw_rate)
    if not _finite(*rates) or any(abs(v) > MAX_ABS_SPEED for v in rates):
        return None
    if any(math.isinf(v) or (math.isfinite(v) and abs(v) > MAX_ABS_M) for v in core + (m.target_x, m.target_y)):
        return None
    slot = -1 if m.slot == NO_SLOT else m.slot
    # extension fields (0 from a sender that predates them); a velocity out of range is unknown
    hvx, hvy = getattr(m, "hull_vx", math.nan), getattr(m, "hull_vy", math.nan)
    if not (_finite(hvx, hvy) and abs(hvx) <= MAX_ABS_SPEED and abs(hvy) <= MAX_ABS_SPEED):
        hvx = hvy = math.nan
    cx, cy = getattr(m, "drift_x", 0.0), getattr(m, "drift_y", 0.0)
    if not (_finite(cx, cy) and abs(cx) <= MAX_ABS_SPEED and abs(cy) <= MAX_ABS_SPEED):
        cx = cy = 0.0
    return VesselState(m.time_usec * 1e-6, m.vessel, slot, m.leader_x, m.leader_y, m.leader_vx, m.leader_vy,
                       m.hull_x, m.hull_y, m.yaw, m.speed, m.health, m.shape_version, m.target_x, m.target_y,
                       m.cmd_speed, m.cmd_yaw_rate, hvx, hvy, cx, cy)


class ShapeAssembler:
    """Collects USV_SHAPE chunks; returns the announcement once a version is complete and valid."""

    def __init__(self, max_slots: int = 254) -> None:
        self.max_slots = max_slots
        self._parts: dict[int, dict[int, Any]] = {}
        self.done: dict[int, ShapeAnnouncement] = {}
        self.rejected = 0

    def add(self, m: Any) -> ShapeAnnouncement | None:
        if m.version in self.done:
            return None
        if not (0 < m.count <= self.max_slots and 0 < m.n <= CHUNK and m.offset + m.n <= m.count
                and m.offset % CHUNK == 0):
            self.rejected += 1
            return None
        if not _finite(*m.slot_x[:m.n], *m.slot_y[:m.n]) or any(a >= m.count for a in m.assignment[:m.n]):
            self.rejected += 1
            return None
        parts = self._parts.setdefault(m.version, {})
        first = next(iter(parts.values()), None)
        if first is not None and first.count != m.count:
            # chunks of one version disagree: drop what was collected and start again from this one,
            # so a stray (or forged) chunk cannot block the version for good
            self.rejected += 1
            parts.clear()
        parts[m.offset] = m
        need = range(0, m.count, CHUNK)
        if not all(o in parts for o in need):
            return None
        slots: list[tuple[float, float]] = []
        assignment: list[int] = []
        for o in need:
            p = parts[o]
            slots += [(float(p.slot_x[k]), float(p.slot_y[k])) for k in range(p.n)]
            assignment += [int(a) for a in p.assignment[:p.n]]
        del self._parts[m.version]
        if len(slots) != m.count or sorted(assignment) != list(range(m.count)):
            self.rejected += 1
            return None
        name = m.name if isinstance(m.name, str) else bytes(m.name).decode("ascii", "replace")
        ann = ShapeAnnouncement(m.version, Shape(name.rstrip("\x00"), tuple(slots)), tuple(assignment))
        self.done[m.version] = ann
        # keep only the 4 most recently completed versions (not the highest: a restarted ground station's
        # versions may be lower; the broadcast says which one is in force)
        while len(self.done) > 4:
            del self.done[next(iter(self.done))]
        return ann


def encode_all(codec: FleetCodec, msgs: Iterable[Any]) -> bytes:
    """Pack several messages into one buffer."""
    return b"".join(codec.pack(m) for m in msgs)   # a dropped message adds nothing
