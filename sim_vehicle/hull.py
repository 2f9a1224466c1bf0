"""Hull dynamics of the simulated vessel: a unicycle with lags and limits.

Frame: local tangent plane, x north (m), y east (m), yaw clockwise from north
(rad), yaw rate positive clockwise seen from above (MAVLink convention).  Eq. (1)
of the paper: x' = v cos(yaw), y' = v sin(yaw), yaw' = omega.

Surge speed v and turn rate omega each follow a first-order lag toward the
(clamped) command, and their rates of change are limited by the acceleration
limits:  dv/dt = clamp((v_cmd - v) / tau, -max_decel, +max_accel).  Within a
step this ODE is solved exactly (a saturated ramp, then an exponential), and
the pose is integrated exactly along the arc of the step's mean v and omega.
Water current and wind drift add a constant ground velocity.

Pure functions of (state, command, params, dt): no clock, no I/O, no globals.
``step`` uses plain floats and ``math`` only, because lockstep simulations call
it about 10^5 times a second.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from sim_vehicle.errors import SimValueError
from usv_common.geometry import clamp, wrap_pi
from usv_common.params import ParamError, check_declared, param

# Below this |u| the sinc series 1 - u^2/6 is exact to double precision.
_SINC_SERIES_BELOW = 1.0e-4


HULL_MODELS = ("unicycle", "otter")
GNSS_RECEIVERS = ("ideal", "rtk", "sbas")
COMPASSES = ("ideal", "magnetic", "dual_antenna")
_SEED_MAX = 2**31 - 1


@dataclass(frozen=True)
class HullParams:
    """Limits, lags, disturbances and sensor noise of one simulated hull.

    Defaults describe a small USV (Clearpath Heron 1.7 m/s, Maritime Robotics
    Otter about 2-3 m/s).  ``tau_* = 0`` with huge acceleration limits gives the
    paper's ideal unicycle.  ``model: otter`` replaces the unicycle by the 3-DOF
    Otter of :mod:`sim_vehicle.otter`, driven through usv-sim's own speed and
    turn-rate PI loops (``atc_*``, :mod:`sim_vehicle.rate_control`); the lags
    ``tau_*`` then do not apply, the limits ``max_*`` cap the targets.
    """

    model: str = param("unicycle", "-", None, None,
                        "hull dynamics: eq. (1) unicycle with lags, or the 3-DOF Otter (Fossen 2021)",
                        choices=HULL_MODELS)

    max_speed_m_s: float = param(2.0, "m/s", 0.1, 20.0, "largest forward (surge) speed through the water")
    max_yaw_rate_rad_s: float = param(0.5, "rad/s", 0.01, 5.0, "largest turn rate, either direction")
    max_accel_m_s2: float = param(0.5, "m/s^2", 0.01, 1.0e6, "largest rate of increase of surge speed")
    max_decel_m_s2: float = param(1.0, "m/s^2", 0.01, 1.0e6, "largest rate of decrease of surge speed")
    max_yaw_accel_rad_s2: float = param(1.0, "rad/s^2", 0.01, 1.0e6, "largest rate of change of turn rate")
    tau_speed_s: float = param(0.5, "s", 0.0, 30.0, "time constant of the surge-speed lag; 0 = no lag")
    tau_yaw_rate_s: float = param(0.3, "s", 0.0, 30.0, "time constant of the turn-rate lag; 0 = no lag")
    current_north_m_s: float = param(0.0, "m/s", -5.0, 5.0, "water current, north component (drifts the hull)")
    current_east_m_s: float = param(0.0, "m/s", -5.0, 5.0, "water current, east component (drifts the hull)")
    wind_drift_north_m_s: float = param(0.0, "m/s", -5.0, 5.0, "leeway drift by wind, north component")
    wind_drift_east_m_s: float = param(0.0, "m/s", -5.0, 5.0, "leeway drift by wind, east component")
    current_variation_m_s: float = param(0.0, "m/s", 0.0, 2.0,
                                          "bound of the slowly varying part of the current; 0 = constant")
    current_correlation_s: float = param(600.0, "s", 1.0, 36000.0,
                                          "correlation time of the current's random walk")
    current_seed: int = param(0, "-", 0, _SEED_MAX,
                               "seed of the current's random walk (the same water for every hull)")
    gnss: str = param("ideal", "-", None, None,
                       "GNSS receiver: white noise + Gauss-Markov bias per receiver (sim_vehicle.sensors)",
                       choices=GNSS_RECEIVERS)
    compass: str = param("ideal", "-", None, None,
                          "heading sensor: noise + slowly varying bias (sim_vehicle.sensors)",
                          choices=COMPASSES)
    atc_speed_p: float = param(1.0, "1/(m/s)", 0.0, 10.0, "otter: ATC_SPEED_P, throttle per m/s of speed error")
    atc_speed_i: float = param(0.2, "1/m", 0.0, 10.0, "otter: ATC_SPEED_I, throttle per m of integrated error")
    atc_speed_imax: float = param(1.0, "-", 0.0, 1.0, "otter: ATC_SPEED_IMAX, largest integrator throttle")
    cruise_speed_m_s: float = param(2.0, "m/s", 0.1, 20.0, "otter: CRUISE_SPEED, speed of the feedforward")
    cruise_throttle: float = param(0.65, "-", 0.0, 1.0,
                                    "otter: CRUISE_THROTTLE, throttle that gives CRUISE_SPEED")
    atc_str_rat_p: float = param(2.0, "1/(rad/s)", 0.0, 10.0, "otter: ATC_STR_RAT_P, steering per rad/s of error")
    atc_str_rat_i: float = param(1.0, "1/rad", 0.0, 10.0, "otter: ATC_STR_RAT_I, steering per rad of integrated error")
    atc_str_rat_ff: float = param(1.5, "1/(rad/s)", 0.0, 10.0, "otter: ATC_STR_RAT_FF, steering per rad/s of target")
    atc_str_rat_imax: float = param(1.0, "-", 0.0, 1.0, "otter: ATC_STR_RAT_IMAX, largest integrator steering")
    mot_thst_asym: float = param(1.0, "-", 1.0, 10.0,
                                  "otter: MOT_THST_ASYM, ahead over astern thrust of the motors (the Otter's "
                                  "bollard pulls give 1.79); 1 = symmetric, ArduPilot's default")
    position_noise_m: float = param(0.0, "m", 0.0, 50.0,
                                     "std dev of reported position noise per axis (measurement only)")
    heading_noise_rad: float = param(0.0, "rad", 0.0, 1.0, "std dev of reported heading noise (measurement only)")
    hull_radius_m: float = param(0.5, "m", 0.05, 50.0, "radius of the circle that bounds the hull")

    def check(self) -> None:
        """Refuse a parameter set the model cannot run; raise ValueError (ParamError) naming the field.

        Checks each field against its declared range (so a set built in code is
        held to the same rules as one loaded from YAML), then the cross-field rule:
        the total drift (current + wind) must stay below the top speed, or the
        hull could never hold station or make headway against it.
        """
        check_declared(self)
        # The worst drift: the mean current at the far edge of its random walk, plus the wind.
        drift_m_s = math.hypot(self.current_north_m_s + self.wind_drift_north_m_s,
                               self.current_east_m_s + self.wind_drift_east_m_s) + self.current_variation_m_s
        if drift_m_s >= self.max_speed_m_s:
            raise ParamError(
                f"HullParams: total drift (current + its variation + wind) {drift_m_s:.3f} m/s must be below "
                f"the hull's top speed max_speed_m_s {self.max_speed_m_s} m/s, or it cannot hold station")


@dataclass(frozen=True)
class HullState:
    """Pose and motion of the hull: position (m, north/east), yaw (rad, cw from north),
    surge speed through the water (m/s, >= 0) and turn rate (rad/s, + clockwise)."""

    x_m: float
    y_m: float
    yaw_rad: float
    speed_m_s: float = 0.0
    yaw_rate_rad_s: float = 0.0


@dataclass(frozen=True)
class HullCommand:
    """Demanded surge speed (m/s, forward) and turn rate (rad/s, + clockwise)."""

    speed_m_s: float
    yaw_rate_rad_s: float
    motors_off: bool = False   # HOLD / disarmed: no thrust at all (the otter's PI loops are bypassed)


def _lagged(x0: float, target: float, tau_s: float, rate_up: float, rate_down: float,
            dt_s: float) -> tuple[float, float]:
    """Solve dx/dt = clamp((target - x) / tau, -rate_down, rate_up) exactly over dt.

    Returns (x at the end of the step, mean of x over the step).  With tau = 0 the
    lag vanishes and x ramps at the rate limit until it reaches the target.
    """
    err = target - x0
    if err == 0.0:
        return x0, x0
    sign = 1.0 if err > 0.0 else -1.0
    rate = rate_up if err > 0.0 else rate_down
    mag = abs(err)
    # Phase 1: rate-saturated ramp while the lag would ask for more than the limit.
    knee = rate * tau_s  # |err| below which the lag is slower than the limit
    t_ramp = (mag - knee) / rate if mag > knee else 0.0
    if t_ramp >= dt_s:
        x1 = x0 + sign * rate * dt_s
        return x1, 0.5 * (x0 + x1)
    x_knee = x0 + sign * rate * t_ramp
    area = 0.5 * (x0 + x_knee) * t_ramp
    t_rest = dt_s - t_ramp
    if tau_s == 0.0:
        # Reached the target inside the step; it stays there.
        return target, (area + target * t_rest) / dt_s
    # Phase 2: exponential approach, err(t) = err_knee * exp(-t / tau).
    err_knee = target - x_knee
    decay = math.exp(-t_rest / tau_s)
    x1 = target - err_knee * decay
    area += target * t_rest - err_knee * tau_s * (1.0 - decay)
    return x1, area / dt_s


def step(state: HullState, cmd: HullCommand, params: HullParams, dt_s: float,
         current_m_s: tuple[float, float] | None = None) -> HullState:
    """Advance the hull by dt_s seconds under a command held constant over the step.

    ``current_m_s`` (north, east) overrides the params' constant current (a
    slowly varying current, :mod:`sim_vehicle.water`).  The command is clamped to
    [0, max_speed] and [-max_yaw_rate, +max_yaw_rate]; a command with any non-finite
    field counts as zero speed and zero turn (stop).
    Raises SimValueError (a ValueError) unless dt_s is finite and > 0.  Deterministic.
    """
    if not (dt_s > 0.0 and math.isfinite(dt_s)):
        raise SimValueError(f"hull.step: dt_s must be finite and > 0, got {dt_s!r}")
    v_cmd, w_cmd = cmd.speed_m_s, cmd.yaw_rate_rad_s
    if cmd.motors_off or not (math.isfinite(v_cmd) and math.isfinite(w_cmd)):
        v_cmd = w_cmd = 0.0
    v_cmd = clamp(v_cmd, 0.0, params.max_speed_m_s)
    w_cmd = clamp(w_cmd, -params.max_yaw_rate_rad_s, params.max_yaw_rate_rad_s)

    v1, v_mean = _lagged(state.speed_m_s, v_cmd, params.tau_speed_s,
                         params.max_accel_m_s2, params.max_decel_m_s2, dt_s)
    w1, w_mean = _lagged(state.yaw_rate_rad_s, w_cmd, params.tau_yaw_rate_s,
                         params.max_yaw_accel_rad_s2, params.max_yaw_accel_rad_s2, dt_s)

    # Exact arc for constant (v_mean, w_mean): the chord has length
    # v dt sinc(h/2) and points along the mid-step heading yaw + h/2, h = w dt.
    half_turn = 0.5 * w_mean * dt_s
    if abs(half_turn) < _SINC_SERIES_BELOW:
        sinc = 1.0 - half_turn * half_turn / 6.0
    else:
        sinc = math.sin(half_turn) / half_turn
    chord_m = v_mean * dt_s * sinc
    mid_yaw = state.yaw_rad + half_turn
    cur_n, cur_e = (params.current_north_m_s, params.current_east_m_s) if current_m_s is None else current_m_s
    drift_n = cur_n + params.wind_drift_north_m_s
    drift_e = cur_e + params.wind_drift_east_m_s
    return HullState(
        x_m=state.x_m + chord_m * math.cos(mid_yaw) + drift_n * dt_s,
        y_m=state.y_m + chord_m * math.sin(mid_yaw) + drift_e * dt_s,
        yaw_rad=wrap_pi(state.yaw_rad + 2.0 * half_turn),
        speed_m_s=v1,
        yaw_rate_rad_s=w1,
    )


class Pose(Protocol):
    """Anything with a pose: the unicycle's HullState, the otter's state."""

    @property
    def x_m(self) -> float: ...
    @property
    def y_m(self) -> float: ...
    @property
    def yaw_rad(self) -> float: ...


def observe(state: Pose, params: HullParams, rng: np.random.Generator) -> tuple[float, float, float]:
    """Measured (x_m, y_m, yaw_rad): the true pose plus Gaussian sensor noise.

    Position noise has std dev ``position_noise_m`` on each axis, heading noise
    ``heading_noise_rad``; yaw is wrapped to (-pi, pi].  A zero std dev draws
    nothing from ``rng``, so a noiseless run leaves the generator untouched.
    """
    x_m, y_m, yaw_rad = state.x_m, state.y_m, state.yaw_rad
    if params.position_noise_m > 0.0:
        dx, dy = rng.normal(0.0, params.position_noise_m, size=2)
        x_m += float(dx)
        y_m += float(dy)
    if params.heading_noise_rad > 0.0:
        yaw_rad = wrap_pi(yaw_rad + float(rng.normal(0.0, params.heading_noise_rad)))
    return x_m, y_m, yaw_rad
