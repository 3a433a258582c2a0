"""Map metres <-> WGS84 lon/lat for a floor plan: :class:`MapFrame`.

Map frame (DESIGN.md): metres, x right, y up on the drawing; ``map_north_deg`` is the true
azimuth of the map's +y axis (clockwise from true north).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["EARTH_RADIUS_M", "MapFrame"]

#: Sphere radius of the Microsoft Indoor Location equirectangular rule (WGS84 a), m.
EARTH_RADIUS_M = 6378137.0


@dataclass(frozen=True)
class MapFrame:
    """How map metres relate to WGS84 longitude/latitude.

    Parameters
    ----------
    kind : {"equirect", "aeqd", "crs"}
        ``"equirect"``: the Microsoft Indoor Location rule
        ``x = (lon − lon0)·π/180·R·cos(lat_c)``, ``y = (lat − lat0)·π/180·R``
        with R = 6378137 m (``map_north_deg`` is 0). ``"aeqd"``: a local
        tangent plane (azimuthal equidistant on WGS84, pyproj) at
        (lat0, lon0), then rotated so that the map's +y axis has true
        azimuth ``map_north_deg``. ``"crs"``: a projected CRS (pyproj,
        easting/northing order whatever the CRS's axis order):
        ``x = (E − crs_x0)·unit_m``, ``y = (N − crs_y0)·unit_m``, so the
        map's +y axis is grid north and ``map_north_deg`` is the meridian
        convergence (informative here; the transform goes through pyproj).
    lat0_deg, lon0_deg : float
        Latitude/longitude of the map point (0, 0), degrees.
    map_north_deg : float
        True azimuth of the map's +y axis, degrees clockwise from true north.
    lat_c_deg : float
        Latitude whose cosine scales x (``"equirect"`` only), degrees.
    crs : str
        The projected CRS as given (``"EPSG:32652"``; ``"crs"`` only).
    crs_x0, crs_y0 : float
        CRS easting/northing of the map point (0, 0), in the CRS's axis unit (``"crs"`` only).
    unit_m : float
        Length of the CRS's axis unit, metres (1 for metres, 0.3048 for feet; ``"crs"`` only).
    """

    kind: str
    lat0_deg: float
    lon0_deg: float
    map_north_deg: float = 0.0
    lat_c_deg: float = 0.0
    crs: str = ""
    crs_x0: float = 0.0
    crs_y0: float = 0.0
    unit_m: float = 1.0

    @classmethod
    def local(cls, lat0_deg: float, lon0_deg: float) -> MapFrame:
        """East/north metres about (lat0, lon0): the equirectangular rule with x scaled at lat0.

        A local tangent plane, fine over a building (``map_north_deg`` 0).

        >>> x, y = MapFrame.local(48.0, 2.0).lonlat_to_xy(2.001, 48.001)
        >>> round(float(x), 2), round(float(y), 2)
        (74.49, 111.32)
        """
        return cls("equirect", float(lat0_deg), float(lon0_deg), 0.0, lat_c_deg=float(lat0_deg))

    def _proj(self) -> Any:
        from pyproj import Proj

        return Proj(proj="aeqd", lat_0=self.lat0_deg, lon_0=self.lon0_deg, ellps="WGS84", units="m")

    def lonlat_to_xy(self, lon_deg: Any, lat_deg: Any) -> tuple[np.ndarray, np.ndarray]:
        """Longitude/latitude (degrees) -> map metres (x, y)."""
        lon = np.asarray(lon_deg, dtype=float)
        lat = np.asarray(lat_deg, dtype=float)
        if self.kind == "crs":
            e, n = _transformer(self.crs, False).transform(lon, lat)
            return (np.asarray(e) - self.crs_x0) * self.unit_m, (np.asarray(n) - self.crs_y0) * self.unit_m
        if self.kind == "equirect":
            k = math.pi / 180.0 * EARTH_RADIUS_M
            return (lon - self.lon0_deg) * k * math.cos(math.radians(self.lat_c_deg)), (lat - self.lat0_deg) * k
        e, n = self._proj()(lon, lat)
        t = math.radians(self.map_north_deg)
        # map axes: +y has azimuth t, +x has azimuth t + 90°:  x = e cos t − n sin t,  y = e sin t + n cos t
        return (np.asarray(e) * math.cos(t) - np.asarray(n) * math.sin(t),
                np.asarray(e) * math.sin(t) + np.asarray(n) * math.cos(t))

    def xy_to_lonlat(self, x_m: Any, y_m: Any) -> tuple[np.ndarray, np.ndarray]:
        """Map metres (x, y) -> longitude/latitude (degrees); the inverse of :meth:`lonlat_to_xy`."""
        x = np.asarray(x_m, dtype=float)
        y = np.asarray(y_m, dtype=float)
        if self.kind == "crs":
            lon, lat = _transformer(self.crs, True).transform(x / self.unit_m + self.crs_x0, y / self.unit_m + self.crs_y0)
            return np.asarray(lon), np.asarray(lat)
        if self.kind == "equirect":
            k = math.pi / 180.0 * EARTH_RADIUS_M
            return self.lon0_deg + x / (k * math.cos(math.radians(self.lat_c_deg))), self.lat0_deg + y / k
        t = math.radians(self.map_north_deg)
        # e = x cos t + y sin t,  n = −x sin t + y cos t
        e = x * math.cos(t) + y * math.sin(t)
        n = -x * math.sin(t) + y * math.cos(t)
        lon, lat = self._proj()(e, n, inverse=True)
        return np.asarray(lon), np.asarray(lat)


@functools.lru_cache(maxsize=16)
def _transformer(crs: str, inverse: bool) -> Any:
    """WGS84 lon/lat -> the CRS's easting/northing (``inverse``: back), always x = east first."""
    from pyproj import Transformer

    a, b = ("EPSG:4326", crs) if not inverse else (crs, "EPSG:4326")
    return Transformer.from_crs(a, b, always_xy=True)
