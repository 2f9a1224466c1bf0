"""Eqs. (7)-(10) and the default setting's hull-safety terms."""
import math

import pytest
from numpy.testing import assert_allclose

from onboard.virtual_leader import LeaderParams, LeaderState, leader_step, repulsion
from usv_common.virtual_structure import SlotTarget

PAPER = LeaderParams(accel_feedforward=False, hull_repulsion=False, leash_m=0.0, vortex=0.0,
                     max_accel_m_s2=1e3, max_speed_m_s=1e3)
TARGET0 = SlotTarget(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@pytest.mark.parametrize("r, expect", [
    (5.0, 0.0),                                   # at r0: no force
    (6.0, 0.0),                                   # beyond r0
    (2.5, 20.0 * (1 / 2.5 - 1 / 5.0) / 2.5 ** 2),  # eta (1/r - 1/r0) / r^2
    (1.0, 20.0 * 0.8),
])
def test_repulsion_magnitude_eq10(r, expect):
    fx, fy = repulsion(r, 0.0, 20.0, 5.0)
    assert_allclose((fx, fy), (expect, 0.0), atol=1e-12)


def test_repulsion_is_minus_gradient_of_the_potential():
    eta, r0 = 20.0, 5.0
    def phi(x, y):
        r = math.hypot(x, y)
        return 0.5 * eta * (1 / r - 1 / r0) ** 2 if r <= r0 else 0.0
    x, y, h = 1.3, -2.1, 1e-6
    grad = ((phi(x + h, y) - phi(x - h, y)) / (2 * h), (phi(x, y + h) - phi(x, y - h)) / (2 * h))
    assert_allclose(repulsion(x, y, eta, r0), (-grad[0], -grad[1]), rtol=1e-6)


def test_repulsion_finite_when_coincident():
    fx, fy = repulsion(0.0, 0.0, 20.0, 5.0)
    assert math.isfinite(fx) and math.isfinite(fy) and fx > 0


def test_pd_without_neighbours_is_eq8():
    s = LeaderState(1.0, 2.0, 0.5, 0.0)
    t = SlotTarget(3.0, 2.0, 1.0, 0.0, 0.0, 0.0)
    n = leader_step(s, t, [], (1.0, 2.0), (0.0, 0.0), [], 5.0, PAPER, 0.1)
    ax = 0.2 * (3.0 - 1.0) + 1.0 * (1.0 - 0.5)
    assert_allclose((n.ax_m_s2, n.ay_m_s2), (ax, 0.0))
    assert_allclose((n.vx_m_s, n.x_m), (0.5 + ax * 0.1, 1.0 + (0.5 + ax * 0.1) * 0.1))


def test_steady_state_on_its_point_is_a_fixed_point():
    t = SlotTarget(4.0, -1.0, 1.0, 0.5, 0.0, 0.0)
    s = LeaderState(4.0, -1.0, 1.0, 0.5)
    n = leader_step(s, t, [], (4.0, -1.0), (1.0, 0.5), [], 5.0, PAPER, 0.05)
    assert_allclose((n.x_m, n.y_m), (4.05, -0.975))


def test_acceleration_and_speed_are_bounded():
    p = LeaderParams(max_accel_m_s2=1.0, max_speed_m_s=1.5, leash_m=0.0)
    s = LeaderState(0.0, 0.0, 1.5, 0.0)
    t = SlotTarget(100.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    n = leader_step(s, t, [(0.2, 0.0)], (0.0, 0.0), (0.0, 0.0), [], 5.0, p, 0.1)
    assert math.hypot(n.ax_m_s2, n.ay_m_s2) <= 1.0 + 1e-12
    assert math.hypot(n.vx_m_s, n.vy_m_s) <= 1.5 + 1e-12


def test_leash_keeps_the_leader_near_its_hull():
    p = LeaderParams(leash_m=1.5)
    s = LeaderState(1.4, 0.0, 1.8, 0.0)
    t = SlotTarget(50.0, 0.0, 1.0, 0.0, 0.0, 0.0)
    n = leader_step(s, t, [], (0.0, 0.0), (0.0, 0.0), [], 5.0, p, 0.1)
    assert math.hypot(n.x_m, n.y_m) <= 1.5 + 1e-9
    assert n.vx_m_s <= 1e-9  # no outward speed relative to the (stopped) hull


def test_hull_repulsion_pushes_the_leader_away_from_a_close_hull():
    p = LeaderParams(vortex=0.0, leash_m=0.0)
    s = LeaderState(0.0, 0.0)
    n = leader_step(s, TARGET0, [], (0.0, 0.0), (0.0, 0.0), [(1.0, 0.0)], 5.0, p, 0.1)
    assert n.ax_m_s2 < 0 and abs(n.ay_m_s2) < 1e-12
    off = leader_step(s, TARGET0, [], (0.0, 0.0), (0.0, 0.0), [(1.0, 0.0)], 5.0,
                      LeaderParams(vortex=0.0, leash_m=0.0, hull_repulsion=False), 0.1)
    assert off.ax_m_s2 == 0.0


def test_vortex_turns_the_push_to_starboard_for_a_head_on_meeting():
    # we head north, the other is ahead (north): the push is south; the vortex adds east (starboard)
    p = LeaderParams(vortex=0.6, leash_m=0.0, hull_repulsion=False)
    n = leader_step(LeaderState(0.0, 0.0), TARGET0, [(2.0, 0.0)], (0.0, 0.0), (0.0, 0.0), [], 5.0, p, 0.1)
    assert n.ax_m_s2 < 0 and n.ay_m_s2 > 0
