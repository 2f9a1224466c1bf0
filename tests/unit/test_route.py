"""The global route around circles (visibility graph + A*)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from planner.route import plan_route, segment_clear, segments_clear


def _obs(*rows: tuple[float, float, float]) -> np.ndarray:
    return np.array([[x, y, r, 0.0, 0.0] for x, y, r in rows]).reshape(-1, 5)


def u_trap() -> np.ndarray:
    """A U of 2 m circles whose bottom (x = 40) faces the goal at (70, 0); it opens toward the start."""
    rows = [(40.0, float(y), 2.0) for y in np.arange(-15.0, 15.1, 3.0)]
    for x in np.arange(22.0, 40.0, 3.0):
        rows += [(float(x), -15.0, 2.0), (float(x), 15.0, 2.0)]
    return _obs(*rows)


def _seg_dist(p: np.ndarray, q: np.ndarray, c: np.ndarray) -> float:
    d = q - p
    t = float(np.clip(np.dot(c - p, d) / max(np.dot(d, d), 1e-12), 0.0, 1.0))
    return float(np.linalg.norm(p + t * d - c))


def _check_legs(start: tuple[float, float], waypoints: tuple, obs: np.ndarray, clearance: float) -> None:
    pts = [np.array(start)] + [np.array(w) for w in waypoints]
    for a, b in zip(pts[:-1], pts[1:]):
        for x, y, r, _, _ in obs:
            assert _seg_dist(a, b, np.array([x, y])) >= r + clearance - 1e-6


@pytest.mark.parametrize("p, q, expected", [
    ((0.0, 0.0), (10.0, 0.0), False),      # through the circle
    ((0.0, 0.0), (0.0, 10.0), True),       # well clear
    ((0.0, 3.0), (10.0, 3.0), True),       # tangent counts as clear
    ((5.0, 1.0), (5.0, 10.0), True),       # leaving a circle we are inside
    ((5.0, 1.0), (5.0, -10.0), False),     # going deeper
])
def test_segment_clear(p: tuple[float, float], q: tuple[float, float], expected: bool) -> None:
    assert segment_clear(p, q, np.array([[5.0, 0.0]]), np.array([3.0])) is expected


def test_segments_clear_without_circles_is_all_true() -> None:
    assert segments_clear(np.zeros(2), np.ones((3, 2)), np.zeros((0, 2)), np.zeros(0)).all()


def test_open_water_is_a_straight_line() -> None:
    route = plan_route((0.0, 0.0), (50.0, 50.0), np.zeros((0, 5)), 5.0)
    assert route.reachable and route.waypoints == ((50.0, 50.0),)
    assert route.length_m == pytest.approx(math.hypot(50.0, 50.0))


def test_route_around_the_4_6_obstacle_keeps_the_clearance() -> None:
    obs = _obs((20.0, 20.0, 4.0))
    route = plan_route((0.0, 0.0), (50.0, 50.0), obs, 7.5, hard_clearance_m=6.0)
    assert route.reachable and route.waypoints[-1] == (50.0, 50.0)
    _check_legs((0.0, 0.0), route.waypoints, obs, 7.5)
    # Close to the true shortest path around an 11.5 m circle (polygon overhead ~1 %).
    assert math.hypot(50, 50) < route.length_m < 1.1 * math.hypot(50, 50)


def test_u_trap_is_routed_around_not_into() -> None:
    obs = u_trap()
    route = plan_route((0.0, 0.0), (70.0, 0.0), obs, 7.5, hard_clearance_m=6.0)
    assert route.reachable
    _check_legs((0.0, 0.0), route.waypoints, obs, 7.5)
    # The route passes outside the U's arms (|y| beyond 15 + 2 + 7.5).
    assert max(abs(y) for _, y in route.waypoints) > 24.0


@pytest.mark.parametrize("goal", [(20.0, 20.0), (20.0, 25.5)])
def test_goal_inside_an_obstacle_is_unreachable(goal: tuple[float, float]) -> None:
    route = plan_route((0.0, 0.0), goal, _obs((20.0, 20.0, 4.0)), 7.5, hard_clearance_m=6.0)
    assert not route.reachable and route.waypoints == ()
    assert "inside obstacle 0" in route.reason


def test_enclosed_goal_is_unreachable() -> None:
    ring = _obs(*[(50 + 12 * math.cos(a), 50 + 12 * math.sin(a), 2.0)
                  for a in np.linspace(0.0, 2 * math.pi, 18, endpoint=False)])
    route = plan_route((0.0, 0.0), (50.0, 50.0), ring, 2.5, hard_clearance_m=1.0)
    assert not route.reachable and "enclosed" in route.reason


def test_goal_in_the_margin_but_clear_of_the_hard_limit_is_reachable() -> None:
    obs = _obs((20.0, 20.0, 4.0))
    route = plan_route((0.0, 0.0), (20.0, 31.0), obs, 7.5, hard_clearance_m=6.0)   # 11 m from the centre
    assert route.reachable and route.waypoints[-1] == (20.0, 31.0)


def test_start_in_the_margin_still_gets_a_route() -> None:
    obs = _obs((20.0, 20.0, 4.0))
    route = plan_route((20.0, 11.0), (20.0, 60.0), obs, 7.5, hard_clearance_m=6.0)  # 9 m from the centre
    assert route.reachable and route.waypoints[-1] == (20.0, 60.0)
