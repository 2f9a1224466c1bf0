"""The lockstep fleet simulator: one clock, the real step functions, no sockets.

The ground station is the real mission step (groundstation/mission.py): before
t = 0 it goes through its waiting and assigning phases while the fleet stands
still (the vessels acknowledge each announcement at once; the ground station
hears the hulls where they start), so the mission starts at t = 0.  Then, each
tick of the onboard rate: (every ground-station period) the mission step applies
the schedule and steps the structure, producing the announcement (when due) and
the broadcast; each hull is observed; each onboard node steps with the broadcast,
the shapes and its neighbours' states from the previous tick; each hull steps
under its command.  Same scenario and seed give identical results.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from groundstation.mission import (Announce, Broadcast, FleetView, Mission, MissionConfig, Phase, Scheduled,
                                   ack_after_shape_ack, ack_after_state, announce_now, mission_init,
                                   mission_step)
from groundstation.scenario import Scenario
from groundstation.station import gs_init
from onboard.inbox import FleetInbox
from usv_common.mavlink.ids import COMPANION_COMPONENT, GS_COMPONENT, GS_SYSID
from onboard.node import HullFix, NodeState, advance_frame, node_step
from sim_vehicle import hull as hullsim
from sim_vehicle import plant, sensors, water
from usv_common.errors import UsvError
from usv_common.mavlink.codec import FleetCodec, decode_state
from usv_common.messages import Health, VesselState

START_TIMEOUT_S = 60.0   # the ground station's wait for the vessels (a lossless link: a few ticks)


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
    fix_xy: np.ndarray | None = None   # (T, N, 2) the position each node was given (receiver error included)
    # for the --record time series (None in records rebuilt from a tlog)
    hull_speed: np.ndarray | None = None     # (T, N) m/s
    leader_vel: np.ndarray | None = None     # (T, N, 2) m/s, north and east
    ref_yaw: np.ndarray | None = None        # (T,) rad, clockwise from north
    ref_speed: np.ndarray | None = None      # (T,) m/s
    gs_every: int = 1                        # node ticks per ground-station tick
    decisions: list | None = None            # the ground station's planner decisions [(t_s, text)]


def decisions_of(gs: object) -> list:
    """The ground station's planner decisions [(t_s, text)]: the navigator's and the formation's, in time order."""
    out = list(getattr(gs, "decisions", ()))
    goal = getattr(gs, "goal", None)
    if goal is not None:
        out += list(goal.nav.events)
    return sorted(out, key=lambda e: e[0])


