"""Air-time model of the fleet's shared radio channel: presets and the accounting.

Pure and stdlib only (the onboard computer imports it).  The SITL radio
emulator (``sitl/radio.py``) charges air time with exactly these functions, and
``predict_utilisation`` applies the same charges to declared flows, so a
prediction and an emulator measurement differ only by how the traffic really
interleaved (see "Turns" below).

The accounting, stated once:

- Frames.  Every MAVLink packet is sent as its own air frame; a packet longer
  than ``max_frame_payload_b`` is split into ceil(len / max) frames.  A frame of
  ``payload_b`` bytes occupies the air for
  ``(frame_overhead_b + payload_b * (2 if ecc else 1)) * 8 / air_bit_s`` seconds
  (``frame_air_time_s``).  SiK packs several queued MAVLink packets into one
  frame when its buffer holds more than one, so one frame per packet is the
  worst case of that firmware and the exact case at light load.
- Turns.  One transmitter at a time (half duplex, TDM).  ``turnaround_s`` of
  dead air is charged each time the transmitting node changes.  The emulator
  gives the air round robin, one packet (all of its frames) per turn, among the
  nodes with data, so a node sends packets back to back only while nobody else
  is waiting.  The prediction assumes senders alternate whenever they can: per
  second, sum over senders of min(P_s, P - P_s) changes, where P_s is sender
  s's packets per second and P the total (every packet of a minority sender is
  a turn; a sender alone on the channel never pays).  This is an upper bound; packets one
  node emits together that find the air free go back to back and cost less.
- Utilisation = (frame air time + turnaround time) / elapsed time.  Serial-side
  time and the fixed latency delay a packet but do not occupy the air.

Presets and the source of each number:

``sik57`` (SiK firmware, 3DR/Holybro telemetry radios, defaults):
  - serial_baud 57,600: SiK's SERIAL_SPEED default 57 ("match APM default").
  - air_bit_s 64,000: SiK's AIR_SPEED default 64.
  - frame_overhead_b 31 = 12 bytes of Si1000 packet framing (SiK radio.c:
    preamble 40 bits = 5 B, 2 sync bytes, 2 header bytes = the net id, 1
    length byte, CRC-16 = 2 B) + 4 bytes of SiK's TDM trailer (13-bit window +
    flags, CRC-16) + 15 byte-times of guard gap: after each packet SiK waits
    ``packet_latency`` (13 byte-times + 13 ticks of 16 us = 1.83 ms at 64 kbit/s)
    before the next, because "the receivers don't cope well with back to back
    packets" (tdm.c).
  - max_frame_payload_b 248: MAX_PACKET_LENGTH 252 less the 4-byte trailer.
  - ecc False: SiK's ECC default 0 (Golay 12/24 doubles the bytes when on).
  - turnaround_s 0.0037: SiK's silence period between transmit windows,
    2 x packet_latency = 2 x 1.83 ms.
  - queue_limit_b 2048: assumption, of the order of SiK's serial buffers (the
    Si1000 has 4,352 bytes of RAM in all).
  - latency_s 0.005: assumption, firmware handling and the hop to the next
    window at light load; the queueing delay comes on top, from the model.
  - loss 0: the presets model a good link; tests set loss explicitly.

``sik250`` (RFD900x with SiK-derived multipoint firmware):
  - serial_baud 230,400 and air_bit_s 250,000: the RFD900x's top rates.
  - frame_overhead_b 36 = 12 + 4 as sik57 + 20 byte-times of guard gap
    (13 byte-times + 208 us = 6.5 byte-times at 250 kbit/s).
  - turnaround_s 0.00125 = 2 x (13 x 32 us + 208 us).
  - the rest as sik57 (assumptions carried over from the same firmware).

``mesh`` (IP mesh radio, e.g. Doodle Labs, Silvus, Microhard; UDP datagrams):
  - medium udp, no serial side.
  - air_bit_s 2,000,000: assumption, a few Mbit/s of usable shared rate at the
    robust modulation a long-range mesh runs at.
  - frame_overhead_b 102 per datagram: IPv4 20 + UDP 8 + 802.11 QoS data header
    26 + LLC/SNAP 8 + FCS 4 = 66 bytes, plus about 36 byte-times at 2 Mbit/s of
    channel access (DIFS 34 us + mean backoff 7.5 x 9 us + PHY preamble 40 us);
    broadcast frames are not acknowledged, so no ACK time.
  - max_frame_payload_b 1472: a 1500-byte MTU less IPv4 and UDP headers.
  - turnaround_s 0: contention (CSMA) is charged per frame in the overhead.
  - queue_limit_b 65,536: assumption, a radio's (or socket's) transmit queue.
  - latency_s 0.005: assumption, one mesh hop including the radio's own queues.
"""
from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

