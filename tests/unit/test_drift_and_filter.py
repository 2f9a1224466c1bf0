"""Drift estimation (current and wind) and the filter of the own fix."""
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from onboard.drift import ZERO_DRIFT, DriftParams, DriftState, drift_update
from onboard.fix_filter import FixFilterParams, estimate_at, filter_step
from onboard.tracking import TrackingParams, TrackingState, TrackTarget, track
from usv_common.vessel import VesselLimits

P = DriftParams()
LIM = VesselLimits(max_speed_m_s=2.0, max_yaw_rate_rad_s=0.5)


def test_estimate_moves_against_the_error():
    # hull 1 m behind its leader (leader to the north): the water pushes south
    st = drift_update(ZERO_DRIFT, 1.0, 0.0, 1.0, 0.0, False, P, 0.5)
    assert st.x_m_s == pytest.approx(-P.gain_1_s2 * 0.5) and st.y_m_s == 0.0


@pytest.mark.parametrize("ex, speed, accel, saturated, why", [
    (P.gate_m + 0.1, 1.0, 0.0, False, "outside the gate: forming, not drift"),
    (1.0, 0.0, 0.0, False, "leader at rest"),
    (1.0, 1.0, P.max_accel_m_s2 + 0.01, False, "leader manoeuvring"),
    (1.0, 1.0, 0.0, True, "command saturated (anti-windup)"),
    (math.nan, 1.0, 0.0, False, "non-finite error"),
    (1.0, math.nan, 0.0, False, "non-finite leader speed"),
])
def test_estimate_frozen(ex, speed, accel, saturated, why):
    st0 = DriftState(0.1, -0.2)
    assert drift_update(st0, ex, 0.0, speed, accel, saturated, P, 0.05) == st0, why


def test_estimate_bounded_and_disabled():
    st = DriftState(0.0, 0.0)
    for _ in range(100_000):
        st = drift_update(st, 2.0, 2.0, 1.0, 0.0, False, P, 0.05)
    assert math.hypot(st.x_m_s, st.y_m_s) == pytest.approx(P.limit_m_s)
    assert drift_update(st, 1.0, 0.0, 1.0, 0.0, False, DriftParams(enabled=False), 0.05) == ZERO_DRIFT


def test_tracker_asks_the_water_for_the_velocity_less_the_drift():
    # on the leader moving north at 1 m/s, the water sets east at 0.5 m/s: crab to port, 1.118 m/s
    tgt = TrackTarget(0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0)
    want = math.atan2(-0.5, 1.0)
    _, cmd = track(TrackingState(), 0.0, 0.0, want, tgt, 1, LIM, TrackingParams(), 0.05, 0.0, 0.5)
    assert_allclose(cmd.speed_m_s, math.hypot(1.0, 0.5), rtol=1e-12)
    assert abs(cmd.yaw_rate_rad_s) < 1e-12


def test_closed_loop_removes_a_constant_current_from_any_direction():
    """A unicycle hull in a 0.5 m/s current follows a leader at 1 m/s: the steady error goes to zero."""
    cp = TrackingParams()
    for k in range(8):
        c = 0.5 * np.array([math.cos(k * math.pi / 4), math.sin(k * math.pi / 4)])
        x = np.array([0.0, 0.0])
        yaw, ts, dr, dt = 0.0, TrackingState(), ZERO_DRIFT, 0.05
        errs = []
        for i in range(int(200 / dt)):
            t = i * dt
            lx, ly = t * 1.0, 0.0
            tgt = TrackTarget(lx, ly, 1.0, 0.0, 0.0, 0.0, 0.0)
            ts, cmd = track(ts, x[0], x[1], yaw, tgt, 1, LIM, cp, dt, dr.x_m_s, dr.y_m_s)
            dr = drift_update(dr, lx - x[0], ly - x[1], 1.0, 0.0, cmd.saturated, P, dt)
            errs.append(math.hypot(lx - x[0], ly - x[1]))
            yaw += cmd.yaw_rate_rad_s * dt
            x = x + dt * (cmd.speed_m_s * np.array([math.cos(yaw), math.sin(yaw)]) + c)
        assert max(errs[-int(50 / dt):]) < 0.02, (k, max(errs[-int(50 / dt):]))
        assert_allclose((dr.x_m_s, dr.y_m_s), c, atol=0.02)


