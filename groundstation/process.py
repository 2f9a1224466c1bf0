"""The ground-station process (`usv-gs run`): the mission over the fleet link.

Phases: wait until every vessel of the mission is heard with a position;
announce the formation origin and shape until every vessel acknowledges;
start (the optimal slot assignment is announced and acknowledged first);
run the reference guidance / DWA at a fixed rate, broadcasting the virtual
structure each tick; end after the mission's duration (the vessels are told
DONE and hold).  On a point-to-point fleet link (udpin) vessel states are
forwarded to the other vessels (MAVLink routing: a broadcast message goes
out on every link but the one it came in on); on a shared medium (a radio:
``fleet.shared``) each packet is sent once and nothing is forwarded, the
vessels hear each other.  Every message sent and received is recorded to a .tlog.
"""
from __future__ import annotations

import dataclasses
import json
import logging
import math
import os
import secrets
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from groundstation.control import (CMD_ABORT, CMD_GOTO, CMD_GOTO_LATLON, CMD_HOLD, CMD_RELEASE, CMD_RESUME,
                                   CMD_SCALE, CMD_SHAPE, CMD_STATUS)
from groundstation.reference import GoalPath
from groundstation.scenario import Scenario
from groundstation.station import (GsState, current, frame_of, gs_init, gs_resume, gs_step, request_scale,
                                   request_shape, set_mission, start_mission)
from groundstation.gcs_link import GcsLink
from groundstation.airtime_report import AirtimeReport
from usv_common.clock import Clock
from usv_common.errors import FormationError, UsvError
from usv_common.geo import Origin
from usv_common.mavlink.codec import FleetCodec, decode_state, pack_with_seq
from usv_common.mavlink.fleet_link import Addr, FleetSocket
from usv_common.mavlink.ids import COMPANION_COMPONENT, GS_COMPONENT, GS_SYSID, VEHICLE_TO_GCS
from usv_common.mavlink.tlog import TlogWriter
from usv_common.messages import Health, MissionState, StructureBroadcast, VesselState
from usv_common.ratelimit import RateLimitedLog
from usv_common.scheduler import RateLoop

log = logging.getLogger(__name__)

ANNOUNCE_PERIOD_S = 0.5
LINK_LOST_S = 3.0
STATUS_PERIOD_S = 1.0
CHECKPOINT_PERIOD_S = 1.0
VERSION_MAX = 65535            # USV_SHAPE.version is a uint16
VERSION_RESUME_GAP = 64        # more than the shape changes between two checkpoints (1 s apart)
VERSION_HEADROOM = 4096        # shape changes a run may still make after its first version
MAX_REQUESTERS = 16            # GCS components whose requests the ground station speaks for on the fleet link


def starting_version(random_draw: int, checkpoint_version: int | None) -> int:
    """The formation version a ground station starts counting from.

    Fresh: a random draw, so a restarted ground station's versions cannot be
    taken for the old one's.  Resumed (--resume, with the checkpoint's version):
    a gap beyond it, so vessels still holding the old versions see new ones.
    Near the top of the uint16 range it starts low again; the vessels' assembler
    keeps the most recently completed versions, so they take those too.
    """
    if checkpoint_version is None:
        return random_draw
    v = checkpoint_version + VERSION_RESUME_GAP
    return v if v <= VERSION_MAX - VERSION_HEADROOM else random_draw % VERSION_RESUME_GAP


@dataclass
class VesselLink:
    """What the ground station knows of one vessel."""

    vessel: int
    addr: Addr | None = None
    last_rx_s: float = -math.inf
    state: VesselState | None = None
    state_raw: bytes = b""
    state_rx_s: float = -math.inf
    acked_version: int = -1
    lost: bool = False
    mode: int | None = None
    armed: bool = False


@dataclass
class GsCounters:
    broadcasts: int = 0
    broadcast_bytes: int = 0
    forwarded: int = 0
    forwarded_bytes: int = 0
    announce_bytes: int = 0
    rejected: dict[str, int] = field(default_factory=dict)
    control_rejected: dict[str, int] = field(default_factory=dict)   # control port: not a USV_COMMAND


