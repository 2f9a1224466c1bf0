"""The lockstep fleet simulator: one clock, the real step functions, no sockets.

Each tick of the onboard rate: (every ground-station period) the schedule is
applied and the ground station steps, producing the broadcast and the shape;
each hull is observed; each onboard node steps with the broadcast, the shapes
and its neighbours' states from the previous tick; each hull steps under its
command.  Same scenario and seed give identical results.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from groundstation.scenario import Scenario
from groundstation.station import frame_of, gs_init, gs_step, request_scale, request_shape, start_mission
from onboard.node import HullFix, NodeState, advance_frame, node_step
from sim_vehicle import hull as hullsim
from usv_common.errors import UsvError
from usv_common.messages import StructureBroadcast, VesselState
from usv_common.virtual_structure import slot_target


@dataclass
class RunRecord:
    """Time series of one run (arrays indexed [tick, vessel, ...]); fleet frame, SI."""

    scenario: Scenario
    seed: int
    t_s: np.ndarray            # (T,)
    hull_xy: np.ndarray        # (T, N, 2)
    hull_yaw: np.ndarray       # (T, N)
    leader_xy: np.ndarray      # (T, N, 2)
    slot_xy: np.ndarray        # (T, N, 2) structure points
    ref_xy: np.ndarray         # (T, 2)
    scale: np.ndarray          # (T,)
    shape_version: np.ndarray  # (T,) int
    formations: dict           # version -> ShapeAnnouncement (shape + assignment)
    cmd: np.ndarray            # (T, N, 2) speed, yaw rate
    saturated: np.ndarray      # (T, N) bool
    active: np.ndarray         # (T, N) bool
    changes: list              # [(t_start, t_end)] of shape/scale changes
    path_length_m: float
    status: str
    reason: str
    reached_time_s: float | None
    wall_time_s: float
    errors: list               # refusals from the schedule (text)


def simulate(sc: Scenario, seed: int | None = None) -> RunRecord:
    """Run one scenario to its duration; return the record (metrics: groundstation.metrics)."""
    seed = sc.seed if seed is None else seed
    p = sc.params
    rng = np.random.default_rng(seed + 1_000_003)  # sensor noise stream, separate from the start draw
    n = sc.vessels
    dt = 1.0 / p.node.rate_hz
    gs_every = max(1, int(round(p.node.rate_hz / p.formation.rate_hz)))
    dt_gs = dt * gs_every
    steps = int(round(sc.duration_s / dt))
    cfg = sc.gs_config()
    node_cfgs = [sc.node_config(i) for i in range(n)]
    hp = p.hull
    hulls = [hullsim.HullState(x, y, yaw) for x, y, yaw in sc.start_poses(seed)]
    gs = start_mission(gs_init(cfg, sc.shape, sc.scale), cfg, [(h.x_m, h.y_m) for h in hulls])
    nodes = [NodeState() for _ in range(n)]
    states: list[VesselState] = []
    rx: list[float] = []

    T = steps + 1
    rec_t = np.zeros(T)
    hull_xy = np.zeros((T, n, 2))
    hull_yaw = np.zeros((T, n))
    leader_xy = np.zeros((T, n, 2))
    slot_xy = np.zeros((T, n, 2))
    ref_xy = np.zeros((T, 2))
    scale = np.zeros(T)
    version = np.zeros(T, dtype=int)
    cmd_rec = np.zeros((T, n, 2))
    sat = np.zeros((T, n), dtype=bool)
    act = np.zeros((T, n), dtype=bool)
    changes: list[tuple[float, float]] = []
    errors: list[str] = []
    pending = list(sc.schedule)
    ramp_start: float | None = None

    bc = StructureBroadcast(0.0, gs.mission, gs.shape_version, frame_of(gs))
    bc_rx = 0.0
    wall0 = time.perf_counter()
    for k in range(T):
        t = k * dt
        if k > 0 and k % gs_every == 0:
            while pending and pending[0].t_s <= t + 1e-9:
                item = pending.pop(0)
                try:
                    if item.shape is not None:
                        gs = request_shape(gs, cfg, item.shape, [(s.hull_x_m, s.hull_y_m) for s in states])
                        changes.append((t, t))
                    else:
                        gs = request_scale(gs, cfg, float(item.scale))  # type: ignore[arg-type]
                        ramp_start = t
                except UsvError as exc:
                    errors.append(f"t={t:.1f} s: {exc}")
            was_ramping = gs.scale != gs.scale_target
            gs, bc, _ann = gs_step(gs, cfg, dt_gs)
            bc_rx = t
            if ramp_start is not None and was_ramping and gs.scale == gs.scale_target:
                changes.append((ramp_start, t))
                ramp_start = None
        formations = gs.formations
        ann = formations[bc.shape_version]
        frame = advance_frame(bc.frame, t - bc_rx)
        new_states: list[VesselState] = []
        for i in range(n):
            h = hulls[i]
            mx, my, myaw = hullsim.observe(h, hp, rng)
            fix = HullFix(t, mx, my, myaw, h.speed_m_s)
            nodes[i], out = node_step(nodes[i], node_cfgs[i], t, dt, fix, bc, bc_rx, formations, states, rx)
            new_states.append(out.state_msg)
            c = out.command
            cmd_rec[k, i] = (c.speed_m_s, c.yaw_rate_rad_s)
            sat[k, i] = c.saturated
            act[k, i] = out.active
            hull_xy[k, i] = (h.x_m, h.y_m)
            hull_yaw[k, i] = h.yaw_rad
            sm = out.state_msg
            leader_xy[k, i] = (sm.leader_x_m, sm.leader_y_m)
            st = slot_target(frame, ann.shape.slots[ann.assignment[i]])
            slot_xy[k, i] = (st.x_m, st.y_m)
            hulls[i] = hullsim.step(h, hullsim.HullCommand(c.speed_m_s, c.yaw_rate_rad_s), hp, dt)
        states = new_states
        rx = [t] * n
        rec_t[k] = t
        ref_xy[k] = (frame.x_m, frame.y_m)
        scale[k] = frame.scale
        version[k] = bc.shape_version
    wall = time.perf_counter() - wall0
    if ramp_start is not None:
        changes.append((ramp_start, steps * dt))
    return RunRecord(sc, seed, rec_t, hull_xy, hull_yaw, leader_xy, slot_xy, ref_xy, scale, version,
                     dict(gs.formations), cmd_rec, sat, act, changes, gs.ref.path_length_m,
                     gs.status, gs.reason, gs.reached_time_s, wall, errors)
