"""The Earth's main field for a place and date (World Magnetic Model via pygeomag).

A shared service: declination (east positive, degrees), inclination (dip,
down positive, degrees), total, horizontal and vertical field (µT), and the
field vector in ENU.

The model epoch is chosen to cover the date: WMM2010, WMM2015v2, WMM2020,
WMM2025 (each valid five years). Outside 2010.0–2030.0 the call raises
:class:`~pdr.errors.TraceError` unless ``allow_outside=True``, in which case
the nearest epoch is extrapolated and the result says so
(``extrapolated=True``).
"""

from __future__ import annotations

import datetime as _dt
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from pdr.errors import TraceError

__all__ = ["EarthField", "earth_field", "decimal_year", "MODEL_EPOCHS"]

#: (first decimal year, coefficient file) of each model epoch, oldest first.
MODEL_EPOCHS: tuple[tuple[float, str], ...] = (
    (2010.0, "WMM_2010.COF"),
    (2015.0, "WMM_2015v2.COF"),
    (2020.0, "WMM_2020.COF"),
    (2025.0, "WMM_2025.COF"),
)
_MODEL_END = 2030.0


@dataclass(frozen=True)
class EarthField:
    """The modelled main field at one place and time.

    Attributes
    ----------
    declination_deg : float
        Angle from true north to magnetic north, east positive.
    inclination_deg : float
        Dip: angle of the field below the horizontal, down positive.
    total_ut, horizontal_ut, down_ut : float
        Field strengths, µT (``down_ut`` is the vertical component, down positive).
    model : str
        e.g. ``WMM-2025``.
    decimal_year : float
    extrapolated : bool
        True when the date lies outside the model's five-year span.
    """

    declination_deg: float
    inclination_deg: float
    total_ut: float
    horizontal_ut: float
    down_ut: float
    model: str
    decimal_year: float
    extrapolated: bool = False

    @property
    def enu_ut(self) -> np.ndarray:
        """The field vector in ENU (east, north, up), µT."""
        d = np.radians(self.declination_deg)
        return np.array(
            [self.horizontal_ut * np.sin(d), self.horizontal_ut * np.cos(d), -self.down_ut], dtype=np.float64
        )


def decimal_year(when: _dt.datetime | _dt.date | float) -> float:
    """Decimal year of a date or datetime (a float passes through).

    >>> decimal_year(_dt.date(2025, 1, 1))
    2025.0
    """
    if isinstance(when, (int, float)):
        return float(when)
    if isinstance(when, _dt.datetime):
        if when.tzinfo is not None:
            when = when.astimezone(_dt.timezone.utc).replace(tzinfo=None)
        start = _dt.datetime(when.year, 1, 1)
        end = _dt.datetime(when.year + 1, 1, 1)
        return when.year + (when - start).total_seconds() / (end - start).total_seconds()
    start_d = _dt.date(when.year, 1, 1)
    days = (_dt.date(when.year + 1, 1, 1) - start_d).days
    return when.year + (when - start_d).days / days


@lru_cache(maxsize=8)
def _model(filename: str):  # pragma: no cover - trivial
    from pygeomag import GeoMag

    return GeoMag(coefficients_file=f"wmm/{filename}")


def _epoch_for(year: float, allow_outside: bool) -> tuple[str, bool]:
    if year < MODEL_EPOCHS[0][0] or year >= _MODEL_END:
        if not allow_outside:
            raise TraceError(
                f"date {year:.2f}: expected a date within the World Magnetic Model's span "
                f"{MODEL_EPOCHS[0][0]:.0f}-{_MODEL_END:.0f}, found {year:.2f}"
            )
        return (MODEL_EPOCHS[0][1] if year < MODEL_EPOCHS[0][0] else MODEL_EPOCHS[-1][1]), True
    chosen = MODEL_EPOCHS[0][1]
    for start, fname in MODEL_EPOCHS:
        if year >= start:
            chosen = fname
    return chosen, False


def earth_field(
    lat_deg: float,
    lon_deg: float,
    when: _dt.datetime | _dt.date | float,
    alt_m: float = 0.0,
    allow_outside: bool = False,
) -> EarthField:
    """The World Magnetic Model's field at a place and date.

    Parameters
    ----------
    lat_deg, lon_deg : float
        Geodetic WGS84 degrees, north and east positive.
    when : datetime (UTC), date, or decimal year.
    alt_m : float
        Height above the WGS84 ellipsoid, metres.
    allow_outside : bool
        Extrapolate the nearest epoch outside 2010–2030 instead of raising.

    Returns
    -------
    EarthField

    Raises
    ------
    TraceError
        Latitude or longitude out of range, or the date outside the models.

    Examples
    --------
    >>> f = earth_field(37.5665, 126.9780, _dt.date(2026, 12, 1))
    >>> round(f.declination_deg)
    -9
    """
    if not (np.isfinite(lat_deg) and -90.0 <= lat_deg <= 90.0):
        raise TraceError(f"latitude: expected -90..90 degrees, found {lat_deg}")
    if not (np.isfinite(lon_deg) and -180.0 <= lon_deg <= 360.0):
        raise TraceError(f"longitude: expected -180..180 degrees, found {lon_deg}")
    if lon_deg > 180.0:
        lon_deg -= 360.0
    year = decimal_year(when)
    fname, extrapolated = _epoch_for(year, allow_outside)
    gm = _model(fname)
    start = gm.life_span[0]
    extrapolated = extrapolated or not (start <= year < start + 5.0)
    r = gm.calculate(
        glat=float(lat_deg),
        glon=float(lon_deg),
        alt=float(alt_m) / 1000.0,
        time=year,
        allow_date_outside_lifespan=True,
    )
    return EarthField(
        declination_deg=float(r.d),
        inclination_deg=float(r.i),
        total_ut=float(r.f) / 1000.0,
        horizontal_ut=float(r.h) / 1000.0,
        down_ut=float(r.z) / 1000.0,
        model=str(gm.model),
        decimal_year=year,
        extrapolated=extrapolated,
    )
