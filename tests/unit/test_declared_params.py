"""One declared-parameter checker: a group built in code or loaded from YAML, and a scenario's own keys,
are held to the same rule (usv_common.params.judge) and refused with the same reason."""
from __future__ import annotations

import dataclasses
import math
from typing import Any

import pytest

from sim_vehicle.hull import HullParams
from sim_vehicle.params import ServerParams
from groundstation.scenario import parse_scenario
from usv_common.errors import ConfigError, UsvError
from usv_common.params import ParamError, build, check_declared


@pytest.mark.parametrize("cls, name, value, reason", [
    (HullParams, "max_speed_m_s", 99, "99 is out of range, allowed [0.1, 20.0] m/s"),
    (HullParams, "max_speed_m_s", 0.0, "0.0 is out of range, allowed [0.1, 20.0] m/s"),
    (HullParams, "tau_speed_s", "fast", "expected a number in [0.0, 30.0] s, got 'fast'"),
    (HullParams, "tau_speed_s", math.nan, "expected a finite number in [0.0, 30.0] s, got nan"),
    (HullParams, "tau_speed_s", True, "expected a number in [0.0, 30.0] s, got True"),
    (HullParams, "current_seed", 1.5, "expected an integer in [0, 2147483647], got 1.5"),
    (HullParams, "model", "catamaran", "expected one of 'unicycle', 'otter', got 'catamaran'"),
    (ServerParams, "guid_timeout_s", 0, "0 is out of range, allowed [0.1, 60.0] s"),
    (ServerParams, "fs_action", 7, "7 is out of range, allowed [0, 6]"),
    (ServerParams, "wp_speed_m_s", math.inf, "expected a finite number in [0.1, 20.0] m/s, got inf"),
])
def test_code_and_yaml_refuse_a_value_with_the_same_reason(cls: type, name: str, value: Any, reason: str) -> None:
    obj = dataclasses.replace(cls(), **{name: value})
    with pytest.raises(ParamError) as in_code:
        check_declared(obj)
    assert str(in_code.value) == f"{cls.__name__}.{name}: {reason}"
    assert isinstance(in_code.value, UsvError) and isinstance(in_code.value, ValueError)
    with pytest.raises(ValueError, match=r"^" + cls.__name__):
        obj.check()                       # the group's own check runs the same rule first
    with pytest.raises(ConfigError) as in_yaml:
        build(cls, {name: value}, "cfg.yaml", "hull")
    assert str(in_yaml.value) == f"cfg.yaml: hull.{name}: {reason}"


@pytest.mark.parametrize("cls", [HullParams, ServerParams])
def test_the_defaults_fit_their_declarations(cls: type) -> None:
    check_declared(cls())
    cls().check()


def test_a_value_on_the_boundary_is_accepted_and_coerced() -> None:
    hull = build(HullParams, {"max_speed_m_s": 20, "current_seed": 0}, "cfg.yaml")
    assert hull.max_speed_m_s == 20.0 and isinstance(hull.max_speed_m_s, float)
    assert hull.current_seed == 0 and isinstance(hull.current_seed, int)


MINIMAL_SCENARIO: dict[str, Any] = {
    "duration_s": 10, "formation": {"shapes": {"triangle": [[5, 0], [0, 5], [0, -5]]}},
    "vessels": {"start": {"random": {"x_m": [-20, 20], "y_m": [-25, 25], "min_spacing_m": 3.0}}},
    "path": {"type": "line"}}


@pytest.mark.parametrize("override, key, reason", [
    ({"duration_s": "soon"}, "duration_s", "expected a number in [0.1, 1000000.0], got 'soon'"),
    ({"duration_s": 0}, "duration_s", "0 is out of range, allowed [0.1, 1000000.0]"),
    ({"seed": 1.5}, "seed", "expected an integer in [0, 4294967295], got 1.5"),
    ({"seed": -1}, "seed", "-1 is out of range, allowed [0, 4294967295]"),
])
def test_a_scenario_key_outside_the_parameter_groups_is_held_to_the_same_rule(
        override: dict[str, Any], key: str, reason: str) -> None:
    data = {**MINIMAL_SCENARIO, **override}
    with pytest.raises(ConfigError) as refused:
        parse_scenario(data, "s.yaml")
    assert str(refused.value) == f"s.yaml: {key}: {reason}"
