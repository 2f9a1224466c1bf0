"""A constant-velocity Kalman filter of the own GNSS fix, at the loop rate.

Receiver noise fed straight into the tracker becomes command chatter: with
K_rho = 0.8 a 0.3 m jump of the fix asks for 0.24 m/s at once.  The filter
fuses the fix's position and ground velocity under a white-acceleration
model, one axis at a time (the model and the measurements are separable
per axis), and predicts the estimate to the tick's time, so a fix that
arrived late is not steered by as if it were of now.

It cannot remove a receiver's slowly wandering bias (a Gauss-Markov error of
minutes looks like a slow motion of the hull): that error stays in the
formation, and is reported next to it.  With the defaults (an RTK-grade
position error and the hull's own acceleration scale) the filter follows a
clean fix within millimetres, so the still-water figures do not move.

Rules: a fix whose time has not changed is not fused again (predict only);
an innovation larger than ``reset_m`` (a receiver jump, a re-acquired fix)
re-seeds the filter on the fix; a non-finite fix or estimate re-seeds too.
Pure functions of (state, fix, params, time); no clock, no I/O.

Frame: fleet frame, x north, y east (m, m/s).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from usv_common.params import param

_DT_MAX_S = 1.0   # a prediction longer than this is a gap: re-seed instead


@dataclass(frozen=True)
class FixFilterParams:
    """The constant-velocity filter of the own fix."""

    enabled: bool = param(True, "-", None, None, "filter the own fix (position and ground velocity)")
    position_sigma_m: float = param(0.3, "m", 0.001, 50.0,
                                    "assumed white error of a reported position, per axis (RTK about 0.02, "
                                    "SBAS about 0.3)")
    velocity_sigma_m_s: float = param(0.05, "m/s", 0.001, 10.0,
                                      "assumed white error of a reported ground velocity, per axis")
    accel_sigma_m_s2: float = param(0.5, "m/s^2", 0.001, 50.0,
                                    "white-acceleration process noise: how hard the hull can be pushed")
    reset_m: float = param(10.0, "m", 0.1, 1000.0, "an innovation beyond this re-seeds the filter on the fix")


@dataclass(frozen=True)
class AxisState:
    """One axis: position, velocity and their covariance [[pp, pv], [pv, vv]]."""

    p: float
    v: float
    pp: float
    pv: float
    vv: float


@dataclass(frozen=True)
class FixFilterState:
    """Both axes, as of the last fix fused (its time, local clock)."""

    time_s: float
    x: AxisState
    y: AxisState


def _seed(p: float, v: float, params: FixFilterParams) -> AxisState:
    return AxisState(p, v, params.position_sigma_m ** 2, 0.0, params.velocity_sigma_m_s ** 2)


def _predict(a: AxisState, dt: float, q: float) -> AxisState:
    pp = a.pp + 2.0 * dt * a.pv + dt * dt * a.vv + q * dt ** 3 / 3.0
    pv = a.pv + dt * a.vv + q * dt * dt / 2.0
    vv = a.vv + q * dt
    return AxisState(a.p + a.v * dt, a.v, pp, pv, vv)


def _update(a: AxisState, z_p: float, z_v: float, r_p: float, r_v: float) -> AxisState:
    # position measurement (H = [1, 0])
    s = a.pp + r_p
    kp, kv = a.pp / s, a.pv / s
    y = z_p - a.p
    p, v = a.p + kp * y, a.v + kv * y
    pp, pv, vv = (1.0 - kp) * a.pp, (1.0 - kp) * a.pv, a.vv - kv * a.pv
    # velocity measurement (H = [0, 1])
    s = vv + r_v
    kp, kv = pv / s, vv / s
    y = z_v - v
    p, v = p + kp * y, v + kv * y
    pp, pv, vv = pp - kp * pv, (1.0 - kv) * pv, (1.0 - kv) * vv
    return AxisState(p, v, pp, pv, vv)


def filter_seed(fix_time_s: float, x_m: float, y_m: float, vx_m_s: float, vy_m_s: float,
                params: FixFilterParams) -> FixFilterState:
    """A filter sitting on one fix."""
    return FixFilterState(fix_time_s, _seed(x_m, vx_m_s, params), _seed(y_m, vy_m_s, params))


def filter_step(state: FixFilterState | None, fix_time_s: float, x_m: float, y_m: float,
                vx_m_s: float, vy_m_s: float, params: FixFilterParams) -> FixFilterState:
    """Fuse one fix (if it is newer than the last one fused); the state is then of the fix's time."""
    if not all(math.isfinite(v) for v in (fix_time_s, x_m, y_m, vx_m_s, vy_m_s)):
        raise ValueError("filter_step: the fix must be finite")
    if state is not None and fix_time_s == state.time_s:
        return state
    dt = -1.0 if state is None else fix_time_s - state.time_s
    if state is None or not params.enabled or not 0.0 < dt <= _DT_MAX_S:
        # first fix, a gap, or a clock step back: start again on the fix
        return filter_seed(fix_time_s, x_m, y_m, vx_m_s, vy_m_s, params)
    q = params.accel_sigma_m_s2 ** 2
    ax, ay = _predict(state.x, dt, q), _predict(state.y, dt, q)
    if math.hypot(x_m - ax.p, y_m - ay.p) > params.reset_m:
        return filter_seed(fix_time_s, x_m, y_m, vx_m_s, vy_m_s, params)
    r_p, r_v = params.position_sigma_m ** 2, params.velocity_sigma_m_s ** 2
    st = FixFilterState(fix_time_s, _update(ax, x_m, vx_m_s, r_p, r_v), _update(ay, y_m, vy_m_s, r_p, r_v))
    if not all(math.isfinite(v) for v in (st.x.p, st.y.p, st.x.v, st.y.v, st.x.pp, st.y.pp, st.x.vv, st.y.vv)):
        return filter_seed(fix_time_s, x_m, y_m, vx_m_s, vy_m_s, params)
    return st


def estimate_at(state: FixFilterState, now_s: float) -> tuple[float, float, float, float]:
    """Position and ground velocity (x, y, vx, vy) predicted to now_s (at constant velocity)."""
    dt = max(0.0, now_s - state.time_s)
    return state.x.p + state.x.v * dt, state.y.p + state.y.v * dt, state.x.v, state.y.v
