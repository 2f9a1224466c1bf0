"""Encoded sizes of the fleet link's packets, for the airtime allocation (usv_common.airtime).

Nominal sizes: the full MAVLink 2 frame of each message (10-byte header, the
whole payload, 2-byte CRC, and the 13-byte signature when signed), taken from
the dialect's own payload layout.  Real packets are at most this long (MAVLink 2
drops trailing zero bytes), so an allocation from these sizes errs on the safe
side, and every process gets the same numbers without encoding anything.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from usv_common.airtime import (DEFAULT_TARGET, Allocation, DefaultRates, LinkCapacity, PacketSizes, allocate,
                                fleet_streams, parse_capacity)
from usv_common.mavlink import dialect
from usv_common.mavlink.codec import CHUNK

MAVLINK2_HEADER_B = 10
MAVLINK2_CRC_B = 2
MAVLINK2_SIGNATURE_B = 13
GCS_FAST_MESSAGES = ("global_position_int", "attitude")
GCS_STATUS_MESSAGES = ("sys_status", "vfr_hud", "gps_raw_int", "battery_status")


def frame_b(mod: Any, name: str, signed: bool) -> int:
    """Bytes of one full MAVLink 2 frame of message `name` (e.g. "usv_state")."""
    payload = int(getattr(mod, f"MAVLink_{name}_message").unpacker.size)
    return MAVLINK2_HEADER_B + payload + MAVLINK2_CRC_B + (MAVLINK2_SIGNATURE_B if signed else 0)


def packet_sizes(vessels: int, signed: bool, mod: Any = None) -> PacketSizes:
    """The nominal sizes for a fleet of `vessels` (the shape goes in ceil(vessels / CHUNK) chunks)."""
    m = mod if mod is not None else dialect.load()

    def f(name: str) -> int:
        return frame_b(m, name, signed)
    return PacketSizes(structure=f("usv_structure"), heartbeat=f("heartbeat"), state=f("usv_state"),
                       origin=f("gps_global_origin"), shape=f("usv_shape"),
                       shape_chunks=max(1, math.ceil(vessels / CHUNK)), shape_ack=f("usv_shape_ack"),
                       gcs_heartbeat=f("heartbeat"), gcs_fast=tuple(f(n) for n in GCS_FAST_MESSAGES),
                       gcs_status=tuple(f(n) for n in GCS_STATUS_MESSAGES))


@dataclass(frozen=True)
class AirtimeSettings:
    """A process's declared link capacity and the default rates it assumes for every sender."""

    capacity: LinkCapacity
    rates: DefaultRates = DefaultRates()
    target: float = DEFAULT_TARGET


def fleet_allocation(settings: AirtimeSettings, vessels: int, signed: bool, shared: bool) -> Allocation:
    """The allocation for this fleet: the same in every process given the same settings.

    shared: vessels hear each other on the medium (each packet once on the air); otherwise
    (point-to-point links) the ground station sends its packets to each vessel and forwards each
    state to the other vessels - 1.
    """
    streams = fleet_streams(packet_sizes(vessels, signed), vessels, settings.rates,
                            state_copies=0 if shared else vessels - 1, gs_copies=1 if shared else vessels)
    return allocate(streams, settings.capacity, settings.target)


def default_rates(link: Any) -> DefaultRates:
    """The DefaultRates of an onboard LinkParams group (its rates and the broadcast rate it declares).

    The heartbeats (1 Hz) and the announcement repeat (2 Hz) are the processes' own constants, the
    DefaultRates defaults; groundstation.process and onboard.process use the same.
    """
    return DefaultRates(structure_hz=float(link.broadcast_rate_hz), state_hz=float(link.state_rate_hz),
                        gcs_fast_hz=float(link.gcs_rate_hz), gcs_status_hz=float(link.gcs_status_rate_hz))


def settings_of(link: Any, source: str = "<config>", capacity: str | None = None) -> AirtimeSettings | None:
    """The airtime settings of a LinkParams group (capacity overridden by `capacity` if given), or None."""
    cap = parse_capacity(capacity if capacity is not None else link.capacity, source, "params.link.capacity")
    if cap is None:
        return None
    return AirtimeSettings(cap, default_rates(link), float(link.airtime_target))
