"""Encoded sizes of the fleet link's packets, for the airtime allocation (usv_common.airtime).

Nominal sizes: the full MAVLink 2 frame of each message (10-byte header, the
whole payload, 2-byte CRC, and the 13-byte signature when signed), taken from
the dialect's own payload layout.  Real packets are at most this long (MAVLink 2
drops trailing zero bytes), so an allocation from these sizes errs on the safe
side, and every process gets the same numbers without encoding anything.
"""
from __future__ import annotations

import math
from typing import Any

from usv_common.airtime import PacketSizes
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
