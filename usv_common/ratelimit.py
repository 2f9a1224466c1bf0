"""Warnings that a flood of bad packets cannot turn into a flood of log lines."""
from __future__ import annotations

import logging
from typing import Any


class RateLimitedLog:
    """Log at most one line per key per interval; say how many were suppressed."""

    def __init__(self, logger: logging.Logger, interval_s: float = 5.0) -> None:
        self.logger = logger
        self.interval_s = interval_s
        self._last: dict[str, float] = {}
        self._suppressed: dict[str, int] = {}

    def warn(self, now_s: float, key: str, fmt: str, *args: Any, exc_info: bool = False) -> None:
        """Log ``fmt % args`` unless ``key`` was logged less than interval_s ago (s of the caller's clock);
        ``exc_info``: add the traceback being handled, as logging does."""
        last = self._last.get(key)
        if last is not None and now_s - last < self.interval_s:
            self._suppressed[key] = self._suppressed.get(key, 0) + 1
            return
        n = self._suppressed.pop(key, 0)
        self._last[key] = now_s
        suffix = f" ({n} similar suppressed)" if n else ""
        self.logger.warning(fmt + suffix, *args, exc_info=exc_info)
