"""Small plane geometry in the fleet frame.

Frame: the horizontal part of a local NED tangent plane about the formation
origin: x north (m), y east (m), headings clockwise from north (rad), turn
rates positive clockwise seen from above, as MAVLink's yaw.  With body axes
x ahead, y to starboard, the paper's R(theta) of eq. (5) maps body to fleet
frame unchanged, and eq. (1)/(15) read x' = v cos(theta), y' = v sin(theta).
"""
from __future__ import annotations

import math

TWO_PI = 2.0 * math.pi


def wrap_pi(angle_rad: float) -> float:
    """Wrap an angle to (-pi, pi]."""
    a = math.fmod(angle_rad + math.pi, TWO_PI)
    if a <= 0.0:
        a += TWO_PI
    return a - math.pi


def clamp(value: float, lo: float, hi: float) -> float:
    """Clamp value to [lo, hi]."""
    return lo if value < lo else hi if value > hi else value


def inside_polygon(x: float, y: float, polygon: tuple[tuple[float, float], ...]) -> bool:
    """Even-odd rule: is (x, y) inside the polygon (vertices in order, fleet frame)?"""
    inside = False
    n = len(polygon)
    for i in range(n):
        x1, y1 = polygon[i]
        x2, y2 = polygon[(i + 1) % n]
        if (y1 > y) != (y2 > y):
            xc = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
            if x < xc:
                inside = not inside
    return inside


def finite(*values: float) -> bool:
    """True when every value is a finite float."""
    return all(math.isfinite(v) for v in values)
