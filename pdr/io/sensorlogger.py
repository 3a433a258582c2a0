"""Reader of Sensor Logger app exports (Android and iOS), a folder or a ``.zip`` of CSVs.

Files (any may be missing): ``Accelerometer.csv``, ``Gravity.csv``,
``TotalAcceleration.csv``, ``AccelerometerUncalibrated.csv``,
``Gyroscope.csv``, ``GyroscopeUncalibrated.csv``, ``Magnetometer.csv``,
``MagnetometerUncalibrated.csv``, ``Orientation.csv``, ``Barometer.csv``,
``Location.csv``, ``Metadata.csv``. Sensor files have the header
``time,seconds_elapsed,z,y,x`` (columns are read by name, in any order);
``time`` is UTC nanoseconds since the epoch, so the trace's clock is unix
seconds (``time / 1e9``).

Conventions of the app (its public docs, awesome-sensor-logger UNITS.md,
COORDINATES.md, CROSSPLATFORM.md) and what pdr does with them:

- ``Accelerometer.csv`` is acceleration WITHOUT gravity, m/s², both
  platforms -> ``linear_acceleration``; ``Gravity.csv`` is gravity alone,
  m/s² -> ``gravity``; ``TotalAcceleration.csv`` (Android) includes gravity;
  ``AccelerometerUncalibrated.csv`` includes gravity, m/s² on Android, but
  in g on iOS unless "Standardise Units & Frames" was on.
- iOS accelerations (all three files and gravity) have the opposite sign to
  Android (flat on a table, iOS gravity points to −z); with
  standardisation on, the app already writes the Android convention.
  Everything is converted to Android's (``Metadata.csv`` ``platform`` and
  ``standardisation``; without them Android is assumed, with a warning).
- ``accelerometer`` (specific force incl. gravity, flat screen-up ≈ +9.81 on
  z) is built from, in order of preference: TotalAcceleration;
  Accelerometer + Gravity (interpolated onto the accelerometer's times);
  AccelerometerUncalibrated (unit fixed: g × 9.80665). The source used is
  stated in the warnings and ``extra["acc_source"]``; the median |a| must
  be about 9.8 or the reader refuses it.
- Gyroscope (rad/s) and Magnetometer (µT) have the same definitions on both
  platforms. ``Orientation.csv``: yaw, pitch, roll in radians -> ``orientation``
  in degrees (columns yaw, pitch, roll; platform definitions differ, see
  COORDINATES.md: iOS yaw is counter-clockwise from true north, Android
  clockwise from magnetic north), quaternion -> ``rotation_vector`` (qx, qy, qz, qw).
- ``Location.csv``: the first fix gives ``metadata`` lat/lon/alt (a place
  for the magnetic model), not ground truth.

A ``.zip`` is read under the limits of :mod:`pdr.archive` (a decompression
bomb is refused before it is inflated) and each member is inflated into one
buffer that the CSV parser reads in place.
"""

from __future__ import annotations

import csv
import datetime as _dt
import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pdr.archive import SafeZip
from pdr.errors import PdrInputError, TraceError
from pdr.io._lines import drop_truncated_last, parse_rows, split_lines
from pdr.io._validate import ZIP_ERRORS, Report, finish, make_stream
from pdr.trace import (
    ACC,
    ACC_UNCAL,
    GRAVITY,
    GYRO,
    GYRO_UNCAL,
    LINEAR_ACC,
    MAG,
    MAG_UNCAL,
    ORIENTATION,
    PRESSURE,
    ROTATION_VECTOR,
    SensorStream,
    Trace,
    TraceMetadata,
)

__all__ = ["read_sensorlogger", "G_MPS2", "LoggerSensor", "SENSORS", "SENSORS_BY_NAME", "to_android_scale",
           "platform_conventions", "guess_platform"]

#: Standard gravity the app assumes, m/s².
G_MPS2 = 9.80665


@dataclass(frozen=True)
class LoggerSensor:
    """One three-axis sensor of Sensor Logger: its push name, its export file, the trace stream it becomes.

    The one mapping of names, frames and units that the file reader (:func:`read_sensorlogger`)
    and the live push parser (:mod:`pdr.serve.push`) share.

    Attributes
    ----------
    name : str
        The name in the app's HTTP push messages (the export's base name, lower case).
    file : str
        The export's CSV file.
    stream : str
        The :class:`~pdr.trace.Trace` stream its samples become (Android convention).
    acceleration : bool
        An acceleration: iOS writes the opposite sign to Android unless "Standardise Units & Frames" was on.
    g_on_ios : bool
        In g (not m/s²) on iOS unless standardised.
    """

    name: str
    file: str
    stream: str
    acceleration: bool = False
    g_on_ios: bool = False


