"""Airtime discipline: the rates every sender on the fleet link uses, given the link's capacity.

Pure and stdlib only (the onboard imports it): every process computes the
same allocation from the same inputs (capacity, fleet size, signing, packet
sizes, default rates), so no rate has to be negotiated on the air.

Priority order, highest first (cut last-priority first, each down to its floor):
  0. KEPT      the HEARTBEATs of the ground station and of each vessel (the ground
               station judges a vessel lost from what it hears): never cut.
  1. STRUCTURE the USV_STRUCTURE broadcast (the vessels hold when it is older than
               node.broadcast_timeout_s, 1 s): cut only once the states are at their
               floor, and only to STRUCTURE_FLOOR_HZ (5 broadcasts per timeout; the
               vessels extrapolate the frame by its age between broadcasts).
  2. STATE     USV_STATE (neighbours' leaders and hulls: the keep-clear terms).
  3. GCS_HEARTBEAT  the autopilot's heartbeat, relayed for a ground control station
               (what a GCS shows the vehicle alive by).
  4. GCS       the rest of that relay: position/attitude and status.
  5. ANNOUNCE  origin + shape repeats until acknowledged (with the vessels' acks).
If even every rate at its floor does not fit, the verdict is OVERLOAD: the rates
stay at their floors (never below), and the operator is told.

Safety and the state floor: a cut USV_STATE rate would make neighbours stale
(node.neighbour_stale_s, 1 s by default, is two periods of 2 Hz).  Chosen: the
staleness timeout is derived from the adapted rate on every side,
``neighbour_stale_s(configured, lowest_state_hz)`` = at least STALE_PERIODS
periods of the slowest rate a neighbour may send at, so a slow neighbour is not
declared stale spuriously; a neighbour that does go silent is still kept clear
of as a growing obstacle (onboard.node), only after the longer grace.  The
state floor (STATE_FLOOR_HZ) bounds that grace to a few seconds.

Measured capacity (SiK RADIO_STATUS): :class:`FlowControl` follows ArduPilot's
GCS_MAVLINK::handle_radio_status: the free transmit buffer (txbuf, percent)
adds to or takes from a slowdown added to every cut-able stream's period (fast
when the buffer is nearly full, slowly when it empties), bounded by the floors.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import Any
from collections.abc import Callable, Mapping, Sequence

from usv_common.errors import ConfigError

DEFAULT_TARGET = 0.8          # fraction of the air the allocation plans for (headroom for bursts, retries)
STRUCTURE_FLOOR_HZ = 5.0      # USV_STRUCTURE: 5 per node.broadcast_timeout_s (1 s), so a lost one or two never hold
STATE_FLOOR_HZ = 0.5          # USV_STATE never slower: a stale neighbour after at most STALE_PERIODS / 0.5 s
# the GCS relay may go entirely (the fleet's own safety does not use it; the operator keeps usv-gs
# status, and the relay keeps the autopilot's STATUSTEXT and its answers to a GCS's requests)
GCS_HEARTBEAT_FLOOR_HZ = 0.0
GCS_FAST_FLOOR_HZ = 0.0
GCS_STATUS_FLOOR_HZ = 0.0
ANNOUNCE_FLOOR_HZ = 0.2       # origin + shape repeat every 5 s until acknowledged
STALE_PERIODS = 2.0           # a neighbour is stale after this many of its state periods (1 s at 2 Hz today)
BISECT_STEPS = 48             # bisection of one tier's scale: 2^-48 resolution, a fixed count (deterministic)
RATE_QUANTUM_HZ = 0.001       # rates are rounded down to this, so equal inputs print equal rates


class Tier(IntEnum):
    """Priority of a stream: a lower tier is kept longer."""

    KEPT = 0
    STRUCTURE = 1
    STATE = 2
    GCS_HEARTBEAT = 3
    GCS = 4
    ANNOUNCE = 5


@dataclass(frozen=True)
class Flow:
    """One sender's packets of one size at one rate (radio_model.Flow has the same fields)."""

    sender: str
    size_b: int
    rate_hz: float


