"""Which north: magnetic → true → grid / map headings.

- **true** = magnetic + declination (east positive, World Magnetic Model for
  the place and date: :func:`pdr.geomag.earth_field`). The paper adds
  Android's ``GeomagneticField.getDeclination()`` (about −7° for Seoul in its
  day; −9.0° for Seoul in December 2026) to the magnetic azimuth: that gives
  *true* north, not yet the grid's.
- **grid** = true − meridian convergence of a projected CRS (UTM, a national
  TM grid), ``pyproj.Proj(crs).get_factors(lon, lat).meridian_convergence``:
  with pyproj's sign, grid north lies that many degrees clockwise of true
  north (east of a zone's central meridian in the northern hemisphere the
  convergence is positive). The sign is locked by a finite-difference test
  (tests/test_reference.py: a geodesic step of known true azimuth, projected).
- **map** = true − ``map_north_deg``, the true azimuth of a floor plan's +y
  axis (DESIGN.md).

All headings are degrees clockwise from their north, in [0, 360).
"""

from __future__ import annotations

import datetime as _dt
from dataclasses import dataclass

import numpy as np

from pdr.crs_text import meridian_convergence_deg
from pdr.errors import ConfigError
from pdr.frames import wrap_360_deg

__all__ = [
    "REFERENCES",
    "declination_deg",
    "magnetic_to_true_deg",
    "true_to_magnetic_deg",
    "meridian_convergence_deg",
    "true_to_grid_deg",
    "grid_to_true_deg",
    "true_to_map_deg",
    "map_to_true_deg",
    "HeadingReference",
]

#: The names every heading carries.
REFERENCES = ("magnetic", "true", "grid", "map")


def declination_deg(lat_deg: float, lon_deg: float, when: _dt.datetime | _dt.date | float, alt_m: float = 0.0,
                    allow_outside: bool = False) -> float:
    """Magnetic declination (east positive, degrees) from the World Magnetic Model.

    >>> round(declination_deg(37.5665, 126.9780, _dt.date(2026, 12, 1)), 1)
    -9.0
    """
    from pdr.geomag import earth_field

    return earth_field(lat_deg, lon_deg, when, alt_m=alt_m, allow_outside=allow_outside).declination_deg


def magnetic_to_true_deg(heading_deg: np.ndarray | float, declination_deg: float) -> np.ndarray | float:
    """True heading = magnetic heading + declination (east positive), [0, 360).

    >>> float(magnetic_to_true_deg(5.0, -9.0))
    356.0
    """
    return wrap_360_deg(np.asarray(heading_deg, dtype=np.float64) + declination_deg)


def true_to_magnetic_deg(heading_deg: np.ndarray | float, declination_deg: float) -> np.ndarray | float:
    """Magnetic heading = true heading − declination, [0, 360)."""
    return wrap_360_deg(np.asarray(heading_deg, dtype=np.float64) - declination_deg)


def true_to_grid_deg(heading_deg: np.ndarray | float, convergence_deg: float) -> np.ndarray | float:
    """Grid heading = true heading − meridian convergence, [0, 360)."""
    return wrap_360_deg(np.asarray(heading_deg, dtype=np.float64) - convergence_deg)


def grid_to_true_deg(heading_deg: np.ndarray | float, convergence_deg: float) -> np.ndarray | float:
    """True heading = grid heading + meridian convergence, [0, 360)."""
    return wrap_360_deg(np.asarray(heading_deg, dtype=np.float64) + convergence_deg)


def true_to_map_deg(heading_deg: np.ndarray | float, map_north_deg: float) -> np.ndarray | float:
    """Map heading = true heading − ``map_north_deg`` (true azimuth of the map's +y axis), [0, 360).

    >>> float(true_to_map_deg(90.0, 30.0))
    60.0
    """
    return wrap_360_deg(np.asarray(heading_deg, dtype=np.float64) - map_north_deg)


def map_to_true_deg(heading_deg: np.ndarray | float, map_north_deg: float) -> np.ndarray | float:
    """True heading = map heading + ``map_north_deg``, [0, 360)."""
    return wrap_360_deg(np.asarray(heading_deg, dtype=np.float64) + map_north_deg)


