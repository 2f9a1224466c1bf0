"""The onboard tick: safe outputs on stale or bad input, hull-safety barrier."""
import math

import pytest

from onboard.hull_safety import SafetyParams, closing_speed_limit, limit_speed
from onboard.node import HullFix, NodeConfig, NodeState, node_step
from onboard.virtual_leader import LeaderState
from usv_common.messages import Health, MissionState, ShapeAnnouncement, StructureBroadcast, VesselState
from usv_common.virtual_structure import Shape, StructureFrame

SHAPES = {0: ShapeAnnouncement(0, Shape("t", ((5.0, 0.0), (0.0, 5.0), (0.0, -5.0))), (0, 1, 2))}
FRAME = StructureFrame(0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0)
CFG = NodeConfig(vessel=0)


def bc(mission=MissionState.RUNNING, frame=FRAME, version=0, t=0.0):
    return StructureBroadcast(t, mission, version, frame)


def fix(t=0.0, x=0.0, y=0.0):
    return HullFix(t, x, y, 0.0, 0.0)


def step(state=NodeState(), now=0.0, f=None, b=None, rx=0.0, shapes=SHAPES, nbs=(), cfg=CFG):
    f = fix(now) if f is None else f
    return node_step(state, cfg, now, 0.05, f, b, rx, shapes, list(nbs), [now] * len(nbs))


def test_running_mission_steers_toward_the_slot():
    _, out = step(b=bc())
    assert out.active and out.command.speed_m_s > 0.0


@pytest.mark.parametrize("mission", [MissionState.IDLE, MissionState.HOLD, MissionState.ABORTED, MissionState.DONE])
def test_not_running_gives_zero_and_reseeds_the_leader_on_the_hull(mission):
    st, out = step(b=bc(mission), f=HullFix(0.0, 3.0, 4.0, 0.0, 0.0))
    assert (out.command.speed_m_s, out.command.yaw_rate_rad_s) == (0.0, 0.0)
    assert not out.active
    assert (st.leader.x_m, st.leader.y_m) == (3.0, 4.0)


def test_stale_broadcast_holds():
    _, out = step(now=5.0, b=bc(), rx=3.5)   # 1.5 s old > 1 s timeout
    assert out.command.speed_m_s == 0.0 and out.state_msg.health & Health.NO_BROADCAST


def test_missing_broadcast_holds():
    _, out = step(b=None)
    assert out.command.speed_m_s == 0.0 and out.state_msg.health & Health.NO_BROADCAST


def test_stale_fix_stops_commanding_and_forgets_the_leader():
    st, out = step(now=5.0, f=fix(3.0), b=bc(t=5.0), rx=5.0)
    assert out.command.speed_m_s == 0.0 and out.state_msg.health & Health.NO_FIX
    assert st.leader is None


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_non_finite_broadcast_is_rejected(bad):
    f = StructureFrame(bad, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0)
    _, out = step(b=bc(frame=f))
    assert out.command.speed_m_s == 0.0 and out.state_msg.health & Health.BAD_INPUT


def test_non_finite_fix_is_rejected():
    _, out = step(f=HullFix(0.0, math.nan, 0.0, 0.0, 0.0), b=bc())
    assert out.command.speed_m_s == 0.0 and out.state_msg.health & Health.NO_FIX


def test_unknown_shape_version_holds():
    _, out = step(b=bc(version=7))
    assert out.command.speed_m_s == 0.0 and out.state_msg.health & Health.NO_SHAPE


def test_vessel_outside_the_assignment_holds():
    _, out = step(b=bc(), cfg=NodeConfig(vessel=5))
    assert out.command.speed_m_s == 0.0 and out.state_msg.health & Health.NO_SHAPE


def test_slot_comes_from_the_announced_assignment():
    swapped = {0: ShapeAnnouncement(0, SHAPES[0].shape, (2, 1, 0))}
    st, out = step(b=bc(), shapes=swapped)
    assert out.state_msg.slot == 2 and st.target_xy == (0.0, -5.0)


def test_restart_rejoins_without_a_jump():
    # a fresh node (restarted process) seeds its leader on the hull, wherever the slot is
    st, out = step(f=HullFix(0.0, -20.0, 7.0, 0.0, 0.0), b=bc())
    assert math.hypot(st.leader.x_m + 20.0, st.leader.y_m - 7.0) < 0.01


