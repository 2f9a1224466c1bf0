"""A minimal stand-in of usv_common.radio_model's API (the radio-emu branch builds the real one).

Only for the airtime tests and, until the real module is in this tree, for
benchmarks/bench_link_budget.py (which says so when it uses it).  Same
functions and fields as the real module; simplified accounting, stated here:
each packet is split into frames of at most max_frame_payload_b, each frame
costs its payload plus a fixed overhead at the air bit rate (payload doubled
with ECC); utilisation is the sum of rate x air time over all flows plus one
turnaround per change of transmitter, counting that senders alternate
whenever they can.  The numbers of the presets are illustrative, not the
radio-emu branch's sourced ones.
"""
from __future__ import annotations

from dataclasses import dataclass
from collections.abc import Iterable


@dataclass(frozen=True)
class RadioPreset:
    name: str
    medium: str
    serial_baud: int | None
    air_bit_s: float
    frame_overhead_b: int
    max_frame_payload_b: int
    ecc: bool
    turnaround_s: float
    queue_limit_b: int
    latency_s: float
    loss: float


PRESETS: dict[str, RadioPreset] = {
    "sik57": RadioPreset("sik57", "serial", 57600, 64000.0, 30, 248, False, 0.004, 2048, 0.005, 0.0),
    "sik250": RadioPreset("sik250", "serial", 230400, 250000.0, 35, 248, False, 0.001, 2048, 0.005, 0.0),
    "mesh": RadioPreset("mesh", "udp", None, 2_000_000.0, 100, 1472, False, 0.0, 65536, 0.005, 0.0),
}


@dataclass(frozen=True)
class Flow:
    sender: str
    size_b: int
    rate_hz: float


def frame_air_time_s(preset: RadioPreset, payload_b: int) -> float:
    if not 0 <= payload_b <= preset.max_frame_payload_b:
        raise ValueError(f"frame payload {payload_b} B outside 0..{preset.max_frame_payload_b}")
    return (preset.frame_overhead_b + payload_b * (2 if preset.ecc else 1)) * 8.0 / preset.air_bit_s


def packet_air_time_s(preset: RadioPreset, packet_b: int) -> float:
    full, rest = divmod(packet_b, preset.max_frame_payload_b)
    return full * frame_air_time_s(preset, preset.max_frame_payload_b) + (frame_air_time_s(preset, rest)
                                                                           if rest else 0.0)


def predict_utilisation(preset: RadioPreset, flows: Iterable[Flow]) -> float:
    air_s = 0.0
    by: dict[str, float] = {}
    for f in flows:
        air_s += f.rate_hz * packet_air_time_s(preset, f.size_b)
        by[f.sender] = by.get(f.sender, 0.0) + f.rate_hz
    total = sum(by.values())
    return air_s + sum(min(p, total - p) for p in by.values()) * preset.turnaround_s


def serial_capacity_b_s(preset: RadioPreset) -> float | None:
    return preset.serial_baud / 10.0 if preset.serial_baud else None