@dataclass(frozen=True)
class Stream:
    """One kind of traffic: the packets one firing puts on the air, at one rate for every sender."""

    name: str
    tier: Tier
    packets: tuple[tuple[str, int], ...]    # (sender, encoded bytes) per firing
    default_hz: float
    floor_hz: float

    def flows(self, rate_hz: float) -> list[Flow]:
        return [Flow(s, b, rate_hz) for s, b in self.packets] if rate_hz > 0.0 else []


@dataclass(frozen=True)
class LinkCapacity:
    """What the air can carry: a utilisation function of the flows (0-1 = fraction of air time)."""

    label: str                                           # "5760 B/s" or a preset name
    utilisation: Callable[[Sequence[Flow]], float]
    air_time_s: Callable[[int], float]                   # air time of one packet of n bytes (all its frames)


def bytes_capacity(bytes_per_s: float) -> LinkCapacity:
    """A declared capacity in bytes per second (each packet once on the air, no other overhead)."""
    if not (math.isfinite(bytes_per_s) and bytes_per_s > 0.0):
        raise ConfigError("<link capacity>", "capacity", f"expected bytes per second > 0, got {bytes_per_s!r}")
    return LinkCapacity(f"{bytes_per_s:g} B/s",
                        lambda flows: sum(f.size_b * f.rate_hz for f in flows) / bytes_per_s,
                        lambda n: n / bytes_per_s)


def parse_capacity(text: str | float | int | None, source: str = "<link capacity>", key: str = "capacity",
                   presets: Any = None) -> LinkCapacity | None:
    """A capacity setting: None/"none" (today's rates), bytes per second, or a radio preset name.

    presets: the module with PRESETS, frame_air_time_s, predict_utilisation and Flow
    (usv_common.radio_model by default, imported only for a preset name).
    """
    if text is None or (isinstance(text, str) and text.strip().lower() in ("", "none")):
        return None
    if isinstance(text, bool):
        raise ConfigError(source, key, f"expected none, bytes per second or a radio preset name, got {text!r}")
    try:
        value = float(text)
    except (TypeError, ValueError):
        value = math.nan
    if isinstance(text, (int, float)) or math.isfinite(value):
        if not (math.isfinite(value) and 1.0 <= value <= 1e9):
            raise ConfigError(source, key, f"expected bytes per second in [1, 1e9], got {text!r}")
        return bytes_capacity(value)
    name = str(text).strip()
    if presets is None:
        try:
            from usv_common import radio_model as presets_mod
        except ImportError as exc:
            raise ConfigError(source, key, f"radio preset {name!r} needs usv_common.radio_model ({exc})") from exc
        presets = presets_mod
    table: Mapping[str, object] = presets.PRESETS
    if name not in table:
        raise ConfigError(source, key, f"unknown radio preset {name!r} (known: {', '.join(sorted(table))}; "
                          "or bytes per second, or none)")
    return preset_capacity(presets, name)


def preset_capacity(presets: Any, name: str) -> LinkCapacity:
    """A radio preset's capacity, by the emulator's own accounting (radio_model.predict_utilisation)."""
    preset = presets.PRESETS[name]
    rm_flow, predict, packet = presets.Flow, presets.predict_utilisation, presets.packet_air_time_s
    return LinkCapacity(name,
                        lambda flows: float(predict(preset, [rm_flow(f.sender, f.size_b, f.rate_hz) for f in flows])),
                        lambda n: float(packet(preset, n)))


@dataclass(frozen=True)
class Cut:
    """One stream whose rate was lowered."""

    name: str
    default_hz: float
    used_hz: float


@dataclass(frozen=True)
class Allocation:
    """The rates to use, what was cut, and the verdict."""

    rates_hz: Mapping[str, float]
    cuts: tuple[Cut, ...]
    utilisation_default: float     # at the default rates
    utilisation: float             # at the allocated rates (the capacity's own accounting)
    target: float
    verdict: str                   # "fits" (nothing cut), "cut" (fits after cuts), "overload" (not even at floors)
    capacity: str = ""

    @property
    def fits(self) -> bool:
        return self.verdict != "overload"

    def cut_text(self) -> str:
        """e.g. "state 2 -> 1.1 Hz, gcs_fast 2 -> 0.2 Hz" (empty when nothing was cut)."""
        return ", ".join(f"{c.name} {c.default_hz:g} -> {c.used_hz:g} Hz" for c in self.cuts)


