"""A minimal stand-in of usv_common.radio_model's API (the radio-emu branch builds the real one).

Only for the airtime tests and, until the real module is in this tree, for
benchmarks/bench_link_budget.py (which says so when it uses it).  Accounting:
each frame costs its payload plus a fixed framing overhead at the air bit rate
(doubled with ECC), split into frames of at most max_frame_payload_b, plus one
turnaround per frame; utilisation is the sum of rate x air time over all flows.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence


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
    "sik57": RadioPreset("sik57", "serial", 57600, 64000.0, 13, 252, False, 0.001, 4096, 0.02, 0.0),
    "sik250": RadioPreset("sik250", "serial", 230400, 250000.0, 13, 252, False, 0.0005, 4096, 0.01, 0.0),
    "mesh": RadioPreset("mesh", "udp", None, 6_000_000.0, 64, 1472, False, 0.0001, 65536, 0.005, 0.0),
}


@dataclass(frozen=True)
class Flow:
    sender: str
    size_b: int
    rate_hz: float


def frame_air_time_s(preset: RadioPreset, payload_b: int) -> float:
    frames = max(1, math.ceil(payload_b / preset.max_frame_payload_b))
    bits = 8.0 * (payload_b + frames * preset.frame_overhead_b) * (2.0 if preset.ecc else 1.0)
    return bits / preset.air_bit_s + frames * preset.turnaround_s


def predict_utilisation(preset: RadioPreset, flows: Sequence[Flow]) -> float:
    return sum(f.rate_hz * frame_air_time_s(preset, f.size_b) for f in flows)


def serial_capacity_b_s(preset: RadioPreset) -> float | None:
    return preset.serial_baud / 10.0 if preset.serial_baud else None
