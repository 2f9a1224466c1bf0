"""Which mode the onboard process wants its autopilot in: a pure decision.

Inputs: the mission state of a fresh broadcast (None when the broadcast is
stale: the ground station is lost), whether this process has latched an
abort, whether the hull is outside the geofence, the mode the vehicle
reports, and the configured failsafe mode.  Output: the mode to ask for, or
None to leave the vehicle alone.

Every stop (hold, abort, done, fence, lost ground station) goes to the
failsafe mode: LOITER by default, since on an ArduPilot boat HOLD stops the
motors and a held fleet in a current drifts, into each other or onto an
obstacle; LOITER holds station within LOIT_RADIUS against the water.
"""
from __future__ import annotations

from usv_common.messages import MissionState

MODE_MANUAL, MODE_HOLD, MODE_LOITER, MODE_GUIDED = 0, 4, 5, 15
FAILSAFE_MODES = {"loiter": MODE_LOITER, "hold": MODE_HOLD}


def wanted_mode(mission: MissionState | None, aborted: bool, outside_fence: bool, vehicle_mode: int | None,
                failsafe_mode: int) -> int | None:
    """The autopilot mode to ask for, or None to leave the vehicle as it is."""
    if aborted or outside_fence:
        return failsafe_mode
    if mission == MissionState.RUNNING:
        return MODE_GUIDED
    if mission is None:
        # broadcast stale: stop if we had been moving it, otherwise leave the vehicle alone
        return failsafe_mode if vehicle_mode == MODE_GUIDED else None
    if mission == MissionState.IDLE:
        return None
    return failsafe_mode