def _rates_at(streams: Sequence[Stream], tier_scale: Mapping[Tier, float]) -> dict[str, float]:
    out = {}
    for s in streams:
        k = tier_scale.get(s.tier, 1.0)
        lo = min(s.floor_hz, s.default_hz)
        out[s.name] = lo + k * (s.default_hz - lo)
    return out


def _utilisation(streams: Sequence[Stream], rates: Mapping[str, float], cap: LinkCapacity) -> float:
    flows: list[Flow] = []
    for s in streams:
        flows += s.flows(rates[s.name])
    return cap.utilisation(flows)


def allocate(streams: Sequence[Stream], cap: LinkCapacity, target: float = DEFAULT_TARGET) -> Allocation:
    """The rates that keep the planned utilisation at or under target, cutting in priority order.

    Each cut-able tier, last priority first, is scaled as one between its floors (0) and its
    defaults (1); the scale is found by a fixed-count bisection, so the answer is the same in
    every process.  Utilisation is assumed not to fall when a rate rises (true of air time).
    """
    if not (math.isfinite(target) and 0.0 < target <= 1.0):
        raise ValueError(f"airtime target must be in (0, 1], got {target!r}")
    names = [s.name for s in streams]
    if len(set(names)) != len(names):
        raise ValueError(f"stream names must be unique, got {names}")
    for s in streams:
        if not (math.isfinite(s.default_hz) and math.isfinite(s.floor_hz) and s.default_hz >= 0 and s.floor_hz >= 0):
            raise ValueError(f"stream {s.name}: rates must be finite and >= 0, got {s.default_hz!r}, {s.floor_hz!r}")
    scale: dict[Tier, float] = {}
    u0 = _utilisation(streams, _rates_at(streams, scale), cap)
    u = u0
    for tier in sorted({s.tier for s in streams if s.tier != Tier.KEPT}, reverse=True):
        if u <= target:
            break
        scale[tier] = 0.0
        u_floor = _utilisation(streams, _rates_at(streams, scale), cap)
        if u_floor > target:
            u = u_floor
            continue        # this tier at its floors is not enough: on to the next
        lo, hi = 0.0, 1.0   # lo fits, hi does not
        for _ in range(BISECT_STEPS):
            mid = 0.5 * (lo + hi)
            scale[tier] = mid
            if _utilisation(streams, _rates_at(streams, scale), cap) <= target:
                lo = mid
            else:
                hi = mid
        scale[tier] = lo
        u = _utilisation(streams, _rates_at(streams, scale), cap)
    rates = _rates_at(streams, scale)
    for s in streams:
        if s.name in rates and s.tier in scale:
            lo_hz = min(s.floor_hz, s.default_hz)
            # rounded down (never up: stays under the target), never below the floor
            rates[s.name] = max(lo_hz, math.floor(rates[s.name] / RATE_QUANTUM_HZ + 1e-9) * RATE_QUANTUM_HZ)
    u = _utilisation(streams, rates, cap)
    cuts = tuple(Cut(s.name, s.default_hz, rates[s.name]) for s in streams if rates[s.name] < s.default_hz)
    verdict = "overload" if u > target else ("cut" if cuts else "fits")
    return Allocation(rates, cuts, u0, u, target, verdict, cap.label)


# ------------------------------------------------------------------ the fleet's streams
@dataclass(frozen=True)
class PacketSizes:
    """Encoded bytes of each packet kind on the fleet link (signature included when signed)."""

    structure: int
    heartbeat: int          # a vessel's or the ground station's own
    state: int
    origin: int
    shape: int              # one USV_SHAPE chunk
    shape_chunks: int       # chunks for the fleet's shape
    shape_ack: int
    gcs_heartbeat: int      # the autopilot's heartbeat, relayed
    gcs_fast: tuple[int, ...]      # one round of the position and attitude relay
    gcs_status: tuple[int, ...]    # one round of the status relay