from usv_common.errors import UsvError

MEDIA = ("serial", "udp")
BITS_PER_SERIAL_BYTE = 10      # 8N1: start bit, 8 data bits, stop bit


class RadioModelError(UsvError, ValueError):
    """A radio preset or a traffic flow that the model cannot account for."""


@dataclass(frozen=True)
class RadioPreset:
    """One kind of radio, as the air-time accounting sees it (module docstring: sources)."""

    name: str                 # 'sik57', 'sik250', 'mesh'
    medium: str               # 'serial' (pty) or 'udp'
    serial_baud: int | None   # serial side, 8N1 = 10 bits per byte; None for udp
    air_bit_s: float          # air data rate
    frame_overhead_b: int     # bytes the radio adds per air frame (preamble, sync, header, CRC, guard)
    max_frame_payload_b: int  # largest air frame payload
    ecc: bool                 # SiK ECC doubles payload bytes on air
    turnaround_s: float       # dead air each time the transmitting node changes (half duplex / TDM)
    queue_limit_b: int        # each node's transmit buffer; bytes beyond it are dropped (counted)
    latency_s: float          # fixed one-way latency added
    loss: float               # probability an air frame is lost

    def __post_init__(self) -> None:
        def bad(key: str, reason: str) -> RadioModelError:
            return RadioModelError(f"radio preset {self.name!r}: {key} {reason}")

        if self.medium not in MEDIA:
            raise bad("medium", f"is {self.medium!r}, expected one of {MEDIA}")
        if self.medium == "serial" and (self.serial_baud is None or self.serial_baud <= 0):
            raise bad("serial_baud", f"is {self.serial_baud!r}, a serial radio needs a positive baud rate")
        if self.medium == "udp" and self.serial_baud is not None:
            raise bad("serial_baud", "must be None on a udp radio")
        if not (math.isfinite(self.air_bit_s) and self.air_bit_s > 0):
            raise bad("air_bit_s", f"is {self.air_bit_s!r}, expected a positive finite rate")
        if self.frame_overhead_b < 0:
            raise bad("frame_overhead_b", f"is {self.frame_overhead_b}, expected >= 0")
        if self.max_frame_payload_b <= 0:
            raise bad("max_frame_payload_b", f"is {self.max_frame_payload_b}, expected > 0")
        if not (math.isfinite(self.turnaround_s) and self.turnaround_s >= 0):
            raise bad("turnaround_s", f"is {self.turnaround_s!r}, expected >= 0")
        if self.queue_limit_b <= 0:
            raise bad("queue_limit_b", f"is {self.queue_limit_b}, expected > 0")
        if not (math.isfinite(self.latency_s) and self.latency_s >= 0):
            raise bad("latency_s", f"is {self.latency_s!r}, expected >= 0")
        if not (math.isfinite(self.loss) and 0.0 <= self.loss < 1.0):
            raise bad("loss", f"is {self.loss!r}, expected 0 <= loss < 1")


