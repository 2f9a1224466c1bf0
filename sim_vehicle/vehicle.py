"""One simulated hull on its link, and the fixed-rate loop that ticks the hulls.

* :class:`SimVehicle` - one hull: link + server + the physics of ``plant.step``.
* :func:`run` - the fixed-rate loop: ticks at ``sim_rate_hz`` of simulated time,
  on a drift-free wall-clock schedule ``speedup`` times faster than real time.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Protocol
from collections.abc import Callable, Iterable, Sequence

import numpy as np

from sim_vehicle import plant, sensors, water
from sim_vehicle.errors import SimValueError
from sim_vehicle.hull import HullParams, HullState, observe
from sim_vehicle.link import Link, Message
from sim_vehicle.server import Home, NavSolution, VehicleServer, _TIME_EPS_S
from usv_common.clock import Clock
from usv_common.geometry import wrap_pi

log = logging.getLogger(__name__)


class MessageLink(Protocol):
    """What :class:`SimVehicle` needs of a link (a :class:`Link`, or a test double)."""

    def poll(self) -> list[Message]: ...
    def send(self, msg: Message) -> None: ...


class SimVehicle:
    """One simulated hull: its link, its autopilot (VehicleServer), its sensors and its physics.

    The water is a function of simulated time and ``current_seed`` (every vehicle with the same
    parameters sees the same current); the receiver's and compass's errors draw from ``rng``.
    """

    def __init__(self, server: VehicleServer, hull: HullParams, link: MessageLink | None,
                 rng: np.random.Generator, initial: HullState) -> None:
        if hull != server.hull:
            raise SimValueError("SimVehicle: hull must be the server's (a PARAM_SET changes both through the server)")
        self.server = server
        self.link = link
        self.rng = rng
        self.state: plant.PlantState = plant.initial(hull, initial.x_m, initial.y_m, initial.yaw_rad) \
            if hull.model != "unicycle" else initial
        self._vel_n_m_s = 0.0
        self._vel_e_m_s = 0.0
        self._water_rng = water.water_rng(hull)
        self._water = water.water_init(hull, self._water_rng)
        self._sensors = sensors.sensors_init(hull, rng)
        self._ideal_sensors = hull.gnss == "ideal" and hull.compass == "ideal"
        self._last_sense_s: float | None = None

    @property
    def hull(self) -> HullParams:
        """The hull's parameters as set now (SIM_* and ATC_* parameters apply live)."""
        return self.server.hull

    def nav_solution(self, now_s: float | None = None) -> NavSolution:
        """Measured pose (receiver and compass errors) and the last step's ground velocity."""
        x_m, y_m, yaw_rad = observe(self.state, self.hull, self.rng)
        vn, ve = self._vel_n_m_s, self._vel_e_m_s
        if not self._ideal_sensors:
            dt_s = 0.0 if self._last_sense_s is None or now_s is None else max(now_s - self._last_sense_s, 0.0)
            self._last_sense_s = now_s
            self._sensors, (x_m, y_m, yaw_rad, vn, ve) = sensors.sense(
                self._sensors, x_m, y_m, yaw_rad, vn, ve, self.hull, self.rng, max(dt_s, 1e-6))
        return NavSolution(x_m, y_m, yaw_rad, self.state.speed_m_s, self.state.yaw_rate_rad_s, vn, ve)

    def tick(self, now_s: float, dt_s: float) -> None:
        """Receive, control, send, then advance the physics from now_s to now_s + dt_s."""
        if self.link is not None:
            for msg in self.link.poll():
                self.server.handle(msg, now_s)
        nav = self.nav_solution(now_s)
        cmd = self.server.control(now_s, nav)
        if self.link is not None:
            for msg in self.server.outgoing(now_s, nav):
                self.link.send(msg)
        prev = self.state
        self._water, current = water.current_at(self._water, self.hull, self._water_rng, now_s)
        self.state = plant.step(prev, cmd, self.hull, dt_s, current)
        # GPS-like ground velocity: the mean over the step, drift included.
        self._vel_n_m_s = (self.state.x_m - prev.x_m) / dt_s
        self._vel_e_m_s = (self.state.y_m - prev.y_m) / dt_s


# ===================================================================== loop
@dataclass
class LoopStats:
    """How well the loop kept its schedule."""

    ticks: int = 0
    late_ticks: int = 0          # started more than one tick period behind schedule
    resyncs: int = 0             # schedule re-anchored after falling too far behind
    max_lateness_s: float = 0.0  # wall seconds


RESYNC_AFTER_S = 1.0             # wall seconds behind schedule before giving up catching up


def run(vehicles: Sequence[SimVehicle], *, sim_rate_hz: float, speedup: float, duration_s: float,
        clock: Clock, should_stop: Callable[[], bool] = lambda: False) -> LoopStats:
    """Tick every vehicle at sim_rate_hz of simulated time until duration_s (0 = forever).

    Simulated time is tick count / sim_rate_hz, so it never drifts; tick k is
    due at wall time t0 + k / (sim_rate_hz * speedup).  A late tick runs at
    once (catching up); more than RESYNC_AFTER_S behind, the schedule is
    re-anchored and simulated time slows down rather than bursting.  ``clock`` is a real-time
    (monotonic) clock, e.g. usv_common.clock.MonotonicClock: the speed-up is applied here.
    """
    if not (sim_rate_hz > 0.0 and math.isfinite(sim_rate_hz)):
        raise SimValueError(f"run: sim_rate_hz must be finite and > 0, got {sim_rate_hz!r}")
    if not (speedup > 0.0 and math.isfinite(speedup)):
        raise SimValueError(f"run: speedup must be finite and > 0, got {speedup!r}")
    dt_s = 1.0 / sim_rate_hz
    wall_dt_s = dt_s / speedup
    stats = LoopStats()
    t0 = clock.now()
    k = 0
    while not should_stop():
        now_s = k * dt_s
        if duration_s > 0.0 and now_s >= duration_s - _TIME_EPS_S:
            break
        for vehicle in vehicles:
            vehicle.tick(now_s, dt_s)
        k += 1
        stats.ticks = k
        delay_s = t0 + k * wall_dt_s - clock.now()
        if delay_s > 0.0:
            clock.sleep(delay_s)
            continue
        lateness_s = -delay_s
        stats.max_lateness_s = max(stats.max_lateness_s, lateness_s)
        if lateness_s > RESYNC_AFTER_S:
            stats.resyncs += 1
            t0 = clock.now() - k * wall_dt_s
        elif lateness_s > wall_dt_s:
            stats.late_ticks += 1
    return stats


def initial_state(home: Home) -> HullState:
    """At rest at the origin of its own frame, pointing along the home heading."""
    return HullState(0.0, 0.0, wrap_pi(math.radians(home.heading_deg)))


def close_all(links: Iterable[Link]) -> None:
    """Close every link, logging (not raising) a failure."""
    for link in links:
        try:
            link.close()
        except OSError as exc:
            log.warning("%s: close failed: %s", link.connection, exc)
