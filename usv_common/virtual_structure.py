"""The virtual structure: shapes, eq. (4)-(6) positions and eq. (13)-(14) velocities.

A shape is a list of slots p_i^s in the formation body frame (x ahead, y to
starboard, metres at scale 1).  The structure frame is the reference point's
state (position, velocity, acceleration), heading theta and its derivatives,
and the scale l and its derivatives.  With q = R(theta) p^s and S the +90 deg
rotation, the slot's point in the fleet frame is

    p_i^r = p^r + l q                                    (eq. 4)
    u_i^r = u^r + l w S q + l' q                         (eq. 14)
    a_i^r = a^r + (l'' - l w^2) q + (2 l' w + l w') S q   (derivative of 14)

The acceleration is what the default setting feeds forward to the virtual
leader (the paper's eq. 12 leaves a steady error on curves without it).

Eq. (11) policy: the potential range r0 follows the scale (r0_eff = r0 * l),
so a shape is allowed when its closest pair of slots is at least r0 apart at
scale 1, and a scale is allowed when r0 * l stays at or above the hull-safety
floor r0_min_m and l lies in the configured range.  Anything else is refused
with FormationError.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from usv_common.errors import FormationError

Slot = tuple[float, float]


@dataclass(frozen=True)
class Shape:
    """A named formation shape: slots in the body frame at scale 1 (m)."""

    name: str
    slots: tuple[Slot, ...]

    def min_spacing_m(self) -> float:
        """Smallest distance between two slots at scale 1 (inf for one slot)."""
        best = math.inf
        s = self.slots
        for i in range(len(s)):
            for j in range(i + 1, len(s)):
                best = min(best, math.hypot(s[i][0] - s[j][0], s[i][1] - s[j][1]))
        return best

    def max_radius_m(self) -> float:
        """Distance of the farthest slot from the reference point at scale 1."""
        return max((math.hypot(x, y) for x, y in self.slots), default=0.0)

    def design_distances(self, scale: float) -> list[tuple[int, int, float]]:
        """(i, j, distance) for every pair i < j at the given scale."""
        s = self.slots
        return [(i, j, scale * math.hypot(s[i][0] - s[j][0], s[i][1] - s[j][1]))
                for i in range(len(s)) for j in range(i + 1, len(s))]


@dataclass(frozen=True)
class StructureFrame:
    """State of the virtual structure in the fleet frame (x north, y east).

    heading_rad is clockwise from north; heading_rate_rad_s positive clockwise.
    """

    x_m: float
    y_m: float
    vx_m_s: float
    vy_m_s: float
    ax_m_s2: float
    ay_m_s2: float
    heading_rad: float
    heading_rate_rad_s: float
    heading_accel_rad_s2: float
    scale: float
    scale_rate_1_s: float
    scale_accel_1_s2: float = 0.0


@dataclass(frozen=True)
class SlotTarget:
    """A structure point p_i^r with its velocity and acceleration (fleet frame)."""

    x_m: float
    y_m: float
    vx_m_s: float
    vy_m_s: float
    ax_m_s2: float
    ay_m_s2: float


def slot_target(frame: StructureFrame, slot: Slot) -> SlotTarget:
    """Position (eq. 4), velocity (eq. 14) and acceleration of one slot's point."""
    c = math.cos(frame.heading_rad)
    s = math.sin(frame.heading_rad)
    qx = c * slot[0] - s * slot[1]
    qy = s * slot[0] + c * slot[1]
    # S q: q turned by +90 deg (toward starboard for a clockwise heading convention)
    sqx, sqy = -qy, qx
    # lam: the scale lambda of eq. 4
    lam, ld, ldd = frame.scale, frame.scale_rate_1_s, frame.scale_accel_1_s2
    w, wd = frame.heading_rate_rad_s, frame.heading_accel_rad_s2
    k_q = ldd - lam * w * w
    k_sq = 2.0 * ld * w + lam * wd
    return SlotTarget(
        x_m=frame.x_m + lam * qx,
        y_m=frame.y_m + lam * qy,
        vx_m_s=frame.vx_m_s + lam * w * sqx + ld * qx,
        vy_m_s=frame.vy_m_s + lam * w * sqy + ld * qy,
        ax_m_s2=frame.ax_m_s2 + k_q * qx + k_sq * sqx,
        ay_m_s2=frame.ay_m_s2 + k_q * qy + k_sq * sqy,
    )


def check_shape(shape: Shape, r0_m: float) -> None:
    """Refuse a shape whose closest slots are nearer than r0 at scale 1 (eq. 11)."""
    if len(shape.slots) == 0:
        raise FormationError(f"shape {shape.name!r} has no slots")
    for x, y in shape.slots:
        if not (math.isfinite(x) and math.isfinite(y)):
            raise FormationError(f"shape {shape.name!r} has a non-finite slot ({x}, {y})")
    spacing = shape.min_spacing_m()
    if spacing < r0_m:
        raise FormationError(
            f"shape {shape.name!r}: closest slots are {spacing:.2f} m apart, less than the "
            f"potential range r0 = {r0_m:.2f} m (eq. 11); move the slots apart or lower r0")


def check_scale(scale: float, r0_m: float, r0_min_m: float, scale_min: float, scale_max: float) -> None:
    """Refuse a scale outside [scale_min, scale_max] or one that shrinks r0 below r0_min_m."""
    if not math.isfinite(scale) or scale < scale_min or scale > scale_max:
        raise FormationError(f"scale {scale!r} is outside the allowed range [{scale_min}, {scale_max}]")
    if r0_m * scale < r0_min_m - 1e-9:
        lowest = r0_min_m / r0_m
        raise FormationError(
            f"scale {scale:g} would shrink the potential range to {r0_m * scale:.2f} m, below the "
            f"hull-safety floor r0_min_m = {r0_min_m:.2f} m (eq. 11 with r0 following the scale); "
            f"the smallest allowed scale is {lowest:.3f}")