@dataclass(frozen=True)
class Flow:
    """A periodic packet stream: who sends it, how big each packet is, how often."""

    sender: str
    size_b: int       # one MAVLink packet, as encoded (signature included when signed)
    rate_hz: float

    def __post_init__(self) -> None:
        if self.size_b <= 0:
            raise RadioModelError(f"flow from {self.sender!r}: size_b is {self.size_b}, expected > 0")
        if not (math.isfinite(self.rate_hz) and self.rate_hz >= 0):
            raise RadioModelError(f"flow from {self.sender!r}: rate_hz is {self.rate_hz!r}, expected >= 0")


PRESETS: dict[str, RadioPreset] = {
    "sik57": RadioPreset(name="sik57", medium="serial", serial_baud=57600, air_bit_s=64000.0,
                         frame_overhead_b=31, max_frame_payload_b=248, ecc=False, turnaround_s=0.0037,
                         queue_limit_b=2048, latency_s=0.005, loss=0.0),
    "sik250": RadioPreset(name="sik250", medium="serial", serial_baud=230400, air_bit_s=250000.0,
                          frame_overhead_b=36, max_frame_payload_b=248, ecc=False, turnaround_s=0.00125,
                          queue_limit_b=2048, latency_s=0.005, loss=0.0),
    "mesh": RadioPreset(name="mesh", medium="udp", serial_baud=None, air_bit_s=2_000_000.0,
                        frame_overhead_b=102, max_frame_payload_b=1472, ecc=False, turnaround_s=0.0,
                        queue_limit_b=65536, latency_s=0.005, loss=0.0),
}


def get_preset(name: str) -> RadioPreset:
    """The preset called ``name``; RadioModelError naming the known ones otherwise."""
    try:
        return PRESETS[name]
    except KeyError:
        raise RadioModelError(f"unknown radio preset {name!r}; known: {', '.join(sorted(PRESETS))}") from None


def frame_air_time_s(preset: RadioPreset, payload_b: int) -> float:
    """Seconds one air frame of ``payload_b`` bytes occupies the channel, overhead and ECC included."""
    if payload_b < 0 or payload_b > preset.max_frame_payload_b:
        raise RadioModelError(f"{preset.name}: frame payload {payload_b} B outside 0..{preset.max_frame_payload_b}")
    on_air_b = preset.frame_overhead_b + payload_b * (2 if preset.ecc else 1)
    return on_air_b * 8.0 / preset.air_bit_s


def frames_for_packet(preset: RadioPreset, packet_b: int) -> list[int]:
    """Payload sizes of the air frames that carry one packet of ``packet_b`` bytes."""
    if packet_b <= 0:
        raise RadioModelError(f"{preset.name}: packet of {packet_b} B")
    full, rest = divmod(packet_b, preset.max_frame_payload_b)
    return [preset.max_frame_payload_b] * full + ([rest] if rest else [])


def packet_air_time_s(preset: RadioPreset, packet_b: int) -> float:
    """Seconds of air one packet costs (all its frames; turnarounds not included)."""
    return sum(frame_air_time_s(preset, p) for p in frames_for_packet(preset, packet_b))


def turns_per_s(packets_per_s_by_sender: dict[str, float]) -> float:
    """Transmitter changes per second if senders alternate whenever they can (an upper bound)."""
    total = sum(packets_per_s_by_sender.values())
    return sum(min(p, total - p) for p in packets_per_s_by_sender.values())


def predict_utilisation(preset: RadioPreset, flows: Iterable[Flow]) -> float:
    """Fraction of air time the flows use (may exceed 1 = overload), charged as the emulator charges it."""
    air_s = 0.0
    packets_by_sender: dict[str, float] = {}
    for f in flows:
        air_s += f.rate_hz * packet_air_time_s(preset, f.size_b)
        packets_by_sender[f.sender] = packets_by_sender.get(f.sender, 0.0) + f.rate_hz
    return air_s + turns_per_s(packets_by_sender) * preset.turnaround_s


def serial_capacity_b_s(preset: RadioPreset) -> float | None:
    """Bytes per second the serial side carries each way (baud / 10 for 8N1); None on a udp radio."""
    if preset.serial_baud is None:
        return None
    return preset.serial_baud / BITS_PER_SERIAL_BYTE
