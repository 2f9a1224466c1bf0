"""Latitude/longitude <-> local tangent plane about a vehicle's home.

Frame: north (m), east (m) on the plane tangent to the WGS-84 ellipsoid at
the origin.  The mapping is the local equirectangular one with the ellipsoid's
radii of curvature at the origin (meridional M, prime vertical N, both raised
by the origin's height):

    lat = lat0 + north / (M + h0),   lon = lon0 + east / ((N + h0) cos lat0)

It is exactly invertible, and within 1 km of the origin it differs from a true
tangent-plane (ENU) projection by under 0.1 m, well below the 1e-7 deg (about
1 cm) quantisation of GLOBAL_POSITION_INT.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from sim_vehicle.errors import SimValueError

WGS84_A_M = 6378137.0                      # semi-major axis
WGS84_F = 1.0 / 298.257223563              # flattening
_WGS84_E2 = WGS84_F * (2.0 - WGS84_F)      # first eccentricity squared


@dataclass(frozen=True)
class GeoOrigin:
    """Origin of a local frame: latitude, longitude (deg, WGS-84) and height (m AMSL)."""

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0
    # Metres per radian of latitude / longitude at the origin, derived once.
    _m_per_rad_lat: float = field(init=False, repr=False, compare=False)
    _m_per_rad_lon: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.lat_deg) and -90.0 < self.lat_deg < 90.0):
            raise SimValueError(f"GeoOrigin.lat_deg: expected a latitude in (-90, 90) deg, got {self.lat_deg!r}")
        if not (math.isfinite(self.lon_deg) and -180.0 <= self.lon_deg <= 180.0):
            raise SimValueError(f"GeoOrigin.lon_deg: expected a longitude in [-180, 180] deg, got {self.lon_deg!r}")
        if not math.isfinite(self.alt_m):
            raise SimValueError(f"GeoOrigin.alt_m: expected a finite height, got {self.alt_m!r}")
        lat = math.radians(self.lat_deg)
        w = math.sqrt(1.0 - _WGS84_E2 * math.sin(lat) ** 2)
        meridional_m = WGS84_A_M * (1.0 - _WGS84_E2) / w ** 3
        prime_vertical_m = WGS84_A_M / w
        object.__setattr__(self, "_m_per_rad_lat", meridional_m + self.alt_m)
        object.__setattr__(self, "_m_per_rad_lon", (prime_vertical_m + self.alt_m) * math.cos(lat))

    def to_global(self, north_m: float, east_m: float) -> tuple[float, float]:
        """(lat_deg, lon_deg) of the point north_m, east_m from the origin; lon wrapped to [-180, 180)."""
        lat_deg = self.lat_deg + math.degrees(north_m / self._m_per_rad_lat)
        lon_deg = self.lon_deg + math.degrees(east_m / self._m_per_rad_lon)
        lon_deg = (lon_deg + 180.0) % 360.0 - 180.0
        return lat_deg, lon_deg

    def to_local(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        """(north_m, east_m) of a point from the origin; the inverse of :meth:`to_global`."""
        dlon_deg = (lon_deg - self.lon_deg + 180.0) % 360.0 - 180.0
        return (math.radians(lat_deg - self.lat_deg) * self._m_per_rad_lat,
                math.radians(dlon_deg) * self._m_per_rad_lon)

    def offset(self, bearing_deg: float, distance_m: float) -> GeoOrigin:
        """The origin moved distance_m along bearing_deg (clockwise from north), same height."""
        b = math.radians(bearing_deg)
        lat_deg, lon_deg = self.to_global(distance_m * math.cos(b), distance_m * math.sin(b))
        return GeoOrigin(lat_deg, lon_deg, self.alt_m)