class GroundStation:
    """The ground station's loop around the pure gs_step."""

    def __init__(self, sc: Scenario, fleet: FleetSocket, clock: Clock, origin: Origin,
                 tlog: TlogWriter | None = None, wait_timeout_s: float = 60.0,
                 status: Callable[[str], None] | None = None, checkpoint: Path | None = None,
                 resume: bool = False, control: FleetSocket | None = None,
                 gcs: GcsLink | FleetSocket | None = None, link_capacity: str | None = None) -> None:
        self.sc = sc
        self.cfg = sc.gs_config()
        self.fleet = fleet
        self.clock = clock
        self.origin = origin
        self.tlog = tlog
        self.wait_timeout_s = wait_timeout_s
        self.status = status
        self.codec = FleetCodec(GS_SYSID, GS_COMPONENT)
        # versions start at a random point: a restarted ground station's cannot be taken for the old one's
        self.gs: GsState = gs_init(self.cfg, sc.shape, sc.scale, first_version=secrets.randbelow(60000))
        self.vessels = {v: VesselLink(v) for v in range(sc.vessels)}
        self.loop = RateLoop(sc.params.formation.rate_hz, clock)
        self.counters = GsCounters()
        self.phase = "waiting"
        self.mission_t0: float | None = None
        self.pending = list(sc.schedule)
        self.result = ""
        self._warn = RateLimitedLog(log)
        self._next_announce = -math.inf
        self._next_status = -math.inf
        self._done_at: float | None = None
        self._t_start: float | None = None
        self._next_heartbeat = -math.inf
        self.checkpoint = checkpoint
        self.control = control
        # a bare socket gets the default admission rules (GCS endpoint, system ids 255/254)
        self.gcs: GcsLink | None = GcsLink(gcs) if isinstance(gcs, FleetSocket) else gcs
        self._requesters: dict[tuple[int, int], Any] = {}
        self._next_checkpoint = -math.inf
        self._resume_mt = 0.0
        # airtime discipline: the scenario's params.link.capacity, or --link-capacity (None = today's rates)
        self.airtime = AirtimeReport.of(sc, fleet, len(self.vessels), link_capacity)
        self.announce_period_s = self.airtime.announce_period_s(ANNOUNCE_PERIOD_S)
        if resume:
            self._load_checkpoint()

    # ------------------------------------------------------------ io
    def _record(self, packet: bytes) -> None:
        if self.tlog is not None:
            self.tlog.write(packet)

    def _send_all(self, packet: bytes, skip: int | None = None) -> None:
        self._record(packet)
        if self.fleet.shared:   # one packet on the air reaches every vessel
            self.fleet.send(packet)
            return
        for v in self.vessels.values():
            if v.addr is not None and v.vessel != skip:
                self.fleet.send(packet, v.addr)

    def _receive(self, now: float) -> None:
        for msg, addr in self.fleet.recv():
            raw = bytes(msg.get_msgbuf())
            self._record(raw)
            src = msg.get_srcSystem() - 1
            vl = self.vessels.get(src)
            if vl is None:
                # our own echo never gets here (the link drops it): on a shared medium this is another node
                # speaking as the ground station, which the vessels would hear; the operator must know
                self._reject(now, f"{msg.get_type()}: another node speaks as the ground station"
                             if msg.get_srcSystem() == GS_SYSID else f"{msg.get_type()}: unknown system id")
                continue
            if vl.addr != addr:
                if vl.addr is not None:
                    log.info("vessel %d now at %s (was %s)", src, addr, vl.addr)
                vl.addr = addr
            vl.last_rx_s = now
            if vl.lost:
                vl.lost = False
                log.warning("vessel %d found again", src)
            kind = msg.get_type()
            # the vessel's autopilot, as a GCS expects to see it; and what its companion says (a takeover)
            if self.gcs is not None and kind in VEHICLE_TO_GCS and (
                    msg.get_srcComponent() != COMPANION_COMPONENT or kind == "STATUSTEXT"):
                self.gcs.forward(msg, raw)
                if kind != "HEARTBEAT":
                    continue
            if self.gcs is not None and kind == "STATUSTEXT":
                self.gcs.forward_subset(msg)   # the onboard computer's own word for the operator (a takeover)
                continue
            if kind == "USV_STATE":
                vs = decode_state(msg, len(self.vessels))
                if vs is None or vs.vessel != src:
                    self._reject(now, "USV_STATE: out of range or wrong vessel")
                    continue
                if vs.health & Health.OUTSIDE_FENCE and not (vl.state and vl.state.health & Health.OUTSIDE_FENCE):
                    log.error("vessel %d is outside the geofence at (%.1f, %.1f): it holds", src, vs.hull_x_m,
                              vs.hull_y_m)
                vl.state = vs
                vl.state_raw = raw
                vl.state_rx_s = now
                if vs.shape_version != self.gs.shape_version or vs.health & Health.NO_SHAPE:
                    # e.g. a restarted onboard process: announce again until it acknowledges
                    if vl.acked_version >= self.gs.shape_version:
                        log.info("vessel %d follows version %d, not %d: announcing again", src,
                                 vs.shape_version, self.gs.shape_version)
                        self._next_announce = -math.inf
                    vl.acked_version = -1
                self._send_all_forward(raw, src)
            elif kind == "HEARTBEAT":
                vl.mode = None if msg.custom_mode == 255 else int(msg.custom_mode)
                vl.armed = bool(msg.base_mode & 128)
            elif kind == "USV_SHAPE_ACK":
                # only the version in force counts: versions are not ordered across restarts
                if msg.vessel == src and int(msg.version) == self.gs.shape_version:
                    vl.acked_version = int(msg.version)

    def _send_all_forward(self, raw: bytes, src: int) -> None:
        if self.fleet.shared:   # the other vessels heard it themselves
            return
        for v in self.vessels.values():
            if v.addr is not None and v.vessel != src:
                self.fleet.send(raw, v.addr)
                self.counters.forwarded += 1
                self.counters.forwarded_bytes += len(raw)

    def _reject(self, now: float, why: str) -> None:
        self.counters.rejected[why] = self.counters.rejected.get(why, 0) + 1
        self._warn.warn(now, "rejected", "rejected: %s", why)

    # ------------------------------------------------------------ phases
    def _positions(self) -> list[tuple[float, float]] | None:
        out = []
        for v in self.vessels.values():
            s = v.state
            if s is None or not (math.isfinite(s.hull_x_m) and math.isfinite(s.hull_y_m)):
                return None
            out.append((s.hull_x_m, s.hull_y_m))
        return out

    def _announce(self, now: float) -> None:
        if now < self._next_announce:
            return
        self._next_announce = now + self.announce_period_s
        version = self.gs.shape_version
        if all(v.acked_version >= version for v in self.vessels.values()):
            return
        packets = [self.codec.pack(self.codec.origin(self.origin.lat_deg, self.origin.lon_deg, self.origin.alt_m))]
        packets += [self.codec.pack(m) for m in self.codec.shape(current(self.gs))]
        for p in packets:
            self.counters.announce_bytes += len(p)
            self._send_all(p)

    def all_acked(self) -> bool:
        return all(v.acked_version >= self.gs.shape_version for v in self.vessels.values())

    def _broadcast(self, now: float, mission: MissionState | None = None) -> None:
        if not self.airtime.broadcast_due(now, self.loop.period_s):
            return   # the airtime allocation cut the structure rate below the tick rate
        bc = StructureBroadcast(now, mission if mission is not None else self.gs.mission, self.gs.shape_version,
                                frame_of(self.gs))
        p = self.codec.pack(self.codec.structure(bc))
        self.counters.broadcasts += 1
        self.counters.broadcast_bytes += len(p)
        self._send_all(p)

    def tick(self, now: float) -> bool:
        """One tick; False once the mission is over and the end has been told."""
        if self._t_start is None:
            self._t_start = now
        self._receive(now)
        self.announce_period_s = self.airtime.tick(now, self.fleet, self.gcs, ANNOUNCE_PERIOD_S, self.codec)
        if self.control is not None:
            for msg, addr in self.control.recv():
                if msg.get_type() == "USV_COMMAND":
                    self._on_command(msg, addr, now)
                else:
                    why = f"{msg.get_type()}: not an operator command"
                    self.counters.control_rejected[why] = self.counters.control_rejected.get(why, 0) + 1
                    self._warn.warn(now, "control", "control port: dropped %s from %s", why, addr)
        if self.gcs is not None:
            self._from_gcs(now)
        for v in self.vessels.values():
            if not v.lost and v.addr is not None and now - v.last_rx_s > LINK_LOST_S:
                v.lost = True
                log.warning("vessel %d lost (nothing heard for %.1f s)", v.vessel, now - v.last_rx_s)
        self._announce(now)
        if now >= self._next_heartbeat:
            # the ground station's own heartbeat (MAV_TYPE_GCS), so vessels and tools see it alive
            self._next_heartbeat = now + 1.0
            self._send_all(self.codec.pack(self.codec.mod.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)))
        dt = self.loop.period_s
        if self.phase == "waiting":
            if self._positions() is not None and self.all_acked():
                pos = self._positions()
                self.gs = start_mission(self.gs, self.cfg, pos)
                self.gs = set_mission(self.gs, MissionState.IDLE)   # running once the assignment is acked
                self.phase = "assigning"
                self._next_announce = -math.inf
                log.info("all %d vessels ready: announcing the slot assignment %s", len(self.vessels),
                         current(self.gs).assignment)
            elif now - self._t_start > self.wait_timeout_s:
                missing = [v.vessel for v in self.vessels.values() if v.state is None or v.acked_version < 0]
                self.result = f"vessels {missing} not ready within {self.wait_timeout_s:.0f} s"
                log.error(self.result)
                return False
            self._broadcast(now, MissionState.IDLE)
        elif self.phase == "assigning":
            if self.all_acked():
                self.gs = set_mission(self.gs, MissionState.RUNNING)
                self.mission_t0 = now - self._resume_mt
                self.phase = "running"
                log.info("mission started")
            self._broadcast(now, MissionState.IDLE if self.phase != "running" else None)
        elif self.phase == "running" and self.gs.mission == MissionState.ABORTED:
            self._broadcast(now)
            if self._done_at is not None and now - self._done_at > 2.0:
                return False
        elif self.phase == "running":
            assert self.mission_t0 is not None
            mt = now - self.mission_t0
            self._apply_schedule(mt)
            version = self.gs.shape_version
            self.gs, _bc, _ann = gs_step(self.gs, self.cfg, dt)
            if self.gs.shape_version != version:
                self._next_announce = -math.inf     # the formation reshaped itself (formation.adapt)
            self._broadcast(now)
            if now >= self._next_checkpoint:
                self._next_checkpoint = now + CHECKPOINT_PERIOD_S
                self._save_checkpoint(mt)
            if mt >= self.sc.duration_s:
                self.gs = set_mission(self.gs, MissionState.DONE)
                self.phase = "ending"
                self._done_at = now
                self.result = "completed"
                log.info("mission complete after %.1f s", mt)
        elif self.phase == "ending":
            self._broadcast(now)
            if self._done_at is not None and now - self._done_at > 2.0:
                return False
        if self.status is not None and now >= self._next_status:
            self._next_status = now + STATUS_PERIOD_S
            self.status(self.status_line(now))
        return True

    def _apply_schedule(self, mt: float) -> None:
        while self.pending and self.pending[0].t_s <= mt + 1e-9:
            item = self.pending.pop(0)
            try:
                if item.shape is not None:
                    self.gs = request_shape(self.gs, self.cfg, item.shape, self._positions())
                    self._next_announce = -math.inf
                else:
                    self.gs = request_scale(self.gs, self.cfg, float(item.scale))  # type: ignore[arg-type]
                log.info("schedule at %.1f s: %s", mt, item)
            except UsvError as exc:
                log.error("schedule at %.1f s refused: %s", mt, exc)

    def _from_gcs(self, now: float) -> None:
        """A ground control station's requests to one vessel go to that vessel only (MAVLink routing)."""
        assert self.gcs is not None
        # only the GCS endpoint's, from allowed system ids (and signed, with a GCS key): see gcs_link
        for msg in self.gcs.recv(now, (v + 1 for v in self.vessels)):
            vl = self.vessels[msg.target_system - 1]
            if vl.addr is None:
                continue
            try:
                # under the GCS's own ids and sequence (signed with the fleet key): the autopilot answers the
                # GCS, not the ground station or the onboard computer, and the GCS's losses stay countable
                if msg.get_srcSystem() > GS_SYSID:
                    packet = pack_with_seq(msg, self._requester(msg.get_srcSystem(), msg.get_srcComponent()),
                                           msg.get_seq())
                else:
                    # a GCS system id among the vessels' (--gcs-sysids): vessels take requests only from the
                    # ground station's id and above, so it speaks for that GCS under its own (answers go to it)
                    self._warn.warn(now, "gcs_sysid", "GCS system id %d is not above %d: its requests are "
                                    "relayed as the ground station's", msg.get_srcSystem(), GS_SYSID)
                    packet = self.codec.pack(msg)
            except (struct.error, ValueError, TypeError, OverflowError) as exc:
                log.debug("GCS %s cannot be packed: %r", msg.get_type(), exc)
                self._reject(now, f"{msg.get_type()} from the GCS: cannot be packed")
                continue
            self.fleet.send(packet, vl.addr)

    def _requester(self, sysid: int, compid: int) -> Any:
        """The MAVLink object that speaks for one GCS component on the fleet link (signed with the fleet key)."""
        mav = self._requesters.get((sysid, compid))
        if mav is None:
            if len(self._requesters) >= MAX_REQUESTERS:
                self._requesters.pop(next(iter(self._requesters)))
            mav = self.codec.mod.MAVLink(None, srcSystem=sysid, srcComponent=compid)
            if self.fleet.signed:
                self.fleet.sign_outgoing(mav)
            self._requesters[(sysid, compid)] = mav
        return mav

    # ------------------------------------------------------------ operator commands
    def _on_command(self, m: Any, addr: Addr, now: float) -> None:
        c = int(m.command)
        text = m.text if isinstance(m.text, str) else bytes(m.text).decode("ascii", "replace")
        text = text.rstrip("\x00")
        ok, answer = True, ""
        try:
            if c == CMD_STATUS:
                from groundstation.adapt import note
                adapted = note(self.gs.adapt, self.gs.adapt_configs)
                answer = f"{self.phase}, mission {self.gs.mission.name.lower()}" + (f"; {adapted}" if adapted else "")
                rej = {k: n for k, n in self.link_rejections().items() if n}
                if rej:   # what the ports refused, for `usv-gs status`
                    answer += ", rejected " + " ".join(f"{k} {n}" for k, n in rej.items())
                if self.recording_failed:
                    answer += ", RECORDING FAILED"
                if self.airtime.brief():
                    answer += f", {self.airtime.brief()}"
            elif self.phase not in ("running", "assigning", "waiting") or self.gs.mission == MissionState.ABORTED:
                ok, answer = False, f"the mission is {self.phase} ({self.gs.mission.name.lower()})"
            elif c == CMD_SHAPE:
                self.gs = request_shape(self.gs, self.cfg, text, self._positions())
                self._next_announce = -math.inf
                answer = f"shape {text} (version {self.gs.shape_version})"
            elif c == CMD_SCALE:
                self.gs = request_scale(self.gs, self.cfg, float(m.param1))
                answer = f"scale to {m.param1:g} at {self.cfg.formation.scale_rate_1_s:g}/s"
            elif c in (CMD_GOTO, CMD_GOTO_LATLON):
                if c == CMD_GOTO:
                    x, y = float(m.param1), float(m.param2)
                else:
                    x, y = self.origin.to_local(m.lat * 1e-7, m.lon * 1e-7)
                if not (math.isfinite(x) and math.isfinite(y)) or max(abs(x), abs(y)) > 1e5:
                    raise FormationError(f"goal ({x}, {y}) is not a place in the fleet frame")
                self._goto(x, y)
                answer = f"goto ({x:.1f}, {y:.1f}) m"
            elif c == CMD_HOLD:
                if self.gs.mission != MissionState.RUNNING:
                    raise FormationError(f"cannot hold: the mission is {self.gs.mission.name.lower()}")
                self.gs = set_mission(self.gs, MissionState.HOLD)
                answer = "holding: every vessel to zero speed and its failsafe mode (LOITER by default)"
            elif c == CMD_RESUME:
                if self.gs.mission != MissionState.HOLD:
                    raise FormationError(f"cannot resume: the mission is {self.gs.mission.name.lower()}")
                self.gs = set_mission(self.gs, MissionState.RUNNING)
                answer = "resumed"
            elif c == CMD_RELEASE:
                answer = self._release(m.param1)
            elif c == CMD_ABORT:
                self.gs = set_mission(self.gs, MissionState.ABORTED)
                self.result = "aborted"
                self._done_at = now
                self.phase = "running"
                answer = "aborted: every vessel to its failsafe mode (LOITER by default), for good"
            else:
                ok, answer = False, f"unknown command {c}"
        except (UsvError, ValueError) as exc:
            ok, answer = False, str(exc)
        log.info("operator command %d %r: %s %s", c, text, "accepted" if ok else "refused", answer)
        self._reply(m.seq, ok, answer, addr, status=(c == CMD_STATUS), now=now)

    def _reply(self, seq: int, ok: bool, text: str, addr: Addr, status: bool, now: float) -> None:
        assert self.control is not None
        mod = self.codec.mod
        packets = [self.codec.pack(mod.MAVLink_usv_command_ack_message(seq, 0 if ok else 1,
                                                                       text.encode("ascii", "replace")[:100]))]
        if status:
            mt = now - self.mission_t0 if self.mission_t0 is not None else 0.0
            goal = getattr(self.cfg.path, "goal_xy", None)
            gd = math.hypot(goal[0] - self.gs.ref.x_m, goal[1] - self.gs.ref.y_m) if goal else math.nan
            phase = {"waiting": 0, "assigning": 1, "running": 2, "ending": 3}.get(self.phase, 3)
            packets.append(self.codec.pack(mod.MAVLink_usv_mission_status_message(
                mt, gd, self.gs.scale, self.gs.shape_version, phase, int(self.gs.mission), len(self.vessels),
                self.gs.shape_name.encode("ascii", "replace")[:16])))
            for v in self.vessels.values():
                age = now - v.last_rx_s if math.isfinite(v.last_rx_s) else 1e9
                state_age = now - v.state_rx_s if math.isfinite(v.state_rx_s) else 1e9
                packets.append(self.codec.pack(mod.MAVLink_usv_vessel_link_message(
                    min(age, 1e9), min(state_age, 1e9), v.vessel, int(v.lost), 255 if v.mode is None else v.mode,
                    int(v.armed))))
                if v.state_raw:
                    packets.append(v.state_raw)
            packets += [self.codec.pack(x) for x in self.codec.shape(current(self.gs))]
            packets += [self.codec.pack(x) for x in self.airtime.status_messages(self.codec.mod, seq)]
        for p in packets:
            self.control.send(p, addr)

    def _release(self, sysid_value: float) -> str:
        """Hand an overridden vessel back to the formation (usv-gs release SYSID).

        Only a vessel whose last state says an operator took it; the release goes out
        on the signed fleet link, and the vessel re-seeds its leader on its hull.
        """
        sysid = int(sysid_value) if math.isfinite(sysid_value) else -1
        v = self.vessels.get(sysid - 1)
        if v is None:
            raise FormationError(f"no vessel with system id {sysid_value:g} in this mission (1..{len(self.vessels)})")
        if v.state is None or not v.state.health & Health.OVERRIDE:
            raise FormationError(f"vessel {sysid} is not under an operator's override: nothing to release")
        msg = self.codec.mod.MAVLink_usv_command_message(0, CMD_RELEASE, float(sysid), 0.0, 0, 0, b"")
        packet = self.codec.pack(msg)
        for _ in range(3):   # a lossy link: the vessel acts once, however many arrive
            self._send_all(packet)
        return f"vessel {sysid} released: it rejoins the formation from where it is"

    def _goto(self, x: float, y: float) -> None:
        """A new goal: the reference goes there with the DWA, from where it is."""
        from groundstation.goal_guidance import goal_init
        r = self.gs.ref
        path = GoalPath((r.x_m, r.y_m), r.heading_rad, (x, y))
        self.cfg = dataclasses.replace(self.cfg, path=path)
        shape = current(self.gs).shape
        g = goal_init(self.cfg, path, shape, self.gs.scale, (r.x_m, r.y_m), r.heading_rad)
        g = dataclasses.replace(g, speed_m_s=math.hypot(r.vx_m_s, r.vy_m_s), yaw_rate_rad_s=r.heading_rate_rad_s)
        self.gs = dataclasses.replace(self.gs, goal=g, status=g.status, reason=g.reason, reached_time_s=None,
                                      ref=dataclasses.replace(r, done=False))

    def _save_checkpoint(self, mt: float) -> None:
        """What a restarted ground station needs to resume (written atomically)."""
        if self.checkpoint is None:
            return
        r = self.gs.ref
        doc = {"mission_time_s": mt, "x_m": r.x_m, "y_m": r.y_m, "heading_rad": r.heading_rad,
               "waypoint": r.waypoint, "path_length_m": r.path_length_m, "shape": self.gs.shape_name,
               "scale": self.gs.scale_target, "schedule_left": len(self.pending),
               "shape_version": self.gs.shape_version}
        tmp = self.checkpoint.with_suffix(".tmp")
        try:
            tmp.write_text(json.dumps(doc))
            os.replace(tmp, self.checkpoint)
        except OSError as exc:   # disk full, read-only folder: the mission goes on, without a fresh checkpoint
            self._warn.warn(self.clock.now(), "checkpoint", "cannot write the checkpoint %s (%s): "
                            "--resume would restart from an older one", self.checkpoint, exc.strerror or exc)

    def _load_checkpoint(self) -> None:
        if self.checkpoint is None or not self.checkpoint.exists():
            log.info("no checkpoint to resume from: starting the mission afresh")
            return
        doc = json.loads(self.checkpoint.read_text())
        # at speedup 1 the vessels see no clock reset: the versions must go on from the old ones
        old = doc.get("shape_version")
        version = starting_version(self.gs.shape_version, int(old) if isinstance(old, int) else None)
        if not isinstance(old, int):
            log.warning("checkpoint without a formation version: vessels may ignore the new formation until "
                        "they see the ground station restart")
        self.gs = gs_resume(self.cfg, doc["shape"], float(doc["scale"]), float(doc["x_m"]), float(doc["y_m"]),
                            float(doc["heading_rad"]), int(doc["waypoint"]), float(doc["path_length_m"]),
                            version)
        self._resume_mt = float(doc["mission_time_s"])
        left = int(doc["schedule_left"])
        self.pending = self.pending[len(self.pending) - left:] if left else []
        log.warning("resuming the mission at t = %.1f s from (%.1f, %.1f)", self._resume_mt, doc["x_m"], doc["y_m"])

    @property
    def recording_failed(self) -> str | None:
        """Why the tlog stopped recording (the mission went on), or None."""
        return self.tlog.failed if self.tlog is not None else None

    def link_rejections(self) -> dict[str, int]:
        """What the ground station's ports refused: fleet, GCS (address, system id, signing) and control."""
        out = {"fleet": sum(self.counters.rejected.values()) + self.fleet.counters.rx_rejected_signing
               + self.fleet.counters.rx_bad}
        if self.gcs is not None:
            out["gcs"] = self.gcs.rejected_total
        if self.control is not None:
            out["control"] = sum(self.counters.control_rejected.values()) + self.control.counters.rx_bad
        return out

    def status_line(self, now: float) -> str:
        """A live status: a header line, then one line per vessel, then what the ports refused (if any)."""
        mt = now - self.mission_t0 if self.mission_t0 is not None else 0.0
        lines = [f"{self.phase} t={mt:6.1f}s mission {self.gs.mission.name.lower()} shape {self.gs.shape_name} "
                 f"scale {self.gs.scale:.2f} reference ({self.gs.ref.x_m:.1f}, {self.gs.ref.y_m:.1f})"
                 f"{' RECORDING FAILED' if self.recording_failed else ''}"]
        for v in self.vessels.values():
            s = v.state
            if s is None:
                lines.append(f"  vessel {v.vessel} (sysid {v.vessel + 1}): not heard")
                continue
            track = math.hypot(s.hull_x_m - s.target_x_m, s.hull_y_m - s.target_y_m)
            lines.append(f"  vessel {v.vessel} (sysid {v.vessel + 1}) slot {s.slot}: ({s.hull_x_m:7.1f}, "
                         f"{s.hull_y_m:7.1f}) m {s.speed_m_s:4.2f} m/s track {track:5.2f} m"
                         f"{' LOST' if v.lost else ''}{' OUTSIDE FENCE' if s.health & Health.OUTSIDE_FENCE else ''}")
        lines += self.airtime.status_lines()
        rej = self.link_rejections()
        if any(rej.values()):
            detail = f" ({', '.join(f'{k} {n}' for k, n in sorted(self.gcs.counters().items()))})" \
                if self.gcs is not None and self.gcs.rejected_total else ""
            lines.append("  rejected: " + ", ".join(f"{k} {n}" for k, n in rej.items()) + detail)
        return "\n".join(lines)

    def run(self, should_stop: Callable[[], bool] = lambda: False) -> str:
        while not should_stop():
            now = self.loop.wait()
            if not self.tick(now):
                break
        if self.tlog is not None:
            self.tlog.flush()
        return self.result
