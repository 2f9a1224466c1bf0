"""A fixed-rate loop that sleeps to the next deadline without drift.

Deadlines are t0 + k * period on the injected clock, so a late tick does not
push the later ones back.  A tick that starts more than one period late is
an overrun: it is counted, and the schedule skips ahead rather than running
a burst of catch-up ticks.  Period jitter (actual start minus deadline) is
recorded for p99 reporting.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, field

from usv_common.clock import Clock

log = logging.getLogger(__name__)


@dataclass
class LoopStats:
    """Ticks, overruns (a tick that started over a period late) and start lateness (s)."""

    ticks: int = 0
    overruns: int = 0
    lateness_s: list[float] = field(default_factory=list)
    busy_s: float = 0.0

    def overrun_fraction(self) -> float:
        return self.overruns / self.ticks if self.ticks else 0.0

    def lateness_p99_s(self) -> float:
        if not self.lateness_s:
            return 0.0
        v = sorted(self.lateness_s)
        return v[min(len(v) - 1, int(0.99 * len(v)))]


class RateLoop:
    """Call wait() at the top of each tick; it returns the tick's start time (clock seconds)."""

    MAX_SAMPLES = 100_000

    def __init__(self, rate_hz: float, clock: Clock) -> None:
        if not rate_hz > 0.0:
            raise ValueError(f"rate must be > 0 Hz, got {rate_hz!r}")
        self.period_s = 1.0 / rate_hz
        self.clock = clock
        self.stats = LoopStats()
        self._next: float | None = None
        self._tick_start = 0.0

    def wait(self) -> float:
        now = self.clock.now()
        if self._next is None:
            self._next = now
        else:
            self.stats.busy_s += now - self._tick_start
            if now < self._next:
                self.clock.sleep(self._next - now)
                now = self.clock.now()
        late = now - self._next
        if late > self.period_s:
            self.stats.overruns += 1
            skipped = int(late / self.period_s)
            self._next += skipped * self.period_s
            late = now - self._next
        if len(self.stats.lateness_s) < self.MAX_SAMPLES:
            self.stats.lateness_s.append(max(0.0, late))
        self.stats.ticks += 1
        start = self._next
        self._next += self.period_s
        self._tick_start = now
        return start