FP = FixFilterParams()


def test_filter_follows_a_clean_fix_at_constant_velocity():
    st = None
    for i in range(200):
        t = i * 0.05
        st = filter_step(st, t, 1.0 * t, -0.5 * t, 1.0, -0.5, FP)
    x, y, vx, vy = estimate_at(st, 10.0)
    assert_allclose((x, y, vx, vy), (10.0, -5.0, 1.0, -0.5), atol=1e-6)


def test_filter_smooths_white_position_noise():
    rng = np.random.default_rng(3)
    st, raw, est = None, [], []
    for i in range(2000):
        t = i * 0.05
        zx, zy = 2.0 + rng.normal(0, 0.3), -1.0 + rng.normal(0, 0.3)
        st = filter_step(st, t, zx, zy, rng.normal(0, 0.02), rng.normal(0, 0.02), FP)
        if i > 200:
            raw.append(zx - 2.0)
            est.append(st.x.p - 2.0)
    assert np.std(est) < 0.2 * np.std(raw)
    # and tick to tick the estimate moves far less than the fix: no command chatter
    assert np.std(np.diff(est)) < 0.05 * np.std(np.diff(raw))


def test_filter_rules_repeat_jump_gap_and_prediction():
    st = filter_step(None, 0.0, 0.0, 0.0, 1.0, 0.0, FP)
    assert filter_step(st, 0.0, 5.0, 5.0, 0.0, 0.0, FP) is st           # same fix: not fused twice
    jumped = filter_step(st, 0.05, 50.0, 0.0, 1.0, 0.0, FP)           # beyond reset_m: re-seeded on it
    assert jumped.x.p == 50.0
    gap = filter_step(st, 5.0, 7.0, 1.0, 1.0, 0.0, FP)                # a gap of 5 s: re-seeded
    assert (gap.x.p, gap.y.p) == (7.0, 1.0)
    assert estimate_at(st, 0.5)[:2] == pytest.approx((0.5, 0.0))      # predicted to the tick's time
    with pytest.raises(ValueError):
        filter_step(st, 0.1, math.nan, 0.0, 0.0, 0.0, FP)


# ---------------------------------------------------------------- the mode decision
from onboard.modes import MODE_GUIDED, MODE_HOLD, MODE_LOITER, wanted_mode  # noqa: E402
from usv_common.messages import MissionState as M  # noqa: E402


@pytest.mark.parametrize("mission, aborted, fence, vmode, failsafe, want", [
    (M.RUNNING, False, False, MODE_HOLD, MODE_LOITER, MODE_GUIDED),
    (M.RUNNING, True, False, MODE_GUIDED, MODE_LOITER, MODE_LOITER),     # an abort latches
    (M.RUNNING, False, True, MODE_GUIDED, MODE_LOITER, MODE_LOITER),     # outside the fence
    (M.HOLD, False, False, MODE_GUIDED, MODE_LOITER, MODE_LOITER),
    (M.HOLD, False, False, MODE_GUIDED, MODE_HOLD, MODE_HOLD),           # failsafe_mode: hold
    (M.DONE, False, False, MODE_GUIDED, MODE_LOITER, MODE_LOITER),
    (M.ABORTED, False, False, MODE_GUIDED, MODE_LOITER, MODE_LOITER),
    (M.IDLE, False, False, 0, MODE_LOITER, None),                        # not started: leave it alone
    (None, False, False, MODE_GUIDED, MODE_LOITER, MODE_LOITER),         # ground station lost while moving
    (None, False, False, MODE_HOLD, MODE_LOITER, None),                  # lost, and not ours to move
])
def test_wanted_mode(mission, aborted, fence, vmode, failsafe, want):
    assert wanted_mode(mission, aborted, fence, vmode, failsafe) == want
