"""The onboard process: one per vessel, on its companion computer.

A fixed-rate loop (20 Hz default).  Each tick: read the vehicle link and the
fleet link, step the node (virtual leader + tracking), drive the vehicle,
publish this vessel's state.  Which mode to ask for, when to arm and whether
to send a command is onboard/modes.py's pure drive_decision; this process
performs it: GUIDED and armed only once the ground station's broadcast says the
mission runs; the failsafe mode (LOITER by default) when the mission is held,
ends or is aborted, or when the broadcast goes stale (and back to GUIDED when it
returns).  An abort is latched: this process never moves the vessel again.
"""
from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass, field
from typing import Any
from collections.abc import Callable

from onboard.inbox import FleetInbox
from onboard.relay import MSG_ATTITUDE, MSG_GLOBAL_POSITION_INT, addressed_here, guard_rate_request, slow_feeds
from onboard.node import NodeConfig, NodeState, node_step
from onboard.modes import (FAILSAFE_MODES, Authority, asks_for_guided, authority_step,
                           drive_decision, operator_request, release, request)
from onboard.vehicle import VehicleLink
from usv_common.mavlink.ids import MODE_NAMES, VEHICLE_TO_GCS, VEHICLE_TO_GCS_ALWAYS
from usv_common.clock import Clock
from usv_common.airtime import (Allocation, FlowControl, flow_control_step, neighbour_stale_s, report_txbuf_pct,
                                slowed_rate_hz)
from usv_common.mavlink.budget import AirtimeSettings, fleet_allocation
from usv_common.mavlink.codec import FleetCodec
from usv_common.mavlink.fleet_link import FleetSocket
from usv_common.messages import Health, MissionState
from usv_common.ratelimit import RateLimitedLog
from usv_common.scheduler import RateLoop

log = logging.getLogger(__name__)

HEARTBEAT_PERIOD_S = 1.0
MODE_RETRY_S = 1.0
RATE_RETRY_S = 2.0
FEED_WINDOW_S = 1.0               # telemetry rates measured over this window (s)
FEED_NAMES = {MSG_GLOBAL_POSITION_INT: "GLOBAL_POSITION_INT", MSG_ATTITUDE: "ATTITUDE"}
# relayed for the GCS at gcs_rate_hz (a map and an attitude display); the rest at gcs_status_rate_hz
GCS_FAST = ("GLOBAL_POSITION_INT", "ATTITUDE")


@dataclass
class OnboardCounters:
    """What the process did, for status and tests."""

    commands_sent: int = 0
    states_sent: int = 0
    mode_requests: int = 0
    arm_requests: int = 0
    max_cmd_speed_m_s: float = 0.0
    max_cmd_yaw_rate_rad_s: float = 0.0
    last_cmd: tuple[float, float] = (0.0, 0.0)
    aborted: bool = False
    extra: dict[str, int] = field(default_factory=dict)


