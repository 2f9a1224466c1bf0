"""Eq. (3) guidance: line, circle, waypoints; heading kept when stopped."""
import math

import pytest
from numpy.testing import assert_allclose

from groundstation.reference import (CirclePath, LinePath, ReferenceParams, WaypointPath, heading_from_velocity,
                                     path_start, reference_step)

P = ReferenceParams(cruise_speed_m_s=1.0)


def run(path, seconds, dt=0.1):
    s = path_start(path)
    for _ in range(int(seconds / dt)):
        s = reference_step(s, path, P, dt)
    return s


def test_line_reaches_cruise_along_the_line():
    s = run(LinePath((0.0, 0.0), math.radians(45)), 60)
    assert_allclose(math.hypot(s.vx_m_s, s.vy_m_s), 1.0, atol=1e-3)
    assert_allclose(s.heading_rad, math.radians(45), atol=1e-3)
    assert abs(s.x_m - s.y_m) < 1e-6  # on the line


def test_circle_stays_on_its_radius_with_heading_rate_v_over_r():
    path = CirclePath((0.0, 0.0), 20.0, True, math.pi)
    s = run(path, 120)
    assert_allclose(math.hypot(s.x_m, s.y_m), 20.0, atol=0.05)
    assert_allclose(s.heading_rate_rad_s, 1.0 / 20.0, rtol=0.02)   # clockwise positive


def test_waypoints_stop_at_the_last_and_keep_the_heading():
    path = WaypointPath((0.0, 0.0), ((20.0, 0.0), (20.0, 20.0)))
    s = run(path, 150)
    assert s.done
    assert math.hypot(s.x_m - 20.0, s.y_m - 20.0) <= P.goal_tolerance_m
    assert_allclose(s.heading_rad, math.pi / 2, atol=0.2)
    s2 = reference_step(s, path, P, 0.1)
    assert (s2.x_m, s2.y_m, s2.heading_rad) == (s.x_m, s.y_m, s.heading_rad)


@pytest.mark.parametrize("vx, vy, keep", [(0.0, 0.0, 1.234), (1e-3, 0.0, -2.0)])
def test_heading_kept_when_stopped(vx, vy, keep):
    assert heading_from_velocity(vx, vy, 0.1, 0.1, keep) == (keep, 0.0)


def test_acceleration_bounded():
    path = LinePath((0.0, 0.0), 0.0)
    s = path_start(path)
    for _ in range(50):
        s = reference_step(s, path, P, 0.1)
        assert math.hypot(s.ax_m_s2, s.ay_m_s2) <= P.max_accel_m_s2 + 1e-12
