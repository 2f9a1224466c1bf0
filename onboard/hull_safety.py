"""Hull safety filter (default setting): a braking barrier between hulls.

The paper's claim that hulls cannot collide because each follows its own
virtual leader does not hold (paper-notes, item 5): leaders keep apart, the
hulls cut across.  This filter caps the forward speed so that the speed at
which this hull closes on each neighbour never exceeds what it can still
brake away within the remaining margin:

    h     = |p_i - p_j| - d_safe                (barrier: >= 0 is safe)
    n     = (p_i - p_j) / |p_i - p_j|           (unit, from neighbour to us)
    close = -(v e_i - v_j) . n                  (closing speed; >0 approaching)
    close <= sqrt(2 a h + (a t_r)^2) - a t_r    (brake at a after reaction time t_r)

Only the forward speed is limited (v >= 0): a hull facing away from every
neighbour is never slowed, and the heading controller keeps turning toward the
leader, whom the potential pushes around the neighbour.  The neighbour's own
velocity is included, so each vessel takes the whole responsibility (safe
when both apply it).  Inside d_safe, motion toward the neighbour is stopped.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from collections.abc import Iterable

from usv_common.params import param


@dataclass(frozen=True)
class SafetyParams:
    """Hull-to-hull braking barrier."""

    enabled: bool = param(True, "-", None, None, "cap speed so hulls can always brake apart (default setting)")
    safe_distance_m: float = param(3.0, "m", 0.0, 100.0, "hull-centre distance the barrier keeps")
    brake_decel_m_s2: float = param(0.6, "m/s^2", 0.01, 10.0, "deceleration assumed for braking (below the hull's)")
    reaction_s: float = param(0.6, "s", 0.0, 10.0, "delay before braking takes hold (speed lag + loop period)")
    range_m: float = param(12.0, "m", 0.0, 1000.0, "neighbours farther than this are ignored")


def closing_speed_limit(h_m: float, p: SafetyParams) -> float:
    """Largest closing speed from which a hull can still brake within h metres."""
    if h_m <= 0.0:
        return 0.0
    at = p.brake_decel_m_s2 * p.reaction_s
    return math.sqrt(2.0 * p.brake_decel_m_s2 * h_m + at * at) - at


def limit_speed(speed_m_s: float, x_m: float, y_m: float, yaw_rad: float,
                neighbours: Iterable[tuple[float, float, float, float]], p: SafetyParams) -> float:
    """Cap the forward speed against every neighbour hull (x, y, vx, vy); never below 0."""
    if not p.enabled or speed_m_s <= 0.0:
        return speed_m_s
    ex, ey = math.cos(yaw_rad), math.sin(yaw_rad)
    v = speed_m_s
    for nx, ny, nvx, nvy in neighbours:
        dx, dy = x_m - nx, y_m - ny
        d = math.hypot(dx, dy)
        if d > p.range_m or d < 1e-9:
            continue
        ux, uy = dx / d, dy / d
        toward = -(ex * ux + ey * uy)       # > 0 when our heading points at the neighbour
        if toward <= 1e-6:
            continue
        # closing = v * toward + (neighbour's velocity along n, toward us)
        nb_close = nvx * ux + nvy * uy
        allowed = closing_speed_limit(d - p.safe_distance_m, p) - nb_close
        v = min(v, max(0.0, allowed / toward))
    return v
