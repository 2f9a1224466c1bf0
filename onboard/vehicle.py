"""The vehicle side of the onboard process: the autopilot over MAVLink.

Speaks only what ArduPilot Rover accepts (see shared notes): HEARTBEAT for
mode and arming, MAV_CMD_DO_SET_MODE and MAV_CMD_COMPONENT_ARM_DISARM,
MAV_CMD_SET_MESSAGE_INTERVAL for telemetry rates, and
SET_POSITION_TARGET_LOCAL_NED with type_mask 1511 in MAV_FRAME_BODY_NED for
forward speed and turn rate.  GLOBAL_POSITION_INT and ATTITUDE give the fix,
converted to the fleet frame about the formation origin: GLOBAL_POSITION_INT's
vx, vy are the ground velocity and ATTITUDE's yaw the heading, kept apart
(under a current they differ).

Only the autopilot is heard.  On UDP the link is locked to one peer: for
``udpout:HOST:PORT`` exactly that address (and the socket is bound to the
loopback interface when HOST is loopback); for a listening ``udpin`` port the
first address a vehicle heartbeat of the expected system id came from, for
the rest of the run.  Datagrams from anywhere else are dropped before parsing.
On every transport, messages from a system id other than the vehicle's (by
default this companion's own: a companion computer shares its autopilot's
system id) are dropped.  Both are counted in ``rejected``.  An outgoing
message that cannot be packed (a field outside its type) is dropped and
counted in ``pack_counters``, never raised and never clamped: a clamped
command would still be obeyed.
"""
from __future__ import annotations

import logging
import math
import socket
import time
from collections import Counter
from dataclasses import dataclass
from typing import Any
from collections.abc import Callable

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from onboard.node import HullFix
from usv_common.geo import Origin
from usv_common.mavlink import dialect
from usv_common.mavlink.codec import PACK_ERRORS, PackCounters, pack_with_seq
from usv_common.mavlink.ids import COMPANION_COMPONENT  # noqa: F401  (re-exported for the onboard's users)
from usv_common.mavlink.ids import HEARTBEAT_MAVLINK_VERSION
from usv_common.mavlink.parser import reset_parser
from usv_common.ratelimit import RateLimitedLog

log = logging.getLogger(__name__)

# use vx, vy, yaw_rate; ignore position, vz, accel, yaw (1511)
TYPE_MASK_SPEED_YAW_RATE = (mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_Y_IGNORE
                            | mavlink.POSITION_TARGET_TYPEMASK_Z_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_VZ_IGNORE
                            | mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE
                            | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE)
MAV_FRAME_BODY_NED = mavlink.MAV_FRAME_BODY_NED
GCS_TYPES = {mavlink.MAV_TYPE_GCS}   # not a vehicle
MAX_REQUESTERS = 16               # GCS components whose requests are relayed under their own ids


@dataclass
class VehicleView:
    """The latest the autopilot told us (local clock times)."""

    sysid: int | None = None
    compid: int = 1
    heartbeat_rx_s: float = -math.inf
    mode: int | None = None
    armed: bool = False
    lat_deg: float = math.nan
    lon_deg: float = math.nan
    speed_m_s: float = math.nan
    vn_m_s: float = math.nan          # ground velocity (GLOBAL_POSITION_INT vx, vy), north and east
    ve_m_s: float = math.nan
    gpi_rx_s: float = -math.inf
    yaw_rad: float = math.nan
    attitude_rx_s: float = -math.inf
    gps_fix_type: int | None = None
    last_statustext: str = ""

    def fix(self, origin: Origin | None, now_s: float) -> HullFix | None:
        """The hull fix in the fleet frame, timed by the older of position and attitude."""
        if origin is None or self.sysid is None:
            return None
        if not all(math.isfinite(v) for v in (self.lat_deg, self.lon_deg, self.yaw_rad, self.speed_m_s)):
            return None
        x, y = origin.to_local(self.lat_deg, self.lon_deg)
        return HullFix(min(self.gpi_rx_s, self.attitude_rx_s), x, y, self.yaw_rad, self.speed_m_s,
                       self.vn_m_s, self.ve_m_s)


