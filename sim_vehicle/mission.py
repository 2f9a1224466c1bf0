"""A small AUTO mission over the MAVLink mission protocol, as ArduPilot Rover keeps one.

Protocol (mission_type 0 only; fence and rally are answered UNSUPPORTED):

* download: MISSION_REQUEST_LIST -> MISSION_COUNT (items + 1: item 0 is home, as
  ArduPilot), then MISSION_REQUEST_INT / MISSION_REQUEST (seq) -> MISSION_ITEM_INT /
  MISSION_ITEM;
* upload: MISSION_COUNT (n) -> the vehicle asks MISSION_REQUEST_INT 0 .. n-1 in
  turn, each MISSION_ITEM_INT / MISSION_ITEM answered by the next request, the last
  by MISSION_ACK ACCEPTED; an item out of sequence is asked for again; an item
  that is not NAV_WAYPOINT in a global frame ends the upload with MISSION_ACK
  UNSUPPORTED (the old mission is kept); MISSION_CLEAR_ALL empties it;
* MISSION_SET_CURRENT chooses the item AUTO drives to next.

:class:`Mission` holds the items and the upload in progress and returns the
replies; it has no sockets and no clock (:mod:`sim_vehicle.mission_protocol` puts it
behind the link).  Positions are kept as MAVLink gives them (degE7) and turned into
the local frame by the server.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

NAV_WAYPOINT = mavlink2.MAV_CMD_NAV_WAYPOINT
_GLOBAL_FRAMES = frozenset({mavlink2.MAV_FRAME_GLOBAL, mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                            mavlink2.MAV_FRAME_GLOBAL_INT, mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT})
MAX_ITEMS = 700                       # ArduPilot's mission storage on a small board holds about this many


@dataclass(frozen=True)
class Waypoint:
    """One mission item: latitude and longitude (degE7), altitude (m, unused by a boat)."""

    lat_e7: int
    lon_e7: int
    alt_m: float = 0.0


@dataclass
class Upload:
    """An upload in progress: from whom, how many items, those received so far."""

    system: int
    component: int
    count: int
    items: list[Waypoint] = field(default_factory=list)


class Mission:
    """Items 1..n of the mission (item 0, home, is the vehicle's) and the protocol around them."""

    def __init__(self, home: Waypoint) -> None:
        self.home = home
        self.items: list[Waypoint] = []
        self.current = 1                  # the item AUTO drives to next (1-based, as ArduPilot)
        self.upload: Upload | None = None

    @property
    def count(self) -> int:
        """MISSION_COUNT as ArduPilot reports it: home plus the items."""
        return len(self.items) + 1

    def item(self, seq: int) -> Waypoint:
        return self.home if seq == 0 else self.items[seq - 1]

    # ------------------------------------------------------------- download
    def on_request_list(self, msg: Any) -> list[Any]:
        if getattr(msg, "mission_type", 0) != mavlink2.MAV_MISSION_TYPE_MISSION:
            return [self._ack(msg, mavlink2.MAV_MISSION_UNSUPPORTED)]
        return [mavlink2.MAVLink_mission_count_message(msg.get_srcSystem(), msg.get_srcComponent(), self.count,
                                                       mavlink2.MAV_MISSION_TYPE_MISSION)]

    def on_request(self, msg: Any, as_int: bool) -> list[Any]:
        if not 0 <= msg.seq < self.count:
            return [self._ack(msg, mavlink2.MAV_MISSION_INVALID_SEQUENCE)]
        wp = self.item(msg.seq)
        to = (msg.get_srcSystem(), msg.get_srcComponent())
        if as_int:
            return [mavlink2.MAVLink_mission_item_int_message(
                *to, msg.seq, mavlink2.MAV_FRAME_GLOBAL, NAV_WAYPOINT, int(msg.seq == self.current), 1,
                0, 0, 0, 0, wp.lat_e7, wp.lon_e7, wp.alt_m, mavlink2.MAV_MISSION_TYPE_MISSION)]
        return [mavlink2.MAVLink_mission_item_message(
            *to, msg.seq, mavlink2.MAV_FRAME_GLOBAL, NAV_WAYPOINT, int(msg.seq == self.current), 1,
            0, 0, 0, 0, wp.lat_e7 * 1e-7, wp.lon_e7 * 1e-7, wp.alt_m, mavlink2.MAV_MISSION_TYPE_MISSION)]

    # --------------------------------------------------------------- upload
    def on_count(self, msg: Any) -> list[Any]:
        if getattr(msg, "mission_type", 0) != mavlink2.MAV_MISSION_TYPE_MISSION:
            return [self._ack(msg, mavlink2.MAV_MISSION_UNSUPPORTED)]
        if msg.count > MAX_ITEMS + 1:
            return [self._ack(msg, mavlink2.MAV_MISSION_NO_SPACE)]
        if msg.count == 0:
            self.clear()
            return [self._ack(msg, mavlink2.MAV_MISSION_ACCEPTED)]
        self.upload = Upload(msg.get_srcSystem(), msg.get_srcComponent(), msg.count)
        return [self._request(0)]

    def on_item(self, msg: Any, lat_e7: int, lon_e7: int) -> list[Any]:
        up = self.upload
        if up is None or (msg.get_srcSystem(), msg.get_srcComponent()) != (up.system, up.component):
            return []                     # no upload from that GCS under way: ignored, as ArduPilot
        expected = len(up.items)
        if msg.seq != expected:
            return [self._request(expected)]
        if msg.seq > 0 and (msg.command != NAV_WAYPOINT or msg.frame not in _GLOBAL_FRAMES):
            self.upload = None
            return [self._ack(msg, mavlink2.MAV_MISSION_UNSUPPORTED)]
        if not (abs(lat_e7) <= 900_000_000 and abs(lon_e7) <= 1_800_000_000):
            self.upload = None
            return [self._ack(msg, mavlink2.MAV_MISSION_INVALID_PARAM5_X if abs(lat_e7) > 900_000_000
                              else mavlink2.MAV_MISSION_INVALID_PARAM6_Y)]
        up.items.append(Waypoint(lat_e7, lon_e7, float(msg.z)))
        if len(up.items) < up.count:
            return [self._request(len(up.items))]
        self.items = up.items[1:]         # item 0 is home: the vehicle keeps its own
        self.current = 1
        self.upload = None
        return [self._ack(msg, mavlink2.MAV_MISSION_ACCEPTED)]

    def clear(self) -> None:
        self.items, self.current, self.upload = [], 1, None

    def _request(self, seq: int) -> Any:
        assert self.upload is not None
        return mavlink2.MAVLink_mission_request_int_message(self.upload.system, self.upload.component, seq,
                                                            mavlink2.MAV_MISSION_TYPE_MISSION)

    @staticmethod
    def _ack(msg: Any, result: int) -> Any:
        return mavlink2.MAVLink_mission_ack_message(msg.get_srcSystem(), msg.get_srcComponent(), result,
                                                    getattr(msg, "mission_type", 0))
