"""The water current: constant, or a slowly varying, bounded, seeded random walk.

The current is the mean (``current_north_m_s``, ``current_east_m_s``) plus a
deviation that follows a first-order Gauss-Markov process per component
(correlation time ``current_correlation_s``, stationary std dev half of
``current_variation_m_s``), its magnitude clamped to ``current_variation_m_s``.
The process is sampled on a fixed grid of WATER_GRID_S of simulated time and
interpolated linearly between samples, from its own generator seeded with
``current_seed``: every hull with the same parameters (each usv-sim process,
every hull of the lockstep) sees the same water, whatever its tick rate.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

WATER_GRID_S = 1.0          # simulated seconds between samples of the random walk


@dataclass(frozen=True)
class WaterState:
    """Two grid samples of the deviation (m/s north, east) bracketing the current time."""

    t0_s: float = 0.0
    dev0: tuple[float, float] = (0.0, 0.0)
    dev1: tuple[float, float] = (0.0, 0.0)


def water_rng(params: Any) -> np.random.Generator:
    """The water's own generator (independent of any vessel's sensor noise)."""
    return np.random.default_rng([int(params.current_seed), 0x57A7E5])


def _next(dev: tuple[float, float], params: Any, rng: np.random.Generator) -> tuple[float, float]:
    bound = params.current_variation_m_s
    a = math.exp(-WATER_GRID_S / params.current_correlation_s)
    sigma = 0.5 * bound * math.sqrt(1.0 - a * a)
    w = rng.normal(0.0, 1.0, size=2)
    n, e = a * dev[0] + sigma * float(w[0]), a * dev[1] + sigma * float(w[1])
    mag = math.hypot(n, e)
    if mag > bound:
        n, e = n * bound / mag, e * bound / mag
    return n, e


def water_init(params: Any, rng: np.random.Generator) -> WaterState:
    """At t = 0 the deviation is zero (the mean current); the first grid sample is drawn."""
    if params.current_variation_m_s <= 0.0:
        return WaterState()
    return WaterState(0.0, (0.0, 0.0), _next((0.0, 0.0), params, rng))


def current_at(state: WaterState, params: Any, rng: np.random.Generator,
               t_s: float) -> tuple[WaterState, tuple[float, float]]:
    """(state advanced to t_s, current (m/s north, m/s east) at t_s); t_s must not go back."""
    mean_n, mean_e = params.current_north_m_s, params.current_east_m_s
    if params.current_variation_m_s <= 0.0:
        return state, (mean_n, mean_e)
    while t_s >= state.t0_s + WATER_GRID_S:
        state = WaterState(state.t0_s + WATER_GRID_S, state.dev1, _next(state.dev1, params, rng))
    f = (t_s - state.t0_s) / WATER_GRID_S
    return state, (mean_n + state.dev0[0] + f * (state.dev1[0] - state.dev0[0]),
                   mean_e + state.dev0[1] + f * (state.dev1[1] - state.dev0[1]))
