"""The data model of a recorded walk: :class:`Trace`.

Conventions (DESIGN.md, stated once here and relied on everywhere):

- Device frame: Android's. x to the right of the screen, y to the top of the
  screen, z out of the screen. iOS data are converted on reading.
- ``accelerometer`` is the *specific force* including gravity, in m/s²: lying
  flat, screen up, it reads about (0, 0, +9.81).
- ``gyroscope`` in rad/s, right-handed about the device axes.
- ``magnetometer`` (calibrated by the OS) and ``magnetometer_uncalibrated``
  in µT; the uncalibrated stream carries the OS's own hard-iron estimate as
  ``bias`` (N, 3) µT where the format has it (calibrated = raw − bias).
- Time: float seconds on the source's own clock, monotonic within each
  sensor's stream (readers repair or refuse anything else).
- Ground truth: timed positions in map metres (``x_m``, ``y_m``) and/or
  lat/lon degrees, optional floor, optional dense heading/attitude truth.

Every array is read-only; slicing and resampling return new objects.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from pdr.errors import TraceError
from pdr.ground_truth import GroundTruth
from pdr.sensor_stream import (
    ACC,
    ACC_UNCAL,
    AHRS,
    GRAVITY,
    GYRO,
    GYRO_UNCAL,
    LINEAR_ACC,
    MAG,
    MAG_UNCAL,
    ORIENTATION,
    PRESSURE,
    ROTATION_VECTOR,
    SENSOR_UNITS,
    SensorStream,
    estimate_rate_hz,
)
from pdr.signal import check_grid

__all__ = [
    "ACC",
    "ACC_UNCAL",
    "GYRO",
    "GYRO_UNCAL",
    "MAG",
    "MAG_UNCAL",
    "GRAVITY",
    "LINEAR_ACC",
    "ROTATION_VECTOR",
    "ORIENTATION",
    "PRESSURE",
    "AHRS",
    "SENSOR_UNITS",
    "SensorStream",
    "GroundTruth",
    "TraceMetadata",
    "Trace",
    "estimate_rate_hz",
]


@dataclass(frozen=True)
class TraceMetadata:
    """What is known about a recording besides its samples.

    Attributes
    ----------
    source_format : str
        ``microsoft``, ``ipin``, ``sensorlogger``, ``pdr`` (own format), ``oxford``...
    path : str
        The file or folder read ('' when built in memory).
    device : str
        Phone or sensor model where known.
    start_utc : datetime or None
        Wall-clock start, timezone-aware UTC (the magnetic model needs the date).
    lat_deg, lon_deg, alt_m : float or None
        Place of the recording where known (WGS84).
    site, floor_name : str
        Site and floor identifiers where the format has them.
    extra : mapping
        Any other header fields, as strings or numbers.
    """

    source_format: str = ""
    path: str = ""
    device: str = ""
    start_utc: _dt.datetime | None = None
    lat_deg: float | None = None
    lon_deg: float | None = None
    alt_m: float | None = None
    site: str = ""
    floor_name: str = ""
    extra: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.start_utc is not None and self.start_utc.tzinfo is None:
            raise TraceError(f"{self.path or 'metadata'}: start_utc must be timezone-aware (UTC)")
        object.__setattr__(self, "extra", MappingProxyType(dict(self.extra)))

    @property
    def has_place(self) -> bool:
        """True when latitude and longitude are known."""
        return self.lat_deg is not None and self.lon_deg is not None


@dataclass(frozen=True)
class Trace:
    """A recorded walk: sensor streams on their own clocks, metadata, truth.

    Attributes
    ----------
    sensors : mapping of name -> SensorStream
    metadata : TraceMetadata
    truth : GroundTruth or None
    warnings : tuple of str
        What the reader repaired (dropped rows, counts) or noticed.

    Examples
    --------
    >>> t = np.arange(0, 2, 0.01)
    >>> tr = Trace({ACC: SensorStream(ACC, t, np.tile([0, 0, 9.81], (t.size, 1)))})
    >>> round(tr.rate_hz(ACC))
    100
    >>> len(tr.slice(0.5, 1.0)[ACC])
    51
    """

    sensors: Mapping[str, SensorStream]
    metadata: TraceMetadata = field(default_factory=TraceMetadata)
    truth: GroundTruth | None = None
    warnings: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "sensors", MappingProxyType(dict(self.sensors)))
        object.__setattr__(self, "warnings", tuple(self.warnings))

    def __getitem__(self, name: str) -> SensorStream:
        try:
            return self.sensors[name]
        except KeyError:
            where = self.metadata.path or "trace"
            have = ", ".join(sorted(self.sensors)) or "none"
            raise TraceError(f"{where}: expected a {name} stream, found only: {have}") from None

    def has(self, name: str) -> bool:
        """True when the trace holds a non-empty stream of that name."""
        return name in self.sensors and len(self.sensors[name]) > 0

    def rate_hz(self, name: str) -> float:
        """Estimated sample rate of one sensor, Hz."""
        return self[name].rate_hz

    @property
    def t_start_s(self) -> float:
        """Earliest sample time over all sensors (source clock)."""
        starts = [s.t_s[0] for s in self.sensors.values() if len(s)]
        if not starts:
            raise TraceError(f"{self.metadata.path or 'trace'}: the trace holds no samples")
        return float(min(starts))

    @property
    def t_end_s(self) -> float:
        """Latest sample time over all sensors (source clock)."""
        ends = [s.t_s[-1] for s in self.sensors.values() if len(s)]
        if not ends:
            raise TraceError(f"{self.metadata.path or 'trace'}: the trace holds no samples")
        return float(max(ends))

    @property
    def duration_s(self) -> float:
        """Span of all samples, s."""
        return self.t_end_s - self.t_start_s

    def slice(self, t0_s: float, t1_s: float) -> Trace:
        """All streams and truth with ``t0_s <= t <= t1_s`` (source clock)."""
        return dataclasses.replace(
            self,
            sensors={k: s.slice(t0_s, t1_s) for k, s in self.sensors.items()},
            truth=None if self.truth is None else self.truth.slice(t0_s, t1_s),
        )

    def slice_relative(self, t0_s: float | None = None, t1_s: float | None = None) -> Trace:
        """Slice with times in seconds from the trace's first sample (the CLI's ``--t0/--t1``).

        ``t0_s`` of None or ≤ 0 keeps everything before ``t1_s`` (ground truth that
        precedes the first sensor sample included); ``t1_s`` of None keeps
        everything after ``t0_s``.

        Raises
        ------
        TraceError
            A bound that is not a finite number, ``t1_s`` before ``t0_s``, or a
            window that lies after the end of the trace.
        """
        where = self.metadata.path or "trace"
        for name, v in (("--t0", t0_s), ("--t1", t1_s)):
            if v is not None and not np.isfinite(v):
                raise TraceError(f"{where}: {name}: expected a finite number of seconds, found {v}")
        if t0_s is not None and t1_s is not None and t1_s < t0_s:
            raise TraceError(f"{where}: --t1 ({t1_s:g} s) is before --t0 ({t0_s:g} s)")
        if t1_s is not None and t0_s is None and t1_s < 0:
            raise TraceError(f"{where}: --t1: expected seconds from the first sample (>= 0), found {t1_s:g}")
        start = self.t_start_s
        if t0_s is not None and t0_s > self.duration_s:
            raise TraceError(
                f"{where}: --t0: expected a time within the trace's {self.duration_s:.1f} s, found {t0_s:g} s"
            )
        a = start + t0_s if (t0_s is not None and t0_s > 0) else -np.inf
        b = start + t1_s if t1_s is not None else np.inf
        return self.slice(a, b)

    def resample(
        self, names: Iterable[str], rate_hz: float | None = None, t_s: np.ndarray | None = None
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Chosen sensors on one common time base, by linear interpolation.

        Parameters
        ----------
        names : sensor names.
        rate_hz : float, optional
            Rate of the common base over the span all chosen streams cover;
            default the fastest chosen stream's estimated rate.
        t_s : (M,) float, optional
            Explicit common times (overrides ``rate_hz``).

        Returns
        -------
        t_s : (M,) float, s
        values : dict name -> (M, k)

        Raises
        ------
        TraceError
            A stream is missing, the streams do not overlap in time or the
            grid would be too large (:func:`pdr.signal.check_grid`).
        """
        names = list(names)
        streams = [self[n] for n in names]
        for s in streams:
            if len(s) < 2:
                raise TraceError(
                    f"{self.metadata.path or 'trace'}: {s.name} has {len(s)} samples, expected at least 2"
                )
        if t_s is None:
            t0 = max(float(s.t_s[0]) for s in streams)
            t1 = min(float(s.t_s[-1]) for s in streams)
            if t1 <= t0:
                raise TraceError(
                    f"{self.metadata.path or 'trace'}: streams {', '.join(names)} do not overlap in time"
                )
            if rate_hz is None:
                rate_hz = max(s.rate_hz for s in streams)
            where = f"{self.metadata.path or 'trace'}: {', '.join(names)}"
            n = check_grid(
                where,
                t1 - t0,
                float(rate_hz),
                max(int(np.sum((s.t_s >= t0) & (s.t_s <= t1))) for s in streams),
            )
            t_s = t0 + np.arange(n) / rate_hz
        t_s = np.asarray(t_s, dtype=np.float64)
        return t_s, {s.name: s.interp(t_s) for s in streams}

    def summary(self) -> dict[str, Any]:
        """A JSON-ready description (what ``pdr info --json`` prints)."""
        md = self.metadata
        out: dict[str, Any] = {
            "path": md.path,
            "format": md.source_format,
            "device": md.device,
            "start_utc": md.start_utc.isoformat() if md.start_utc else None,
            "place": (
                {"lat_deg": md.lat_deg, "lon_deg": md.lon_deg, "alt_m": md.alt_m} if md.has_place else None
            ),
            "site": md.site,
            "floor": md.floor_name,
            "sensors": {},
            "truth": None,
            "warnings": list(self.warnings),
        }
        if self.sensors:
            out["duration_s"] = round(self.duration_s, 3)
        for name, s in self.sensors.items():
            out["sensors"][name] = {
                "samples": len(s),
                "rate_hz": None if not np.isfinite(s.rate_hz) else round(s.rate_hz, 2),
                "duration_s": round(s.duration_s, 3),
                "columns": int(s.values.shape[1]),
                "has_os_bias": s.bias is not None,
            }
        if self.truth is not None:
            tr = self.truth
            kind = "map_xy_m" if tr.has_xy else ("latlon_deg" if tr.has_latlon else "times_only")
            out["truth"] = {
                "points": len(tr),
                "kind": kind,
                "floors": sorted({float(f) for f in tr.floor}) if tr.floor is not None else [],
                "series": sorted(tr.series),
                "events": {k: int(v.shape[0]) for k, v in tr.events.items()},
            }
        for k, v in md.extra.items():
            if isinstance(v, (str, int, float, bool)) or v is None:
                out.setdefault("extra", {})[k] = v
        return out