#: The three-axis sensors read (columns or push values ``x``, ``y``, ``z``), in the reader's order.
SENSORS = (
    LoggerSensor("accelerometer", "Accelerometer.csv", LINEAR_ACC, acceleration=True),
    LoggerSensor("gravity", "Gravity.csv", GRAVITY, acceleration=True),
    LoggerSensor("gyroscope", "Gyroscope.csv", GYRO),
    LoggerSensor("gyroscopeuncalibrated", "GyroscopeUncalibrated.csv", GYRO_UNCAL),
    LoggerSensor("magnetometer", "Magnetometer.csv", MAG),
    LoggerSensor("magnetometeruncalibrated", "MagnetometerUncalibrated.csv", MAG_UNCAL),
    LoggerSensor("accelerometeruncalibrated", "AccelerometerUncalibrated.csv", ACC_UNCAL, acceleration=True,
                 g_on_ios=True),
    LoggerSensor("totalacceleration", "TotalAcceleration.csv", ACC, acceleration=True),
)
SENSORS_BY_NAME = {s.name: s for s in SENSORS}


def platform_conventions(platform: str, standardised: bool) -> bool:
    """Whether values need iOS's conversion: the platform is iOS and the app did not standardise them."""
    return platform == "ios" and not standardised


def to_android_scale(sensor: LoggerSensor, ios_raw: bool) -> float:
    """The factor turning the app's values into Android's frame and SI units (``ios_raw``: :func:`platform_conventions`).

    >>> to_android_scale(SENSORS_BY_NAME["accelerometeruncalibrated"], True) == -G_MPS2
    True
    >>> to_android_scale(SENSORS_BY_NAME["gyroscope"], True)
    1.0
    """
    sign = -1.0 if (ios_raw and sensor.acceleration) else 1.0
    return sign * (G_MPS2 if (ios_raw and sensor.g_on_ios) else 1.0)


def guess_platform(has_total_acceleration: bool, acc_uncalibrated: np.ndarray | None) -> str:
    """The platform when the recording does not say.

    ``android`` with TotalAcceleration, ``ios`` when the uncalibrated accelerometer (N, 3) reads about
    1 (g), else ``android``.
    """
    if has_total_acceleration or acc_uncalibrated is None or not len(acc_uncalibrated):
        return "android"
    with np.errstate(over="ignore", invalid="ignore"):
        med = float(np.median(np.linalg.norm(acc_uncalibrated, axis=1)))
    return "ios" if 0.5 < med < 2.0 else "android"


#: The files the reader reads (the sensor tables, then Metadata.csv).
_TABLES = (
    "Accelerometer.csv", "Gravity.csv", "TotalAcceleration.csv", "AccelerometerUncalibrated.csv",
    "Gyroscope.csv", "GyroscopeUncalibrated.csv", "Magnetometer.csv", "MagnetometerUncalibrated.csv",
    "Orientation.csv", "Barometer.csv", "Location.csv")
_FILES = _TABLES + ("Metadata.csv",)


class _Source:
    """A folder or a zip, files looked up by base name (zips may nest a folder).

    A zip is read under the archive limits of :mod:`pdr.archive` (inflated size, inflation
    ratio, member count; ``PDR_MAX_INFLATED_MB`` ...): the members the reader will read are
    checked before any is inflated, and each is inflated into one buffer.
    """

    def __init__(self, path: Path, rep: Report) -> None:
        self.path = path
        self.rep = rep
        self.files: dict[str, str] = {}
        self.zip: SafeZip | None = None
        if path.is_dir():
            for q in path.iterdir():
                if q.is_file():
                    self.files[q.name] = str(q)
        else:
            try:
                self.zip = SafeZip(path, TraceError)
            except PdrInputError:  # over a limit, a bad PDR_MAX_* variable (ValueErrors, like some zipfile errors)
                raise
            except ZIP_ERRORS as e:
                raise rep.error(f"expected a Sensor Logger folder or .zip, found: {e}") from None
            for n in self.zip.names():
                if not n.endswith("/"):
                    self.files.setdefault(Path(n).name, n)
            try:
                self.zip.check(self.files[f] for f in _FILES if f in self.files)
            except TraceError:
                self.zip.close()
                raise

    def read(self, name: str) -> bytes | bytearray | None:
        where = self.files.get(name)
        if where is None:
            return None
        if self.zip is not None:
            try:
                return self.zip.read(where)
            except TraceError:
                raise
            except ZIP_ERRORS as e:
                raise self.rep.error(f"{name}: cannot be extracted: {e}") from None
        return Path(where).read_bytes()

    def close(self) -> None:
        if self.zip is not None:
            self.zip.close()

    def where(self, name: str) -> str:
        return f"{self.path}!{name}" if self.zip is not None else str(Path(self.path) / name)


