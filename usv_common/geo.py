"""Latitude/longitude to and from the fleet frame (a local tangent plane).

The fleet frame is about one formation origin shared by every vessel (not
each autopilot's own EKF origin).  The mapping is equirectangular with the
WGS-84 meridian and prime-vertical radii of curvature at the origin: exact
inverse of itself, within 0.1 m of a true tangent plane inside 1 km, which is
the scale of a formation mission.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

WGS84_A_M = 6378137.0
WGS84_E2 = 6.69437999014e-3


@dataclass(frozen=True)
class Origin:
    """The formation origin: latitude and longitude in degrees, altitude in metres (AMSL)."""

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0

    def _radii(self) -> tuple[float, float]:
        s = math.sin(math.radians(self.lat_deg))
        w = math.sqrt(1.0 - WGS84_E2 * s * s)
        meridian = WGS84_A_M * (1.0 - WGS84_E2) / (w ** 3)
        normal = WGS84_A_M / w
        return meridian, normal * math.cos(math.radians(self.lat_deg))

    def to_local(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        """(north_m, east_m) of a point."""
        rn, re = self._radii()
        dlon = (lon_deg - self.lon_deg + 180.0) % 360.0 - 180.0
        return math.radians(lat_deg - self.lat_deg) * rn, math.radians(dlon) * re

    def to_global(self, north_m: float, east_m: float) -> tuple[float, float]:
        """(lat_deg, lon_deg) of a point given in the fleet frame."""
        rn, re = self._radii()
        return self.lat_deg + math.degrees(north_m / rn), self.lon_deg + math.degrees(east_m / re)
