"""Limits of one vessel, shared by the onboard controller and the ground station.

The onboard process bounds every command by these; the ground station uses
them to limit the formation reference point so that the outermost slot never
needs more than a vessel can give.  Defaults describe a small USV of about
1.5-2 m length (Clearpath Heron: 1.7 m/s; Maritime Robotics Otter: about
2 m/s cruise), turning at about 0.5 rad/s.
"""
from __future__ import annotations

from dataclasses import dataclass

from usv_common.params import param


@dataclass(frozen=True)
class VesselLimits:
    """Speed, turn-rate and acceleration limits of a vessel (controller side)."""

    max_speed_m_s: float = param(2.0, "m/s", 0.1, 20.0, "top forward speed a command may ask for")
    max_yaw_rate_rad_s: float = param(0.5, "rad/s", 0.01, 3.0, "largest turn rate a command may ask for")
    max_accel_m_s2: float = param(0.5, "m/s^2", 0.01, 10.0, "forward acceleration the hull can give")
    max_decel_m_s2: float = param(1.0, "m/s^2", 0.01, 10.0, "braking deceleration the hull can give")
    hull_radius_m: float = param(0.5, "m", 0.05, 10.0, "radius of a circle that contains the hull")