def _table(src: _Source, name: str, rep: Report) -> dict[str, np.ndarray] | None:
    """A numeric CSV with a header, as columns by name; None when the file is absent."""
    data = src.read(name)
    if data is None:
        return None
    where = src.where(name)
    if _blank(data):
        rep.warn(f"{name}: empty file, ignored")
        return None
    L = split_lines(data, b",", where)
    nonempty = np.flatnonzero(L.ends > L.starts)
    h = int(nonempty[0])
    cols = [c.strip().strip('"') for c in data[L.starts[h] : L.ends[h]].decode("utf-8", "replace").split(",")]
    if "time" not in cols:
        raise rep.error(f"expected a header with a 'time' column (e.g. time,seconds_elapsed,z,y,x), found {','.join(cols)[:80]!r}", line=h + 1, path=where)
    rows = nonempty[1:]
    bad = L.nsep[rows] != len(cols) - 1
    rows = drop_truncated_last(
        L,
        rows,
        bad,
        rep,
        name,
        lambda b: rep.error(
            f"expected {len(cols)} comma-separated fields ({','.join(cols)}), found {int(L.nsep[rows[b]]) + 1}",
            line=int(rows[b]) + 1,
            path=where,
        ),
    )
    if rows.size == 0:
        rep.warn(f"{name}: no rows, ignored")
        return None
    a = parse_rows(L, rows, what=name)
    return {c: a[:, i] for i, c in enumerate(cols)}


def _blank(data: bytes | bytearray) -> bool:
    """Whether a file holds only whitespace (its head looked at first: no copy of a large file)."""
    return not data[:4096].strip() and not data.strip()


def _xyz(tab: dict[str, np.ndarray], name: str, where: str, rep: Report) -> np.ndarray:
    missing = [c for c in ("x", "y", "z") if c not in tab]
    if missing:
        raise rep.error(f"{name}: expected columns x, y, z, found {', '.join(sorted(tab))}", path=where)
    return np.column_stack((tab["x"], tab["y"], tab["z"]))


def _metadata(src: _Source, rep: Report) -> dict[str, str]:
    data = src.read("Metadata.csv")
    if data is None:
        return {}
    try:
        rows = list(csv.reader(io.StringIO(data.decode("utf-8", "replace"))))
    except csv.Error as e:
        rep.warn(f"Metadata.csv: unreadable ({e}), ignored")
        return {}
    if len(rows) < 2:
        return {}
    return {k.strip(): v.strip() for k, v in zip(rows[0], rows[1], strict=False)}


