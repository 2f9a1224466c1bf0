"""The encounter classification and the alteration choice of planner/colregs.py (table-driven)."""
import math

import numpy as np
import pytest

from planner.colregs import (
    GIVE_WAY,
    HEAD_ON,
    OVERTAKEN,
    OVERTAKING,
    STAND_ON,
    ColregsParams,
    choose_alteration,
    classify,
    colregs_step,
    cpa,
    passes_astern,
)

P = ColregsParams()


# own at the origin heading north (0 rad) at 1.5 m/s; the other's position (north, east) and velocity
@pytest.mark.parametrize("other_xy, other_v, expected", [
    ((100.0, 0.0), (-1.0, 0.0), HEAD_ON),            # dead ahead, reciprocal
    ((100.0, 10.0), (-1.0, -0.1), HEAD_ON),          # nearly ahead (6 deg), nearly reciprocal
    ((100.0, -1.0), (-1.0, 0.5), STAND_ON),          # ahead, 27 deg off the reciprocal: a crossing from port
    ((50.0, 40.0), (0.0, -1.0), GIVE_WAY),           # from starboard, crossing westward
    ((50.0, -40.0), (0.0, 1.0), STAND_ON),           # from port, crossing eastward
    ((30.0, 1.0), (0.5, 0.0), OVERTAKING),           # slower, ahead, same course
    ((-30.0, 1.0), (2.5, 0.0), OVERTAKEN),           # faster, from astern
    ((100.0, 0.0), (1.0, 0.0), OVERTAKING),          # dead ahead, same course, slower
])
def test_classify(other_xy, other_v, expected):
    assert classify((0.0, 0.0), 0.0, 1.5, other_xy, other_v, P) == expected


def test_cpa_of_a_reciprocal_course():
    ap = cpa((0.0, 0.0), (1.0, 0.0), (100.0, 5.0), (-1.0, 0.0))
    assert ap.t_s == pytest.approx(50.0) and ap.d_m == pytest.approx(5.0)
    assert cpa((0.0, 0.0), (1.0, 0.0), (-10.0, 0.0), (-1.0, 0.0)).t_s == 0.0     # opening


@pytest.mark.parametrize("situation, other_xy, other_v", [
    (HEAD_ON, (100.0, 1.5), (-1.0, 0.0)),
    (GIVE_WAY, (55.0, 40.0), (0.0, -1.0)),
])
def test_alteration_is_to_starboard_and_at_least_the_minimum(situation, other_xy, other_v):
    c = choose_alteration(situation, (0.0, 0.0), 0.0, 1.5, other_xy, other_v, 10.5, P)
    assert math.radians(P.min_alteration_deg) - 1e-9 <= c <= math.radians(P.max_alteration_deg) + 1e-9
    v = (1.5 * math.cos(c), 1.5 * math.sin(c))
    assert cpa((0.0, 0.0), v, other_xy, other_v).d_m >= 10.5 or c == pytest.approx(math.radians(90.0))
    if situation == GIVE_WAY:
        assert passes_astern((0.0, 0.0), v, other_xy, other_v)


def test_stand_on_keeps_course_until_the_act_time_then_slows():
    # from port, eastward, closest approach at ~37 s: no action at first
    obs = np.array([[55.0, -40.0, 2.0, 0.0, 1.0]])
    enc, out, ev = colregs_step((), (0.0, 0.0), 0.0, 1.5, obs, 6.0, 1.0, 0.05, P, 0.0)
    assert enc[0].situation == STAND_ON and out.subgoal_xy is None and len(ev) == 1
    # 20 s later (both moved on): it has not given way
    obs_late = np.array([[55.0, -20.0, 2.0, 0.0, 1.0]])
    enc, out, ev = colregs_step(enc, (30.0, 0.0), 0.0, 1.5, obs_late, 6.0, 1.0, 0.05, P, 20.0)
    assert out.subgoal_xy is not None and out.course_rad == pytest.approx(0.0)
    assert out.speed_cap_m_s == P.stand_on_speed_m_s


def test_a_static_or_distant_obstacle_is_no_encounter():
    obs = np.array([[50.0, 0.0, 2.0, 0.0, 0.0], [500.0, 0.0, 2.0, -1.0, 0.0]])
    enc, out, ev = colregs_step((), (0.0, 0.0), 0.0, 1.5, obs, 6.0, 1.0, 0.05, P, 0.0)
    assert enc == () and out.subgoal_xy is None and ev == []


def test_at_rest_a_vessel_from_astern_makes_the_formation_step_aside_until_it_has_passed():
    from planner.colregs import aside_point, still_coming
    # the formation at rest at the origin facing north; a boat 12 m astern on our track at 0.8 m/s
    obs = np.array([[-12.0, 0.5, 2.0, 0.8, 0.0]])
    pt, why = aside_point((0.0, 0.0), 0.0, obs, 6.0, 1.0, 0.05, P)
    keep = 2.0 + 6.0 + 1.0 + P.pass_margin_m
    assert pt is not None and "stepping aside" in why
    assert pt[1] == pytest.approx(-(keep + P.pass_margin_m - 0.5), abs=1e-9)     # off its track, on our side
    assert pt[0] > 0.0                                                             # and ahead, as we face
    assert still_coming((0.0, 0.0), obs, 6.0, 1.0, 0.05, P)
    assert not still_coming((0.0, 0.0), np.array([[5.0, 0.5, 2.0, 0.8, 0.0]]), 6.0, 1.0, 0.05, P)   # gone by
    # far astern (beyond stand_on_act_s) or passing wide: nothing yet
    assert aside_point((0.0, 0.0), 0.0, np.array([[-40.0, 0.5, 2.0, 0.8, 0.0]]), 6.0, 1.0, 0.05, P)[0] is None
    assert aside_point((0.0, 0.0), 0.0, np.array([[-12.0, 15.0, 2.0, 0.8, 0.0]]), 6.0, 1.0, 0.05, P)[0] is None
