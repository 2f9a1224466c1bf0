"""One tick of the onboard process, as a pure function.

Inputs: the latest structure broadcast (with the local time it arrived), the
shapes this vessel knows, the latest state of each neighbour, and the hull's
own fix.  Output: the new node state, the command for the autopilot and the
VesselState to publish.  The real process (sockets, clock) and the lockstep
simulator both call :func:`node_step`.

Safe outputs: without a fresh fix, without a fresh broadcast, without the
broadcast's shape, or while the mission is not RUNNING, the command is zero
and the leader is re-seeded on the hull, so a later start (or a restart of
this process) rejoins without a jump.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from collections.abc import Mapping, Sequence

from onboard.drift import ZERO_DRIFT, DriftParams, DriftState, drift_update, lateral_update
from onboard.fix_filter import FixFilterParams, FixFilterState, estimate_at, filter_step
from onboard.hull_safety import SafetyParams, limit_speed
from onboard.tracking import ZERO_COMMAND, TrackCommand, TrackingParams, TrackingState, TrackTarget, track
from onboard.virtual_leader import LeaderParams, LeaderState, leader_step
from usv_common.geometry import finite, inside_polygon
from usv_common.messages import Health, MissionState, ShapeAnnouncement, StructureBroadcast, VesselState
from usv_common.params import param
from usv_common.vessel import VesselLimits
from usv_common.virtual_structure import StructureFrame, slot_target


_MIN_SOURCE_DISTANCE_M = 0.01


@dataclass(frozen=True)
class NodeParams:
    """Timeouts of the onboard loop."""

    rate_hz: float = param(20.0, "Hz", 1.0, 200.0, "control loop rate")
    broadcast_timeout_s: float = param(1.0, "s", 0.05, 30.0, "hold when the structure broadcast is older than this")
    fix_timeout_s: float = param(1.0, "s", 0.05, 30.0, "stop commanding when the own position fix is older than this")
    neighbour_stale_s: float = param(1.0, "s", 0.1, 60.0,
                                     "a neighbour's state older than this is stale: "
                                     "kept clear of as a growing obstacle")
    neighbour_growth_m_s: float = param(0.5, "m/s", 0.0, 10.0, "how fast a stale neighbour's keep-clear circle grows")
    neighbour_max_growth_m: float = param(10.0, "m", 0.0, 100.0,
                                          "largest growth of a stale neighbour's keep-clear circle")
    failsafe_mode: str = param("loiter", "-", None, None,
                               "the autopilot mode of every stop (hold, abort, done, fence, ground station lost): "
                               "loiter holds station against the current, hold stops the motors and drifts",
                               choices=("loiter", "hold"))


@dataclass(frozen=True)
class HullFix:
    """The vessel's own position in the fleet frame and when it was measured (local clock).

    yaw_rad is the heading (where the bow points, from the compass); vx/vy the
    ground velocity (GNSS, fleet frame).  Under a current or in a turn they point
    different ways.  Without a ground velocity (NaN) it is taken as speed along
    the heading.
    """

    time_s: float
    x_m: float
    y_m: float
    yaw_rad: float
    speed_m_s: float
    vx_m_s: float = math.nan
    vy_m_s: float = math.nan

    def ground_velocity(self) -> tuple[float, float]:
        """Ground velocity (north, east) in m/s."""
        if math.isfinite(self.vx_m_s) and math.isfinite(self.vy_m_s):
            return self.vx_m_s, self.vy_m_s
        return self.speed_m_s * math.cos(self.yaw_rad), self.speed_m_s * math.sin(self.yaw_rad)


@dataclass(frozen=True)
class NodeConfig:
    """Everything fixed about one onboard node."""

    vessel: int   # index in the fleet (system id - 1); the slot comes from the announcement
    limits: VesselLimits = field(default_factory=VesselLimits)
    leader: LeaderParams = field(default_factory=LeaderParams)
    tracking: TrackingParams = field(default_factory=TrackingParams)
    node: NodeParams = field(default_factory=NodeParams)
    safety: SafetyParams = field(default_factory=SafetyParams)
    drift: DriftParams = field(default_factory=DriftParams)
    fix_filter: FixFilterParams = field(default_factory=FixFilterParams)
    geofence: tuple[tuple[float, float], ...] | None = None   # polygon, fleet frame (m); None = no fence


@dataclass(frozen=True)
class NodeState:
    """What the node carries from tick to tick."""

    leader: LeaderState | None = None
    tracking: TrackingState = TrackingState()
    target_xy: tuple[float, float] | None = None   # last structure point (for status)
    drift: DriftState = ZERO_DRIFT                  # estimated drift of current and wind (fleet frame)
    fix_filter: FixFilterState | None = None         # the filtered own fix


@dataclass(frozen=True)
class NodeOutput:
    """Command for the autopilot, state to publish, and whether we are actively steering."""

    command: TrackCommand
    state_msg: VesselState
    active: bool


def advance_frame(frame: StructureFrame, dt_s: float) -> StructureFrame:
    """Extrapolate the structure frame by dt (the broadcast's age) at constant rates."""
    if dt_s <= 0.0:
        return frame
    h = 0.5 * dt_s * dt_s
    return StructureFrame(
        x_m=frame.x_m + frame.vx_m_s * dt_s + frame.ax_m_s2 * h,
        y_m=frame.y_m + frame.vy_m_s * dt_s + frame.ay_m_s2 * h,
        vx_m_s=frame.vx_m_s + frame.ax_m_s2 * dt_s,
        vy_m_s=frame.vy_m_s + frame.ay_m_s2 * dt_s,
        ax_m_s2=frame.ax_m_s2, ay_m_s2=frame.ay_m_s2,
        heading_rad=frame.heading_rad + frame.heading_rate_rad_s * dt_s + frame.heading_accel_rad_s2 * h,
        heading_rate_rad_s=frame.heading_rate_rad_s + frame.heading_accel_rad_s2 * dt_s,
        heading_accel_rad_s2=frame.heading_accel_rad_s2,
        scale=frame.scale + frame.scale_rate_1_s * dt_s,
        scale_rate_1_s=frame.scale_rate_1_s,
        scale_accel_1_s2=frame.scale_accel_1_s2,
    )


def _published_drift(drift: DriftState, cfg: NodeConfig) -> tuple[float, float]:
    """The drift estimate the tracker uses (with a ground-speed autopilot: integral plus observer)."""
    return drift.total if cfg.tracking.speed_reference == "ground" else (drift.x_m_s, drift.y_m_s)


def _frame_finite(f: StructureFrame) -> bool:
    return finite(f.x_m, f.y_m, f.vx_m_s, f.vy_m_s, f.ax_m_s2, f.ay_m_s2, f.heading_rad,
                  f.heading_rate_rad_s, f.heading_accel_rad_s2, f.scale, f.scale_rate_1_s,
                  f.scale_accel_1_s2) and f.scale > 0.0


def node_step(state: NodeState, cfg: NodeConfig, now_s: float, dt_s: float,
              fix: HullFix | None,
              broadcast: StructureBroadcast | None, broadcast_rx_s: float,
              formations: Mapping[int, ShapeAnnouncement],
              neighbours: Sequence[VesselState], neighbours_rx_s: Sequence[float],
              override: bool = False) -> tuple[NodeState, NodeOutput]:
    """Advance the node by one tick of dt at local time now_s.

    override: an operator has taken the vehicle (onboard.modes): the node does
    not steer (zero command, leader on the hull, so a hand-back rejoins without
    a jump) and reports the OVERRIDE health bit; its hull is still published.

    formations: the shape announcements this vessel knows, by version.
    neighbours / neighbours_rx_s: the latest state of each other vessel and the
    local time it arrived (this vessel's own state is skipped if present).
    """
    health = int(Health.OVERRIDE) if override else 0
    fix_ok = (fix is not None and finite(fix.x_m, fix.y_m, fix.yaw_rad, fix.speed_m_s, fix.time_s)
              and now_s - fix.time_s <= cfg.node.fix_timeout_s)
    if not fix_ok:
        health |= Health.NO_FIX
    bc_ok = broadcast is not None and now_s - broadcast_rx_s <= cfg.node.broadcast_timeout_s
    if not bc_ok:
        health |= Health.NO_BROADCAST
    elif not _frame_finite(broadcast.frame):  # type: ignore[union-attr]
        bc_ok = False
        health |= Health.BAD_INPUT
    ann = formations.get(broadcast.shape_version) if bc_ok and broadcast is not None else None
    slot = ann.slot_of(cfg.vessel) if ann is not None else None
    shape = ann.shape if ann is not None else None
    if bc_ok and (shape is None or slot is None or not 0 <= slot < len(shape.slots)):
        health |= Health.NO_SHAPE
        shape = None
    slot_i = -1 if slot is None else slot
    mission = broadcast.mission if bc_ok and broadcast is not None else MissionState.IDLE
    version = broadcast.shape_version if broadcast is not None else -1

    if fix is None or not fix_ok:
        # nothing to steer by: stop commanding, forget the leader (re-seed later)
        msg = VesselState(now_s, cfg.vessel, slot_i, math.nan, math.nan, 0.0, 0.0, math.nan, math.nan,
                          math.nan, 0.0, int(health), version)
        # the drift estimate is reset too: it was learnt against a fix we no longer have
        return NodeState(None, TrackingState(0.0, -1), None), NodeOutput(ZERO_COMMAND, msg, False)

    hvx, hvy = fix.ground_velocity()
    if not finite(hvx, hvy):
        hvx, hvy = 0.0, 0.0
        health |= Health.BAD_INPUT
    ff: FixFilterState | None = None
    if cfg.fix_filter.enabled:
        ff = filter_step(state.fix_filter, fix.time_s, fix.x_m, fix.y_m, hvx, hvy, cfg.fix_filter)
        hx, hy, hvx, hvy = estimate_at(ff, now_s)
    else:
        hx, hy = fix.x_m, fix.y_m
    if cfg.geofence is not None and not inside_polygon(hx, hy, cfg.geofence):
        health |= Health.OUTSIDE_FENCE
    active = (bc_ok and shape is not None and mission == MissionState.RUNNING
              and not health & (Health.OUTSIDE_FENCE | Health.OVERRIDE))
    if not active or broadcast is None or shape is None:
        leader = LeaderState(hx, hy, hvx, hvy)
        pdx, pdy = _published_drift(state.drift, cfg)
        msg = VesselState(now_s, cfg.vessel, slot_i, hx, hy, hvx, hvy, hx, hy, fix.yaw_rad, fix.speed_m_s,
                          int(health), version, hull_vx_m_s=hvx, hull_vy_m_s=hvy,
                          drift_x_m_s=pdx, drift_y_m_s=pdy)
        # the water did not change: keep the drift estimate for the resume
        return (NodeState(leader, TrackingState(0.0, int(mission)), None, state.drift, ff),
                NodeOutput(ZERO_COMMAND, msg, False))

    frame = advance_frame(broadcast.frame, now_s - broadcast_rx_s)
    target = slot_target(frame, shape.slots[slot_i])
    leader = state.leader if state.leader is not None else LeaderState(hx, hy, hvx, hvy)
    r0_eff = cfg.leader.r0_m * frame.scale
    # farther neighbours cannot act this tick
    reach = max(r0_eff + cfg.leader.leash_m + 1.0, cfg.safety.range_m if cfg.safety.enabled else 0.0)
    n_leaders: list[tuple[float, float]] = []
    n_hulls: list[tuple[float, float]] = []
    n_motion: list[tuple[float, float, float, float]] = []
    stale_s = cfg.node.neighbour_stale_s
    isfinite = math.isfinite
    max_growth = cfg.node.neighbour_max_growth_m
    for nb, rx in zip(neighbours, neighbours_rx_s, strict=True):
        # far away (even grown to its largest, NaN compares False): nothing to do this tick
        if not (abs(nb.hull_x_m - hx) <= reach + max_growth and abs(nb.hull_y_m - hy) <= reach + max_growth):
            continue
        if nb.vessel == cfg.vessel or not (isfinite(nb.hull_x_m) and isfinite(nb.hull_y_m)):
            continue
        age = max(0.0, now_s - rx)
        if isfinite(nb.hull_vx_m_s) and isfinite(nb.hull_vy_m_s):
            # its ground velocity: where it goes, which under a current is not where it points
            nvx, nvy = nb.hull_vx_m_s, nb.hull_vy_m_s
        else:
            moving = isfinite(nb.yaw_rad) and isfinite(nb.speed_m_s)
            nvx = nb.speed_m_s * math.cos(nb.yaw_rad) if moving else 0.0
            nvy = nb.speed_m_s * math.sin(nb.yaw_rad) if moving else 0.0
        if age <= stale_s:
            # fresh: where it is now, at the velocity it reported
            nx, ny = nb.hull_x_m + nvx * age, nb.hull_y_m + nvy * age
            growth = 0.0
        else:
            # stale: its last known position, grown with time (it may have moved anywhere near)
            nx, ny, nvx, nvy = nb.hull_x_m, nb.hull_y_m, 0.0, 0.0
            growth = min(cfg.node.neighbour_growth_m_s * (age - stale_s), cfg.node.neighbour_max_growth_m)
        if abs(nx - hx) > reach + growth or abs(ny - hy) > reach + growth:
            continue
        if growth > 0.0:
            # a grown obstacle acts as a point that much nearer to us
            dx, dy = hx - nx, hy - ny
            d = math.hypot(dx, dy)
            if d > 1e-9:
                # keep a sliver of distance so the direction (toward or away) stays defined
                k = min(growth, d - _MIN_SOURCE_DISTANCE_M) / d if d > _MIN_SOURCE_DISTANCE_M else 0.0
                nx, ny = nx + dx * k, ny + dy * k
        elif isfinite(nb.leader_x_m) and isfinite(nb.leader_y_m) and isfinite(nb.leader_vx_m_s) \
                and isfinite(nb.leader_vy_m_s):
            n_leaders.append((nb.leader_x_m + nb.leader_vx_m_s * age, nb.leader_y_m + nb.leader_vy_m_s * age))
        n_hulls.append((nx, ny))
        n_motion.append((nx, ny, nvx, nvy))
    now = leader  # the leader at now_s
    leader = leader_step(leader, target, n_leaders, (hx, hy), (hvx, hvy), n_hulls, r0_eff, cfg.leader, dt_s)
    speed = math.hypot(leader.vx_m_s, leader.vy_m_s)
    heading = math.atan2(leader.vy_m_s, leader.vx_m_s) if speed > 0.05 else frame.heading_rad
    # track where the leader is now (the hull's pose is of now), moving as it will over this tick
    tt = TrackTarget(now.x_m, now.y_m, leader.vx_m_s, leader.vy_m_s, leader.ax_m_s2, leader.ay_m_s2, heading,
                     math.hypot(target.vx_m_s, target.vy_m_s))
    drift = state.drift if cfg.drift.enabled else ZERO_DRIFT
    ground = cfg.tracking.speed_reference == "ground"
    if ground:
        # the autopilot cancels the along-heading drift: observe the rest across the heading
        drift = lateral_update(drift, fix.yaw_rad, hvx, hvy, cfg.drift, dt_s)
    drift_x, drift_y = _published_drift(drift, cfg)
    tstate, cmd = track(state.tracking, hx, hy, fix.yaw_rad, tt, int(mission), cfg.limits, cfg.tracking, dt_s,
                        drift_x, drift_y)
    safe_speed = limit_speed(cmd.speed_m_s, hx, hy, fix.yaw_rad, n_motion, cfg.safety)
    if safe_speed != cmd.speed_m_s:
        cmd = TrackCommand(safe_speed, cmd.yaw_rate_rad_s, cmd.saturated)
    if cmd.saturated:
        health |= Health.SATURATED
    drift = drift_update(drift, now.x_m - hx, now.y_m - hy, speed, math.hypot(leader.ax_m_s2, leader.ay_m_s2),
                         cmd.saturated, cfg.drift, dt_s)
    msg = VesselState(now_s, cfg.vessel, slot_i, now.x_m, now.y_m, leader.vx_m_s, leader.vy_m_s,
                      hx, hy, fix.yaw_rad, fix.speed_m_s, int(health), version,
                      target.x_m, target.y_m, cmd.speed_m_s, cmd.yaw_rate_rad_s, hvx, hvy,
                      *_published_drift(drift, cfg))
    return NodeState(leader, tstate, (target.x_m, target.y_m), drift, ff), NodeOutput(cmd, msg, True)
