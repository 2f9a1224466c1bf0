"""The ground-speed tracking law and its station keeping at rest (onboard.tracking, speed_reference: ground),
the cross-heading drift observer (onboard.drift.lateral_update), and astern targets on the otter plant."""
import math

import pytest
from numpy.testing import assert_allclose

from onboard.drift import ZERO_DRIFT, DriftParams, DriftState, lateral_update
from onboard.tracking import (
    ZERO_COMMAND,
    TrackingParams,
    TrackingState,
    TrackTarget,
    track,
)
from sim_vehicle import plant
from sim_vehicle.hull import HullCommand, HullParams
from usv_common.vessel import VesselLimits

LIM = VesselLimits(max_speed_m_s=2.0, max_yaw_rate_rad_s=0.5)
GROUND = TrackingParams(speed_reference="ground")
K = GROUND.station_k_rho
W_REST = GROUND.station_max_yaw_rate_rad_s
V_REV = GROUND.station_reverse_m_s
DT = 0.05


def rest_target(x, y, heading=0.0):
    return TrackTarget(x, y, 0.0, 0.0, 0.0, 0.0, heading, 0.0)


def step(tx, ty, yaw=0.0, state=None, params=GROUND, drift=(0.0, 0.0), limits=LIM):
    state = TrackingState() if state is None else state
    return track(state, 0.0, 0.0, yaw, rest_target(tx, ty), 1, limits, params, DT, *drift)


# hull at the origin heading north (yaw 0), leader at rest at (tx, ty), still water
@pytest.mark.parametrize("case, tx, ty, v_expect, w_expect, reversing", [
    ("ahead", 1.0, 0.0, K * 1.0, 0.0, False),                       # slow approach, no turn
    ("ahead, far: capped", 10.0, 0.0, GROUND.station_speed_m_s, 0.0, False),
    ("just behind: back up", -1.0, 0.0, -K * 1.0, 0.0, True),        # astern along the line, no turn round
    ("behind, beyond reverse range: turn round", -10.0, 1e-6, 0.0, W_REST, False),
    ("abeam to starboard: turn toward", 0.0, 1.0, 0.0, W_REST, False),
    ("abeam to port: turn toward", 0.0, -1.0, 0.0, -W_REST, False),
    ("on the point: keep heading", 0.0, 0.0, 0.0, 0.0, False),       # deadband: no hunting at rho = 0
])
def test_station_keeping_at_rest(case, tx, ty, v_expect, w_expect, reversing):
    st, cmd = step(tx, ty)
    assert_allclose((cmd.speed_m_s, cmd.yaw_rate_rad_s), (v_expect, w_expect), atol=1e-6, err_msg=case)
    assert st.reversing is reversing, case


@pytest.mark.parametrize("tx", [-2.0, -2.9, -0.5])
@pytest.mark.parametrize("reverse_m_s", [0.1, 0.3])
def test_astern_speed_is_bounded_by_its_limit(tx, reverse_m_s):
    p = TrackingParams(speed_reference="ground", station_k_rho=5.0, station_reverse_m_s=reverse_m_s)
    _, cmd = step(tx, 0.0, params=p)
    assert -reverse_m_s - 1e-12 <= cmd.speed_m_s < 0.0
    assert_allclose(cmd.speed_m_s, -reverse_m_s)
    assert not cmd.saturated    # backing up at the astern bound is the plan, not a saturation


def test_no_reverse_when_reverse_is_off_or_the_current_is_strong():
    _, cmd = step(-1.0, 0.0, params=TrackingParams(speed_reference="ground", station_reverse_m_s=0.0))
    assert cmd.speed_m_s == 0.0 and abs(cmd.yaw_rate_rad_s) == pytest.approx(W_REST)
    # a 0.4 m/s current from astern: the bow goes round into it rather than backing up against it
    st, cmd = step(-1.0, 0.0, drift=(0.4, 0.0))
    assert not st.reversing and abs(cmd.yaw_rate_rad_s) == pytest.approx(W_REST)


def test_reverse_choice_has_hysteresis():
    # bearing 100 deg: behind the beam, but not enough to start backing up ...
    b = math.radians(100.0)
    st, _ = step(math.cos(b), math.sin(b))
    assert not st.reversing
    # ... while a hull already backing up keeps backing up there
    st, cmd = step(math.cos(b), math.sin(b), state=TrackingState(0.0, 1, True))
    assert st.reversing and cmd.speed_m_s < 0.0