@dataclass(frozen=True)
class HeadingReference:
    """The angles that turn a magnetic heading into a true, grid or map one.

    Attributes
    ----------
    declination_deg : float
        East positive (WMM). 0 when unknown (then "true" is only magnetic: say so).
    convergence_deg : float or None
        Meridian convergence of the grid's CRS (None: no grid).
    map_north_deg : float or None
        True azimuth of the floor plan's +y axis (None: no map).
    source : str
        Where the declination came from (``"WMM-2025"``, ``"user"``, ``"none"``).

    Examples
    --------
    >>> ref = HeadingReference(declination_deg=-9.0, map_north_deg=10.0)
    >>> float(ref.convert(100.0, "magnetic", "map"))
    81.0
    """

    declination_deg: float = 0.0
    convergence_deg: float | None = None
    map_north_deg: float | None = None
    source: str = "none"

    @classmethod
    def for_place(cls, lat_deg: float, lon_deg: float, when: _dt.datetime | _dt.date | float, alt_m: float = 0.0,
                  crs: str | int | None = None, map_north_deg: float | None = None) -> HeadingReference:
        """Declination from the WMM (and convergence from ``crs``) at a place and date.

        Parameters
        ----------
        lat_deg, lon_deg : float
            WGS84 degrees.
        when : datetime, date or float
            The date of the magnetic model (a float: decimal year).
        alt_m : float
            Height above the ellipsoid, metres.
        crs : str or int, optional
            The map's projected CRS, for the meridian convergence: an EPSG code or an
            authority code / URN / WKT / PROJJSON (see :func:`meridian_convergence_deg`; a
            PROJ string or a path raises :class:`~pdr.errors.ConfigError` without reaching PROJ).
        map_north_deg : float, optional
            A local plan's north angle (true azimuth of its +y axis), degrees.
        """
        from pdr.geomag import earth_field

        f = earth_field(lat_deg, lon_deg, when, alt_m=alt_m)
        conv = None if crs is None else float(meridian_convergence_deg(lat_deg, lon_deg, crs))
        return cls(declination_deg=f.declination_deg, convergence_deg=conv, map_north_deg=map_north_deg,
                   source=f.model)

    def to_true(self, heading_deg: np.ndarray | float, reference: str) -> np.ndarray | float:
        """Any reference → true."""
        if reference == "true":
            return wrap_360_deg(np.asarray(heading_deg, dtype=np.float64))
        if reference == "magnetic":
            return magnetic_to_true_deg(heading_deg, self.declination_deg)
        if reference == "grid":
            return grid_to_true_deg(heading_deg, self._need("convergence_deg"))
        if reference == "map":
            return map_to_true_deg(heading_deg, self._need("map_north_deg"))
        raise ConfigError(f"heading reference: expected one of {', '.join(REFERENCES)}, found {reference!r}")

    def convert(self, heading_deg: np.ndarray | float, from_ref: str, to_ref: str) -> np.ndarray | float:
        """Heading from one reference to another (each of :data:`REFERENCES`)."""
        t = self.to_true(heading_deg, from_ref)
        if to_ref == "true":
            return t
        if to_ref == "magnetic":
            return true_to_magnetic_deg(t, self.declination_deg)
        if to_ref == "grid":
            return true_to_grid_deg(t, self._need("convergence_deg"))
        if to_ref == "map":
            return true_to_map_deg(t, self._need("map_north_deg"))
        raise ConfigError(f"heading reference: expected one of {', '.join(REFERENCES)}, found {to_ref!r}")

    def offset_from_magnetic_deg(self, to_ref: str) -> float:
        """The angle added to a magnetic heading to make it ``to_ref`` (a constant), degrees.

        ``true``: + declination; ``grid``: + declination − convergence (a plan in a projected CRS,
        whose ``map_north_deg`` is that convergence) or − ``map_north_deg`` (a plan's own north,
        the pipeline's ``grid``); ``map``: − ``map_north_deg``. What the heading provider and the
        pipeline's heading sources add, sample by sample.

        >>> HeadingReference(declination_deg=-9.0, map_north_deg=10.0).offset_from_magnetic_deg("grid")
        -19.0
        """
        if to_ref == "magnetic":
            return 0.0
        if to_ref == "true":
            return float(self.declination_deg)
        if to_ref == "grid" and self.convergence_deg is not None:
            return float(self.declination_deg) - float(self.convergence_deg)
        if to_ref in ("grid", "map"):
            return float(self.declination_deg) - self._need("map_north_deg")
        raise ConfigError(f"heading reference: expected one of {', '.join(REFERENCES)}, found {to_ref!r}")

    def _need(self, name: str) -> float:
        v = getattr(self, name)
        if v is None:
            what = "a projected CRS (grid)" if name == "convergence_deg" else "a floor plan's north angle"
            raise ConfigError(f"heading reference: {name} is unknown; expected {what}")
        return float(v)
