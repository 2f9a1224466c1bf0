"""Unit tests of usv-sim's field realism: the Otter hull, its rate loops, the water and the sensors (fast)."""
from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose

from usv_cli.main import main
from groundstation.scenario import load_scenario
from sim_vehicle import otter, plant, rate_control, sensors, water
from sim_vehicle.hull import HullCommand, HullParams, HullState
from usv_common.errors import ConfigError
from tests.helpers.scenario import GOOD

OTTER = HullParams(model="otter")
DT_S = 0.05                                    # the onboard loop's 20 Hz


def drive(params: HullParams, cmd: HullCommand, duration_s: float, yaw_rad: float = 0.0,
          current: tuple[float, float] | None = None) -> list[Any]:
    s = plant.initial(params, 0.0, 0.0, yaw_rad)
    out: list[Any] = []
    for _ in range(round(duration_s / DT_S)):
        s = plant.step(s, cmd, params, DT_S, current)
        out.append(s)
    return out


# ------------------------------------------------------------------- otter
def test_mass_matrix_from_fossens_figures() -> None:
    # 80 kg with payload; M66 of about 41.4 kg m^2, the figure Fossen's heading autopilot uses.
    assert_allclose([otter.MASS_KG, otter.M11, otter.M22, otter.M66], [80.0, 85.5, 162.5, 41.4], atol=0.1)
    assert_allclose(otter.DRAFT_M, 0.195, atol=1e-3)
    assert_allclose(2 * otter.THRUST_AHEAD_MAX_N, 24.4 * 9.81)


@pytest.mark.parametrize("motor", [0.25, 0.5, 1.0])
def test_steady_surge_speed_under_a_thrust(motor: float) -> None:
    s = otter.OtterState(0.0, 0.0, 0.0)
    for _ in range(3000):                      # 60 s at 50 Hz
        s = otter.step(s, motor, motor, 0.0, 0.0, (0.0, 0.0), 0.02)
    thrust = 2 * motor * otter.THRUST_AHEAD_MAX_N
    assert_allclose(s.u_r_m_s, thrust / -otter.X_U_N_S_M, rtol=1e-3)  # linear surge damping balances thrust
    assert abs(s.v_r_m_s) < 1e-9 and abs(s.yaw_rate_rad_s) < 1e-9 and abs(s.yaw_rad) < 1e-9
    if motor == 1.0:
        assert_allclose(s.u_r_m_s, otter.U_MAX_M_S, rtol=1e-3)        # 6 kn at full thrust


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_side_slip_in_a_turn(direction: float) -> None:
    s = otter.OtterState(0.0, 0.0, 0.0, u_r_m_s=1.5)
    left, right = (0.8, 0.2) if direction > 0 else (0.2, 0.8)
    for _ in range(1000):
        s = otter.step(s, left, right, 0.0, 0.0, (0.0, 0.0), 0.02)
    assert s.yaw_rate_rad_s * direction > 0.05            # left ahead turns clockwise (starboard)
    # The hull slides outward: sway to port in a starboard turn (v < 0), drift angle of some degrees.
    assert s.v_r_m_s * direction < 0.0
    assert math.degrees(abs(math.atan2(s.v_r_m_s, s.u_r_m_s))) > 1.0


@pytest.mark.parametrize("current", [(0.4, 0.0), (0.0, -0.3), (0.25, 0.25)])
@pytest.mark.parametrize("yaw_rad", [0.0, 1.2])
def test_zero_thrust_drifts_with_the_current(current: tuple[float, float], yaw_rad: float) -> None:
    s = otter.OtterState(0.0, 0.0, yaw_rad)
    for _ in range(1000):
        s = otter.step(s, 0.0, 0.0, *current, (0.0, 0.0), 0.02)
    assert_allclose([s.x_m, s.y_m], [current[0] * 20.0, current[1] * 20.0], atol=1e-9)
    assert_allclose([s.u_r_m_s, s.v_r_m_s, s.yaw_rate_rad_s, s.yaw_rad], [0, 0, 0, yaw_rad], atol=1e-12)


def test_wind_force_drifts_a_hull_at_rest_at_the_leeway_drift() -> None:
    p = dataclasses.replace(OTTER, wind_drift_east_m_s=0.2)
    states = drive(p, HullCommand(0.0, 0.0, motors_off=True), 60.0, yaw_rad=0.3)
    vn, ve = plant.ground_velocity(states[-1], (0.0, 0.0), p)
    assert_allclose([vn, ve], [0.0, 0.2], atol=0.01)


def test_limits_honoured() -> None:
    # Full steering: the moment of one propeller ahead and one astern bounds the turn rate.
    states = drive(OTTER, HullCommand(0.0, 5.0), 40.0)
    r = [s.yaw_rate_rad_s for s in states]
    assert max(r) <= OTTER.max_yaw_rate_rad_s and 0.2 < r[-1] < 0.45
    for s in states:
        assert -otter.THRUST_ASTERN_MAX_N - 1e-9 <= min(s.body.thrust_left_n, s.body.thrust_right_n)
        assert max(s.body.thrust_left_n, s.body.thrust_right_n) <= otter.THRUST_AHEAD_MAX_N + 1e-9
    # A speed command beyond the top speed is held at max_speed_m_s.
    fast = drive(OTTER, HullCommand(10.0, 0.0), 60.0)
    assert_allclose(fast[-1].speed_m_s, OTTER.max_speed_m_s, atol=0.02)


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_non_finite_command_stops(bad: float) -> None:
    s = drive(OTTER, HullCommand(bad, 0.1), 30.0)[-1]
    assert abs(s.speed_m_s) < 0.05 and all(math.isfinite(v) for v in (s.x_m, s.y_m, s.yaw_rad))


