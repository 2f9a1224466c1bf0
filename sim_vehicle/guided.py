"""GUIDED targets from SET_POSITION_TARGET_LOCAL_NED, as ArduPilot Rover takes them.

Ignored outside GUIDED (and, a project choice, while disarmed) or in a frame other
than LOCAL_NED, LOCAL_OFFSET_NED, BODY_NED, BODY_OFFSET_NED; ignore bits are read as
Rover does (any bit of a group set = the group is ignored); a target whose
acceleration is not ignored is dropped with STATUSTEXT "Ignoring
SET_POSITION_TARGET_LOCAL_NED; set ACC_IGNORE in mask"; a non-finite one holds
station; speed is clamped to WP_SPEED.
"""
from __future__ import annotations

import math
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sim_vehicle.context import Autopilot
from sim_vehicle.modes import Mode


# SET_POSITION_TARGET_*.type_mask groups (POSITION_TARGET_TYPEMASK) as Rover
# reads them (Rover/defines.h): horizontal bits only, a group is ignored when
# any of its bits is set; the z bits (2, 5, 8) do not matter to a boat.
MASK_POS_IGNORE = 0b000_000_011
MASK_VEL_IGNORE = 0b000_011_000
MASK_ACC_IGNORE = 0b011_000_000
MASK_YAW_IGNORE = 1 << 10
MASK_YAW_RATE_IGNORE = 1 << 11
BODY_FRAMES = frozenset({mavlink2.MAV_FRAME_BODY_NED, mavlink2.MAV_FRAME_BODY_OFFSET_NED})
LOCAL_FRAMES = frozenset({mavlink2.MAV_FRAME_LOCAL_NED, mavlink2.MAV_FRAME_LOCAL_OFFSET_NED}) | BODY_FRAMES


def on_set_position_target_local_ned(srv: Autopilot, msg: Any, now_s: float) -> None:
    """A guided target, read as ArduPilot Rover's handle_set_position_target_local_ned reads it."""
    if not srv.for_us(msg.target_system, msg.target_component):
        return
    if srv.mode != Mode.GUIDED or not srv.armed or msg.coordinate_frame not in LOCAL_FRAMES:
        srv.stats.targets_ignored += 1
        return
    mask = msg.type_mask
    pos_ignore = bool(mask & MASK_POS_IGNORE)
    vel_ignore = bool(mask & MASK_VEL_IGNORE)
    acc_ignore = bool(mask & MASK_ACC_IGNORE)
    yaw_ignore = bool(mask & MASK_YAW_IGNORE)
    yaw_rate_ignore = bool(mask & MASK_YAW_RATE_IGNORE)
    if not acc_ignore:
        srv.stats.targets_dropped += 1
        srv.statustext(mavlink2.MAV_SEVERITY_INFO,
                        "Ignoring SET_POSITION_TARGET_LOCAL_NED; set ACC_IGNORE in mask")
        return
    values = ([] if pos_ignore else [msg.x, msg.y]) + ([] if vel_ignore else [msg.vx, msg.vy]) \
        + ([] if yaw_ignore else [msg.yaw]) + ([] if yaw_rate_ignore else [msg.yaw_rate])
    if not all(math.isfinite(v) for v in values):
        # A corrupt setpoint: hold station rather than keep the old target.
        srv.stats.targets_dropped += 1
        srv.warn(now_s, "sysid %d: non-finite SET_POSITION_TARGET_LOCAL_NED, holding station",
                        srv.sysid)
        srv.start_loiter()
        return
    nav = srv.nav
    body = msg.coordinate_frame in BODY_FRAMES
    if not pos_ignore:
        srv.stats.targets_accepted += 1
        srv.set_destination(msg.coordinate_frame, msg.x, msg.y, nav)
        return
    yaw_offset = nav.yaw_rad if body else 0.0
    speed = 0.0
    if not vel_ignore:
        speed = min(math.hypot(msg.vx, msg.vy), srv.params.wp_speed_m_s)
        if (not yaw_ignore or not yaw_rate_ignore) and msg.vx < 0.0:
            speed = -speed  # ArduPilot's reverse; the hull clamps it to zero
    # (velocity used, yaw used, yaw rate used) -> target, as ArduPilot's
    # handle_set_position_target_local_ned; other combinations are ignored.
    used = (not vel_ignore, not yaw_ignore, not yaw_rate_ignore)
    if used in ((True, False, False), (True, True, False), (False, True, False)):
        heading = msg.yaw if not yaw_ignore else math.atan2(msg.vy, msg.vx)
        srv.set_heading_and_speed(heading + yaw_offset, speed, now_s)
    elif used in ((True, False, True), (False, False, True)):
        srv.set_turn_rate_and_speed(msg.yaw_rate, speed, now_s)
    else:
        srv.stats.targets_ignored += 1
        return
    srv.stats.targets_accepted += 1
