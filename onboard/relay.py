"""What the onboard process relays between its autopilot and a ground control station, as pure decisions.

The control loop is the onboard's: a GCS's stream-rate request that would
slow the messages the loop depends on (GLOBAL_POSITION_INT and ATTITUDE at
the configured telemetry rate) is not obeyed as asked.  A SET_MESSAGE_INTERVAL
for one of them is relayed with the onboard's interval when the GCS asks for
less (slower, default or off), so the autopilot's ACK still answers the GCS and
says what is kept; a REQUEST_DATA_STREAM is relayed (the GCS gets the other
streams it asked for) and followed at once by the onboard's own
SET_MESSAGE_INTERVAL for each dependent message of the streams it names.

Feeds: a dependent message that arrives, but below FEED_SLOW_FRACTION of its
configured rate over a window, is slow (another GCS on another port of the
autopilot may have changed it); the process reports and re-requests it.

Routing (MAVLink's rule for targeted messages): what the autopilot addresses to
this companion computer (its ACKs to the onboard's own commands) stays here;
everything else of VEHICLE_TO_GCS goes on to the ground station.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any
from collections.abc import Mapping, Sequence

from pymavlink.dialects.v20 import common as mavlink

MAV_CMD_SET_MESSAGE_INTERVAL = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
# ArduPilot's REQUEST_DATA_STREAM groups (MAV_DATA_STREAM_*) that hold a message the loop depends on
MAV_DATA_STREAM_ALL, MAV_DATA_STREAM_POSITION, MAV_DATA_STREAM_EXTRA1 = (
    mavlink.MAV_DATA_STREAM_ALL, mavlink.MAV_DATA_STREAM_POSITION, mavlink.MAV_DATA_STREAM_EXTRA1)
MSG_GLOBAL_POSITION_INT, MSG_ATTITUDE = mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, mavlink.MAVLINK_MSG_ID_ATTITUDE
STREAM_OF: Mapping[int, int] = {MSG_GLOBAL_POSITION_INT: MAV_DATA_STREAM_POSITION, MSG_ATTITUDE: MAV_DATA_STREAM_EXTRA1}
FEED_SLOW_FRACTION = 0.75        # a feed measured below this share of its rate is slow
INTERVAL_DEFAULT, INTERVAL_OFF = 0.0, -1.0   # SET_MESSAGE_INTERVAL param2 specials (us otherwise)


@dataclass(frozen=True)
class RateGuard:
    """What to do with one GCS request: send `forward` (None: nothing), then restore these message ids."""

    forward: Any
    restore: tuple[int, ...] = ()
    changed: bool = False        # forward is the request with the onboard's interval in place of the GCS's


def guard_rate_request(msg: Any, kept_hz: Mapping[int, float], mod: Any) -> RateGuard:
    """The request as it may reach the autopilot, given the rates the onboard keeps (message id -> Hz).

    mod: the dialect module (to build a COMMAND_LONG/INT with another interval).
    """
    kind = msg.get_type()
    if kind == "REQUEST_DATA_STREAM":
        sid = int(msg.req_stream_id)
        lowers = not msg.start_stop or float(msg.req_message_rate) <= 0.0
        restore = tuple(i for i, hz in kept_hz.items()
                        if sid in (MAV_DATA_STREAM_ALL, STREAM_OF.get(i)) and (lowers or msg.req_message_rate < hz))
        return RateGuard(msg, restore)
    if kind in ("COMMAND_LONG", "COMMAND_INT") and int(msg.command) == MAV_CMD_SET_MESSAGE_INTERVAL:
        msg_id = int(msg.param1) if msg.param1 == msg.param1 else -1   # NaN: not one of ours
        hz = kept_hz.get(msg_id)
        if hz is None:
            return RateGuard(msg)
        ours_us = 1e6 / hz
        asked = float(msg.param2)
        if asked in (INTERVAL_DEFAULT, INTERVAL_OFF) or asked > ours_us:
            return RateGuard(_with_param2(msg, ours_us, mod), changed=True)
    return RateGuard(msg)


def _with_param2(msg: Any, param2: float, mod: Any) -> Any:
    """A copy of a COMMAND_LONG/INT with another param2, keeping its ids and sequence for forwarding."""
    if msg.get_type() == "COMMAND_LONG":
        out = mod.MAVLink_command_long_message(msg.target_system, msg.target_component, msg.command,
                                               msg.confirmation, msg.param1, param2, msg.param3, msg.param4,
                                               msg.param5, msg.param6, msg.param7)
    else:
        out = mod.MAVLink_command_int_message(msg.target_system, msg.target_component, msg.frame, msg.command,
                                              msg.current, msg.autocontinue, msg.param1, param2, msg.param3,
                                              msg.param4, msg.x, msg.y, msg.z)
    out._header = msg._header        # the requester's system/component id and sequence
    return out


def addressed_here(msg: Any, own_sysid: int, own_compid: int) -> bool:
    """True for a message the autopilot addressed to this companion computer (not for the GCS)."""
    target = getattr(msg, "target_system", 0)
    if not target or target != own_sysid:
        return False
    return getattr(msg, "target_component", 0) in (0, own_compid)


def slow_feeds(ids: Sequence[int], counts_then: Mapping[int, int], counts_now: Mapping[int, int], dt_s: float,
               want_hz: float, fraction: float = FEED_SLOW_FRACTION) -> dict[int, float]:
    """The feeds that arrived over dt_s but below fraction x want_hz: message id -> measured Hz.

    A feed with nothing in the window is not slow but stale (the caller re-requests it as such).
    """
    if not dt_s > 0.0:
        return {}
    out = {}
    for i in ids:
        n = counts_now.get(i, 0) - counts_then.get(i, 0)
        rate = n / dt_s
        if n > 0 and rate < fraction * want_hz:
            out[i] = rate
    return out
