"""The ground-station process (`usv-gs run`): the mission over the fleet link.

This is the shell around the pure mission step (groundstation/mission.py), which
decides the phases (wait for every vessel, assign the slots, run, hold, end or
abort), the schedule and the operator's commands.  Each tick: receive, turn what
was heard into a FleetView and the operator's USV_COMMANDs into OperatorCommands,
call the step, perform its actions (broadcast, announce, reply, forward a release,
checkpoint, log).  On a point-to-point fleet link (udpin) vessel states are
forwarded to the other vessels (MAVLink routing: a broadcast message goes out on
every link but the one it came in on); on a shared medium (a radio: ``fleet.shared``)
each packet is sent once and nothing is forwarded, the vessels hear each other.
Every message sent and received is recorded to a .tlog.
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
from typing import Any
from collections.abc import Callable

from groundstation.mission import (ANNOUNCE_PERIOD_S, Action, Announce, Broadcast, FleetView, ForwardRelease, Log,
                                   Mission,
                                   MissionConfig, OperatorCommand, Reply, SaveCheckpoint, Scheduled,
                                   ack_after_shape_ack, ack_after_state, announce_now, mission_init,
                                   mission_step)
from groundstation.scenario import Scenario
from groundstation.station import GsState, current, gs_init, gs_resume
from groundstation.config import GsConfig
from groundstation.airtime_report import AirtimeReport
from groundstation.gcs_link import GcsLink
from usv_common.clock import Clock
from usv_common.geo import Origin
from usv_common.mavlink.codec import FleetCodec, decode_state, pack_with_seq
from usv_common.mavlink.fleet_link import Addr, FleetSocket
from usv_common.mavlink.ids import COMPANION_COMPONENT, GS_COMPONENT, GS_SYSID, VEHICLE_TO_GCS, UsvCommand
from usv_common.mavlink.tlog import TlogWriter
from usv_common.messages import Health, VesselState
from usv_common.ratelimit import RateLimitedLog
from usv_common.scheduler import RateLoop

log = logging.getLogger(__name__)

LINK_LOST_S = 3.0
STATUS_PERIOD_S = 1.0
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
    unknown: dict[str, int] = field(default_factory=dict)            # fleet messages of no handler's type


class GroundStation:
    """The ground station's loop around the pure mission step: I/O and time only."""

    def __init__(self, sc: Scenario, fleet: FleetSocket, clock: Clock, origin: Origin,
                 tlog: TlogWriter | None = None, wait_timeout_s: float = 60.0,
                 status: Callable[[str], None] | None = None, checkpoint: Path | None = None,
                 resume: bool = False, control: FleetSocket | None = None,
                 gcs: GcsLink | FleetSocket | None = None, link_capacity: str | None = None) -> None:
        self.sc = sc
        cfg = sc.gs_config()
        self.fleet = fleet
        self.clock = clock
        self.origin = origin
        self.tlog = tlog
        self.wait_timeout_s = wait_timeout_s
        self.status = status
        self.codec = FleetCodec(GS_SYSID, GS_COMPONENT)
        # versions start at a random point: a restarted ground station's cannot be taken for the old one's
        gs = gs_init(cfg, sc.shape, sc.scale, first_version=secrets.randbelow(60000))
        self.mission: Mission = mission_init(gs, cfg, sc.schedule)
        self.mission_cfg = MissionConfig(sc.vessels, sc.duration_s, wait_timeout_s, origin)
        self.vessels = {v: VesselLink(v) for v in range(sc.vessels)}
        self.loop = RateLoop(sc.params.formation.rate_hz, clock)
        self.counters = GsCounters()
        self._commands: list[OperatorCommand] = []
        self._warn = RateLimitedLog(log)
        self._next_status = -math.inf
        self._next_heartbeat = -math.inf
        self.checkpoint = checkpoint
        self.control = control
        # a bare socket gets the default admission rules (GCS endpoint, system ids 255/254)
        self.gcs: GcsLink | None = GcsLink(gcs) if isinstance(gcs, FleetSocket) else gcs
        self._requesters: dict[tuple[int, int], Any] = {}
        # airtime discipline: the scenario's params.link.capacity, or --link-capacity (None = today's rates)
        self.airtime = AirtimeReport.of(sc, fleet, len(self.vessels), link_capacity)
        self.mission_cfg = dataclasses.replace(self.mission_cfg,
                                               announce_period_s=self.airtime.announce_period_s(ANNOUNCE_PERIOD_S))
        # what each fleet message type means; any other type is counted and dropped
        self._handlers: dict[str, Callable[[Any, bytes, VesselLink, float], None]] = {
            "USV_STATE": self._on_state,
            "HEARTBEAT": self._on_heartbeat,
            "USV_SHAPE_ACK": self._on_shape_ack,
            "STATUSTEXT": lambda msg, raw, vl, now: None,   # for the GCS only (above)
        }
        self._performers: dict[type, Callable[[Any, float], None]] = {
            Broadcast: self._do_broadcast, Announce: self._do_announce, Reply: self._do_reply,
            ForwardRelease: self._do_release, SaveCheckpoint: self._do_checkpoint, Scheduled: self._do_scheduled,
            Log: self._do_log,
        }
        if resume:
            self._load_checkpoint()

    # ------------------------------------------------------------ the mission's state, as before
    @property
    def announce_period_s(self) -> float:
        """How often the origin and shape are repeated until acknowledged (slowed by the airtime allocation)."""
        return self.mission_cfg.announce_period_s

    @property
    def gs(self) -> GsState:
        return self.mission.gs

    @gs.setter
    def gs(self, gs: GsState) -> None:
        self.mission = dataclasses.replace(self.mission, gs=gs)

    @property
    def cfg(self) -> GsConfig:
        """The ground station's configuration in force (a GOTO replaces its path)."""
        return self.mission.cfg

    @property
    def phase(self) -> str:
        """The phase as the operator reads it (waiting, assigning, running, ending)."""
        return self.mission.phase.word

    @property
    def result(self) -> str:
        return self.mission.result

    @property
    def mission_t0(self) -> float | None:
        return self.mission.mission_t0_s

    @property
    def pending(self) -> list:
        return list(self.mission.pending)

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
            handler = self._handlers.get(kind)
            if handler is None:
                self.counters.unknown[kind] = self.counters.unknown.get(kind, 0) + 1
                continue
            try:
                handler(msg, raw, vl, now)
            except (ValueError, TypeError, AttributeError, OverflowError) as exc:
                # contained: one bad message must not stop the ground station's loop
                log.debug("%s handler failed: %r", kind, exc)
                self._reject(now, f"{kind}: handler error")

    def _on_state(self, msg: Any, raw: bytes, vl: VesselLink, now: float) -> None:
        src = vl.vessel
        vs = decode_state(msg, len(self.vessels))
        if vs is None or vs.vessel != src:
            self._reject(now, "USV_STATE: out of range or wrong vessel")
            return
        if vs.health & Health.OUTSIDE_FENCE and not (vl.state and vl.state.health & Health.OUTSIDE_FENCE):
            log.error("vessel %d is outside the geofence at (%.1f, %.1f): it holds", src, vs.hull_x_m,
                      vs.hull_y_m)
        vl.state = vs
        vl.state_raw = raw
        vl.state_rx_s = now
        version = self.gs.shape_version
        vl.acked_version, again = ack_after_state(vl.acked_version, vs.shape_version,
                                                  bool(vs.health & Health.NO_SHAPE), version)
        if again:
            # e.g. a restarted onboard process: announce again until it acknowledges
            log.info("vessel %d follows version %d, not %d: announcing again", src, vs.shape_version, version)
            self.mission = announce_now(self.mission)
        self._send_all_forward(raw, src)

    def _on_heartbeat(self, msg: Any, raw: bytes, vl: VesselLink, now: float) -> None:
        vl.mode = None if msg.custom_mode == 255 else int(msg.custom_mode)
        vl.armed = bool(msg.base_mode & 128)

    def _on_shape_ack(self, msg: Any, raw: bytes, vl: VesselLink, now: float) -> None:
        if msg.vessel == vl.vessel:
            vl.acked_version = ack_after_shape_ack(vl.acked_version, int(msg.version), self.gs.shape_version)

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

    # ------------------------------------------------------------ the mission step
    def fleet_view(self) -> FleetView:
        """What the mission step needs of what was heard: positions, acknowledgements, overrides."""
        def position(s: VesselState | None) -> tuple[float, float] | None:
            if s is None or not (math.isfinite(s.hull_x_m) and math.isfinite(s.hull_y_m)):
                return None
            return (s.hull_x_m, s.hull_y_m)
        vs = list(self.vessels.values())
        return FleetView(tuple(position(v.state) for v in vs), tuple(v.acked_version for v in vs),
                         tuple(v.state is not None and bool(v.state.health & Health.OVERRIDE) for v in vs))

    def all_acked(self) -> bool:
        return all(v.acked_version >= self.gs.shape_version for v in self.vessels.values())

    def tick(self, now: float) -> bool:
        """One tick; False once the mission is over and the end has been told."""
        self._receive(now)
        announce_period_s = self.airtime.tick(now, self.fleet, self.gcs, ANNOUNCE_PERIOD_S, self.codec)
        if announce_period_s != self.mission_cfg.announce_period_s:
            self.mission_cfg = dataclasses.replace(self.mission_cfg, announce_period_s=announce_period_s)
        if self.control is not None:
            for msg, addr in self.control.recv():
                if msg.get_type() == "USV_COMMAND":
                    self._commands.append(self._command_of(msg, addr))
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
        if now >= self._next_heartbeat:
            # the ground station's own heartbeat (MAV_TYPE_GCS), so vessels and tools see it alive
            self._next_heartbeat = now + 1.0
            self._send_all(self.codec.pack(self.codec.mod.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)))
        commands, self._commands = self._commands, []
        self.mission, actions = mission_step(self.mission, self.fleet_view(), commands, self.mission_cfg,
                                             self.loop.period_s, now)
        for act in actions:
            self._perform(act, now)
        if self.mission.over:
            return False
        if self.status is not None and now >= self._next_status:
            self._next_status = now + STATUS_PERIOD_S
            self.status(self.status_line(now))
        return True

    def _perform(self, act: Action, now: float) -> None:
        self._performers[type(act)](act, now)

    def _do_broadcast(self, act: Broadcast, now: float) -> None:
        if not self.airtime.broadcast_due(now, self.loop.period_s):
            return   # the airtime allocation cut the structure rate below the tick rate
        p = self.codec.pack(self.codec.structure(act.bc))
        self.counters.broadcasts += 1
        self.counters.broadcast_bytes += len(p)
        self._send_all(p)

    def _do_announce(self, act: Announce, now: float) -> None:
        packets = [self.codec.pack(self.codec.origin(self.origin.lat_deg, self.origin.lon_deg, self.origin.alt_m))]
        packets += [self.codec.pack(m) for m in self.codec.shape(act.ann)]
        for p in packets:
            self.counters.announce_bytes += len(p)
            self._send_all(p)

    def _do_reply(self, act: Reply, now: float) -> None:
        c = act.command
        text = act.text
        if act.status:
            rej = {k: n for k, n in self.link_rejections().items() if n}
            if rej:   # what the ports refused, for `usv-gs status`
                text += ", rejected " + " ".join(f"{k} {n}" for k, n in rej.items())
            if self.recording_failed:
                text += ", RECORDING FAILED"
            if self.airtime.brief():
                text += f", {self.airtime.brief()}"
        log.info("operator command %d %r: %s %s", c.command, c.text, "accepted" if act.ok else "refused", text)
        self._reply(c.seq, act.ok, text, c.reply_to, status=act.status, now=now)   # type: ignore[arg-type]

    def _do_release(self, act: ForwardRelease, now: float) -> None:
        """The release of an overridden vessel goes out on the signed fleet link; the vessel acts once."""
        msg = self.codec.mod.MAVLink_usv_command_message(0, int(UsvCommand.RELEASE), float(act.sysid), 0.0, 0, 0, b"")
        packet = self.codec.pack(msg)
        for _ in range(3):   # a lossy link: the vessel acts once, however many arrive
            self._send_all(packet)

    def _do_checkpoint(self, act: SaveCheckpoint, now: float) -> None:
        self._save_checkpoint(act.mission_time_s)

    def _do_scheduled(self, act: Scheduled, now: float) -> None:
        if act.refused:
            log.error("schedule at %.1f s refused: %s", act.mission_time_s, act.refused)
        else:
            log.info("schedule at %.1f s: %s", act.mission_time_s, act.item)

    def _do_log(self, act: Log, now: float) -> None:
        log.log(act.level, "%s", act.text)

    @staticmethod
    def _command_of(m: Any, addr: Addr) -> OperatorCommand:
        """A USV_COMMAND as the mission step takes it (text: ASCII, without its padding)."""
        text = m.text if isinstance(m.text, str) else bytes(m.text).decode("ascii", "replace")
        return OperatorCommand(int(m.seq), int(m.command), float(m.param1), float(m.param2), int(m.lat), int(m.lon),
                               text.rstrip("\x00"), addr)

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

    # ------------------------------------------------------------ operator replies
    def _reply(self, seq: int, ok: bool, text: str, addr: Addr, status: bool, now: float) -> None:
        assert self.control is not None
        mod = self.codec.mod
        packets = [self.codec.pack(mod.MAVLink_usv_command_ack_message(seq, 0 if ok else 1,
                                                                       text.encode("ascii", "replace")[:100]))]
        if status:
            mt = now - self.mission_t0 if self.mission_t0 is not None else 0.0
            goal = getattr(self.cfg.path, "goal_xy", None)
            gd = math.hypot(goal[0] - self.gs.ref.x_m, goal[1] - self.gs.ref.y_m) if goal else math.nan
            phase = self.mission.phase.wire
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
        gs = gs_resume(self.cfg, doc["shape"], float(doc["scale"]), float(doc["x_m"]), float(doc["y_m"]),
                       float(doc["heading_rad"]), int(doc["waypoint"]), float(doc["path_length_m"]), version)
        resume_mt = float(doc["mission_time_s"])
        left = int(doc["schedule_left"])
        pending = self.mission.pending
        self.mission = mission_init(gs, self.cfg, pending[len(pending) - left:] if left else (), resume_mt)
        log.warning("resuming the mission at t = %.1f s from (%.1f, %.1f)", resume_mt, doc["x_m"], doc["y_m"])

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