# ----------------------------------------------------------- rate loops
@pytest.mark.parametrize("speed, current", [(1.0, (0.0, 0.0)), (1.5, (-0.4, 0.0)), (0.8, (0.3, 0.0))])
def test_speed_loop_reaches_its_target_over_ground(speed: float, current: tuple[float, float]) -> None:
    states = drive(OTTER, HullCommand(speed, 0.0), 40.0, current=current)
    vn, _ = plant.ground_velocity(states[-1], current, OTTER)
    assert_allclose(vn, speed, atol=0.01)           # the integrator makes up for a head or following current


@pytest.mark.parametrize("rate", [0.1, -0.2, 0.25])
def test_turn_rate_loop_reaches_its_target(rate: float) -> None:
    states = drive(OTTER, HullCommand(1.0, rate), 30.0)
    assert_allclose(states[-1].yaw_rate_rad_s, rate, atol=0.01)
    assert_allclose(states[-1].speed_m_s, 1.0, atol=0.1)


def test_integrators_stay_bounded_and_reset_when_motors_off() -> None:
    states = drive(OTTER, HullCommand(2.0, 0.5), 60.0)     # beyond what the moment allows: saturated
    rs = states[-1].rates
    assert abs(rs.speed_i) <= OTTER.atc_speed_imax and abs(rs.steer_i) <= OTTER.atc_str_rat_imax
    off = plant.step(states[-1], HullCommand(0.0, 0.0, motors_off=True), OTTER, DT_S)
    assert isinstance(off, plant.OtterHull) and off.rates == rate_control.RateState()


@pytest.mark.parametrize("throttle, steering", [(0.5, 0.2), (1.0, 1.0), (-0.8, 0.6), (0.0, -1.0)])
def test_skid_mixer_stays_in_range_and_keeps_the_turn_sign(throttle: float, steering: float) -> None:
    left, right = rate_control.mix_skid(throttle, steering)
    assert -1.0 <= left <= 1.0 and -1.0 <= right <= 1.0
    assert math.copysign(1.0, left - right) == math.copysign(1.0, steering)


# ------------------------------------------------------------------- water
def test_constant_current_draws_nothing() -> None:
    rng = water.water_rng(HullParams())
    before = rng.bit_generator.state
    ws = water.water_init(HullParams(current_east_m_s=0.3), rng)
    _, cur = water.current_at(ws, HullParams(current_east_m_s=0.3), rng, 100.0)
    assert cur == (0.0, 0.3) and rng.bit_generator.state == before


def test_varying_current_is_bounded_slow_and_seeded() -> None:
    p = HullParams(current_north_m_s=0.2, current_variation_m_s=0.1, current_correlation_s=300.0, current_seed=3)

    def series(params: HullParams) -> np.ndarray:
        rng = water.water_rng(params)
        ws = water.water_init(params, rng)
        out = []
        for k in range(36000):                 # one hour at 10 Hz
            ws, cur = water.current_at(ws, params, rng, k * 0.1)
            out.append(cur)
        return np.array(out)

    a, b = series(p), series(p)
    assert np.array_equal(a, b)
    dev = np.hypot(a[:, 0] - 0.2, a[:, 1])
    assert dev.max() <= 0.1 + 1e-12 and dev.max() > 0.03
    assert np.abs(np.diff(a, axis=0)).max() < 0.01          # slowly varying: no jumps
    assert not np.array_equal(a, series(dataclasses.replace(p, current_seed=4)))


# ------------------------------------------------------------------ sensors
def _receiver_run(gnss: str, seed: int, duration_s: float = 3600.0, dt_s: float = 0.5) -> np.ndarray:
    p = HullParams(gnss=gnss, compass="magnetic")
    rng = np.random.default_rng(seed)
    st = sensors.sensors_init(p, rng)
    out = []
    for _ in range(round(duration_s / dt_s)):
        st, m = sensors.sense(st, 0.0, 0.0, 0.0, 0.0, 0.0, p, rng, dt_s)
        out.append(m)
    return np.array(out)


