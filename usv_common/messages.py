"""Typed messages exchanged between the ground station and the vessels.

These are the payloads the fleet link carries (their MAVLink encoding lives
at the link boundary).  The uplink per tick is one StructureBroadcast whatever
the fleet size; each vessel derives its own point from it and the current
ShapeAnnouncement, which is sent only when the shape changes.  Each vessel
publishes one VesselState per tick.  All fields SI, fleet frame (x north,
y east, headings clockwise from north).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

from usv_common.virtual_structure import Shape, StructureFrame


class MissionState(IntEnum):
    """What the ground station asks of the fleet."""

    IDLE = 0       # not started: vessels must not move
    RUNNING = 1    # follow the structure
    HOLD = 2       # operator hold: zero speed, keep the leader at the hull
    ABORTED = 3    # every vessel to HOLD at once
    DONE = 4       # mission ended: vessels to HOLD


class Health(IntEnum):
    """Bit flags in VesselState.health."""

    OK = 0
    NO_BROADCAST = 1       # ground station's broadcast missing or stale
    NO_FIX = 2             # own position fix missing or stale
    BAD_INPUT = 4          # a non-finite or out-of-range input was rejected this tick
    NO_SHAPE = 8           # the shape of the broadcast's version is not known yet
    SATURATED = 16         # the command hit a vessel limit
    OUTSIDE_FENCE = 32     # the hull is outside the mission's geofence: held
    OVERRIDE = 64          # an operator took the vehicle (mode change, disarm, manual control): not commanded


@dataclass(frozen=True)
class StructureBroadcast:
    """One per ground-station tick: the virtual structure's state."""

    time_s: float
    mission: MissionState
    shape_version: int
    frame: StructureFrame


@dataclass(frozen=True)
class ShapeAnnouncement:
    """Sent when the shape or the assignment changes (and repeated until acknowledged).

    assignment[v] is the slot index of vessel v (vessel v has system id v + 1).
    """

    version: int
    shape: Shape
    assignment: tuple[int, ...]

    def slot_of(self, vessel: int) -> int | None:
        """Slot index of a vessel, or None if the vessel is not in this formation."""
        if 0 <= vessel < len(self.assignment):
            return self.assignment[vessel]
        return None


@dataclass(frozen=True)
class VesselState:
    """One per vessel tick: what neighbours need for the repulsion, and health."""

    time_s: float
    vessel: int
    slot: int
    leader_x_m: float
    leader_y_m: float
    leader_vx_m_s: float
    leader_vy_m_s: float
    hull_x_m: float
    hull_y_m: float
    yaw_rad: float
    speed_m_s: float
    health: int
    shape_version: int
    target_x_m: float = math.nan      # structure point followed (for the record)
    target_y_m: float = math.nan
    cmd_speed_m_s: float = 0.0        # command sent this tick (for the record)
    cmd_yaw_rate_rad_s: float = 0.0
    hull_vx_m_s: float = math.nan     # ground velocity (NaN: unknown, take speed along yaw)
    hull_vy_m_s: float = math.nan
    drift_x_m_s: float = 0.0          # estimated drift of current and wind (onboard.drift)
    drift_y_m_s: float = 0.0
