"""Eqs. (4)-(6), (13)-(14) and the eq. (11) policy against hand-computed cases."""
import math

import pytest
from numpy.testing import assert_allclose

from usv_common.errors import FormationError
from usv_common.virtual_structure import Shape, StructureFrame, check_scale, check_shape, slot_target


def frame(**kw):
    base = dict(x_m=0.0, y_m=0.0, vx_m_s=0.0, vy_m_s=0.0, ax_m_s2=0.0, ay_m_s2=0.0, heading_rad=0.0,
                heading_rate_rad_s=0.0, heading_accel_rad_s2=0.0, scale=1.0, scale_rate_1_s=0.0)
    base.update(kw)
    return StructureFrame(**base)


@pytest.mark.parametrize("heading, slot, scale, expect", [
    (0.0, (5.0, 0.0), 1.0, (5.0, 0.0)),                 # ahead, heading north
    (math.pi / 2, (5.0, 0.0), 1.0, (0.0, 5.0)),         # heading east: ahead is east
    (math.pi / 2, (0.0, 5.0), 1.0, (-5.0, 0.0)),        # starboard of an east heading is south
    (0.0, (0.0, -5.0), 0.7, (0.0, -3.5)),               # scaling (eq. 6)
    (math.pi, (5.0, 5.0), 2.0, (-10.0, -10.0)),
])
def test_slot_position_eq4(heading, slot, scale, expect):
    st = slot_target(frame(x_m=1.0, y_m=2.0, heading_rad=heading, scale=scale), slot)
    assert_allclose((st.x_m - 1.0, st.y_m - 2.0), expect, atol=1e-12)


def test_slot_velocity_rotation_and_scaling_eq14():
    # turning clockwise at w: a point ahead at r moves to starboard at w r
    st = slot_target(frame(vx_m_s=1.0, heading_rate_rad_s=0.1), (5.0, 0.0))
    assert_allclose((st.vx_m_s, st.vy_m_s), (1.0, 0.5), atol=1e-12)
    # growing at l': a point moves outward at l' |p|
    st = slot_target(frame(scale_rate_1_s=0.02), (0.0, 5.0))
    assert_allclose((st.vx_m_s, st.vy_m_s), (0.0, 0.1), atol=1e-12)


def test_slot_velocity_and_acceleration_match_finite_differences():
    def f(t):
        return frame(x_m=t, y_m=0.3 * t * t, vx_m_s=1.0, vy_m_s=0.6 * t, ax_m_s2=0.0, ay_m_s2=0.6,
                     heading_rad=0.2 + 0.1 * t + 0.05 * t * t, heading_rate_rad_s=0.1 + 0.1 * t,
                     heading_accel_rad_s2=0.1, scale=1.0 + 0.02 * t, scale_rate_1_s=0.02)
    slot = (3.0, -4.0)
    h = 1e-5
    p = [slot_target(f(t), slot) for t in (1.0 - h, 1.0, 1.0 + h)]
    v_fd = ((p[2].x_m - p[0].x_m) / (2 * h), (p[2].y_m - p[0].y_m) / (2 * h))
    a_fd = ((p[2].vx_m_s - p[0].vx_m_s) / (2 * h), (p[2].vy_m_s - p[0].vy_m_s) / (2 * h))
    assert_allclose((p[1].vx_m_s, p[1].vy_m_s), v_fd, rtol=1e-6)
    assert_allclose((p[1].ax_m_s2, p[1].ay_m_s2), a_fd, rtol=1e-5)


def test_shape_geometry_of_the_paper():
    arrow = Shape("t", ((5, 0), (0, 5), (0, -5)))
    assert_allclose(sorted(d for _, _, d in arrow.design_distances(1.0)), [7.0711, 7.0711, 10.0], atol=1e-4)
    assert arrow.max_radius_m() == 5.0
    six = Shape("s", ((10, 0), (5, 5), (0, 10), (5, -5), (0, 0), (0, -10)))
    assert_allclose(six.min_spacing_m(), math.sqrt(50))


def test_eq11_shape_refused_when_slots_nearer_than_r0():
    check_shape(Shape("ok", ((5, 0), (0, 5), (0, -5))), 5.0)
    with pytest.raises(FormationError, match="eq. 11"):
        check_shape(Shape("tight", ((2, 0), (0, 2), (0, -2))), 5.0)
    with pytest.raises(FormationError, match="non-finite"):
        check_shape(Shape("nan", ((math.nan, 0), (0, 5))), 1.0)


@pytest.mark.parametrize("scale, ok", [(0.7, True), (0.6, True), (0.59, False), (3.0, True), (3.5, False),
                                       (math.nan, False)])
def test_eq11_scale_with_r0_following_the_scale(scale, ok):
    # r0 = 5 m following the scale, floor 3 m: the smallest scale is 0.6
    if ok:
        check_scale(scale, 5.0, 3.0, 0.3, 3.0)
    else:
        with pytest.raises(FormationError):
            check_scale(scale, 5.0, 3.0, 0.3, 3.0)
