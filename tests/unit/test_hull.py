"""Unit tests of sim_vehicle.hull: the pure hull dynamics (fast, table-driven)."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from sim_vehicle.hull import HullCommand, HullParams, HullState, observe, step, wrap_pi

# The paper's ideal unicycle: no lag, limits far beyond anything commanded.
IDEAL = HullParams(max_speed_m_s=5.0, max_yaw_rate_rad_s=2.0, max_accel_m_s2=1.0e6,
                   max_decel_m_s2=1.0e6, max_yaw_accel_rad_s2=1.0e6,
                   tau_speed_s=0.0, tau_yaw_rate_s=0.0)
DT_S = 0.02


def run(state: HullState, cmd: HullCommand, params: HullParams, duration_s: float,
        dt_s: float = DT_S) -> HullState:
    for _ in range(round(duration_s / dt_s)):
        state = step(state, cmd, params, dt_s)
    return state


def as_row(s: HullState) -> list[float]:
    return [s.x_m, s.y_m, s.yaw_rad, s.speed_m_s, s.yaw_rate_rad_s]


@pytest.mark.parametrize("params", [HullParams(), IDEAL], ids=["default", "ideal"])
@pytest.mark.parametrize("yaw_rad", [0.0, 1.0, -2.5])
def test_zero_command_stays_put(params: HullParams, yaw_rad: float) -> None:
    s = run(HullState(3.0, -4.0, yaw_rad), HullCommand(0.0, 0.0), params, 5.0)
    assert_allclose(as_row(s), [3.0, -4.0, yaw_rad, 0.0, 0.0], atol=1e-12)


@pytest.mark.parametrize("yaw_rad, speed_m_s, duration_s", [
    (0.0, 1.0, 10.0),            # north
    (math.pi / 2, 2.0, 3.0),     # east
    (-3.0 * math.pi / 4, 0.5, 4.0),
])
def test_straight_line_distance(yaw_rad: float, speed_m_s: float, duration_s: float) -> None:
    s = run(HullState(0.0, 0.0, yaw_rad), HullCommand(speed_m_s, 0.0), IDEAL, duration_s)
    dist = speed_m_s * duration_s
    assert_allclose([s.x_m, s.y_m], [dist * math.cos(yaw_rad), dist * math.sin(yaw_rad)], atol=1e-5)
    assert_allclose(s.yaw_rad, yaw_rad, atol=1e-12)


@pytest.mark.parametrize("speed_m_s, omega_rad_s", [(1.0, 0.5), (2.0, -0.25), (0.5, 1.0)])
@pytest.mark.parametrize("n_steps", [1000, 64, 7])
def test_circle_closes(speed_m_s: float, omega_rad_s: float, n_steps: int) -> None:
    start = HullState(10.0, 20.0, 0.3, speed_m_s, omega_rad_s)
    period_s = 2.0 * math.pi / abs(omega_rad_s)
    n = n_steps
    s, max_r_err = start, 0.0
    radius_m = speed_m_s / abs(omega_rad_s)
    # Circle centre: to starboard (right, +90 deg of yaw) for clockwise (+) omega.
    side = math.copysign(1.0, omega_rad_s)
    cx = start.x_m + radius_m * math.cos(start.yaw_rad + side * math.pi / 2)
    cy = start.y_m + radius_m * math.sin(start.yaw_rad + side * math.pi / 2)
    for _ in range(n):
        s = step(s, HullCommand(speed_m_s, omega_rad_s), IDEAL, period_s / n)
        max_r_err = max(max_r_err, abs(math.hypot(s.x_m - cx, s.y_m - cy) - radius_m))
    assert_allclose(as_row(s), as_row(start), atol=1e-9)
    assert max_r_err < 1e-9  # exact arc: every point on the circle, even with coarse steps


@pytest.mark.parametrize("cmd, expect", [
    (HullCommand(9.0, 0.0), (2.0, 0.0)),
    (HullCommand(-1.0, 0.0), (0.0, 0.0)),       # no reverse
    (HullCommand(1.0, 3.0), (1.0, 0.5)),
    (HullCommand(1.0, -3.0), (1.0, -0.5)),
    (HullCommand(9.0, -9.0), (2.0, -0.5)),
])
def test_saturation(cmd: HullCommand, expect: tuple[float, float]) -> None:
    s = run(HullState(0.0, 0.0, 0.0), cmd, HullParams(), 20.0)
    assert_allclose([s.speed_m_s, s.yaw_rate_rad_s], expect, atol=1e-9)


@pytest.mark.parametrize("tau_s, dt_s", [(0.5, 0.01), (0.5, 0.5), (2.0, 0.1), (0.3, 0.3)])
def test_lag_reaches_63_percent_after_tau(tau_s: float, dt_s: float) -> None:
    params = dataclasses.replace(IDEAL, tau_speed_s=tau_s, tau_yaw_rate_s=tau_s)
    s = run(HullState(0.0, 0.0, 0.0), HullCommand(2.0, 1.0), params, tau_s, dt_s)
    frac = 1.0 - math.exp(-1.0)
    assert_allclose([s.speed_m_s, s.yaw_rate_rad_s], [2.0 * frac, 1.0 * frac], rtol=1e-9)


@pytest.mark.parametrize("v0, v_cmd, rate, t_s, v_expect", [
    (0.0, 2.0, 0.5, 2.0, 1.0),    # accelerating at max_accel
    (2.0, 0.0, 1.0, 1.0, 1.0),    # braking at max_decel
    (2.0, 0.0, 1.0, 3.0, 0.0),    # then at rest, no overshoot
])
def test_speed_accel_limit(v0: float, v_cmd: float, rate: float, t_s: float, v_expect: float) -> None:
    params = dataclasses.replace(HullParams(), tau_speed_s=0.0)
    s = run(HullState(0.0, 0.0, 0.0, v0), HullCommand(v_cmd, 0.0), params, t_s)
    assert_allclose(s.speed_m_s, v_expect, atol=1e-9)
    # Distance of a linear ramp to/from v_expect (then at rest).
    t_move = min(t_s, abs(v_cmd - v0) / rate)
    assert_allclose(s.x_m, 0.5 * (v0 + (v0 + math.copysign(rate, v_cmd - v0) * t_move)) * t_move, atol=1e-9)


def test_yaw_accel_limit_and_lag_combined() -> None:
    # tau 0.3 s, 1 rad/s^2: from rest toward 0.5 rad/s the ramp lasts until the error is 0.3.
    params = dataclasses.replace(HullParams(), tau_yaw_rate_s=0.3)
    s = run(HullState(0.0, 0.0, 0.0), HullCommand(0.0, 0.5), params, 0.2)
    assert_allclose(s.yaw_rate_rad_s, 0.2, atol=1e-9)
    s = run(s, HullCommand(0.0, 0.5), params, 0.3)
    assert_allclose(s.yaw_rate_rad_s, 0.5 - 0.3 * math.exp(-1.0), atol=1e-9)


@pytest.mark.parametrize("current, wind", [((0.3, 0.0), (0.0, 0.0)), ((0.1, -0.2), (0.05, 0.05))])
def test_drift(current: tuple[float, float], wind: tuple[float, float]) -> None:
    params = HullParams(current_north_m_s=current[0], current_east_m_s=current[1],
                        wind_drift_north_m_s=wind[0], wind_drift_east_m_s=wind[1])
    s = run(HullState(0.0, 0.0, 1.0), HullCommand(0.0, 0.0), params, 10.0)
    assert_allclose([s.x_m, s.y_m, s.yaw_rad],
                    [10.0 * (current[0] + wind[0]), 10.0 * (current[1] + wind[1]), 1.0], atol=1e-9)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("which", ["speed", "yaw_rate"])
def test_non_finite_command_decelerates(bad: float, which: str) -> None:
    params = HullParams()
    moving = HullState(0.0, 0.0, 0.0, speed_m_s=2.0, yaw_rate_rad_s=0.4)
    cmd = HullCommand(bad, 0.1) if which == "speed" else HullCommand(1.5, bad)
    s = step(moving, cmd, params, DT_S)
    assert s.speed_m_s < moving.speed_m_s
    assert abs(s.yaw_rate_rad_s) < abs(moving.yaw_rate_rad_s)
    s = run(s, cmd, params, 10.0)
    # The lag's exponential tail: exp(-19) of the knee error after 10 s.
    assert_allclose([s.speed_m_s, s.yaw_rate_rad_s], [0.0, 0.0], atol=1e-7)
    assert all(math.isfinite(v) for v in as_row(s))


@pytest.mark.parametrize("dt_s", [0.0, -0.01, math.nan, math.inf])
def test_bad_dt_raises(dt_s: float) -> None:
    with pytest.raises(ValueError, match="dt_s"):
        step(HullState(0.0, 0.0, 0.0), HullCommand(1.0, 0.0), HullParams(), dt_s)


@pytest.mark.parametrize("angle, expect", [
    (0.0, 0.0), (math.pi, math.pi), (-math.pi, math.pi), (3 * math.pi, math.pi),
    (2 * math.pi + 0.5, 0.5), (-2 * math.pi - 0.5, -0.5),
])
def test_wrap_pi(angle: float, expect: float) -> None:
    assert_allclose(wrap_pi(angle), expect, atol=1e-12)


def test_yaw_stays_wrapped() -> None:
    s = run(HullState(0.0, 0.0, 3.0), HullCommand(1.0, 0.5), IDEAL, 30.0)
    assert -math.pi < s.yaw_rad <= math.pi


def test_noise_deterministic_with_seed() -> None:
    params = HullParams(position_noise_m=0.5, heading_noise_rad=0.05)
    state = HullState(1.0, 2.0, 3.1)
    a = [observe(state, params, np.random.default_rng(7)) for _ in range(3)]
    rng1, rng2 = np.random.default_rng(11), np.random.default_rng(11)
    seq1 = [observe(state, params, rng1) for _ in range(200)]
    seq2 = [observe(state, params, rng2) for _ in range(200)]
    assert a[0] == a[1] == a[2]
    assert_allclose(seq1, seq2, rtol=0, atol=0)
    xy = np.array(seq1)[:, :2] - [1.0, 2.0]
    assert_allclose(xy.std(), 0.5, rtol=0.15)
    assert all(-math.pi < yaw <= math.pi for _, _, yaw in seq1)


def test_no_noise_draws_nothing() -> None:
    rng = np.random.default_rng(3)
    before = rng.bit_generator.state
    assert observe(HullState(1.0, 2.0, 0.5), HullParams(), rng) == (1.0, 2.0, 0.5)
    assert rng.bit_generator.state == before


def test_step_is_deterministic() -> None:
    params = HullParams(current_north_m_s=0.1, tau_speed_s=0.7)
    cmds = [HullCommand(1.0 + 0.5 * math.sin(k / 10), 0.4 * math.cos(k / 7)) for k in range(500)]
    runs = []
    for _ in range(2):
        s = HullState(0.0, 0.0, 0.0)
        for c in cmds:
            s = step(s, c, params, DT_S)
        runs.append(s)
    assert runs[0] == runs[1]


@pytest.mark.parametrize("overrides, match", [
    ({}, None),
    ({"max_speed_m_s": 0.0}, "max_speed_m_s.*out of range"),
    ({"tau_speed_s": -1.0}, "tau_speed_s"),
    ({"max_accel_m_s2": math.nan}, "max_accel_m_s2.*finite"),
    ({"current_north_m_s": 1.5, "wind_drift_north_m_s": 0.6}, "drift"),
])
def test_params_check(overrides: dict[str, float], match: str | None) -> None:
    params = HullParams(**overrides)
    if match is None:
        params.check()
    else:
        with pytest.raises(ValueError, match=match):
            params.check()


def test_params_metadata_declared() -> None:
    for f in dataclasses.fields(HullParams):
        assert set(f.metadata) >= {"unit", "min", "max", "doc"}, f.name
        if "choices" in f.metadata:
            assert f.default in f.metadata["choices"], f.name
        else:
            assert f.metadata["min"] <= f.default <= f.metadata["max"], f.name
