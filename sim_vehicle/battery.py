"""A simple battery: charge drawn by the motors and the electronics, voltage falling with charge and
sagging with current.

* current (A) = IDLE_CURRENT_A + SIM_BATT_MAX_A x thrust fraction, the thrust
  fraction being (surge speed / top speed)^2 while the motors run (a hull's
  drag, so its steady thrust, grows with the square of its speed), 0 with the
  motors off (HOLD, disarmed);
* open-circuit voltage falls linearly with the charge used, from
  SIM_BATT_VOLTAGE full to EMPTY_VOLTAGE_FRACTION of it empty (about a LiPo's
  4.2 -> 3.5 V per cell over its useful range); the terminal voltage sags by
  current x SIM_BATT_RES;
* remaining (%) = charge left over BATT_CAPACITY, as ArduPilot's monitor
  reports it from the consumed mAh.

Pure: a frozen state advanced by :func:`step` (state, current, params, dt).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

IDLE_CURRENT_A = 0.5                 # autopilot, radio, GNSS: drawn whenever powered
EMPTY_VOLTAGE_FRACTION = 0.833       # open-circuit voltage when empty / when full
_S_PER_H = 3600.0


@dataclass(frozen=True)
class BatteryState:
    """Charge used (mAh), energy used (J), and the last current (A) and terminal voltage (V)."""

    consumed_mah: float = 0.0
    consumed_j: float = 0.0
    current_a: float = 0.0
    voltage_v: float = 0.0


def draw_a(thrust_fraction: float, params: Any) -> float:
    """Current (A) for a thrust fraction in [0, 1]; params: ServerParams (batt_max_current_a)."""
    return IDLE_CURRENT_A + params.batt_max_current_a * min(max(thrust_fraction, 0.0), 1.0)


def remaining_fraction(state: BatteryState, params: Any) -> float:
    """Charge left over the capacity, in [0, 1]."""
    return min(max(1.0 - state.consumed_mah / params.batt_capacity_mah, 0.0), 1.0)


def terminal_v(state: BatteryState, current_a: float, params: Any) -> float:
    """Open-circuit voltage at the charge left, less the sag of the current."""
    soc = remaining_fraction(state, params)
    ocv = params.battery_voltage_v * (EMPTY_VOLTAGE_FRACTION + (1.0 - EMPTY_VOLTAGE_FRACTION) * soc)
    return max(ocv - current_a * params.batt_resistance_ohm, 0.0)


def initial(params: Any) -> BatteryState:
    """Full, at rest (idle draw only)."""
    state = BatteryState()
    return BatteryState(0.0, 0.0, IDLE_CURRENT_A, terminal_v(state, IDLE_CURRENT_A, params))


def step(state: BatteryState, current_a: float, params: Any, dt_s: float) -> BatteryState:
    """Draw current_a (A) for dt_s (s)."""
    volts = terminal_v(state, current_a, params)
    mah = state.consumed_mah + current_a * dt_s * 1000.0 / _S_PER_H
    return BatteryState(mah, state.consumed_j + volts * current_a * dt_s, current_a,
                        terminal_v(BatteryState(mah), current_a, params))
