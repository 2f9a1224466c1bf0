"""Clocks, injected into every loop: never wall time for control.

MonotonicClock for the field; ScaledClock runs S times faster than the
monotonic clock for SITL with a speed-up (every process of a run is given
the same S); sleeping is done on the same scale.
"""
from __future__ import annotations

import time
from typing import Protocol

from usv_common.params import ParamError


class Clock(Protocol):
    """The one clock protocol of every loop: seconds now, and a sleep on the same scale."""

    def now(self) -> float: ...
    def sleep(self, seconds: float) -> None: ...


class MonotonicClock:
    """Seconds of the OS monotonic clock."""

    def now(self) -> float:
        return time.monotonic()

    def sleep(self, seconds: float) -> None:
        if seconds > 0.0:
            time.sleep(seconds)


class ScaledClock:
    """Simulated seconds advancing speedup times faster than the monotonic clock."""

    def __init__(self, speedup: float = 1.0) -> None:
        if not speedup > 0.0:
            raise ParamError(f"ScaledClock.speedup: must be > 0, got {speedup!r}")
        self.speedup = speedup
        self._t0 = time.monotonic()

    def now(self) -> float:
        return (time.monotonic() - self._t0) * self.speedup

    def sleep(self, seconds: float) -> None:
        if seconds > 0.0:
            time.sleep(seconds / self.speedup)
