"""The onboard side of the fleet protocol: from MAVLink messages to node inputs.

A table of handlers, one per message type, each validating its message and
turning it into state the node reads (broadcast, formations, origin,
neighbours).  Rejections are counted per reason; unknown types are counted;
nothing raises.  Used by the onboard process and by the lockstep simulator,
so both run the same protocol code.
"""
from __future__ import annotations

import logging
import math
from collections import Counter
from typing import Any
from collections.abc import Callable

from usv_common.geo import Origin
from usv_common.mavlink.ids import GCS_TO_VEHICLE, GS_SYSID, UsvCommand, VEHICLE_TO_GCS, VEHICLE_TO_GCS_ALWAYS  # noqa: F401
from usv_common.mavlink.codec import FleetCodec, ShapeAssembler, decode_state, decode_structure
from usv_common.messages import ShapeAnnouncement, StructureBroadcast, VesselState
from usv_common.ratelimit import RateLimitedLog

log = logging.getLogger(__name__)

CMD_RELEASE = UsvCommand.RELEASE
RESTART_GAP_S = 5.0       # a broadcast this much older than the last means the ground station restarted


class FleetInbox:
    """What one vessel knows of the fleet; feed it every message from the fleet link."""

    def __init__(self, vessel: int, codec: FleetCodec, max_vessels: int = 254) -> None:
        self.vessel = vessel
        self.codec = codec
        self.max_vessels = max_vessels
        self.broadcast: StructureBroadcast | None = None
        self.broadcast_rx_s = -math.inf
        self.assembler = ShapeAssembler(max_vessels)
        self.origin: Origin | None = None
        self.neighbours: dict[int, tuple[VesselState, float]] = {}
        self.rejected: Counter[str] = Counter()
        self.unknown: Counter[str] = Counter()
        self.outbox: list[bytes] = []          # replies to send on the fleet link (acks)
        self._warn = RateLimitedLog(log)
        self._handlers: dict[str, Callable[[Any, float], None]] = {
            "USV_STRUCTURE": self._on_structure,
            "USV_SHAPE": self._on_shape,
            "GPS_GLOBAL_ORIGIN": self._on_origin,
            "USV_STATE": self._on_state,
            "HEARTBEAT": lambda m, t: None,
            "USV_SHAPE_ACK": lambda m, t: None,
            "USV_COMMAND": self._on_command,
        }
        # what a ground control station may ask of this vessel's autopilot (relayed by the ground station)
        for kind in GCS_TO_VEHICLE:
            self._handlers[kind] = self._on_for_vehicle
        self.to_vehicle: list[Any] = []
        self.release_requested = False   # the ground station handed an overridden vehicle back

    @property
    def formations(self) -> dict[int, ShapeAnnouncement]:
        return self.assembler.done

    def handle(self, msg: Any, now_s: float) -> None:
        """Take one decoded message (any exception in a handler is contained and counted)."""
        kind = msg.get_type()
        handler = self._handlers.get(kind)
        if handler is None:
            self.unknown[kind] += 1
            return
        try:
            handler(msg, now_s)
        except Exception as exc:  # contained: one bad message must not stop the vessel's loop
            self.rejected[f"{kind}: handler error"] += 1
            log.debug("handler %s failed: %r", kind, exc)

    def neighbour_lists(self) -> tuple[list[VesselState], list[float]]:
        states = [s for s, _ in self.neighbours.values()]
        rx = [t for _, t in self.neighbours.values()]
        return states, rx

    # ------------------------------------------------------------ handlers
    def _from_gs(self, msg: Any) -> bool:
        return bool(msg.get_srcSystem() == GS_SYSID)

    def _on_structure(self, msg: Any, now_s: float) -> None:
        if not self._from_gs(msg):
            self.rejected["USV_STRUCTURE: not from the ground station"] += 1
            return
        bc = decode_structure(msg)
        if bc is None:
            self.rejected["USV_STRUCTURE: field non-finite or out of range"] += 1
            return
        last = self.broadcast
        if last is not None and bc.time_s <= last.time_s:
            if last.time_s - bc.time_s < RESTART_GAP_S:
                self.rejected["USV_STRUCTURE: stale or repeated timestamp"] += 1
                return
            # the ground station restarted: its formation versions are new
            log.warning("ground station restarted (its clock went back %.1f s)", last.time_s - bc.time_s)
            self.assembler.done.clear()
        self.broadcast = bc
        self.broadcast_rx_s = now_s

    def _on_shape(self, msg: Any, now_s: float) -> None:
        if not self._from_gs(msg):
            self.rejected["USV_SHAPE: not from the ground station"] += 1
            return
        before = self.assembler.rejected
        ann = self.assembler.add(msg)
        if self.assembler.rejected != before:
            self.rejected["USV_SHAPE: malformed chunk"] += 1
            return
        if msg.version in self.assembler.done and self.origin is not None:
            # complete (now or before): acknowledge, again if the ground station repeats
            self.outbox.append(self.codec.pack(self.codec.shape_ack(msg.version, self.vessel)))
        if ann is not None:
            log.info("formation version %d: shape %s, slot %s", ann.version, ann.shape.name, ann.slot_of(self.vessel))

    def _on_origin(self, msg: Any, now_s: float) -> None:
        if not self._from_gs(msg):
            self.rejected["GPS_GLOBAL_ORIGIN: not from the ground station"] += 1
            return
        lat, lon = msg.latitude * 1e-7, msg.longitude * 1e-7
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            self.rejected["GPS_GLOBAL_ORIGIN: out of range"] += 1
            return
        origin = Origin(lat, lon, msg.altitude * 1e-3)
        if self.origin is not None and origin != self.origin:
            self._warn.warn(now_s, "origin", "formation origin changed to %.7f, %.7f", lat, lon)
        self.origin = origin

    def _on_command(self, msg: Any, now_s: float) -> None:
        """The ground station's release of an overridden vessel (usv-gs release); nothing else is taken."""
        if not self._from_gs(msg):
            self.rejected["USV_COMMAND: not from the ground station"] += 1
            return
        if int(msg.command) != CMD_RELEASE:
            self.rejected["USV_COMMAND: not for a vessel"] += 1
            return
        if msg.param1 == float(self.vessel + 1):
            self.release_requested = True

    def _on_for_vehicle(self, msg: Any, now_s: float) -> None:
        # relayed by the ground station under the requester's own ids (an operator's tool, above the
        # ground station's system id), so the autopilot's answer is addressed to whoever asked
        if msg.get_srcSystem() < GS_SYSID:
            self.rejected[f"{msg.get_type()}: not from the ground station"] += 1
            return
        if getattr(msg, "target_system", None) != self.vessel + 1:
            return   # for another vessel
        if len(self.to_vehicle) < 64:
            self.to_vehicle.append(msg)

    def _on_state(self, msg: Any, now_s: float) -> None:
        self.accept_state(decode_state(msg, self.max_vessels), msg.get_srcSystem(), now_s)

    def accept_state(self, vs: VesselState | None, src_system: int, now_s: float) -> None:
        """A decoded USV_STATE (None if it failed validation) from src_system.

        A broadcast medium delivers the same packet to every vessel: a simulator decodes it
        once and hands the result to each inbox here.
        """
        if vs is None:
            self.rejected["USV_STATE: field out of range"] += 1
            return
        if src_system != vs.vessel + 1:
            self.rejected["USV_STATE: system id does not match the vessel"] += 1
            return
        if vs.vessel == self.vessel:
            return
        prev = self.neighbours.get(vs.vessel)
        if prev is not None and vs.time_s <= prev[0].time_s and prev[0].time_s - vs.time_s < RESTART_GAP_S:
            self.rejected["USV_STATE: stale or repeated timestamp"] += 1
            return
        self.neighbours[vs.vessel] = (vs, now_s)