@dataclass(frozen=True)
class DefaultRates:
    """The rates the code uses without a capacity (Hz), each with its floor."""

    structure_hz: float = 10.0
    heartbeat_hz: float = 1.0
    state_hz: float = 2.0
    gcs_heartbeat_hz: float = 1.0
    gcs_fast_hz: float = 2.0
    gcs_status_hz: float = 0.5
    announce_hz: float = 2.0
    structure_floor_hz: float = STRUCTURE_FLOOR_HZ
    state_floor_hz: float = STATE_FLOOR_HZ
    gcs_heartbeat_floor_hz: float = GCS_HEARTBEAT_FLOOR_HZ
    gcs_fast_floor_hz: float = GCS_FAST_FLOOR_HZ
    gcs_status_floor_hz: float = GCS_STATUS_FLOOR_HZ
    announce_floor_hz: float = ANNOUNCE_FLOOR_HZ


GS = "gs"


def vessel_sender(v: int) -> str:
    return f"v{v}"


def fleet_streams(sizes: PacketSizes, vessels: int, rates: DefaultRates = DefaultRates(),
                  state_copies: int = 0, gs_copies: int = 1) -> list[Stream]:
    """The fleet link's streams for `vessels` vessels.

    state_copies: how many times the ground station re-sends each state (0 on a shared medium where
    vessels hear each other; vessels - 1 where it forwards over point-to-point links).
    gs_copies: how many times each of the ground station's own packets goes out (1 on a shared
    medium; one per vessel on point-to-point links).
    """
    if vessels < 1:
        raise ValueError(f"a fleet has at least one vessel, got {vessels}")
    vs = [vessel_sender(v) for v in range(vessels)]
    k = max(1, gs_copies)
    state = tuple((v, sizes.state) for v in vs) + ((GS, sizes.state),) * (vessels * max(0, state_copies))
    announce = (((GS, sizes.origin),) * k + ((GS, sizes.shape),) * (sizes.shape_chunks * k)
                + tuple((v, sizes.shape_ack) for v in vs for _ in range(sizes.shape_chunks)))
    r = rates
    return [
        Stream("structure", Tier.STRUCTURE, ((GS, sizes.structure),) * k, r.structure_hz, r.structure_floor_hz),
        Stream("gs_heartbeat", Tier.KEPT, ((GS, sizes.heartbeat),) * k, r.heartbeat_hz, r.heartbeat_hz),
        Stream("heartbeat", Tier.KEPT, tuple((v, sizes.heartbeat) for v in vs), r.heartbeat_hz, r.heartbeat_hz),
        Stream("state", Tier.STATE, state, r.state_hz, r.state_floor_hz),
        # the autopilot's heartbeat (what a GCS shows the vehicle alive by): relayed whenever the relay is on
        Stream("gcs_heartbeat", Tier.GCS_HEARTBEAT, tuple((v, sizes.gcs_heartbeat) for v in vs),
               r.gcs_heartbeat_hz if r.gcs_fast_hz > 0 else 0.0, r.gcs_heartbeat_floor_hz),
        Stream("gcs_fast", Tier.GCS, tuple((v, b) for v in vs for b in sizes.gcs_fast), r.gcs_fast_hz,
               r.gcs_fast_floor_hz),
        Stream("gcs_status", Tier.GCS, tuple((v, b) for v in vs for b in sizes.gcs_status),
               r.gcs_status_hz if r.gcs_fast_hz > 0 else 0.0, r.gcs_status_floor_hz),
        Stream("announce", Tier.ANNOUNCE, announce, r.announce_hz, r.announce_floor_hz),
    ]


def neighbour_stale_s(configured_s: float, lowest_state_hz: float) -> float:
    """The staleness timeout that does not call a neighbour at lowest_state_hz stale between its states."""
    if not lowest_state_hz > 0.0:
        return configured_s
    return max(configured_s, STALE_PERIODS / lowest_state_hz)


