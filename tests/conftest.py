"""The test tiers: each test is marked by the folder it lives in.

- tests/unit: pure and fast (no processes, sockets only on 127.0.0.1 inside the test's own process);
  marked ``unit``.  The whole tier runs in under 60 s.
- tests/lockstep: whole-fleet simulations in lockstep (minutes in all); marked ``lockstep`` and ``slow``.
- tests/sitl: start real processes (the CLIs, usv-sim, a whole fleet on 127.0.0.1); marked ``sitl``.

So ``-m unit``, ``-m "not sitl and not slow"`` (the same set) and ``-m "not sitl"`` keep working.
Shared helpers live in the tests.helpers package, never in a test module.
"""
from __future__ import annotations

from pathlib import Path

import pytest

from onboard.inbox import GS_SYSID
from usv_common.mavlink.codec import FleetCodec

TESTS = Path(__file__).resolve().parent
TIER_MARKS = {"unit": ("unit",), "lockstep": ("lockstep", "slow"), "sitl": ("sitl",)}


def tier_of(path: Path) -> str | None:
    """The tier folder a test file lies in (None outside the tiers)."""
    try:
        rel = Path(path).resolve().relative_to(TESTS)
    except ValueError:
        return None
    return rel.parts[0] if len(rel.parts) > 1 and rel.parts[0] in TIER_MARKS else None


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        tier = tier_of(item.path)
        for name in TIER_MARKS.get(tier or "", ()):
            item.add_marker(getattr(pytest.mark, name))


@pytest.fixture(scope="module")
def codecs() -> tuple[FleetCodec, FleetCodec]:
    """The fleet codecs of the ground station and of vessel 0 (system id 1)."""
    return FleetCodec(GS_SYSID, 190), FleetCodec(1, 191)
