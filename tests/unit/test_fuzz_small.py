"""A small run of benchmarks/fuzz_receive.py: hostile inputs through every receive path, nothing escapes.

The full run (100,000 inputs per path) is `python benchmarks/fuzz_receive.py`.
"""
from __future__ import annotations

import pytest

from benchmarks.fuzz_receive import PathResult, fuzz_onboard, run

N = 1500   # per path: about 6,000 hostile inputs in all


@pytest.fixture(scope="module")
def results() -> dict[str, PathResult]:
    names = ["onboard", "vehicle", "gs", "sim", "signed"]
    return dict(zip(names, run(N, seed=1, paths=names)))


def _escaped(r: PathResult, skip: str = "") -> dict[str, int]:
    return {k: v for k, v in r.escaped.items() if not (skip and k.startswith(skip))}


@pytest.mark.parametrize("path", ["onboard", "vehicle", "gs"])
def test_nothing_escapes_and_every_command_is_within_limits(results: dict[str, PathResult], path: str) -> None:
    r = results[path]
    assert r.hostile >= N
    assert len(r.categories) >= 15, r.categories          # every kind of input was tried
    assert _escaped(r) == {}, r.first_failures
    assert r.violations == 0, r.first_failures
    assert r.max_speed_m_s <= 2.0 + 1e-9 and r.max_abs_yaw_rate_rad_s <= 0.5 + 1e-9


def test_the_onboard_node_was_steering_through_the_hostile_traffic(results: dict[str, PathResult]) -> None:
    r = results["onboard"]
    assert r.commands == N and r.active_commands > 0.8 * N   # the limits were tested on live commands
    assert r.rejected > 0.2 * N                               # and the inbox did reject the hostile ones


def test_vehicle_link_fix_drives_the_node_within_limits(results: dict[str, PathResult]) -> None:
    r = results["vehicle"]
    assert r.commands > 0 and r.active_commands == r.commands


def test_ground_station_broadcasts_stay_well_formed(results: dict[str, PathResult]) -> None:
    r = results["gs"]
    assert not any(k.startswith("GroundStation broadcast") for k in r.escaped)
    assert r.rejected > 0.2 * N


def test_simulator_handlers_and_control_contain_everything(results: dict[str, PathResult]) -> None:
    r = results["sim"]
    assert _escaped(r, skip="reply pack") == {}, r.first_failures
    assert r.violations == 0, r.first_failures            # the hull stays within its limits
    assert r.contained == 0


def test_a_signed_fleet_link_accepts_every_genuine_message_and_nothing_else(results: dict[str, PathResult]) -> None:
    r = results["signed"]
    assert r.escaped == {}, r.notes          # includes: accepted count == genuine count
    assert {"wrong_key", "replayed", "altered", "future_timestamp"} <= set(r.categories)


def test_simulator_replies_always_pack(results: dict[str, PathResult]) -> None:
    assert _escaped(results["sim"]) == {}, results["sim"].first_failures


def test_same_seed_same_run() -> None:
    a, b, c = fuzz_onboard(300, 5), fuzz_onboard(300, 5), fuzz_onboard(300, 6)
    key = lambda r: (dict(r.categories), r.rejected, r.active_commands, r.max_speed_m_s, r.max_abs_yaw_rate_rad_s)
    assert key(a) == key(b)
    assert dict(a.categories) != dict(c.categories)