# ------------------------------------------------------------------ measured capacity (SiK RADIO_STATUS)
# ArduPilot's thresholds (txbuf = free transmit buffer, percent) and steps (ms of slowdown per report)
TXBUF_VERY_LOW, TXBUF_LOW, TXBUF_HIGH, TXBUF_VERY_HIGH = 20, 50, 90, 95
SLOW_LOT_S, SLOW_BIT_S, FAST_LOT_S, FAST_BIT_S = 0.060, 0.020, 0.040, 0.020
SLOWDOWN_MAX_S = 2.0          # no further slowing once the slowdown reaches this
SLOWDOWN_FAST_FLOOR_S = 0.2   # the big speed-up step only above this slowdown


@dataclass(frozen=True)
class FlowControl:
    """Software flow control from the radio's free transmit buffer: a slowdown added to each period."""

    slowdown_s: float = 0.0
    reports: int = 0


def flow_control_step(fc: FlowControl, txbuf_pct: float) -> FlowControl:
    """One RADIO_STATUS report: slow down a lot / a bit when the buffer is low, speed up when it is free."""
    s = fc.slowdown_s
    if not math.isfinite(txbuf_pct):
        return fc
    if txbuf_pct < TXBUF_VERY_LOW and s < SLOWDOWN_MAX_S:
        s += SLOW_LOT_S
    elif txbuf_pct < TXBUF_LOW and s < SLOWDOWN_MAX_S:
        s += SLOW_BIT_S
    elif txbuf_pct > TXBUF_VERY_HIGH and s > SLOWDOWN_FAST_FLOOR_S:
        s -= FAST_LOT_S
    elif txbuf_pct > TXBUF_HIGH and s > 0.0:
        s = max(0.0, s - FAST_BIT_S)
    return FlowControl(round(s, 6), fc.reports + 1)


def report_txbuf_pct(report: Any) -> float:
    """The free transmit buffer (%) of a radio's status report (transports.RadioStatus.txbuf_pct); NaN if none."""
    v = getattr(report, "txbuf_pct", getattr(report, "txbuf", math.nan))
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def slowed_rate_hz(rate_hz: float, floor_hz: float, slowdown_s: float) -> float:
    """A stream's rate with the flow-control slowdown added to its period, never below its floor."""
    if rate_hz <= 0.0 or slowdown_s <= 0.0:
        return rate_hz
    slowed = 1.0 / (1.0 / rate_hz + slowdown_s)
    return max(min(floor_hz, rate_hz), slowed)


# ------------------------------------------------------------------ measured use
@dataclass
class AirtimeMeter:
    """A process's measured use of the air, from its link's running totals of packets and bytes.

    Each window: bytes per second sent and heard, and the utilisation of what was sent and heard
    by the capacity's own accounting (NaN without a capacity), each side's packets at the window's
    mean size; the heard packets are counted as one sender's, so the turnarounds between two other
    senders are not seen.  On a shared medium a process hears every other sender, so this is the
    whole channel; on point-to-point links it is this process's share.
    """

    utilisation_of: Callable[[Sequence[Flow]], float] | None
    window_s: float = 5.0
    _t0: float = -math.inf
    _last: tuple[int, int, int, int] = (0, 0, 0, 0)
    sent_b_s: float = 0.0
    heard_b_s: float = 0.0
    utilisation: float = math.nan        # of the last full window (NaN before the first)
    peak_utilisation: float = 0.0
    windows: int = 0

    def update(self, now_s: float, tx_packets: int, tx_bytes: int, rx_packets: int, rx_bytes: int) -> bool:
        """Give the totals so far; True when a window closed and a new measurement was made."""
        totals = (tx_packets, tx_bytes, rx_packets, rx_bytes)
        if not math.isfinite(self._t0):
            self._t0, self._last = now_s, totals
            return False
        dt = now_s - self._t0
        if dt < self.window_s:
            return False
        tp, tb, rp, rb = (max(0, a - b) for a, b in zip(totals, self._last, strict=True))
        self.sent_b_s, self.heard_b_s = tb / dt, rb / dt
        if self.utilisation_of is not None:
            flows = [Flow(who, max(1, round(b / n)), n / dt) for who, n, b in (("self", tp, tb), ("heard", rp, rb))
                     if n > 0 and b > 0]
            self.utilisation = self.utilisation_of(flows)
            self.peak_utilisation = max(self.peak_utilisation, self.utilisation)
        self.windows += 1
        self._t0, self._last = now_s, totals
        return True