def read_sensorlogger(path: str | Path) -> Trace:
    """Read a Sensor Logger export (folder or ``.zip``).

    Returns
    -------
    Trace
        Android-convention streams: ``accelerometer`` (incl. gravity, m/s²),
        ``gravity``, ``linear_acceleration``, ``gyroscope``, ``magnetometer``,
        the uncalibrated streams, ``orientation`` (deg), ``rotation_vector``,
        ``pressure`` (hPa); unix-second clock; no ground truth.

    Raises
    ------
    TraceError
        No sensor file, a malformed CSV (file:line, expected, found), no
        source of gravity-including acceleration with a plausible magnitude;
        a zip over the archive limits (:mod:`pdr.archive`: the message names
        the member, the limit and the environment variable that raises it,
        ``PDR_MAX_INFLATED_MB``, ``PDR_MAX_INFLATION_RATIO`` or
        ``PDR_MAX_ZIP_MEMBERS``), refused before it is inflated.
    """
    path = Path(path)
    rep = Report(str(path))
    src = _Source(path, rep)
    try:
        meta = _metadata(src, rep)
        tabs = {n: _table(src, n, rep) for n in _TABLES}
    finally:
        src.close()
    low = {k.lower(): v for k, v in meta.items()}
    platform = low.get("platform", "").lower()
    std = low.get("standardisation", low.get("standardization", "")).lower() in ("true", "1", "yes", "on")
    if not any(v is not None for v in tabs.values()):
        raise rep.error(
            "expected Sensor Logger CSVs (Accelerometer.csv, Gyroscope.csv, Magnetometer.csv...), found "
            + (", ".join(sorted(src.files)[:8]) or "none")
        )
    if platform not in ("ios", "android"):
        au = tabs["AccelerometerUncalibrated.csv"]
        platform = guess_platform(tabs["TotalAcceleration.csv"] is not None,
                                  None if au is None else _xyz(au, "AccelerometerUncalibrated.csv", "", rep))
        rep.warn(f"Metadata.csv gives no platform: assumed {platform} conventions")
    ios_raw = platform_conventions(platform, std)
    extra: dict[str, object] = {"platform": platform, "standardisation": std}
    for k in ("device name", "appVersion", "recording timezone", "version"):
        if meta.get(k):
            extra[k.replace(" ", "_")] = meta[k]
    sensors: dict[str, SensorStream | None] = {}
    read: dict[str, SensorStream | None] = {}
    for sensor in SENSORS:
        tab = tabs[sensor.file]
        if tab is None:
            read[sensor.name] = None
            continue
        values = to_android_scale(sensor, ios_raw) * _xyz(tab, sensor.file, src.where(sensor.file), rep)
        s = make_stream(sensor.stream, tab["time"] / 1e9, values, rep)
        read[sensor.name] = s
        if sensor.stream != ACC:
            sensors[sensor.stream] = s
    lin, grav, au = read["accelerometer"], read["gravity"], read["accelerometeruncalibrated"]
    acc: SensorStream | None = None
    source = ""
    if read["totalacceleration"] is not None:
        acc = read["totalacceleration"]
        source = "TotalAcceleration.csv"
    elif lin is not None and grav is not None and len(grav) >= 2:
        g = np.column_stack([np.interp(lin.t_s, grav.t_s, grav.values[:, j]) for j in range(3)])
        acc = SensorStream(ACC, lin.t_s, lin.values + g)
        source = "Accelerometer.csv + Gravity.csv"
    elif au is not None:
        acc = SensorStream(ACC, au.t_s, au.values)
        source = "AccelerometerUncalibrated.csv" + (" (g -> m/s²)" if ios_raw else "")
    if acc is not None and len(acc):
        with np.errstate(over="ignore", invalid="ignore"):
            med = float(np.median(np.linalg.norm(acc.values, axis=1)))
        if not 7.0 < med < 13.0:
            raise rep.error(
                f"accelerometer from {source}: expected a median |a| of about 9.8 m/s² (gravity included), "
                f"found {med:.4g}" + (": looks like g" if 0.5 < med < 2.0 else "")
            )
        sensors[ACC] = acc
        extra["acc_source"] = source
        rep.warn(f"accelerometer (with gravity) from {source}; median |a| {med:.3f} m/s²")
    else:
        rep.warn("no gravity-including acceleration (no TotalAcceleration.csv, Gravity.csv or AccelerometerUncalibrated.csv): no accelerometer stream")
    ori = tabs["Orientation.csv"]
    if ori is not None:
        t = ori["time"] / 1e9
        if all(c in ori for c in ("yaw", "pitch", "roll")):
            sensors[ORIENTATION] = make_stream(ORIENTATION, t, np.degrees(np.column_stack((ori["yaw"], ori["pitch"], ori["roll"]))), rep)
        if all(c in ori for c in ("qx", "qy", "qz", "qw")):
            sensors[ROTATION_VECTOR] = make_stream(ROTATION_VECTOR, t, np.column_stack((ori["qx"], ori["qy"], ori["qz"], ori["qw"])), rep)
    bar = tabs["Barometer.csv"]
    if bar is not None and "pressure" in bar:
        sensors[PRESSURE] = make_stream(PRESSURE, bar["time"] / 1e9, bar["pressure"], rep)
    lat = lon = alt = None
    loc = tabs["Location.csv"]
    if loc is not None and "latitude" in loc and "longitude" in loc:
        ok = np.isfinite(loc["latitude"]) & np.isfinite(loc["longitude"])
        if ok.any():
            i = int(np.flatnonzero(ok)[0])
            lat, lon = float(loc["latitude"][i]), float(loc["longitude"][i])
            alt = float(loc["altitude"][i]) if "altitude" in loc and np.isfinite(loc["altitude"][i]) else None
            extra["location_fixes"] = int(ok.sum())
    starts = [s.t_s[0] for s in sensors.values() if s is not None and len(s)]
    start = _dt.datetime.fromtimestamp(min(starts), tz=_dt.timezone.utc) if starts and 0 < min(starts) < 4e9 else None
    md = TraceMetadata(
        source_format="sensorlogger",
        path=str(path),
        device=meta.get("device name", ""),
        start_utc=start,
        lat_deg=lat,
        lon_deg=lon,
        alt_m=alt,
        extra=extra,
    )
    return finish(sensors, md, None, rep)
