"""The MAVLink parameter protocol of the simulated autopilot: PARAM_REQUEST_LIST, PARAM_REQUEST_READ, PARAM_SET.

Each handler is ``(autopilot, msg) -> None`` over :class:`sim_vehicle.context.Autopilot`; replies go out
through its outbox.  The table, the range checks and the parameter file are :mod:`sim_vehicle.params`.
"""
from __future__ import annotations

import logging
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sim_vehicle.context import Autopilot
from sim_vehicle.params import BY_NAME, TABLE, ParamRefused, param_id, param_value

log = logging.getLogger(__name__)


def on_param_request_list(srv: Autopilot, msg: Any) -> None:
    if srv.for_us(msg.target_system, msg.target_component):
        srv.queue_param_list()      # sent a few per tick, as ArduPilot paces them


def on_param_request_read(srv: Autopilot, msg: Any) -> None:
    """By index when param_index >= 0, else by name; nothing for an unknown one (as ArduPilot)."""
    if not srv.for_us(msg.target_system, msg.target_component):
        return
    index = msg.param_index if msg.param_index >= 0 else BY_NAME.get(param_id(msg.param_id), -1)
    if not 0 <= index < len(TABLE):
        srv.stats.params_unknown += 1
        return
    srv.send(param_value(srv.table, index))


def on_param_set(srv: Autopilot, msg: Any) -> None:
    """Apply, store and echo a set; a refusal is echoed with the old value and a STATUSTEXT."""
    if not srv.for_us(msg.target_system, msg.target_component):
        return
    name = param_id(msg.param_id)
    index = BY_NAME.get(name)
    if index is None:
        srv.stats.params_unknown += 1    # ArduPilot ignores a set of a parameter it does not have
        return
    try:
        srv.table.set(index, float(msg.param_value))
    except ParamRefused as exc:
        srv.stats.params_refused += 1
        srv.statustext(mavlink2.MAV_SEVERITY_WARNING, f"Param write denied ({name}): {exc}")
        srv.send(param_value(srv.table, index))
        return
    srv.params, srv.hull = srv.table.server, srv.table.hull
    log.info("sysid %d: %s set to %g", srv.sysid, name, srv.table.value(index))
    if TABLE[index].reboot:
        srv.statustext(mavlink2.MAV_SEVERITY_INFO, f"{name} takes effect at the next start")
    if srv.param_store is not None and not srv.param_store(srv.table.stored):
        srv.statustext(mavlink2.MAV_SEVERITY_WARNING, "Parameter save failed")
    srv.send(param_value(srv.table, index))