def test_bow_goes_into_the_drift_at_rest():
    # on the point, heading east, a 0.4 m/s current setting north: turn toward south (clockwise from east)
    _, cmd = step(0.0, 0.0, yaw=math.pi / 2, drift=(0.4, 0.0))
    assert cmd.yaw_rate_rad_s == pytest.approx(W_REST) and cmd.speed_m_s == pytest.approx(0.0, abs=1e-12)
    # bow into it (south): no turn, zero ground speed asked (the autopilot holds it against the water)
    _, cmd = step(0.0, 0.0, yaw=math.pi, drift=(0.4, 0.0))
    assert_allclose((cmd.speed_m_s, cmd.yaw_rate_rad_s), (0.0, 0.0), atol=1e-12)
    # a point 0.2 m to the east (port of a southward bow): a small tilt to port ferries the hull across
    _, cmd = step(0.0, 0.2, yaw=math.pi, drift=(0.4, 0.0))
    assert -W_REST < cmd.yaw_rate_rad_s < 0.0


def test_turn_rate_at_rest_respects_the_vessel_limit_and_flags_saturation():
    slow = VesselLimits(max_speed_m_s=2.0, max_yaw_rate_rad_s=0.1)
    _, cmd = step(0.0, 1.0, limits=slow)
    assert cmd.yaw_rate_rad_s == pytest.approx(0.1) and cmd.saturated


def test_yaw_rate_feedforward_gated_as_the_leader_stops():
    # a leader creeping at 1 cm/s with a large lateral acceleration, the structure still moving:
    # v x a / v^2 would ask for 100 rad/s; the law must not follow it
    t = TrackTarget(0.0, 0.0, 0.01, 0.0, 0.0, 1.0, 0.0, 1.0)
    _, cmd = track(TrackingState(), 0.0, 0.0, 0.0, t, 1, LIM, GROUND, DT)
    assert abs(cmd.yaw_rate_rad_s) < 1e-9
    # moving at 1 m/s on a curve: fed forward as in the water law
    t = TrackTarget(0.0, 0.0, 1.0, 0.0, 0.0, 0.2, 0.0, 1.0)
    _, cmd = track(TrackingState(), 0.0, 0.0, 0.0, t, 1, LIM, GROUND, DT)
    assert cmd.yaw_rate_rad_s == pytest.approx(0.2)


def test_moving_leader_asks_ground_speed_along_the_heading():
    # cross drift 0.3 m/s east, leader north at 1 m/s on the hull: crab to port, ask g . h (ground speed)
    t = TrackTarget(0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0)
    yaw = math.atan2(-0.3, 1.0)
    _, cmd = track(TrackingState(), 0.0, 0.0, yaw, t, 1, LIM, GROUND, DT, 0.0, 0.3)
    assert_allclose((cmd.speed_m_s, cmd.yaw_rate_rad_s), (math.cos(yaw), 0.0), atol=1e-9)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("where", ["x", "yaw", "target", "drift"])
def test_non_finite_input_gives_zero_and_resets(bad, where):
    x, yaw, tx, dr = 0.0, 0.0, 1.0, 0.0
    x = bad if where == "x" else x
    yaw = bad if where == "yaw" else yaw
    tx = bad if where == "target" else tx
    dr = bad if where == "drift" else dr
    st, cmd = track(TrackingState(3.0, 1, True), x, 0.0, yaw, rest_target(tx, 0.0), 1, LIM, GROUND, DT, dr, 0.0)
    assert cmd == ZERO_COMMAND and st.integral_rad_s == 0.0 and not st.reversing