@pytest.mark.parametrize("gnss", ["rtk", "sbas"])
def test_gnss_error_statistics(gnss: str) -> None:
    g = sensors.GNSS_PRESETS[gnss]
    dt_s = 0.5
    runs = [_receiver_run(gnss, seed) for seed in range(6)]
    err = np.concatenate([r[:, :2] for r in runs])
    # Per-axis std dev: the bias and the white noise together (a few correlation times per run: 25 %).
    assert_allclose(err.std(), math.hypot(g.bias_m, g.white_m), rtol=0.25)
    assert 0.005 < g.horizontal_rms_m < 0.02 if gnss == "rtk" else 0.5 < g.horizontal_rms_m < 1.0
    # Correlated, not white: the autocorrelation at one correlation time is near bias^2 / total * e^-1.
    lag = round(g.bias_tau_s / dt_s)
    ac = np.mean([np.corrcoef(r[:-lag, 0], r[lag:, 0])[0, 1] for r in runs])
    expect = g.bias_m ** 2 / (g.bias_m ** 2 + g.white_m ** 2) * math.exp(-1.0)
    assert abs(ac - expect) < 0.2
    one = np.mean([np.corrcoef(r[:-1, 0], r[1:, 0])[0, 1] for r in runs])
    assert one > 0.8 * g.bias_m ** 2 / (g.bias_m ** 2 + g.white_m ** 2)


def test_compass_has_a_slow_bias() -> None:
    c = sensors.COMPASS_PRESETS["magnetic"]
    yaw = np.concatenate([_receiver_run("sbas", s)[:, 2] for s in range(6)])
    assert_allclose(yaw.std(), math.hypot(c.bias_rad, c.white_rad), rtol=0.3)


def test_ideal_sensors_draw_nothing_and_same_seed_same_errors() -> None:
    rng = np.random.default_rng(1)
    before = rng.bit_generator.state
    st = sensors.sensors_init(HullParams(), rng)
    _, m = sensors.sense(st, 1.0, 2.0, 0.5, 0.1, 0.2, HullParams(), rng, 0.05)
    assert m == (1.0, 2.0, 0.5, 0.1, 0.2) and rng.bit_generator.state == before
    assert np.array_equal(_receiver_run("sbas", 5, 60.0), _receiver_run("sbas", 5, 60.0))


# ------------------------------------------------------------ determinism
def test_otter_in_a_varying_current_is_deterministic() -> None:
    p = dataclasses.replace(OTTER, current_east_m_s=0.3, current_variation_m_s=0.1, wind_drift_north_m_s=0.1)

    def run() -> plant.PlantState:
        rng = water.water_rng(p)
        ws = water.water_init(p, rng)
        s = plant.initial(p, 0.0, 0.0, 0.0)
        for k in range(1200):
            ws, cur = water.current_at(ws, p, rng, k * DT_S)
            s = plant.step(s, HullCommand(1.0 + 0.5 * math.sin(k / 30), 0.2 * math.cos(k / 50)), p, DT_S, cur)
        return s

    assert run() == run()


def test_unicycle_through_the_plant_is_the_hull_step() -> None:
    from sim_vehicle.hull import step
    p = HullParams(current_north_m_s=0.1)
    a: Any = HullState(0.0, 0.0, 0.2)
    b = a
    for k in range(300):
        c = HullCommand(1.0, 0.3 * math.sin(k / 20))
        a, b = plant.step(a, c, p, DT_S), step(b, c, p, DT_S)
    assert a == b


# --------------------------------------------------------------- bad input


@pytest.mark.parametrize("hull, key, words", [
    ("{model: catamaran}", "params.hull.model", "one of 'unicycle', 'otter'"),
    ("{gnss: ppp}", "params.hull.gnss", "one of 'ideal', 'rtk', 'sbas'"),
    ("{compass: gyro}", "params.hull.compass", "one of"),
    ("{current_east_m_s: 2.0}", "params.hull", "top speed"),
    ("{current_north_m_s: 1.2, wind_drift_north_m_s: 0.8}", "params.hull", "top speed"),
    ("{current_east_m_s: 1.5, current_variation_m_s: 0.5}", "params.hull", "top speed"),
    ("{model: otter, max_speed_m_s: 1.0, current_east_m_s: 1.0}", "params.hull", "top speed"),
    ("{current_seed: 1.5}", "params.hull.current_seed", "integer"),
])
def test_bad_hull_input_refused(tmp_path, capsys, hull: str, key: str, words: str) -> None:
    path = tmp_path / "s.yaml"
    path.write_text(GOOD + f"params:\n  hull: {hull}\n")
    with pytest.raises(ConfigError) as err:
        load_scenario(path)
    assert err.value.key == key and words in str(err.value)
    assert main(["simulate", str(path)]) == 2
    assert words in capsys.readouterr().err


# ----------------------------------------------------------------- lockstep
def test_lockstep_with_otter_sbas_and_varying_current_is_deterministic() -> None:
    from pathlib import Path

    from simulation.lockstep import simulate
    path = Path(__file__).resolve().parents[2] / "config" / "scenarios" / "current_varying_otter.yaml"
    sc = load_scenario(path)
    hull = dataclasses.replace(sc.params.hull, gnss="sbas", compass="magnetic")
    sc = dataclasses.replace(sc, duration_s=20.0, params=dataclasses.replace(sc.params, hull=hull))
    a, b = simulate(sc), simulate(sc)
    assert np.array_equal(a.hull_xy, b.hull_xy) and np.array_equal(a.cmd, b.cmd)
    c = simulate(sc, seed=1)
    assert not np.array_equal(a.hull_xy, c.hull_xy)