class Onboard:
    """One vessel's companion-computer process (links injected, clock injected)."""

    def __init__(self, cfg: NodeConfig, vehicle: VehicleLink, fleet: FleetSocket, clock: Clock,
                 state_rate_hz: float = 5.0, telemetry_rate_hz: float = 20.0, gcs_rate_hz: float = 2.0,
                 gcs_status_rate_hz: float = 0.5, airtime: AirtimeSettings | None = None) -> None:
        self.cfg = cfg
        self.vehicle = vehicle
        self.fleet = fleet
        self.clock = clock
        self.codec = FleetCodec(cfg.vessel + 1, 191)
        self.inbox = FleetInbox(cfg.vessel, self.codec)
        self.state = NodeState()
        self.loop = RateLoop(cfg.node.rate_hz, clock)
        self.state_period_s = 1.0 / state_rate_hz
        self.telemetry_rate_hz = telemetry_rate_hz
        self.counters = OnboardCounters()
        self.gcs_period_s = 1.0 / gcs_rate_hz if gcs_rate_hz > 0 else math.inf
        self.gcs_status_period_s = 1.0 / gcs_status_rate_hz if gcs_status_rate_hz > 0 else math.inf
        self._feed_t0 = -math.inf
        self._feed_counts: dict[int, int] = {}
        self.feed_rates_hz: dict[int, float] = {}   # the slow feeds of the last window (message id -> Hz)
        self._next_gcs: dict[str, float] = {}
        self.relay_codec: FleetCodec | None = None   # speaks for the vehicle on the fleet link
        self._warn = RateLimitedLog(log)
        self._next_state_s = -math.inf
        self._next_hb_s = -math.inf
        self._next_mode_s = -math.inf
        self._next_rates_s = -math.inf
        self._last_mission: MissionState | None = None
        self.want_mode: int | None = None
        self.state_health = 0
        self.auth = Authority()
        self._operator_asked: str | None = None   # an operator's takeover request seen on the relay this tick
        self._handback_asked = False               # a GCS asked for GUIDED on the relay this tick
        # airtime discipline (usv_common.airtime): None = the configured rates, as they are
        self.airtime = airtime
        self.allocation: Allocation | None = None
        self.flow = FlowControl()
        self._airtime_n: int | None = None
        self._radio_report: object | None = None
        self._gcs_relay_on = gcs_rate_hz > 0
        self.gcs_heartbeat_period_s = 0.0          # the autopilot's heartbeats relayed as they come (0), or this
        self._configured_stale_s = cfg.node.neighbour_stale_s

    # ------------------------------------------------------------ loop
    def run(self, duration_s: float | None = None, should_stop: Callable[[], bool] = lambda: False) -> None:
        start = self.clock.now()
        while not should_stop():
            now = self.loop.wait()
            if duration_s is not None and now - start >= duration_s:
                break
            self.tick(now)

    def tick(self, now: float) -> None:
        dt = self.loop.period_s
        self._relay_to_gcs(now, self.vehicle.poll(now))
        for msg, _addr in self.fleet.recv():
            self.inbox.handle(msg, now)
        for reply in self.inbox.outbox:
            self.fleet.send(reply)
        self.inbox.outbox.clear()
        for req in self.inbox.to_vehicle:
            asked = operator_request(req)
            if asked is not None:
                self._operator_asked = asked
            self._handback_asked = self._handback_asked or asks_for_guided(req)
            self._to_vehicle(now, req)
        self.inbox.to_vehicle.clear()
        if self.inbox.release_requested:
            self.inbox.release_requested = False
            if self.auth.override:
                self.auth = release(self.auth)
                self._announce("handed back by the ground station (usv-gs release)")
        self._housekeeping(now)
        self._apply_airtime(now)
        v = self.vehicle.view
        self.auth, event = authority_step(self.auth, v.mode, v.armed, self._operator_asked, self._handback_asked)
        self._operator_asked = None
        self._handback_asked = False
        if event is not None:
            self._announce(event)

        fix = self.vehicle.view.fix(self.inbox.origin, now)
        states, rx = self.inbox.neighbour_lists()
        self.state, out = node_step(self.state, self.cfg, now, dt, fix, self.inbox.broadcast,
                                    self.inbox.broadcast_rx_s, self.inbox.formations, states, rx,
                                    override=self.auth.override)
        if out.state_msg.health & Health.OUTSIDE_FENCE and not self.state_health & Health.OUTSIDE_FENCE:
            log.error("vessel %d is outside the geofence: holding", self.cfg.vessel)
        self.state_health = out.state_msg.health
        self._drive(now, out.active, out.command.speed_m_s, out.command.yaw_rate_rad_s)
        if now >= self._next_state_s:
            self._next_state_s = now + self.state_period_s
            try:
                self.fleet.send(self.codec.pack(self.codec.state(out.state_msg)))
                self.counters.states_sent += 1
            except (ValueError, OverflowError, TypeError) as exc:   # a value with no encoding: drop, count, go on
                self._count("state_not_sent")
                self._warn.warn(now, "state", "USV_STATE not sent: %r", exc)

    def _count(self, what: str) -> None:
        self.counters.extra[what] = self.counters.extra.get(what, 0) + 1

    # ------------------------------------------------------------ vehicle
    def _mission(self, now: float) -> MissionState | None:
        """The mission state if the broadcast is fresh, else None (failsafe)."""
        bc = self.inbox.broadcast
        if bc is None or now - self.inbox.broadcast_rx_s > self.cfg.node.broadcast_timeout_s:
            return None
        return bc.mission

    def _drive(self, now: float, active: bool, speed: float, yaw_rate: float) -> None:
        """Perform the tick's mode, arming and command decision (onboard/modes.py drive_decision)."""
        v = self.vehicle.view
        mission = self._mission(now)
        d = drive_decision(mission, self.counters.aborted, bool(self.state_health & Health.OUTSIDE_FENCE),
                           self.auth.override, v.sysid is not None, v.mode, v.armed, now >= self._next_mode_s,
                           active, FAILSAFE_MODES[self.cfg.node.failsafe_mode])
        if d.aborted and not self.counters.aborted:
            self.counters.aborted = True
            log.warning("mission aborted by the ground station: stopping (%s), and never moving again",
                        self.cfg.node.failsafe_mode.upper())
        if mission != self._last_mission:
            log.info("mission state %s", "stale broadcast" if mission is None else mission.name)
            self._last_mission = mission
        # while the operator has the vehicle (takeover): nothing asked, nothing sent, until handed back
        self.want_mode = d.want
        if d.want is not None:
            self.auth = request(self.auth, d.want)   # the mode we mean: seeing it engages us
        if d.set_mode and d.want is not None:
            self.vehicle.set_mode(d.want)
            self.counters.mode_requests += 1
            self._next_mode_s = now + MODE_RETRY_S
        elif d.arm:
            self.vehicle.arm(True)
            self.counters.arm_requests += 1
            self._next_mode_s = now + MODE_RETRY_S
        # speed and turn rate go out only while GUIDED and we mean it; zero unless active
        if d.send:
            if d.zero:
                speed, yaw_rate = 0.0, 0.0
            self.vehicle.speed_yaw_rate(speed, yaw_rate, int(now * 1000.0))
            c = self.counters
            c.commands_sent += 1
            c.last_cmd = (speed, yaw_rate)
            c.max_cmd_speed_m_s = max(c.max_cmd_speed_m_s, speed)
            c.max_cmd_yaw_rate_rad_s = max(c.max_cmd_yaw_rate_rad_s, abs(yaw_rate))

    def _announce(self, event: str) -> None:
        """A change of hands: a log line, and a STATUSTEXT for the GCS and the ground station."""
        text = f"USV{self.cfg.vessel + 1}: {event}"
        log.warning("vessel %d: %s", self.cfg.vessel, event)
        self.counters.extra["authority_events"] = self.counters.extra.get("authority_events", 0) + 1
        severity = 4 if event.startswith("takeover") else 6   # MAV_SEVERITY_WARNING / INFO
        try:
            self.fleet.send(self.codec.pack(self.codec.mod.MAVLink_statustext_message(
                severity, text[:50].encode("ascii", "replace"))))
        except Exception as exc:  # never let a report kill the loop
            log.debug("statustext: %r", exc)

    def _to_vehicle(self, now: float, req: Any) -> None:
        """A GCS's request (relayed by the ground station) to the autopilot; the loop's own rates kept."""
        g = guard_rate_request(req, self._kept_rates(), self.codec.mod)
        if g.changed:
            self._count("gcs_rate_requests_kept")
            self._warn.warn(now, "gcs_rate", "a GCS asked to slow a feed of the control loop: relayed with "
                            "the onboard's %.0f Hz", self.telemetry_rate_hz)
        self.vehicle.forward(g.forward)
        for msg_id in g.restore:
            self.vehicle.request_interval(msg_id, self.telemetry_rate_hz)
        if g.restore:
            self._count("gcs_rate_requests_restored")
            self._warn.warn(now, "gcs_stream", "a GCS's REQUEST_DATA_STREAM would slow the control loop's "
                            "feeds: %s restored to %.0f Hz", list(g.restore), self.telemetry_rate_hz)

    def _kept_rates(self) -> dict[int, float]:
        return {MSG_GLOBAL_POSITION_INT: self.telemetry_rate_hz, MSG_ATTITUDE: self.telemetry_rate_hz}

    def _relay_to_gcs(self, now: float, msgs: list[Any]) -> None:
        """Relay the autopilot's telemetry for the ground control station, rate-limited per type.

        The relayed messages are a subset of the autopilot's: the relay numbers them as a stream of its
        own (one per source), so the GCS counts only what is lost between here and it.
        """
        v = self.vehicle.view
        if not self._gcs_relay_on or v.sysid is None:
            return
        if self.relay_codec is None:
            self.relay_codec = FleetCodec(v.sysid, v.compid, self.codec.mod)
            if self.fleet.signed:
                self.fleet.sign_outgoing(self.relay_codec.mav)
        for m in msgs:
            kind = m.get_type()
            if kind not in VEHICLE_TO_GCS or m.get_srcSystem() != v.sysid or m.get_srcComponent() != v.compid:
                continue
            if addressed_here(m, self.codec.system_id, self.codec.component_id):
                continue   # the autopilot's answer to this companion's own command, not the GCS's
            if kind not in VEHICLE_TO_GCS_ALWAYS or (kind == "HEARTBEAT" and self.gcs_heartbeat_period_s > 0):
                if now < self._next_gcs.get(kind, -math.inf):
                    continue
                period = (self.gcs_heartbeat_period_s if kind == "HEARTBEAT" else
                          self.gcs_period_s if kind in GCS_FAST else self.gcs_status_period_s)
                if period == math.inf:
                    continue
                # on a fixed schedule (no drift): the 20 Hz arrivals would stretch now + period by a tick
                nxt = self._next_gcs.get(kind, -math.inf) + period
                self._next_gcs[kind] = nxt if nxt > now else now + period
            # the codec clamps what exceeds its type (PX4's custom_mode > 255 is fine in HEARTBEAT's uint32,
            # not in a uint8) and drops what it cannot pack, counting both: nothing raises into the loop
            self.fleet.send(self.relay_codec.pack(m))

    def _apply_airtime(self, now: float) -> None:
        """The allocated rates once the fleet's size is known (from the formation), slowed by the radio's txbuf."""
        if self.airtime is None:
            return
        bc = self.inbox.broadcast
        ann = self.inbox.formations.get(bc.shape_version) if bc is not None else None
        if ann is not None and len(ann.shape.slots) != self._airtime_n:
            self._airtime_n = len(ann.shape.slots)
            a = fleet_allocation(self.airtime, self._airtime_n, self.fleet.signed,
                                 bool(getattr(self.fleet, "shared", False)))
            self.allocation = a
            (log.warning if a.cuts else log.info)(
                "vessel %d: airtime on %s for %d vessels: %s (planned %.0f %% of the air, default %.0f %%)%s",
                self.cfg.vessel, a.capacity, self._airtime_n, a.cut_text() or "nothing cut", 100 * a.utilisation,
                100 * a.utilisation_default, "; OVERLOAD: the fleet does not fit even at the floors"
                if not a.fits else "")
        alloc = self.allocation
        if alloc is None:
            return
        report = getattr(self.fleet, "radio_status", None)   # a SiK radio's latest RADIO_STATUS (serial links)
        if report is not None and report is not self._radio_report:
            self._radio_report = report
            self.flow = flow_control_step(self.flow, report_txbuf_pct(report))
        r, d = alloc.rates_hz, self.airtime.rates
        slow = self.flow.slowdown_s
        state_hz = slowed_rate_hz(r["state"], d.state_floor_hz, slow)
        self.state_period_s = 1.0 / state_hz
        fast_hz = slowed_rate_hz(r["gcs_fast"], d.gcs_fast_floor_hz, slow)
        status_hz = slowed_rate_hz(r["gcs_status"], d.gcs_status_floor_hz, slow)
        self.gcs_period_s = 1.0 / fast_hz if fast_hz > 0 else math.inf
        self.gcs_status_period_s = 1.0 / status_hz if status_hz > 0 else math.inf
        hb_hz = slowed_rate_hz(r["gcs_heartbeat"], d.gcs_heartbeat_floor_hz, slow)
        # the autopilot sends its heartbeat at d.gcs_heartbeat_hz: as it comes unless the allocation wants fewer
        self.gcs_heartbeat_period_s = (0.0 if hb_hz >= d.gcs_heartbeat_hz else 1.0 / hb_hz if hb_hz > 0
                                       else math.inf)
        # neighbours send as slowly as this: not stale before.  On a link whose radio reports its txbuf
        # (serial SiK) any vessel may be slowed to the floor, so every vessel there counts the floor
        lowest = d.state_floor_hz if getattr(self.fleet, "reports_radio_status", False) else r["state"]
        stale = neighbour_stale_s(self._configured_stale_s, lowest)
        if stale != self.cfg.node.neighbour_stale_s:
            log.info("vessel %d: neighbours stale after %.1f s (states at %.2f Hz or more)", self.cfg.vessel, stale,
                     lowest)
            self.cfg = dataclasses.replace(self.cfg, node=dataclasses.replace(self.cfg.node, neighbour_stale_s=stale))

    def _housekeeping(self, now: float) -> None:
        v = self.vehicle.view
        if now >= self._next_hb_s:
            self._next_hb_s = now + HEARTBEAT_PERIOD_S
            self.vehicle.heartbeat()
            # on the fleet link the vessel speaks for its vehicle: its mode and armed state
            base = 1 | (128 if v.armed else 0)
            self.fleet.send(self.codec.pack(self.codec.mod.MAVLink_heartbeat_message(
                11, 8, base, v.mode if v.mode is not None else 255, 4, 3)))
        if v.sysid is not None and now >= self._next_rates_s and not self._rates_ok(now):
            self._next_rates_s = now + RATE_RETRY_S
            for msg_id in (MSG_GLOBAL_POSITION_INT, MSG_ATTITUDE):
                self.vehicle.request_interval(msg_id, self.telemetry_rate_hz)
            self._feed_t0 = -math.inf   # judge the rates from the next full window, not the one asked in
        self._check_feeds(now)

    def _check_feeds(self, now: float) -> None:
        """A feed that arrives but too slowly (e.g. 4 Hz of 20): reported, counted and asked for again."""
        if now - self._feed_t0 < FEED_WINDOW_S:
            return
        counts = dict(self.vehicle.rx_counts)
        ids = (MSG_GLOBAL_POSITION_INT, MSG_ATTITUDE)
        slow = slow_feeds(ids, self._feed_counts, counts, now - self._feed_t0, self.telemetry_rate_hz) \
            if math.isfinite(self._feed_t0) else {}
        self._feed_t0, self._feed_counts = now, counts
        self.feed_rates_hz = slow
        if not slow or self.vehicle.view.sysid is None:
            return
        self._count("feeds_slow")
        self._warn.warn(now, "feed_slow", "vessel %d: telemetry below its %.0f Hz: %s; asking again",
                        self.cfg.vessel, self.telemetry_rate_hz,
                        ", ".join(f"{FEED_NAMES.get(i, i)} {hz:.1f} Hz" for i, hz in slow.items()))
        for msg_id in slow:
            self.vehicle.request_interval(msg_id, self.telemetry_rate_hz)

    def _rates_ok(self, now: float) -> bool:
        v = self.vehicle.view
        fresh = 2.0 / self.telemetry_rate_hz + 0.5
        return now - v.gpi_rx_s < fresh and now - v.attitude_rx_s < fresh

    def status_line(self) -> str:
        v = self.vehicle.view
        mode = MODE_NAMES.get(v.mode, str(v.mode)) if v.mode is not None else "?"
        return (f"vessel {self.cfg.vessel} mode {mode} {'armed' if v.armed else 'disarmed'} "
                f"cmd {self.counters.last_cmd[0]:.2f} m/s {self.counters.last_cmd[1]:+.2f} rad/s"
                + (f" state {1.0 / self.state_period_s:.2f} Hz (airtime {self.allocation.verdict})"
                   if self.allocation is not None else ""))
