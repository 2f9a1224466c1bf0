"""The tests' own scaffolding: scenario_with refuses what is not there, and every test module lies in a tier."""
from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from groundstation.scenario import load_scenario
from tests.conftest import TESTS, TIER_MARKS, tier_of
from tests.helpers.scenario import GOOD, SC, ScenarioEditError, scenario_with, write_scenario
from tests.helpers.sitl import guard_s, position_at, wait_sim, wait_until


def test_without_edits_the_scenario_loads_the_same(tmp_path: Path) -> None:
    src = SC / "three_line.yaml"
    copy = write_scenario(tmp_path / "three_line.yaml", src)
    assert yaml.safe_load(copy.read_text()) == yaml.safe_load(src.read_text())
    a, b = load_scenario(copy), load_scenario(src)
    assert (a.name, a.duration_s, a.vessels, a.raw_params) == (b.name, b.duration_s, b.vessels, b.raw_params)


@pytest.mark.parametrize("edits, expect", [
    ({"duration_s": 150}, {"duration_s": 150}),
    ({"params.reference.cruise_speed_m_s": 0.8}, {"params": {"reference": {"cruise_speed_m_s": 0.8}}}),
    ({"params": {"reference": {"cruise_speed_m_s": 0.8}}}, {"params": {"reference": {"cruise_speed_m_s": 0.8}}}),
    ({"formation.shapes.triangle.0": [6, 0]}, {"formation": {"shapes": {"triangle": [[6, 0], [0, 5], [0, -5]]}}}),
    ({"remove": ["params.reference"]}, {"params": {}}),
    ({"add": {"params.hull": {"position_noise_m": 0.1}}}, {"params": {"hull": {"position_noise_m": 0.1}}}),
])
def test_edits_land_where_they_are_named(edits: dict, expect: dict) -> None:
    doc = yaml.safe_load(scenario_with(SC / "three_line.yaml", **edits))
    base = yaml.safe_load((SC / "three_line.yaml").read_text())

    def check(want: dict, got: dict, was: dict) -> None:
        for k, v in want.items():
            if isinstance(v, dict) and v:
                check(v, got[k], was.get(k, {}))
            else:
                assert got[k] == v, k
        # nothing else changed at this level
        assert {k: v for k, v in got.items() if k not in want} == {k: v for k, v in was.items() if k not in want}
    check(expect, doc, base)


@pytest.mark.parametrize("edits, words", [
    ({"duration": 150}, "no key 'duration'"),                       # a typo of duration_s
    ({"params.leader.c1": 1.0}, "no key 'leader'"),                 # not in this file
    ({"params": {"referense": {"cruise_speed_m_s": 1.0}}}, "no key 'referense'"),
    ({"formation.shapes.triangle.5": [1, 1]}, "no item '5'"),
    ({"duration_s.x": 1}, "not a mapping or list"),
    ({"remove": ["schedule"]}, "no key 'schedule'"),
    ({"add": {"duration_s": 5}}, "already there"),
    ({"add": {"nowhere.key": 5}}, "no key 'nowhere'"),
])
def test_a_key_that_is_not_there_is_refused(edits: dict, words: str) -> None:
    with pytest.raises(ScenarioEditError, match=words):
        scenario_with(SC / "three_line.yaml", **edits)


def test_text_is_edited_as_well_as_a_file() -> None:
    assert yaml.safe_load(scenario_with(GOOD, add={"vessels.count": 4}))["vessels"]["count"] == 4
    with pytest.raises(ScenarioEditError):
        scenario_with("just a string", duration_s=1)


def test_every_test_module_lies_in_a_tier() -> None:
    # a test file outside the tier folders would not run (testpaths lists the tiers)
    stray = [p.relative_to(TESTS) for p in TESTS.rglob("test_*.py") if tier_of(p) is None]
    assert not stray, f"not in tests/unit, tests/lockstep or tests/sitl: {stray}"
    assert set(TIER_MARKS) == {"unit", "lockstep", "sitl"}


class FakeClock:
    """A vehicle clock that advances 1 s (simulated) each time it is read."""

    def __init__(self) -> None:
        self.t = 0.0

    @property
    def sim_s(self) -> float:
        self.t += 1.0
        return self.t


def test_waits_are_deadlines_in_simulated_time() -> None:
    clock = FakeClock()
    assert wait_sim(clock, 5.0, each=lambda: None) >= 5.0
    with pytest.raises(AssertionError, match="not within 3 s"):
        wait_until(lambda: False, "nothing", clock=clock, sim_s=3.0, each=lambda: None)
    seen = []
    wait_until(lambda: len(seen) > 2, "three looks", clock=clock, sim_s=10.0, each=lambda: seen.append(1))
    assert guard_s(100.0) > 100.0 / 5.0     # the wall-clock guard leaves room for slow simulators


def test_position_at_is_the_last_at_or_before() -> None:
    rows = [(1.0, 0.0, 0.0), (2.0, 1.0, 0.0)]
    assert position_at(rows, 1.5) == (0.0, 0.0) and position_at(rows, 2.0) == (1.0, 0.0)
    assert all(v != v for v in position_at(rows, 0.5))   # NaN before the first