# ---- hull-safety barrier
@pytest.mark.parametrize("h, expect", [(0.0, 0.0), (-1.0, 0.0)])
def test_closing_limit_zero_inside_the_safe_distance(h, expect):
    assert closing_speed_limit(h, SafetyParams()) == expect


def test_closing_limit_allows_braking_from_speed():
    p = SafetyParams(brake_decel_m_s2=1.0, reaction_s=0.0)
    assert math.isclose(closing_speed_limit(2.0, p), 2.0)  # v^2 = 2 a h


def test_barrier_stops_a_hull_heading_at_a_neighbour_and_ignores_one_behind():
    p = SafetyParams(safe_distance_m=3.0)
    assert limit_speed(2.0, 0.0, 0.0, 0.0, [(3.0, 0.0, 0.0, 0.0)], p) == 0.0
    assert limit_speed(2.0, 0.0, 0.0, 0.0, [(-3.0, 0.0, 0.0, 0.0)], p) == 2.0
    mid = limit_speed(2.0, 0.0, 0.0, 0.0, [(6.0, 0.0, 0.0, 0.0)], p)
    assert 0.0 < mid < 2.0
    # a neighbour running away at 1 m/s lets us close at 1 m/s more
    assert limit_speed(2.0, 0.0, 0.0, 0.0, [(6.0, 0.0, 1.0, 0.0)], p) > mid


def test_barrier_applied_in_the_node():
    nb = VesselState(0.0, 1, 1, 2.0, 0.0, 0.0, 0.0, 3.0, 0.0, 0.0, 0.0, 0, 0)   # hull 3 m ahead
    _, out = step(b=bc(), nbs=[nb])
    assert out.command.speed_m_s == 0.0


def _nb_ahead(dist_m, t_s=0.0):
    return VesselState(t_s, 1, 1, dist_m, 0.0, 0.0, 0.0, dist_m, 0.0, 0.0, 0.0, 0, 0)


MOVING = NodeState(leader=LeaderState(1.0, 0.0, 1.5, 0.0))


def test_stale_neighbour_is_kept_clear_of_as_a_growing_obstacle():
    cfg = CFG
    def speed(age):
        nb = _nb_ahead(7.0)
        f = HullFix(age, 0.0, 0.0, 0.0, 1.5)
        _, out = node_step(MOVING, cfg, age, 0.05, f, bc(t=age), age, SHAPES, [nb], [0.0])
        return out.command.speed_m_s
    fresh, stale, very_stale = speed(0.0), speed(5.0), speed(30.0)
    assert fresh > stale > 0.0
    assert very_stale == 0.0   # grown past us: never drive into where it may be


def test_neighbour_is_never_forgotten():
    nb = _nb_ahead(3.2)
    f = HullFix(600.0, 0.0, 0.0, 0.0, 1.5)
    _, out = node_step(MOVING, CFG, 600.0, 0.05, f, bc(t=600.0), 600.0, SHAPES, [nb], [0.0])
    assert out.command.speed_m_s == 0.0


def test_outside_the_geofence_is_held_and_reported():
    fence = ((-10.0, -10.0), (-10.0, 10.0), (10.0, 10.0), (10.0, -10.0))
    cfg = NodeConfig(vessel=0, geofence=fence)
    _, out = step(b=bc(), cfg=cfg, f=HullFix(0.0, 20.0, 0.0, 0.0, 0.0))
    assert out.command.speed_m_s == 0.0 and not out.active and out.state_msg.health & Health.OUTSIDE_FENCE
    _, out = step(b=bc(), cfg=cfg, f=HullFix(0.0, 0.0, 0.0, 0.0, 0.0))
    assert out.active and not out.state_msg.health & Health.OUTSIDE_FENCE


def test_override_does_not_steer_and_reports_it():
    st, out = node_step(NodeState(), CFG, 0.0, 0.05, HullFix(0.0, 3.0, 4.0, 0.0, 0.0), bc(), 0.0, SHAPES, [], [],
                        override=True)
    assert not out.active and out.command.speed_m_s == 0.0 and out.command.yaw_rate_rad_s == 0.0
    assert out.state_msg.health & Health.OVERRIDE
    assert (out.state_msg.hull_x_m, out.state_msg.hull_y_m) == (3.0, 4.0)
    assert (st.leader.x_m, st.leader.y_m) == (3.0, 4.0)
