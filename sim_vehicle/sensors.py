"""GNSS receiver and compass errors: white noise plus a first-order Gauss-Markov bias.

Receiver error is not white: a slowly wandering bias (correlation time of
minutes, the satellites' geometry and the atmosphere) plus small white noise.
Each receiver has its own bias (independent receivers: the worst case for the
distances between vessels).  Figures (horizontal, per the project's note
../shared/notes/field-realism.md, and receiver data sheets of the class):

* ``rtk``: RTK fixed, about 0.01-0.02 m horizontal (u-blox ZED-F9P: 0.01 m + 1 ppm
  CEP); here per axis bias 8 mm (tau 120 s) and white 5 mm: ~0.013 m rms
  horizontal; fix type 6 (RTK fixed), 18 satellites.
* ``sbas``: SBAS / DGNSS, about 0.5-1 m horizontal; per axis bias 0.4 m
  (tau 300 s, Gauss-Markov times of minutes as in Fossen 2021 ch. 14 and GNSS
  error budgets) and white 0.15 m: ~0.6 m rms horizontal; fix type 4 (DGPS), 12
  satellites.
* ``ideal``: no error (today's default); fix type 3 (3D), 12 satellites.

Ground velocity (Doppler) gets white noise only (rtk 0.02 m/s, sbas 0.05 m/s).
Compass (heading, not course): ``magnetic`` 1-3 degrees near steel and
motors: bias 2 deg (tau 600 s) + white 0.5 deg; ``dual_antenna`` GNSS heading
0.1-0.3 deg: bias 0.15 deg (tau 300 s) + white 0.1 deg; ``ideal`` none.

The bias starts from its stationary distribution (a receiver switched on
long ago).  A preset with zero error draws nothing, so an ideal run leaves the
generator untouched.  The older ``position_noise_m`` / ``heading_noise_rad``
(white) are applied by ``hull.observe`` and add to these.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from usv_common.geometry import wrap_pi

# MAVLink GPS_FIX_TYPE
FIX_3D = 3
FIX_DGPS = 4
FIX_RTK_FIXED = 6


@dataclass(frozen=True)
class GnssPreset:
    """Per-axis error figures (m, s, m/s) and what GPS_RAW_INT reports."""

    white_m: float
    bias_m: float
    bias_tau_s: float
    velocity_white_m_s: float
    fix_type: int
    satellites: int

    @property
    def horizontal_rms_m(self) -> float:
        return math.sqrt(2.0 * (self.white_m ** 2 + self.bias_m ** 2))


@dataclass(frozen=True)
class CompassPreset:
    """Heading error figures (rad, s)."""

    white_rad: float
    bias_rad: float
    bias_tau_s: float


GNSS_PRESETS: dict[str, GnssPreset] = {
    "ideal": GnssPreset(0.0, 0.0, 60.0, 0.0, FIX_3D, 12),
    "rtk": GnssPreset(0.005, 0.008, 120.0, 0.02, FIX_RTK_FIXED, 18),
    "sbas": GnssPreset(0.15, 0.4, 300.0, 0.05, FIX_DGPS, 12),
}
COMPASS_PRESETS: dict[str, CompassPreset] = {
    "ideal": CompassPreset(0.0, 0.0, 60.0),
    "magnetic": CompassPreset(math.radians(0.5), math.radians(2.0), 600.0),
    "dual_antenna": CompassPreset(math.radians(0.1), math.radians(0.15), 300.0),
}


@dataclass(frozen=True)
class SensorState:
    """The slowly varying biases of one vessel's receiver (m north, m east) and compass (rad)."""

    bias_north_m: float = 0.0
    bias_east_m: float = 0.0
    bias_yaw_rad: float = 0.0


def sensors_init(params: Any, rng: np.random.Generator) -> SensorState:
    """Biases drawn from their stationary distributions (nothing drawn for ideal sensors)."""
    g, c = GNSS_PRESETS[params.gnss], COMPASS_PRESETS[params.compass]
    bn = be = by = 0.0
    if g.bias_m > 0.0:
        bn, be = (float(x) for x in rng.normal(0.0, g.bias_m, size=2))
    if c.bias_rad > 0.0:
        by = float(rng.normal(0.0, c.bias_rad))
    return SensorState(bn, be, by)


def _gauss_markov(b: float, sigma: float, tau_s: float, dt_s: float, w: float) -> float:
    """Exact discretisation of db/dt = -b/tau + noise with stationary std dev sigma."""
    a = math.exp(-dt_s / tau_s)
    return a * b + sigma * math.sqrt(1.0 - a * a) * w


def sense(state: SensorState, x_m: float, y_m: float, yaw_rad: float, vel_n_m_s: float, vel_e_m_s: float,
          params: Any, rng: np.random.Generator, dt_s: float
          ) -> tuple[SensorState, tuple[float, float, float, float, float]]:
    """Advance the biases by dt_s and measure: (state, (x_m, y_m, yaw_rad, vel_n_m_s, vel_e_m_s))."""
    g, c = GNSS_PRESETS[params.gnss], COMPASS_PRESETS[params.compass]
    bn, be, by = state.bias_north_m, state.bias_east_m, state.bias_yaw_rad
    if g.bias_m > 0.0:
        w = rng.normal(0.0, 1.0, size=2)
        bn = _gauss_markov(bn, g.bias_m, g.bias_tau_s, dt_s, float(w[0]))
        be = _gauss_markov(be, g.bias_m, g.bias_tau_s, dt_s, float(w[1]))
    mx, my = x_m + bn, y_m + be
    if g.white_m > 0.0:
        w = rng.normal(0.0, g.white_m, size=2)
        mx += float(w[0])
        my += float(w[1])
    if g.velocity_white_m_s > 0.0:
        w = rng.normal(0.0, g.velocity_white_m_s, size=2)
        vel_n_m_s += float(w[0])
        vel_e_m_s += float(w[1])
    if c.bias_rad > 0.0:
        by = _gauss_markov(by, c.bias_rad, c.bias_tau_s, dt_s, float(rng.normal()))
    myaw = yaw_rad + by
    if c.white_rad > 0.0:
        myaw += float(rng.normal(0.0, c.white_rad))
    if myaw != yaw_rad:
        myaw = wrap_pi(myaw)
    return SensorState(bn, be, by), (mx, my, myaw, vel_n_m_s, vel_e_m_s)
