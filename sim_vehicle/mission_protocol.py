"""The mission messages on the simulated autopilot: :class:`sim_vehicle.mission.Mission` behind the link.

:func:`on_message` answers the mission protocol (see :mod:`sim_vehicle.mission`) for the messages in
:data:`MESSAGES` addressed to us, through the outbox of a :class:`sim_vehicle.context.Autopilot`, and tells
it when the mission changed (AUTO then heads for the current item).
"""
from __future__ import annotations

import math
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sim_vehicle.context import Autopilot
from sim_vehicle.mission import Mission


def on_message(srv: Autopilot, msg: Any, now_s: float) -> None:
    """The mission messages addressed to us, answered through the server's outbox."""
    if not srv.for_us(msg.target_system, msg.target_component):
        return
    m = srv.mission
    mtype = msg.get_type()
    if mtype == "MISSION_REQUEST_LIST":
        replies = m.on_request_list(msg)
    elif mtype in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
        replies = m.on_request(msg, as_int=mtype == "MISSION_REQUEST_INT")
    elif mtype == "MISSION_COUNT":
        replies = m.on_count(msg)
    elif mtype == "MISSION_ITEM_INT":
        replies = m.on_item(msg, int(msg.x), int(msg.y))
    elif mtype == "MISSION_ITEM":
        finite = math.isfinite(msg.x) and math.isfinite(msg.y)
        # A non-finite float position is no position: refused as out of range.
        replies = m.on_item(msg, int(round(msg.x * 1e7)) if finite else 2**31, int(round(msg.y * 1e7)) if finite else 0)
    elif mtype == "MISSION_CLEAR_ALL":
        m.clear()
        replies = [Mission._ack(msg, mavlink2.MAV_MISSION_ACCEPTED)]
    else:  # MISSION_SET_CURRENT
        if not 1 <= msg.seq <= len(m.items):
            replies = [Mission._ack(msg, mavlink2.MAV_MISSION_INVALID_SEQUENCE)]
        else:
            m.current = msg.seq
            replies = [mission_current(srv, now_s, None)]
    for reply in replies:
        srv.send(reply)
    if mtype in ("MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_CLEAR_ALL", "MISSION_SET_CURRENT", "MISSION_COUNT"):
        srv.mission_changed(now_s)


def mission_current(srv: Autopilot, now_s: float, nav: Any) -> Any:
    """MISSION_CURRENT: the item AUTO drives to, and the item count."""
    m = srv.mission
    return mavlink2.MAVLink_mission_current_message(m.current, total=m.count)


MESSAGES = ("MISSION_REQUEST_LIST", "MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_COUNT", "MISSION_ITEM_INT",
            "MISSION_ITEM", "MISSION_CLEAR_ALL", "MISSION_SET_CURRENT")
