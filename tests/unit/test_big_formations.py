"""Big formations find their way (issue 14): no orbiting a goal inside the turning circle; circling is caught."""
from __future__ import annotations

import math

import numpy as np
import pytest

from planner.dwa import DwaParams, DwaState
from planner.navigator import nav_init, nav_step, turn_speed_cap

P = DwaParams()


@pytest.mark.parametrize("goal_xy, rim_m, expected", [
    ((50.0, 0.0), 10.8, P.v_max_m_s),              # dead ahead: no cap
    ((20.0, 20.0), 10.8, 20.0 * 1.8 / (10.8 + 20.0)),   # R = d / (2 sin 45 deg) = 20 m
    ((0.0, 10.0), 10.8, 5.0 * 1.8 / (10.8 + 5.0)),  # abeam: R = d / 2
    ((-10.0, 0.0), 10.8, 5.0 * 1.8 / (10.8 + 5.0)),  # astern: the tightest circle, R = d / 2
    ((0.0, 10.0), 0.0, min(1.5, 5.0 * 0.3)),        # a point vessel: the turn-rate bound alone
])
def test_turn_speed_cap(goal_xy, rim_m, expected):
    st = DwaState(0.0, 0.0, 0.0, 1.5, 0.0)
    assert turn_speed_cap(st, goal_xy, rim_m, 1.8, P) == pytest.approx(min(expected, P.v_max_m_s))


def test_circling_the_goal_is_caught_by_the_progress_monitor():
    # the reference is carried round the goal on a 20 m circle whatever the navigator commands
    goal = (0.0, 0.0)
    nav = nav_init(DwaState(20.0, 0.0, math.pi / 2, 1.0, 0.0), goal, np.zeros((0, 5)), 6.0, P)
    dt, status, reason, t = P.plan_period_s, "moving", "", 0.0
    for k in range(int(120.0 / dt)):
        t = k * dt
        a = 0.05 * t                                    # 1 m/s on a 20 m circle
        st = DwaState(20.0 * math.cos(a), 20.0 * math.sin(a), a + math.pi / 2, 1.0, 0.05)
        nav, out = nav_step(nav, st, goal, np.zeros((0, 5)), 6.0, 5.0, 2.0, P, t)
        status, reason = out.status, out.reason
        if status == "unreachable":
            break
    assert status == "unreachable" and "no progress" in reason
    assert t <= (P.max_replans + 1) * P.stuck_window_s + 5.0