Addr = tuple[str, int]


class VehicleLink:
    """A pymavlink connection with its own MAVLink 2 codec of the fleet dialect.

    sysid: this companion's system id; vehicle_sysid: the autopilot's (default: the same).
    """

    MAX_READS = 256          # datagrams parsed per poll
    MAX_REFUSED = 1024       # datagrams from a stranger dropped per poll (a recvfrom each, no parsing)

    def __init__(self, connection: str, sysid: int, compid: int = COMPANION_COMPONENT,
                 vehicle_sysid: int | None = None) -> None:
        self.connection = connection
        mod = dialect.load()
        self.mod = mod
        self.vehicle_sysid = sysid if vehicle_sysid is None else vehicle_sysid
        self.rejected: Counter[str] = Counter()
        self.pack_counters = PackCounters()
        self._warn = RateLimitedLog(log)
        self.conn = mavutil.mavlink_connection(connection, source_system=sysid, source_component=compid,
                                               autoreconnect=True)
        self.peer: Addr | None = None            # UDP: the only address heard (None: not locked yet)
        self._udp = isinstance(self.conn, mavutil.mavudp)
        if self._udp and not self.conn.udp_server and not self.conn.broadcast:
            host, port = self.conn.destination_addr
            self.peer = (socket.gethostbyname(host), int(port))
            if self.peer[0].startswith("127."):
                self.conn.port.bind(("127.0.0.1", 0))   # not reachable from other hosts at all
            try:
                self.conn.port.connect(self.peer)       # the kernel drops everyone else's datagrams
            except OSError as exc:                      # e.g. no route yet: filtered by address in poll()
                log.info("vehicle link %s: not connected (%s); filtering by address", connection, exc)
        self.conn.mav = mod.MAVLink(self.conn, srcSystem=sysid, srcComponent=compid)
        self.conn.mav.robust_parsing = True
        self.conn.WIRE_PROTOCOL_VERSION = "2.0"
        self.conn.first_byte = False
        self._last_addr: Addr = ("", 0)
        self.view = VehicleView()
        self.bad = 0
        self.rate_acks: dict[int, int] = {}
        self._relay_mavs: dict[tuple[int, int], Any] = {}
        self.rx_counts: Counter[int] = Counter()   # messages of the vehicle received, per message id
        self._handlers: dict[str, Callable[[Any, float], None]] = {
            "HEARTBEAT": self._on_heartbeat,
            "GLOBAL_POSITION_INT": self._on_gpi,
            "ATTITUDE": self._on_attitude,
            "GPS_RAW_INT": self._on_gps_raw,
            "COMMAND_ACK": self._on_ack,
            "STATUSTEXT": self._on_statustext,
        }

    @property
    def mav(self) -> Any:
        return self.conn.mav

    def poll(self, now_s: float) -> list[Any]:
        """Handle every pending message; return them (for logs)."""
        got = []
        mav = self.conn.mav
        datagrams = self._udp
        refused = 0
        reads = 0
        while reads < self.MAX_READS:
            try:
                data = self._recv()
            except Exception as exc:  # serial hiccups, a vanished device: count and go on
                self.bad += 1
                log.debug("vehicle recv: %r", exc)
                break
            if data is None:
                # a stranger's datagram, dropped unparsed; bounded so a flood cannot hold the loop
                refused += 1
                if refused >= self.MAX_REFUSED:
                    break
                continue
            if not data:
                break
            reads += 1
            try:
                msgs = mav.parse_buffer(data) or []
            except Exception as exc:  # a malformed frame must not stop the loop
                self.bad += 1
                log.debug("vehicle parser: %r", exc)
                msgs = []
                datagrams = True   # drop the partial state below
            if datagrams:
                # a datagram holds whole packets: a truncated one must not swallow the next
                reset_parser(mav)
            for msg in msgs:
                kind = msg.get_type()
                if kind == "BAD_DATA":
                    self.bad += 1
                    continue
                if msg.get_srcSystem() != self.vehicle_sysid:
                    self.rejected["sysid"] += 1
                    self._warn.warn(now_s, "sysid", "vehicle link: dropped %s from system %d (the vehicle is %d)",
                                    kind, msg.get_srcSystem(), self.vehicle_sysid)
                    continue
                if self._udp and self.peer is None:
                    if kind != "HEARTBEAT" or msg.type in GCS_TYPES or msg.get_srcComponent() == COMPANION_COMPONENT:
                        continue   # not locked yet: only a vehicle heartbeat names the peer
                    self._lock(self._last_addr)
                self.rx_counts[msg.get_msgId()] += 1
                h = self._handlers.get(kind)
                if h is not None:
                    try:
                        h(msg, now_s)
                    except Exception as exc:
                        self.bad += 1
                        log.debug("vehicle handler %s: %r", kind, exc)
                got.append(msg)
        return got

    def _recv(self) -> bytes | None:
        """One datagram (b"" if none), or None for one from an address other than the locked peer."""
        data: bytes
        if not self._udp:
            data = self.conn.recv(65535)
            return data
        try:
            data, addr = self.conn.port.recvfrom(65535)
        except (BlockingIOError, InterruptedError):
            return b""
        except ConnectionRefusedError:   # an ICMP port unreachable for an earlier send
            return b""
        if self.peer is not None and addr[:2] != self.peer:
            self.rejected["address"] += 1
            self._warn.warn(time.monotonic(), "address", "vehicle link: dropped datagrams from %s:%d (the "
                            "vehicle is %s:%d)", addr[0], addr[1], *self.peer)
            return None
        self._last_addr = (addr[0], int(addr[1]))
        return data

    def _lock(self, addr: Addr) -> None:
        """A listening UDP link: from now on only addr is heard, and only addr is sent to."""
        self.peer = addr
        self.conn.clients = {addr}
        self.conn.clients_last_alive = {addr: time.time()}
        self.conn.last_address = addr
        log.info("vehicle link locked to %s:%d", *addr)

    def _is_vehicle(self, msg: Any) -> bool:
        return self.view.sysid is not None and msg.get_srcSystem() == self.view.sysid

    def _on_heartbeat(self, m: Any, now_s: float) -> None:
        if m.type in GCS_TYPES or m.get_srcComponent() == COMPANION_COMPONENT:
            return
        v = self.view
        if v.sysid is None:
            v.sysid, v.compid = m.get_srcSystem(), m.get_srcComponent()
            log.info("vehicle found: system %d component %d type %d", v.sysid, v.compid, m.type)
        if not self._is_vehicle(m):
            return
        v.heartbeat_rx_s = now_s
        v.mode = int(m.custom_mode)
        v.armed = bool(m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)

    def _on_gpi(self, m: Any, now_s: float) -> None:
        if not self._is_vehicle(m):
            return
        lat, lon = m.lat * 1e-7, m.lon * 1e-7
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0) or (m.lat == 0 and m.lon == 0):
            return
        v = self.view
        v.lat_deg, v.lon_deg = lat, lon
        v.vn_m_s, v.ve_m_s = m.vx * 0.01, m.vy * 0.01
        v.speed_m_s = math.hypot(v.vn_m_s, v.ve_m_s)
        v.gpi_rx_s = now_s

    def _on_attitude(self, m: Any, now_s: float) -> None:
        if not self._is_vehicle(m) or not math.isfinite(m.yaw):
            return
        self.view.yaw_rad = float(m.yaw)
        self.view.attitude_rx_s = now_s

    def _on_gps_raw(self, m: Any, now_s: float) -> None:
        if self._is_vehicle(m):
            self.view.gps_fix_type = int(m.fix_type)

    def _on_ack(self, m: Any, now_s: float) -> None:
        if m.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            self.rate_acks[-1] = int(m.result)

    def _on_statustext(self, m: Any, now_s: float) -> None:
        text = m.text if isinstance(m.text, str) else bytes(m.text).decode("ascii", "replace")
        self.view.last_statustext = text.rstrip("\x00")
        log.info("vehicle says: %s", self.view.last_statustext)

    # ------------------------------------------------------------ commands
    def _target(self) -> tuple[int, int]:
        return (self.view.sysid or 1), self.view.compid

    def _send(self, msg: Any) -> None:
        """Send one message to the autopilot; one that cannot be packed is dropped and counted, never raised.

        Not clamped, unlike the fleet codec: a command out of its type's range is garbage, and a clamped
        speed or mode would still be obeyed.
        """
        try:
            self.conn.mav.send(msg)
        except PACK_ERRORS as exc:   # struct refused a field before anything was written or counted
            self.pack_counters.dropped += 1
            self._warn.warn(time.monotonic(), "drop", "vehicle link: %s not sent: %s", msg.get_type(), exc)
        except Exception as exc:  # a dead link must not kill the loop; staleness is seen by the caller
            log.debug("vehicle send: %r", exc)

    def forward(self, msg: Any) -> None:
        """A GCS's request relayed to the autopilot under the requester's system/component id and sequence.

        MAVLink routing as a router does it: the autopilot answers the requester (its COMMAND_ACK is
        addressed to the GCS, not to this companion) and the requester's losses stay countable.
        """
        key = (msg.get_srcSystem(), msg.get_srcComponent())
        mav = self._relay_mavs.get(key)
        if mav is None:
            if len(self._relay_mavs) >= MAX_REQUESTERS:
                self._relay_mavs.pop(next(iter(self._relay_mavs)))
            mav = self.mod.MAVLink(None, srcSystem=key[0], srcComponent=key[1])
            self._relay_mavs[key] = mav
        try:
            buf = pack_with_seq(msg, mav, msg.get_seq())
        except PACK_ERRORS as exc:
            self.pack_counters.dropped += 1
            self._warn.warn(time.monotonic(), "drop", "vehicle link: relayed %s not sent: %s", msg.get_type(), exc)
            return
        try:
            self.conn.write(buf)
        except Exception as exc:  # a dead link must not kill the loop
            log.debug("vehicle relay send: %r", exc)

    def set_mode(self, mode: int) -> None:
        s, c = self._target()
        self._send(self.mod.MAVLink_command_long_message(s, c, mavlink.MAV_CMD_DO_SET_MODE, 0,
                                                         mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, float(mode),
                                                         0, 0, 0, 0, 0))

    def arm(self, arm: bool) -> None:
        s, c = self._target()
        self._send(self.mod.MAVLink_command_long_message(s, c, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                                         1.0 if arm else 0.0, 0, 0, 0, 0, 0, 0))

    def request_interval(self, msg_id: int, rate_hz: float) -> None:
        s, c = self._target()
        self._send(self.mod.MAVLink_command_long_message(s, c, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, float(msg_id),
                                                         1e6 / rate_hz, 0, 0, 0, 0, 0))

    def speed_yaw_rate(self, speed_m_s: float, yaw_rate_rad_s: float, time_boot_ms: int) -> None:
        s, c = self._target()
        self._send(self.mod.MAVLink_set_position_target_local_ned_message(
            time_boot_ms & 0xFFFFFFFF, s, c, MAV_FRAME_BODY_NED, TYPE_MASK_SPEED_YAW_RATE,
            0.0, 0.0, 0.0, speed_m_s, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, yaw_rate_rad_s))

    def heartbeat(self) -> None:
        # a companion computer, not an autopilot: GCSs and the autopilot do not take it for a vehicle
        self._send(self.mod.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE,
            HEARTBEAT_MAVLINK_VERSION))

    def close(self) -> None:
        try:
            self.conn.close()
        except Exception:
            pass
