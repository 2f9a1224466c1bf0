"""Eqs. (22)-(26) with the notes' corrections: wrap, anti-windup, fallback, reset, limits."""
import math

import pytest
from numpy.testing import assert_allclose

from onboard.tracking import TrackingParams, TrackingState, TrackTarget, track
from usv_common.vessel import VesselLimits

LIM = VesselLimits(max_speed_m_s=2.0, max_yaw_rate_rad_s=0.5)
PAPER = TrackingParams(velocity_feedforward=False, yaw_rate_feedforward=False)
DEFAULT = TrackingParams()


def target(x, y, vx=0.0, vy=0.0, heading=0.0):
    return TrackTarget(x, y, vx, vy, 0.0, 0.0, heading)


@pytest.mark.parametrize("tx, ty, yaw, v_expect, w_expect", [
    (1.0, 0.0, 0.0, 0.8, 0.0),                          # ahead: v = K_rho rho, no turn
    (0.0, 1.0, 0.0, 0.8, 0.5),                          # abeam to starboard: bearing +90 deg -> saturated +
    (0.0, -0.2, 0.0, 0.8 * 0.2, 0.0),                   # rho < rho_min: fall back to the leader's heading
    (10.0, 0.0, 0.0, 2.0, 0.0),                         # speed saturates at the vessel's limit
    (-1.0, 1e-9, math.pi - 0.01, 0.8, 1.5 * 0.01),      # wrap: target behind a north-west heading
])
def test_paper_law_eq24_to_26(tx, ty, yaw, v_expect, w_expect):
    _, cmd = track(TrackingState(), 0.0, 0.0, yaw, target(tx, ty), 1, LIM, PAPER, 0.05)
    assert_allclose((cmd.speed_m_s, cmd.yaw_rate_rad_s), (v_expect, w_expect), atol=1e-9)


def test_bearing_uses_atan2_across_the_branch_cut():
    # target to the south-west, heading just south of west: error small, never a pi jump
    _, cmd = track(TrackingState(), 0.0, 0.0, -math.pi + 0.05, target(-1.0, -0.05), 1, LIM, PAPER, 0.05)
    assert abs(cmd.yaw_rate_rad_s) < 0.1


def test_default_feedforward_removes_the_trail():
    # on the leader, moving with it at 1 m/s: the paper law would stop, the default keeps 1 m/s
    _, cmd = track(TrackingState(), 0.0, 0.0, 0.0, target(0.0, 0.0, 1.0, 0.0), 1, LIM, DEFAULT, 0.05)
    assert_allclose((cmd.speed_m_s, cmd.yaw_rate_rad_s), (1.0, 0.0), atol=1e-12)
    _, cmd = track(TrackingState(), 0.0, 0.0, 0.0, target(0.0, 0.0, 1.0, 0.0), 1, LIM, PAPER, 0.05)
    assert cmd.speed_m_s == 0.0


def test_anti_windup_holds_the_integral_while_saturated():
    st = TrackingState()
    for _ in range(200):  # target abeam: the turn command saturates
        st, cmd = track(st, 0.0, 0.0, 0.0, target(0.0, 5.0), 1, LIM, PAPER, 0.05)
        assert abs(cmd.yaw_rate_rad_s) <= LIM.max_yaw_rate_rad_s
    assert st.integral_rad_s == 0.0


def test_integral_bounded_and_reset_on_mode_change():
    p = TrackingParams(k_p=0.01, k_i=1.0, integral_limit_rad_s=0.2, velocity_feedforward=False)
    st = TrackingState()
    for _ in range(400):
        st, _ = track(st, 0.0, 0.0, 0.0, target(1.0, 0.2), 1, LIM, p, 0.05)
    assert abs(p.k_i * st.integral_rad_s) <= 0.2 + 1e-12
    st2, _ = track(st, 0.0, 0.0, 0.0, target(1.0, 0.2), 2, LIM, p, 0.05)
    assert abs(st2.integral_rad_s) < abs(st.integral_rad_s)
    assert st2.mode == 2


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_input_gives_zero_command_and_reset(bad):
    st = TrackingState(0.5, 1)
    st2, cmd = track(st, 0.0, 0.0, 0.0, target(bad, 0.0), 1, LIM, DEFAULT, 0.05)
    assert (cmd.speed_m_s, cmd.yaw_rate_rad_s) == (0.0, 0.0)
    assert st2.integral_rad_s == 0.0
    _, cmd = track(st, bad, 0.0, 0.0, target(1.0, 0.0), 1, LIM, DEFAULT, 0.05)
    assert (cmd.speed_m_s, cmd.yaw_rate_rad_s) == (0.0, 0.0)


def test_commands_always_within_limits_on_random_inputs():
    import numpy as np
    rng = np.random.default_rng(3)
    st = TrackingState()
    for _ in range(2000):
        x, y, yaw, tx, ty, vx, vy = rng.normal(0, 20, 7)
        st, cmd = track(st, x, y, yaw, TrackTarget(tx, ty, vx, vy, *rng.normal(0, 5, 2), yaw), 1, LIM,
                        DEFAULT, 0.05)
        assert 0.0 <= cmd.speed_m_s <= LIM.max_speed_m_s
        assert abs(cmd.yaw_rate_rad_s) <= LIM.max_yaw_rate_rad_s