def simulate(sc: Scenario, seed: int | None = None) -> RunRecord:
    """Run one scenario to its duration; return the record (metrics: analysis.metrics)."""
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
    hulls = [plant.initial(hp, x, y, yaw) for x, y, yaw in sc.start_poses(seed)]
    # The water is shared by the fleet; each receiver and compass has its own error stream.
    water_rng = water.water_rng(hp)
    water_state = water.water_init(hp, water_rng)
    sensor_rngs = [np.random.default_rng([seed, 0x5E45, i]) for i in range(n)]
    sensor_states = [sensors.sensors_init(hp, r) for r in sensor_rngs]
    ideal_sensors = hp.gnss == "ideal" and hp.compass == "ideal"
    mc = MissionConfig(n, sc.duration_s, START_TIMEOUT_S, sc.origin)
    mission: Mission = mission_init(gs_init(cfg, sc.shape, sc.scale), cfg, sc.schedule)
    nodes = [NodeState() for _ in range(n)]
    # the protocol: every message is encoded and decoded as on the link (each packet decoded once,
    # as a broadcast radio delivers the same bytes to every receiver)
    gs_codec = FleetCodec(GS_SYSID, GS_COMPONENT)
    mod = gs_codec.mod
    vessel_codecs = [FleetCodec(i + 1, COMPANION_COMPONENT, mod) for i in range(n)]
    inboxes = [FleetInbox(i, vessel_codecs[i]) for i in range(n)]
    gs_known: dict[int, VesselState] = {}
    acked = [-1] * n          # the formation version each vessel acknowledged, as the ground station keeps it
    state_every = max(1, int(round(p.node.rate_hz / p.link.state_rate_hz)))

    def deliver(packet: bytes, t_rx: float, skip: int | None = None) -> None:
        for m in gs_codec.parse(packet):
            for j in range(n):
                if j != skip:
                    inboxes[j].handle(m, t_rx)

    def announce(act: Announce, t_rx: float) -> None:
        o = sc.origin
        deliver(gs_codec.pack(gs_codec.origin(o.lat_deg, o.lon_deg, o.alt_m)), t_rx)
        for m in gs_codec.shape(act.ann):
            deliver(gs_codec.pack(m), t_rx)
        # the vessels' acknowledgements, back on a lossless link at once
        for i, box in enumerate(inboxes):
            for packet in box.outbox:
                for m in gs_codec.parse(packet):
                    if m.get_type() == "USV_SHAPE_ACK" and m.vessel == i:
                        acked[i] = ack_after_shape_ack(acked[i], int(m.version), mission.gs.shape_version)
            box.outbox.clear()

    def fleet_view(start: list[tuple[float, float]] | None = None) -> FleetView:
        # before the first USV_STATE (t = 0) the ground station hears the hulls where they start
        pos = start if start is not None else [(gs_known[i].hull_x_m, gs_known[i].hull_y_m) if i in gs_known
                                               else None for i in range(n)]
        over = [i in gs_known and bool(gs_known[i].health & Health.OVERRIDE) for i in range(n)]
        return FleetView(tuple(pos), tuple(acked), tuple(over))

    def perform(acts: list, t_rx: float) -> list[Scheduled]:
        done = []
        for a in acts:
            if isinstance(a, Announce):
                announce(a, t_rx)
            elif isinstance(a, Broadcast):
                deliver(gs_codec.pack(gs_codec.structure(a.bc)), t_rx)
            elif isinstance(a, Scheduled):
                done.append(a)
        return done

    T = steps + 1
    rec_t = np.zeros(T)
    hull_xy = np.zeros((T, n, 2))
    hull_yaw = np.zeros((T, n))
    hull_speed = np.zeros((T, n))
    leader_vel = np.zeros((T, n, 2))
    ref_yaw = np.zeros(T)
    ref_speed = np.zeros(T)
    leader_xy = np.zeros((T, n, 2))
    slot_xy = np.zeros((T, n, 2))
    ref_xy = np.zeros((T, 2))
    scale = np.zeros(T)
    version = np.zeros(T, dtype=int)
    cmd_rec = np.zeros((T, n, 2))
    fix_xy = np.zeros((T, n, 2))
    sat = np.zeros((T, n), dtype=bool)
    act = np.zeros((T, n), dtype=bool)
    changes: list[tuple[float, float]] = []
    errors: list[str] = []
    ramp_start: float | None = None

    # the start, while the fleet stands still at t = 0: the ground station's clock runs on (its broadcasts'
    # stamps must increase), so the fleet's t is the ground station's less the time the start took
    start = [(h.x_m, h.y_m) for h in hulls]
    gs_now = 0.0
    while mission.phase in (Phase.WAITING, Phase.ASSIGNING):
        mission, acts = mission_step(mission, fleet_view(start), (), mc, dt_gs, gs_now)
        perform(acts, 0.0)
        if mission.over:
            raise UsvError(f"{sc.name}: the lockstep mission did not start: {mission.result}")
        if mission.phase in (Phase.WAITING, Phase.ASSIGNING):
            gs_now += dt_gs
    gs_t0 = gs_now
    wall0 = time.perf_counter()
    for k in range(T):
        t = k * dt
        if k > 0 and k % gs_every == 0:
            before = mission.gs
            mission, acts = mission_step(mission, fleet_view(), (), mc, dt_gs, gs_t0 + t)
            gs = mission.gs
            target = before.scale_target   # the scale asked for before this step (the schedule's, if any)
            for a in perform(acts, t):
                if a.refused:
                    errors.append(f"t={t:.1f} s: {a.refused}")
                elif a.item.shape is not None:
                    changes.append((t, t))
                elif a.item.scale is not None:
                    ramp_start, target = t, float(a.item.scale)
            if ramp_start is not None and before.scale != target and gs.scale == gs.scale_target:
                changes.append((ramp_start, t))
                ramp_start = None
        publish = k % state_every == 0
        water_state, cur = water.current_at(water_state, hp, water_rng, t)
        for i in range(n):
            h = hulls[i]
            box = inboxes[i]
            mx, my, myaw = hullsim.observe(h, hp, rng)
            # ground velocity (GNSS) apart from heading (compass): under a current they differ
            vn, ve = plant.ground_velocity(h, cur, hp)
            if not ideal_sensors:
                sensor_states[i], (mx, my, myaw, vn, ve) = sensors.sense(
                    sensor_states[i], mx, my, myaw, vn, ve, hp, sensor_rngs[i], dt)
            fix = HullFix(t, mx, my, myaw, math.hypot(vn, ve), vn, ve)
            fix_xy[k, i] = (mx, my)
            states, rx = box.neighbour_lists()
            nodes[i], out = node_step(nodes[i], node_cfgs[i], t, dt, fix, box.broadcast, box.broadcast_rx_s,
                                      box.formations, states, rx)
            c = out.command
            cmd_rec[k, i] = (c.speed_m_s, c.yaw_rate_rad_s)
            sat[k, i] = c.saturated
            act[k, i] = out.active
            hull_xy[k, i] = (h.x_m, h.y_m)
            hull_yaw[k, i] = h.yaw_rad
            hull_speed[k, i] = h.speed_m_s
            sm = out.state_msg
            leader_xy[k, i] = (sm.leader_x_m, sm.leader_y_m)
            leader_vel[k, i] = (sm.leader_vx_m_s, sm.leader_vy_m_s)
            slot_xy[k, i] = (sm.target_x_m, sm.target_y_m) if out.active else (math.nan, math.nan)
            hulls[i] = plant.step(h, hullsim.HullCommand(c.speed_m_s, c.yaw_rate_rad_s), hp, dt, cur)
            if publish:
                packet = vessel_codecs[i].pack(vessel_codecs[i].state(sm))
                for m in gs_codec.parse(packet):
                    vs = decode_state(m, n)      # once: every receiver gets the same bytes
                    if vs is not None:
                        gs_known[i] = vs
                        acked[i], again = ack_after_state(acked[i], vs.shape_version,
                                                          bool(vs.health & Health.NO_SHAPE), mission.gs.shape_version)
                        if again:
                            mission = announce_now(mission)
                    src = m.get_srcSystem()
                    for j in range(n):
                        if j != i:
                            inboxes[j].accept_state(vs, src, t)
        box0 = inboxes[0]
        bcast = box0.broadcast
        assert bcast is not None
        frame = advance_frame(bcast.frame, t - box0.broadcast_rx_s)
        rec_t[k] = t
        ref_xy[k] = (frame.x_m, frame.y_m)
        ref_yaw[k] = frame.heading_rad
        ref_speed[k] = math.hypot(frame.vx_m_s, frame.vy_m_s)
        scale[k] = frame.scale
        version[k] = bcast.shape_version
    wall = time.perf_counter() - wall0
    if ramp_start is not None:
        changes.append((ramp_start, steps * dt))
    gs = mission.gs
    return RunRecord(sc, seed, rec_t, hull_xy, hull_yaw, leader_xy, slot_xy, ref_xy, scale, version,
                     dict(gs.formations), cmd_rec, sat, act, changes, gs.ref.path_length_m,
                     gs.status, gs.reason, gs.reached_time_s, wall, errors, fix_xy=fix_xy,
                     hull_speed=hull_speed, leader_vel=leader_vel, ref_yaw=ref_yaw, ref_speed=ref_speed,
                     gs_every=gs_every, decisions=decisions_of(gs))
