"""The DWA's critics (eqs. 20-21), one by one on hand-built trajectories, and their weighted sum."""
from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

import planner.dwa as dwa
from planner.dwa.critics import (CLEARANCE, GOAL_CRITICS, GOAL_DISTANCE, HEADING, VELOCITY, Samples,
                                 against_turn_side, critics_for, normalise, weighted_sum)
from planner.dwa.params import EVALUATIONS, DwaParams
from planner.dwa.rollout import Trajectories

P = DwaParams()


def samples(end_xy: list[tuple[float, float]], yaw_end: list[float] | None = None,
            goal_min: list[float] | None = None, clearance: list[float] | None = None,
            speed: list[float] | None = None, yaw_rate: list[float] | None = None) -> Samples:
    n = len(end_xy)
    end = np.array(end_xy, dtype=float)
    traj = Trajectories(np.array(clearance if clearance is not None else [P.saturation_m()] * n, dtype=float),
                        end[:, 0], end[:, 1], None if goal_min is None else np.array(goal_min, dtype=float),
                        np.array(yaw_end if yaw_end is not None else [0.0] * n, dtype=float))
    return Samples(np.array(speed if speed is not None else [1.0] * n, dtype=float),
                   np.array(yaw_rate if yaw_rate is not None else [0.0] * n, dtype=float), traj)


def test_every_evaluation_has_its_goal_critic_and_the_critics_come_in_eq_order() -> None:
    assert set(GOAL_CRITICS) == set(EVALUATIONS)
    assert critics_for(DwaParams(evaluation="improved")) == (GOAL_DISTANCE, CLEARANCE, VELOCITY)
    assert critics_for(DwaParams(evaluation="original")) == (HEADING, CLEARANCE, VELOCITY)
    assert len({c.name for c in (GOAL_DISTANCE, HEADING, CLEARANCE, VELOCITY)}) == 4


@pytest.mark.parametrize("end_xy, goal_min, expect", [
    ((3.0, 4.0), None, -5.0),                 # no trajectory may arrive: the end point's distance
    ((0.0, 0.0), None, 0.0),                  # ends on the goal
    ((3.0, 4.0), 0.5, -0.5),                  # arrives (closest approach within tolerance): that approach
    ((3.0, 4.0), 2.0, -5.0),                  # passes 2 m off (> tolerance 1 m): the end point again
])
def test_goal_distance_critic_eq_21(end_xy: tuple[float, float], goal_min: float | None, expect: float) -> None:
    s = samples([end_xy], goal_min=None if goal_min is None else [goal_min])
    assert_allclose(GOAL_DISTANCE.term(s, P), [expect])


@pytest.mark.parametrize("end_xy, yaw_end, goal_min, expect", [
    ((-10.0, 0.0), 0.0, None, math.pi),                       # goal dead ahead (north of the end point)
    ((-10.0, 0.0), math.pi / 2, None, math.pi / 2),           # goal abeam to port
    ((-10.0, 0.0), math.pi, None, 0.0),                       # goal astern
    ((0.0, -10.0), math.pi / 2, None, math.pi),               # goal east, heading east
    ((0.0, -10.0), -3 * math.pi / 2, None, math.pi),          # the same heading, wound once: wrapped
    ((-10.0, 0.0), math.pi, 0.3, math.pi),                    # arrives: full score whatever the heading
])
def test_heading_critic_eq_20(end_xy: tuple[float, float], yaw_end: float, goal_min: float | None,
                              expect: float) -> None:
    s = samples([end_xy], yaw_end=[yaw_end], goal_min=None if goal_min is None else [goal_min])
    assert_allclose(HEADING.term(s, P), [expect], atol=1e-12)


@pytest.mark.parametrize("clearance_m, expect", [
    (4.0, 4.0 - P.inflation_m),               # beyond the margin: slope 1
    (P.inflation_m, 0.0),
    (0.5, P.margin_gain * (0.5 - P.inflation_m)),   # inside the margin: margin_gain times steeper
    (0.0, -P.margin_gain * P.inflation_m),
])
def test_clearance_critic(clearance_m: float, expect: float) -> None:
    assert_allclose(CLEARANCE.term(samples([(1.0, 1.0)], clearance=[clearance_m]), P), [expect])


def test_velocity_critic_is_the_speed_and_a_copy() -> None:
    s = samples([(1.0, 1.0), (2.0, 2.0)], speed=[0.2, 1.4])
    term = VELOCITY.term(s, P)
    assert_array_equal(term, [0.2, 1.4])
    term[0] = 9.0
    assert s.speed_m_s[0] == 0.2


@pytest.mark.parametrize("sign, expect", [
    (0, [False, False, False, False]),
    (1, [True, False, False, False]),         # prefers clockwise: only the clear port turn is against
    (-1, [False, False, False, True]),
])
def test_turn_side_critic_has_a_dead_band(sign: int, expect: list[bool]) -> None:
    w = [-0.1, -0.5 * P.turn_deadband_rad_s, 0.5 * P.turn_deadband_rad_s, 0.1]
    s = samples([(1.0, 1.0)] * 4, yaw_rate=w)
    assert_array_equal(against_turn_side(s, sign, P), expect)


@pytest.mark.parametrize("term, mask, floor, expect", [
    ([1.0, 2.0, 3.0], [True, True, True], 0.0, [0.0, 0.5, 1.0]),      # pure min-max
    ([1.0, 2.0, 3.0], [True, True, True], 4.0, [0.0, 0.25, 0.5]),     # span floored
    ([1.0, 2.0, 9.0], [True, True, False], 0.0, [0.0, 1.0, 0.0]),     # over the admissible ones only
    ([5.0, 5.0, 5.0], [True, True, True], 1.0, [0.0, 0.0, 0.0]),      # flat: adds nothing
])
def test_normalise(term: list[float], mask: list[bool], floor: float, expect: list[float]) -> None:
    assert_allclose(normalise(np.array(term), np.array(mask), floor), expect)


def test_weighted_sum_is_alpha_beta_gamma_of_the_normalised_terms_less_the_turn_penalty() -> None:
    p = DwaParams(alpha=1.0, beta=0.8, gamma=0.5, goal_span_floor_m=0.0, clearance_span_floor_m=0.0,
                  reversal_penalty=0.2)
    s = samples([(3.0, 4.0), (6.0, 8.0)], clearance=[4.0, 2.0], speed=[0.5, 1.5], yaw_rate=[0.0, -0.2])
    critics = critics_for(p)
    terms = [c.term(s, p) for c in critics]
    ok = np.array([True, True])
    against = against_turn_side(s, 1, p)
    # sample 0: nearer the goal and clearer; sample 1: faster and against the preferred side
    expect = [1.0 * 1.0 + 0.8 * 1.0 + 0.5 * 0.0, 0.0 + 0.0 + 0.5 * 1.0 - 0.2]
    assert_allclose(weighted_sum(critics, terms, ok, against, p), expect)


def test_the_package_re_exports_the_planner_it_always_had() -> None:
    from planner.dwa import plan, rollout, window
    assert dwa.dwa_plan is plan.dwa_plan and dwa.dwa_evaluate is plan.dwa_evaluate
    assert dwa.point_clearance is rollout.point_clearance and dwa.dynamic_window is window.dynamic_window
    assert all(hasattr(dwa, name) for name in dwa.__all__)