def test_water_law_is_untouched_by_the_station_parameters():
    t = TrackTarget(-1.0, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    a = track(TrackingState(), 0.0, 0.0, 0.2, t, 1, LIM, TrackingParams(), DT, 0.1, 0.0)
    b = track(TrackingState(), 0.0, 0.0, 0.2, t, 1, LIM, TrackingParams(station_k_rho=3.0, station_k_p=5.0), DT,
              0.1, 0.0)
    assert a == b and a[1].speed_m_s >= 0.0


# ------------------------------------------------------------ the cross-heading observer
def observe(yaw, v, steps=400, state=None, params=None):
    params = DriftParams() if params is None else params
    st = DriftState(yaw_rad=yaw) if state is None else state
    for _ in range(steps):
        st = lateral_update(st, yaw, v[0], v[1], params, DT)
    return st


def test_observer_learns_only_across_the_heading():
    # heading north, the hull drifting east at 0.2 and north at 0.5 (the north part is the autopilot's)
    st = observe(0.0, (0.5, 0.2))
    assert_allclose((st.obs_x_m_s, st.obs_y_m_s), (0.0, 0.2), atol=1e-3)
    # then heading east: the north part appears across the heading and is learnt too
    st = observe(math.pi / 2, (0.5, 0.0), steps=1000,
                 state=DriftState(0.0, 0.0, st.obs_x_m_s, st.obs_y_m_s, math.pi / 2))
    assert_allclose(st.total, (0.5, 0.2), atol=1e-3)


def test_observer_innovation_is_of_the_total():
    # the integral already holds the cross drift: nothing more to learn
    st = observe(0.0, (0.0, 0.2), state=DriftState(0.0, 0.2, 0.0, 0.0, 0.0))
    assert_allclose((st.obs_x_m_s, st.obs_y_m_s), (0.0, 0.0), atol=1e-12)


def test_observer_waits_while_turning_and_keeps_bad_input_out():
    st = DriftState(yaw_rad=0.0)
    st = lateral_update(st, 0.1, 0.0, 0.3, DriftParams(), DT)      # 2 rad/s: a turn, side slip
    assert (st.obs_x_m_s, st.obs_y_m_s) == (0.0, 0.0) and st.yaw_rad == 0.1
    for bad in (math.nan, math.inf):
        assert lateral_update(st, bad, 0.0, 0.3, DriftParams(), DT) == st
        assert lateral_update(st, 0.1, bad, 0.3, DriftParams(), DT) == st
    assert lateral_update(st, 0.1, 0.0, 0.3, DriftParams(enabled=False), DT) == ZERO_DRIFT


def test_observer_is_bounded():
    st = observe(0.0, (0.0, 5.0), params=DriftParams(limit_m_s=0.6))
    assert math.hypot(st.obs_x_m_s, st.obs_y_m_s) <= 0.6 + 1e-12


# ------------------------------------------------------------ astern on the otter plant
def test_otter_plant_takes_an_astern_target_and_the_unicycle_does_not():
    hp = HullParams(model="otter")
    s = plant.initial(hp, 0.0, 0.0, 0.0)
    for _ in range(200):
        s = plant.step(s, HullCommand(-0.3, 0.0), hp, DT)
    vx, _ = plant.ground_velocity(s, (0.0, 0.0), hp)
    assert vx == pytest.approx(-0.3, abs=0.05) and s.x_m < -0.5
    hu = HullParams()
    u = plant.initial(hu, 0.0, 0.0, 0.0)
    for _ in range(200):
        u = plant.step(u, HullCommand(-0.3, 0.0), hu, DT)
    assert u.x_m == 0.0 and u.speed_m_s == 0.0


# ------------------------------------------------------------ MOT_THST_ASYM in the skid mixer
@pytest.mark.parametrize("throttle, steering", [(0.0, 1.0), (0.0, -0.4), (0.3, 1.0), (-0.5, 0.5), (1.0, 0.0),
                                                (-1.0, 0.0), (0.2, -0.1)])
def test_skid_mixer_with_thrust_asymmetry(throttle, steering):
    from sim_vehicle import otter, rate_control
    asym = otter.THRUST_AHEAD_MAX_N / otter.THRUST_ASTERN_MAX_N
    left, right = rate_control.mix_skid(throttle, steering, asym)
    assert -1.0 <= left <= 1.0 and -1.0 <= right <= 1.0
    if steering:
        assert math.copysign(1.0, left - right) == math.copysign(1.0, steering)
    if throttle == 0.0:
        # a pivot: no net thrust to creep ahead with
        assert otter.thrust_of(left) + otter.thrust_of(right) == pytest.approx(0.0, abs=1e-9)
    assert rate_control.mix_skid(throttle, steering, 1.0) == rate_control.mix_skid(throttle, steering)


@pytest.mark.parametrize("reference, expect", [("ground", (0.3, 0.2)), ("water", (0.1, 0.0)), ("auto", (0.1, 0.0))])
def test_node_publishes_the_drift_its_tracker_uses(reference, expect):
    from onboard.node import NodeConfig, _published_drift
    cfg = NodeConfig(0, tracking=TrackingParams(speed_reference=reference))
    assert_allclose(_published_drift(DriftState(0.1, 0.0, 0.2, 0.2, 0.0), cfg), expect)
