"""The virtual leader: eqs. (7)-(10), plus the default setting's hull safety.

The leader is a double integrator (eq. 7) driven by a PD law toward its
structure point and by the repulsion of its neighbours (eq. 8), with the
potential of eq. (10):  phi(r) = eta/2 (1/r - 1/r0)^2 for r <= r0.
The force on leader i from a source at distance r is -grad phi:

    f = eta (1/r - 1/r0) / r^2 * (p_i - p_j) / r      (pointing away from j)

Default setting, beyond the paper (see config/README.md):
- acceleration feedforward of the structure point (removes eq. 12's steady
  error on curves);
- hull safety: the potential also acts between this vessel's hull and its
  neighbours' reported hulls, and the leader is kept on a leash of
  leash_m around its own hull, so the leader cannot run ahead of a hull that
  is being pushed apart from another;
- a tangential share of the repulsion (vortex), turned 90 deg to starboard of
  the push, so two vessels in each other's way pass port to port (as the
  collision regulations ask) instead of settling in the potential's local
  minimum beside each other.
Both settings bound the leader's acceleration and speed (the paper's "speed
tends to saturation") so that a vessel can follow it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from collections.abc import Iterable

from usv_common.params import param
from usv_common.virtual_structure import SlotTarget

_R_FLOOR_M = 0.05  # distances below this are treated as this: keeps the force finite


@dataclass(frozen=True)
class LeaderParams:
    """Gains and limits of the virtual leader."""

    c1: float = param(0.2, "1/s^2", 0.0, 10.0, "position-error gain of eq. (8)")
    c2: float = param(1.0, "1/s", 0.0, 20.0, "velocity-error gain of eq. (8)")
    eta: float = param(20.0, "m^3/s^2", 0.0, 1.0e4, "potential gain of eq. (10)")
    r0_m: float = param(5.0, "m", 0.1, 100.0, "potential range of eq. (10) at scale 1 (follows the scale)")
    r0_min_m: float = param(3.0, "m", 0.0, 100.0, "smallest r0 a scale change may give (hull-safety floor)")
    max_speed_m_s: float = param(1.8, "m/s", 0.01, 20.0, "leader speed bound (a vessel must be able to follow)")
    max_accel_m_s2: float = param(1.0, "m/s^2", 0.01, 20.0, "leader acceleration bound")
    accel_feedforward: bool = param(True, "-", None, None,
                                    "feed the structure point's acceleration forward (default setting)")
    hull_repulsion: bool = param(True, "-", None, None, "potential also acts between hulls (default setting)")
    leash_m: float = param(1.5, "m", 0.0, 100.0, "leader kept within this of its hull; 0 = no leash (paper)")
    vortex: float = param(0.6, "-", 0.0, 5.0,
                          "starboard-turning share of the repulsion, breaks symmetric deadlocks; 0 = paper")

    def check(self) -> None:
        if self.r0_min_m > self.r0_m:
            raise ValueError(f"r0_min_m ({self.r0_min_m}) must not exceed r0_m ({self.r0_m})")


@dataclass(frozen=True)
class LeaderState:
    """Virtual leader position and velocity, fleet frame."""

    x_m: float
    y_m: float
    vx_m_s: float = 0.0
    vy_m_s: float = 0.0
    ax_m_s2: float = 0.0
    ay_m_s2: float = 0.0


def repulsion(dx_m: float, dy_m: float, eta: float, r0_m: float) -> tuple[float, float]:
    """Force of eq. (10)'s potential on a body displaced (dx, dy) from the source."""
    r = math.hypot(dx_m, dy_m)
    if r >= r0_m:
        return 0.0, 0.0
    if r < _R_FLOOR_M:
        # coincident: push along +x by convention (deterministic, any direction is as good)
        if r == 0.0:
            dx_m, dy_m, r = 1.0, 0.0, 1.0
        rr = _R_FLOOR_M
    else:
        rr = r
    mag = eta * (1.0 / rr - 1.0 / r0_m) / (rr * rr)
    return mag * dx_m / r, mag * dy_m / r


def leader_step(state: LeaderState, target: SlotTarget,
                neighbour_leaders: Iterable[tuple[float, float]],
                hull_xy: tuple[float, float], hull_v_xy: tuple[float, float],
                neighbour_hulls: Iterable[tuple[float, float]],
                r0_eff_m: float, params: LeaderParams, dt_s: float) -> LeaderState:
    """Advance the leader by dt (semi-implicit Euler of eqs. 7-8).

    neighbour_leaders / neighbour_hulls: (x, y) of the other vessels' leaders
    and hulls (fleet frame); only those within r0 act.  hull_xy / hull_v_xy:
    this vessel's hull position and velocity (for the hull repulsion and the
    leash).  r0_eff_m is the potential range at the current scale.
    """
    px, py = state.x_m, state.y_m
    tx = params.c1 * (target.x_m - px) + params.c2 * (target.vx_m_s - state.vx_m_s)
    ty = params.c1 * (target.y_m - py) + params.c2 * (target.vy_m_s - state.vy_m_s)
    if params.accel_feedforward:
        tx += target.ax_m_s2
        ty += target.ay_m_s2
    eta = params.eta
    fx_sum = fy_sum = 0.0
    for nx, ny in neighbour_leaders:
        fx, fy = repulsion(px - nx, py - ny, eta, r0_eff_m)
        fx_sum += fx
        fy_sum += fy
    if params.hull_repulsion:
        hx, hy = hull_xy
        for nx, ny in neighbour_hulls:
            fx, fy = repulsion(hx - nx, hy - ny, eta, r0_eff_m)
            fx_sum += fx
            fy_sum += fy
    # the push, plus its share turned 90 deg clockwise (to starboard of the push's reverse)
    k = params.vortex
    tx += fx_sum + k * fy_sum
    ty += fy_sum - k * fx_sum
    # bound the acceleration (direction kept), then the speed
    a = math.hypot(tx, ty)
    if a > params.max_accel_m_s2:
        k = params.max_accel_m_s2 / a
        tx *= k
        ty *= k
    vx = state.vx_m_s + tx * dt_s
    vy = state.vy_m_s + ty * dt_s
    v = math.hypot(vx, vy)
    if v > params.max_speed_m_s:
        k = params.max_speed_m_s / v
        vx *= k
        vy *= k
    px += vx * dt_s
    py += vy * dt_s
    if params.leash_m > 0.0:
        hx, hy = hull_xy
        dx, dy = px - hx, py - hy
        d = math.hypot(dx, dy)
        if d > params.leash_m:
            nx, ny = dx / d, dy / d
            px = hx + params.leash_m * nx
            py = hy + params.leash_m * ny
            # drop the outward part of the velocity relative to the hull
            rel = (vx - hull_v_xy[0]) * nx + (vy - hull_v_xy[1]) * ny
            if rel > 0.0:
                vx -= rel * nx
                vy -= rel * ny
    return LeaderState(px, py, vx, vy, tx, ty)
