"""The one rate-limited log (usv_common.ratelimit): one line per key per interval, the held-back count
told with the next line, a traceback when asked."""
from __future__ import annotations

import logging

import pytest

from usv_common.ratelimit import RateLimitedLog


def test_one_line_per_key_per_interval_then_the_count_held_back(caplog: pytest.LogCaptureFixture) -> None:
    warn = RateLimitedLog(logging.getLogger("t.ratelimit"), interval_s=5.0)
    with caplog.at_level(logging.WARNING, "t.ratelimit"):
        for t in (0.0, 1.0, 4.9):
            warn.warn(t, "bad", "bad packet %d", int(t))
        warn.warn(2.0, "send", "send failed")          # another key is not held back by the first
        warn.warn(5.0, "bad", "bad packet %d", 5)
    assert [r.getMessage() for r in caplog.records] == [
        "bad packet 0", "send failed", "bad packet 5 (2 similar suppressed)"]


def test_exc_info_carries_the_traceback(caplog: pytest.LogCaptureFixture) -> None:
    warn = RateLimitedLog(logging.getLogger("t.ratelimit"))
    with caplog.at_level(logging.WARNING, "t.ratelimit"):
        try:
            raise KeyError("boom")
        except KeyError:
            warn.warn(0.0, "handler", "handler failed", exc_info=True)
        warn.warn(10.0, "other", "no traceback")
    assert caplog.records[0].exc_info is not None and caplog.records[0].exc_info[0] is KeyError
    assert not caplog.records[1].exc_info
