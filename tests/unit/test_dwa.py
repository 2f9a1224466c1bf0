"""The DWA of the reference point (eqs. 15-21): window, constraints, scoring, the loop reference."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from planner.dwa import (DwaInputError, DwaParams, DwaState, dwa_evaluate, dwa_plan, dynamic_window,
                               sample_grid)
from simulation.dwa_reference import dwa_plan_loop
from usv_common.errors import ConfigError
from usv_common.params import build

NO_OBS = np.zeros((0, 5))
# A small grid keeps the loop reference fast in the agreement test.
SMALL = DwaParams(v_samples=5, omega_samples=7, horizon_s=2.0, step_s=0.2)


def _random_case(rng: np.random.Generator) -> tuple:
    """One random planning problem: state, goal, obstacles (some moving), body, rim, limit, params, prefer."""
    state = DwaState(float(rng.uniform(-15, 15)), float(rng.uniform(-15, 15)), float(rng.uniform(-4, 4)),
                     float(rng.uniform(0.0, 1.6)), float(rng.uniform(-0.35, 0.35)))
    k = int(rng.integers(0, 7))
    moving = rng.random(k) < 0.4
    obs = np.column_stack([
        state.x_m + rng.uniform(-14, 14, k), state.y_m + rng.uniform(-14, 14, k), rng.uniform(0.3, 4.0, k),
        np.where(moving, rng.uniform(-1.2, 1.2, k), 0.0), np.where(moving, rng.uniform(-1.2, 1.2, k), 0.0)])
    near_goal = rng.random() < 0.15
    spread = 2.5 if near_goal else 30.0
    goal = (state.x_m + float(rng.uniform(-spread, spread)), state.y_m + float(rng.uniform(-spread, spread)))
    params = dataclasses.replace(SMALL, evaluation=str(rng.choice(["improved", "original"])),
                                 reversal_penalty=float(rng.choice([0.0, 0.2, 1.0])))
    return (state, goal, obs, float(rng.uniform(0.5, 5.0)), float(rng.uniform(0.0, 4.0)),
            float(rng.uniform(1.6, 2.5)), params, int(rng.integers(-1, 2)))


def test_vectorised_and_loop_pick_the_same_command_on_1000_random_states() -> None:
    rng = np.random.default_rng(20240613)
    statuses: dict[str, int] = {}
    partial = 0
    near = 0
    for _ in range(1000):
        state, goal, obs, body, rim, limit, params, prefer = _random_case(rng)
        a = dwa_plan(state, goal, obs, body, rim, limit, params, prefer)
        b = dwa_plan_loop(state, goal, obs, body, rim, limit, params, prefer)
        assert (a.speed_m_s, a.yaw_rate_rad_s, a.status, a.admissible, a.samples) == \
            (b.speed_m_s, b.yaw_rate_rad_s, b.status, b.admissible, b.samples), (state, goal, obs)
        assert_allclose(a.min_clearance_m, b.min_clearance_m, rtol=0, atol=1e-9)
        if math.isfinite(a.score):
            assert_allclose(a.score, b.score, rtol=0, atol=1e-9)
        statuses[a.status] = statuses.get(a.status, 0) + 1
        partial += 0 < a.admissible < a.samples
        near += a.status == "ok" and a.min_clearance_m < params.saturation_m()
    # The random set exercises every branch, and obstacles that matter.
    assert statuses.get("ok", 0) > 500
    assert statuses.get("no_admissible", 0) >= 10
    assert statuses.get("at_goal", 0) >= 10
    assert partial >= 30
    assert near >= 100, near


@pytest.mark.parametrize("speed, rate", [(0.0, 0.0), (0.8, 0.1), (1.5, -0.3), (1.5, 0.3), (3.0, 0.0), (0.02, -0.29)])
def test_window_is_vm_cap_vd_eqs_16_17(speed: float, rate: float) -> None:
    p = DwaParams()
    state = DwaState(0.0, 0.0, 0.3, speed, rate)
    win = dynamic_window(state, 100.0, p)
    dt = p.plan_period_s
    assert p.v_min_m_s <= win.v_lo_m_s <= win.v_hi_m_s <= p.v_max_m_s
    assert -p.omega_max_rad_s <= win.omega_lo_rad_s <= win.omega_hi_rad_s <= p.omega_max_rad_s
    if p.v_min_m_s <= speed <= p.v_max_m_s:
        assert win.v_lo_m_s >= speed - p.decel_m_s2 * dt - 1e-12
        assert win.v_hi_m_s <= speed + p.accel_m_s2 * dt + 1e-12
    assert win.omega_lo_rad_s >= rate - p.yaw_accel_rad_s2 * dt - 1e-12
    assert win.omega_hi_rad_s <= rate + p.yaw_accel_rad_s2 * dt + 1e-12
    ev = dwa_evaluate(state, (100.0, 0.0), NO_OBS, 1.0, 0.0, 10.0, p)
    assert np.all((ev.speed_m_s >= win.v_lo_m_s - 1e-12) & (ev.speed_m_s <= win.v_hi_m_s + 1e-12))
    assert np.all((ev.yaw_rate_rad_s >= win.omega_lo_rad_s - 1e-12) & (ev.yaw_rate_rad_s <= win.omega_hi_rad_s + 1e-12))
    assert len(ev.speed_m_s) == p.v_samples * p.omega_samples


def test_symmetric_grid_has_exact_zero_and_is_antisymmetric() -> None:
    g = sample_grid(-0.05, 0.05, 31)
    assert g[15] == 0.0
    assert np.array_equal(g, -g[::-1])
    assert_allclose(sample_grid(0.2, 0.4, 1), [0.3])


def test_va_eq_18_admissible_speed_and_turn_rate_respect_the_clearance() -> None:
    p = DwaParams()
    obs = np.array([[6.0, 6.5, 2.0, 0.0, 0.0]])                   # to starboard, 1.5 m clear of the body
    state = DwaState(0.0, 0.0, 0.0, 1.2, 0.0)
    ev = dwa_evaluate(state, (30.0, 0.0), obs, 3.0, 0.0, 10.0, p)
    adm = ev.admissible
    assert adm.any() and not adm.all()
    c = ev.clearance_m[adm]
    assert np.all(c >= 0.0)
    assert np.all(ev.speed_m_s[adm] <= np.sqrt(2.0 * c * p.decel_m_s2) + 1e-12)
    assert np.all(np.abs(ev.yaw_rate_rad_s[adm]) <= np.sqrt(2.0 * c * p.yaw_accel_rad_s2) + 1e-12)


def test_rim_constraint_keeps_the_outermost_slot_within_a_vessels_top_speed() -> None:
    p = DwaParams()
    state = DwaState(0.0, 0.0, 0.0, 1.5, 0.1)
    rim, limit = 5.0, 2.0
    ev = dwa_evaluate(state, (0.0, 40.0), NO_OBS, 6.0, rim, limit, p)
    adm = ev.admissible
    assert np.all(ev.speed_m_s[adm] + np.abs(ev.yaw_rate_rad_s[adm]) * rim <= limit + 1e-12)
    assert not ev.rim_ok.all()
    res = dwa_plan(state, (0.0, 40.0), NO_OBS, 6.0, rim, limit, p)
    assert res.speed_m_s + abs(res.yaw_rate_rad_s) * rim <= limit + 1e-12
    # Without the rim the same goal (to starboard) is turned to faster.
    free = dwa_plan(state, (0.0, 40.0), NO_OBS, 6.0, 0.0, limit, p)
    assert free.yaw_rate_rad_s > res.yaw_rate_rad_s


@pytest.mark.parametrize("evaluation", ["improved", "original"])
def test_grazing_path_scores_worse_than_one_keeping_the_margin(evaluation: str) -> None:
    p = dataclasses.replace(DwaParams(), evaluation=evaluation)
    body = 2.0
    # Straight ahead passes 0.3 m from the obstacle's edge (inside the 1 m margin); goal dead ahead.
    obs = np.array([[2.0, 2.0 + body + 0.3, 2.0, 0.0, 0.0]])
    state = DwaState(0.0, 0.0, 0.0, 0.4, 0.0)
    ev = dwa_evaluate(state, (40.0, 0.0), obs, body, 0.0, 10.0, p)
    straight = int(np.flatnonzero((ev.yaw_rate_rad_s == 0.0) & (ev.speed_m_s == ev.speed_m_s.max()))[0])
    away = int(np.flatnonzero((ev.yaw_rate_rad_s == ev.yaw_rate_rad_s.min())
                              & (ev.speed_m_s == ev.speed_m_s.max()))[0])
    assert ev.admissible[straight] and ev.admissible[away]
    assert ev.clearance_m[straight] < ev.clearance_m[away]
    assert ev.clearance_m[straight] == pytest.approx(0.3, abs=0.01)
    assert ev.clearance_term[straight] < ev.clearance_term[away]
    if evaluation == "improved":
        # Goal distance barely changes with a small turn, so the margin wins: it turns away (to port).
        # (The original's heading term keeps it straight here: the paper's point in 4.5.)
        assert ev.yaw_rate_rad_s[ev.index] < 0.0
        assert ev.score[ev.index] > ev.score[straight]


def test_inadmissible_trajectories_are_never_chosen() -> None:
    rng = np.random.default_rng(7)
    p = DwaParams(horizon_s=3.0)
    chosen_near = 0
    for _ in range(300):
        state = DwaState(0.0, 0.0, float(rng.uniform(-math.pi, math.pi)), float(rng.uniform(0, 1.5)),
                         float(rng.uniform(-0.3, 0.3)))
        k = 8
        obs = np.column_stack([rng.uniform(-12, 12, k), rng.uniform(-12, 12, k), rng.uniform(0.5, 2.5, k),
                               np.zeros(k), np.zeros(k)])
        ev = dwa_evaluate(state, (float(rng.uniform(-40, 40)), float(rng.uniform(-40, 40))), obs, 2.0, 3.0, 2.0, p)
        i = ev.index
        if ev.status == "ok":
            assert ev.admissible[i]
            assert ev.clearance_m[i] >= 0.0
            assert ev.speed_m_s[i] <= math.sqrt(2.0 * ev.clearance_m[i] * p.decel_m_s2) + 1e-12
            chosen_near += ev.clearance_m[i] < p.saturation_m()
        else:
            assert not ev.admissible.any()
    assert chosen_near > 20


def test_all_inadmissible_gives_the_safest_stop_never_the_fastest_motion() -> None:
    p = DwaParams()
    body = 3.0
    # Already 0.05 m from the obstacle's edge, heading at it at speed: nothing is admissible.
    obs = np.array([[2.0 + body + 0.05 + 1.0, 0.6, 2.0, 0.0, 0.0]])
    state = DwaState(0.0, 0.0, 0.0, 1.2, 0.0)
    ev = dwa_evaluate(state, (30.0, 0.0), obs, body, 0.0, 10.0, p)
    assert ev.status == "no_admissible" and not ev.admissible.any()
    res = dwa_plan(state, (30.0, 0.0), obs, body, 0.0, 10.0, p)
    assert res.status == "no_admissible" and res.admissible == 0 and res.score == -math.inf
    assert res.speed_m_s == pytest.approx(ev.window.v_lo_m_s)       # maximum deceleration
    assert res.speed_m_s < ev.window.v_hi_m_s
    row = ev.speed_m_s == ev.speed_m_s.min()
    assert res.min_clearance_m == pytest.approx(ev.clearance_m[row].max())   # the side of most clearance
    assert res.yaw_rate_rad_s < 0.0                                  # obstacle centre to starboard: turn to port
    assert dwa_plan_loop(state, (30.0, 0.0), obs, body, 0.0, 10.0, p) == res


def test_at_goal_gives_a_zero_command_and_the_approach_is_braked() -> None:
    p = DwaParams()
    res = dwa_plan(DwaState(10.0, 10.0, 1.0, 0.4, 0.1), (10.5, 10.3), NO_OBS, 6.0, 5.0, 2.0, p)
    assert (res.speed_m_s, res.yaw_rate_rad_s, res.status, res.samples) == (0.0, 0.0, "at_goal", 0)
    for d in (1.2, 2.0, 3.0):
        state = DwaState(0.0, 0.0, 0.0, 1.5, 0.0)
        win = dynamic_window(state, d, p)
        cap = math.sqrt(2.0 * p.decel_m_s2 * (d - p.goal_tolerance_m))
        assert win.v_hi_m_s <= max(cap, win.v_lo_m_s) + 1e-12
        res = dwa_plan(state, (d, 0.0), NO_OBS, 6.0, 5.0, 2.0, p)
        assert res.speed_m_s <= max(cap, win.v_lo_m_s) + 1e-12


def test_moving_obstacle_is_predicted_along_its_velocity() -> None:
    p = DwaParams(horizon_s=3.0)
    state = DwaState(0.0, 0.0, 0.0, 1.0, 0.0)
    # Static it is far to starboard; moving west at 2 m/s it crosses ahead within the horizon.
    static = np.array([[4.0, 8.0, 1.0, 0.0, 0.0]])
    moving = np.array([[4.0, 8.0, 1.0, 0.0, -2.0]])
    c_static = dwa_evaluate(state, (30.0, 0.0), static, 1.0, 0.0, 10.0, p).clearance_m
    c_moving = dwa_evaluate(state, (30.0, 0.0), moving, 1.0, 0.0, 10.0, p).clearance_m
    assert c_moving.min() < 0.0 < c_static.min()


def test_oscillation_guard_penalises_turning_against_the_preferred_side() -> None:
    p = DwaParams(reversal_penalty=5.0)
    state = DwaState(0.0, 0.0, 0.0, 1.0, 0.0)
    goal = (30.0, -8.0)                                             # to port
    assert dwa_plan(state, goal, NO_OBS, 1.0, 0.0, 10.0, p).yaw_rate_rad_s < 0.0
    held = dwa_plan(state, goal, NO_OBS, 1.0, 0.0, 10.0, p, prefer_turn_sign=1)
    assert held.yaw_rate_rad_s >= -p.turn_deadband_rad_s


@pytest.mark.parametrize("bad, key", [
    ({"v_min_m_s": 2.0, "v_max_m_s": 1.0}, ""),
    ({"v_max_m_s": -1.0}, "dwa.v_max_m_s"),
    ({"evaluation": "best"}, "dwa.evaluation"),
    ({"v_samples": 0}, "dwa.v_samples"),
    ({"v_samples": 2.5}, "dwa.v_samples"),
    ({"horizon_s": float("nan")}, "dwa.horizon_s"),
    ({"alpha": 0.0, "beta": 0.0, "gamma": 0.0}, ""),
    ({"clearance_cap_m": 0.5, "inflation_m": 0.5}, ""),
    ({"switch_radius_m": 2.0}, ""),
    ({"step_s": 0.5, "horizon_s": 0.2}, ""),
    ({"no_such_key": 1.0}, "dwa.no_such_key"),
])
def test_invalid_parameters_are_refused(bad: dict, key: str) -> None:
    with pytest.raises(ConfigError) as err:
        build(DwaParams, bad, "dwa.yaml", "dwa")
    assert err.value.source == "dwa.yaml"
    if key:
        assert err.value.key == key


def test_defaults_pass_their_own_checks() -> None:
    assert build(DwaParams, {}, "dwa.yaml", "dwa") == DwaParams()


@pytest.mark.parametrize("state, obs", [
    (DwaState(float("nan"), 0.0, 0.0, 0.0, 0.0), NO_OBS),
    (DwaState(0.0, 0.0, 0.0, 0.0, 0.0), np.zeros((2, 3))),
    (DwaState(0.0, 0.0, 0.0, 0.0, 0.0), np.array([[1.0, 1.0, float("inf"), 0.0, 0.0]])),
    (DwaState(0.0, 0.0, 0.0, 0.0, 0.0), np.array([[1.0, 1.0, -1.0, 0.0, 0.0]])),
])
def test_bad_inputs_raise(state: DwaState, obs: np.ndarray) -> None:
    for plan in (dwa_plan, dwa_plan_loop):
        with pytest.raises(DwaInputError):
            plan(state, (10.0, 0.0), obs, 1.0, 0.0, 2.0, DwaParams())
