"""Validation shared by every reader: repair what can be repaired, refuse the rest.

A repair comes with a counted warning; a refusal is a
:class:`~pdr.errors.TraceError` that names the file (and line), what was
expected and what was found.

Per sensor stream (:func:`make_stream`):

- rows with NaN or inf in time or values are dropped (counted);
- isolated corrupt timestamps are dropped, each named by its line (or
  sample) and value: a few samples far from both neighbours (which agree with
  each other) and outside the time span of the rest of the stream (t = 1e20,
  0, or 1e6 s after the rest); a stray line inside the span is sorted
  instead (:func:`pdr.io._clock.clock_outliers`);
- samples out of time order are sorted (stable; counted); a clock that goes
  back and stays back over a stretch of samples (a restart, two recordings
  run together) is refused (:func:`pdr.io._clock.repair_clock`);
- samples with a timestamp equal to the previous one are dropped, the
  first kept (counted);
- gaps longer than 5 median sample intervals are reported (count, longest);
- an empty stream is left out (the reader decides whether that is an error).

Over the trace (:func:`finish`): at least one stream with samples, and unit
sanity (:func:`check_units`): a magnetometer whose median field strength is
about 1000x or 0.01x the plausible 20-70 µT "looks like nT" / "looks like
gauss"; an accelerometer with median ``|a|`` about 1 "looks like g"; a
gyroscope whose median rate is tens of units "looks like deg/s". The
magnetometer is judged on its plausible samples only: a sensor glitch
(:func:`magnetometer_glitches`: ``|m|`` beyond ``MAG_MAX_UT``, or a start-up
stretch ``MAG_GLITCH_FACTOR`` times off the stream's median) is masked by
:func:`finish` with one warning per stream saying where and why, and refused
only when it leaves too little (under 10 %) of the stream.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import math
import zipfile
import zlib
from collections.abc import Mapping
from typing import Any

import numpy as np

from pdr.errors import TraceError
from pdr.io._clock import MAX_BACK_JUMP_S, clock_outliers, repair_clock
from pdr.trace import (
    ACC,
    ACC_UNCAL,
    GRAVITY,
    GYRO,
    GYRO_UNCAL,
    MAG,
    MAG_UNCAL,
    GroundTruth,
    SensorStream,
    Trace,
    TraceMetadata,
)

__all__ = [
    "ZIP_ERRORS",
    "Report",
    "make_stream",
    "clock_outliers",
    "MAX_BACK_JUMP_S",
    "check_units",
    "finish",
    "gyro_field_scale",
    "magnetometer_glitches",
    "GAP_FACTOR",
    "check_ranges",
    "MAX_TIME_S",
    "MAX_VALUE",
    "MAX_TRUTH_XY_M",
    "START_YEARS",
]

#: Largest plausible |timestamp|, s (Unix seconds of the year 2286; a relative clock is far below).
MAX_TIME_S = 1e10

#: Largest plausible |sensor value| in pdr's units (m/s², rad/s, hPa, deg, ...); the magnetometer is
#: judged by its own glitch test (:func:`magnetometer_glitches`).
MAX_VALUE = 1e9

#: Largest plausible |truth x / y|, m (10,000 km from the origin).
MAX_TRUTH_XY_M = 1e7

#: Plausible years of a recording's start (first and last).
START_YEARS = (1970, 2100)

#: Plausible place of a recording: field -> (low, high).
_PLACE_RANGES = {"lat_deg": (-90.0, 90.0), "lon_deg": (-180.0, 180.0), "alt_m": (-12_000.0, 100_000.0)}

#: What a damaged zip archive can raise from :mod:`zipfile` (beyond BadZipFile: an unsupported
#: version or compression, an "encrypted" flag, a truncated member, a broken deflate stream).
ZIP_ERRORS = (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError, RuntimeError, OSError, ValueError)

#: An interval longer than this many median intervals is reported as a gap.
GAP_FACTOR = 5.0

#: Plausible median magnetic field strength, µT (Earth 20-70; hard iron and
#: indoor disturbance may raise the raw field to a few hundred).
MAG_RANGE_UT = (1.5, 4000.0)

#: Largest plausible magnetometer sample, µT: the Earth's field (up to 70) plus a phone's hard iron
#: (``|m - bias|`` where the stream has the OS's bias estimate). Samples beyond it are a glitch.
MAG_MAX_UT = 1000.0

#: A stretch at the start of a magnetometer stream whose ``|m|`` is more than this factor above
#: or below the stream's median is a start-up glitch (and masked).
MAG_GLITCH_FACTOR = 5.0

#: A glitch that leaves less than this fraction of the magnetometer's samples is refused.
MAG_MIN_KEPT = 0.1


class Report:
    """Collects a reader's warnings and builds its errors.

    Parameters
    ----------
    path : the file or folder being read.
    """

    def __init__(self, path: str) -> None:
        self.path = str(path)
        self.warnings: list[str] = []

    def warn(self, msg: str) -> None:
        """Record a repair or observation."""
        self.warnings.append(msg)

    def error(self, msg: str, line: int | None = None, path: str | None = None) -> TraceError:
        """A TraceError ``'<path>[:<line>]: <msg>'`` (line is 1-based)."""
        where = path if path is not None else self.path
        return TraceError(f"{where}:{line}: {msg}" if line is not None else f"{where}: {msg}")


def make_stream(
    name: str,
    t_s: np.ndarray,
    values: np.ndarray,
    rep: Report,
    bias: np.ndarray | None = None,
    accuracy: np.ndarray | None = None,
    lines: np.ndarray | None = None,
) -> SensorStream | None:
    """A clean :class:`SensorStream` from raw columns, repairs recorded in ``rep``.

    Parameters
    ----------
    name : stream name.
    t_s : (N,) float, s, in the file's order.
    values : (N, k) float.
    rep : the reader's report.
    bias, accuracy : optional (N, 3) and (N,).
    lines : optional (N,) int, the 1-based line of each row in the file; a
        warning or error about a row names its line (else its sample number).

    Returns
    -------
    SensorStream, or None when no valid sample is left.

    Raises
    ------
    TraceError
        A restarted or overlapping clock (a stretch of samples going back), or
        too many corrupt timestamps to drop.
    """
    t = np.asarray(t_s, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    if v.ndim == 1:
        v = v.reshape(-1, 1)
    if t.shape[0] == 0:
        return None
    rows = None  # row in the file's order of each sample, once some are dropped (for messages)
    good = np.isfinite(t) & np.isfinite(v).all(axis=1)
    if bias is not None:
        bias = np.asarray(bias, dtype=np.float64)
        good &= np.isfinite(bias).all(axis=1)
    if not good.all():
        nbad = int((~good).sum())
        rep.warn(f"{name}: dropped {nbad} row{'s' * (nbad != 1)} with NaN/inf values")
        rows = np.flatnonzero(good)
        t, v = t[good], v[good]
        bias = None if bias is None else bias[good]
        accuracy = None if accuracy is None else np.asarray(accuracy)[good]
    if t.shape[0] == 0:
        return None
    dt = np.diff(t)
    if dt.shape[0] and (dt.min() < 0 or dt.max() > MAX_BACK_JUMP_S):  # only then can a sample be far off

        def where(i: int) -> str:
            r = int(i) if rows is None else int(rows[i])
            return f"line {int(lines[r])}" if lines is not None else f"sample {r + 1}"

        idx = repair_clock(name, t, rep, where)
        if idx is not None:
            t, v = t[idx], v[idx]
            bias = None if bias is None else bias[idx]
            accuracy = None if accuracy is None else np.asarray(accuracy)[idx]
            dt = np.diff(t)
    dup = dt == 0
    if dup.any():
        keep = np.concatenate(([True], ~dup))
        nd = int(dup.sum())
        rep.warn(f"{name}: dropped {nd} sample{'s' * (nd != 1)} with a duplicate timestamp (first kept)")
        t, v = t[keep], v[keep]
        bias = None if bias is None else bias[keep]
        accuracy = None if accuracy is None else np.asarray(accuracy)[keep]
        dt = np.diff(t)
    if dt.shape[0] >= 2:
        med = float(np.median(dt))
        gaps = dt > GAP_FACTOR * med
        if gaps.any():
            g = int(np.argmax(dt))
            ng = int(gaps.sum())
            rep.warn(
                f"{name}: {ng} gap{'s' * (ng != 1)} longer than {GAP_FACTOR:g} median intervals "
                f"({med * 1e3:.3g} ms); longest {dt[g]:.3f} s after t={t[g]:.3f} s"
            )
    return SensorStream(name, t, v, bias=bias, accuracy=accuracy)


def _median_norm(s: SensorStream, use_bias: bool = False) -> float:
    return float(np.median(_norm(s, use_bias)))


def _norm(s: SensorStream, use_bias: bool = False) -> np.ndarray:
    v = s.values[:, :3]
    if use_bias and s.bias is not None:
        v = v - s.bias
    with np.errstate(over="ignore", invalid="ignore"):
        return np.linalg.norm(v, axis=1)


def _glitches(norm: np.ndarray) -> tuple[np.ndarray, float]:
    """The glitch mask of a magnetometer's ``|m|`` (:func:`magnetometer_glitches`) and the median of the rest."""
    bad = ~(norm <= MAG_MAX_UT)
    if bad.all():
        return bad, float("nan")
    level = float(np.median(norm[~bad] if bad.any() else norm))
    with np.errstate(invalid="ignore"):
        off = bad | (norm > MAG_GLITCH_FACTOR * level) | (norm < level / MAG_GLITCH_FACTOR)
    k = off.shape[0] if off.all() else int(np.argmin(off))  # the start-up stretch: samples 0..k-1
    if k:
        bad[:k] = True
        level = float(np.median(norm[~bad])) if not bad.all() else float("nan")
    return bad, level


def magnetometer_glitches(mag: SensorStream) -> np.ndarray:
    """The samples of a magnetometer stream that are a sensor glitch, not a field.

    A sample is a glitch when its magnitude is beyond the physical range,
    ``|m| > MAG_MAX_UT`` (1000 µT: the Earth's field plus a phone's hard
    iron; ``|m - bias|`` where the stream has the OS's bias estimate), and
    so is the stretch at the start of the stream (a sensor starting up)
    whose ``|m|`` is more than ``MAG_GLITCH_FACTOR`` (5) times above or
    below the median ``|m|`` of the physically plausible samples.

    Parameters
    ----------
    mag : magnetometer stream, µT, (N, >= 3) values.

    Returns
    -------
    (N,) bool, True for the glitch samples.

    Examples
    --------
    >>> t = np.arange(8) * 0.02
    >>> m = np.array([[1750.0, 0, 0]] * 2 + [[300.0, 0, 0]] + [[30.0, 0, -40]] * 4 + [[2e4, 0, 0]])
    >>> magnetometer_glitches(SensorStream("magnetometer", t, m)).astype(int).tolist()
    [1, 1, 1, 0, 0, 0, 0, 1]
    """
    return _glitches(_norm(mag, use_bias=True))[0]


def _check_mag_level(name: str, med: float, rep: Report) -> None:
    if med > MAG_RANGE_UT[1]:
        raise rep.error(
            f"{name}: expected a field of 20-70 µT (raw up to a few hundred), found a median |m| of "
            f"{med:.4g}: looks like nT (1000x µT)"
        )
    if med < MAG_RANGE_UT[0]:
        unit = "gauss (0.01x µT)" if med > 0.05 else "tesla or mT, far below µT"
        raise rep.error(f"{name}: expected a field of 20-70 µT, found a median |m| of {med:.4g}: looks like {unit}")


def check_units(sensors: Mapping[str, SensorStream], rep: Report) -> None:
    """Refuse streams whose magnitudes say the unit is wrong.

    A magnetometer is judged on its plausible samples only (a sensor glitch,
    :func:`magnetometer_glitches`, left out), and so is the gyroscope's
    check against it (:func:`gyro_field_scale`).

    Parameters
    ----------
    sensors : the streams by name.
    rep : the reader's report.

    Raises
    ------
    TraceError
        Magnetometer median ``|m|`` outside 1.5-4000 µT (naming nT or gauss),
        or glitched in more than 90 % of its samples; accelerometer median
        ``|a|`` near 1 (g) or outside 3-30 m/s²; gyroscope median ``|w|``
        above 15 rad/s, or rates about 57x the turning of the magnetic field
        (deg/s).
    """
    _check_units(sensors, rep)


def _check_units(sensors: Mapping[str, SensorStream], rep: Report) -> dict[str, tuple[np.ndarray, float]]:
    """:func:`check_units`; returns per magnetometer stream with a glitch its mask and the rest's median |m|."""
    glitches: dict[str, tuple[np.ndarray, float]] = {}
    plausible: dict[str, SensorStream] = {}
    for name in (MAG, MAG_UNCAL):
        s = sensors.get(name)
        if s is None or len(s) == 0 or s.values.shape[1] < 3:
            continue
        norm = _norm(s, use_bias=True)
        g, level = _glitches(norm)
        if g.any():
            nkept = int((~g).sum())
            if nkept < max(10, MAG_MIN_KEPT * g.shape[0]):
                with np.errstate(invalid="ignore"):
                    med = float(np.median(norm))
                _check_mag_level(name, med, rep)  # all of it off: more likely a unit than a glitch
                raise rep.error(
                    f"{name}: expected a field of 20-70 µT (at most {MAG_MAX_UT:g} µT with a phone's hard iron), "
                    f"found {100.0 * (1 - nkept / g.shape[0]):.0f} % of the samples implausible (median |m| {med:.4g} "
                    f"µT; beyond {MAG_MAX_UT:g} µT, or a start-up stretch {MAG_GLITCH_FACTOR:g}x off the rest): "
                    f"a magnetometer fault, too little left to mask it"
                )
            glitches[name] = (g, level)
            plausible[name] = _subset(s, ~g)
        _check_mag_level(name, level, rep)
    for name in (ACC, ACC_UNCAL, GRAVITY):
        s = sensors.get(name)
        if s is None or len(s) == 0 or s.values.shape[1] < 3:
            continue
        med = _median_norm(s)
        if 0.5 < med < 2.0:
            raise rep.error(
                f"{name}: expected m/s² including gravity (median |a| ≈ 9.8), found {med:.4g}: looks like g"
            )
        if not 3.0 <= med <= 30.0:
            raise rep.error(
                f"{name}: expected a specific force including gravity (median |a| ≈ 9.8 m/s²), "
                f"found a median |a| of {med:.4g}"
            )
    for name in (GYRO, GYRO_UNCAL):
        s = sensors.get(name)
        if s is None or len(s) == 0 or s.values.shape[1] < 3:
            continue
        med = _median_norm(s)
        if med > 15.0:
            raise rep.error(
                f"{name}: expected rad/s (median |w| below a few rad/s), found {med:.4g}: looks like deg/s"
            )
    _check_gyro_against_magnetometer({**sensors, **plausible}, rep)
    return glitches


def _subset(s: SensorStream, keep: np.ndarray) -> SensorStream:
    return SensorStream(
        s.name,
        s.t_s[keep],
        s.values[keep],
        bias=None if s.bias is None else s.bias[keep],
        accuracy=None if s.accuracy is None else s.accuracy[keep],
    )


def gyro_field_scale(gyro: SensorStream, mag: SensorStream, max_rows: int = 20000) -> tuple[float, float, np.ndarray]:
    """How the gyroscope's rate explains the turning of the field in the device frame.

    A field fixed in the world turns in the device frame as
    ``dm/dt = −ω × (m − h)`` (h: the phone's hard iron, constant). Fitting
    ``Δm ≈ k · (−ω Δt × m) + (ω Δt) × c`` by least squares (c = k h) gives the
    scale ``k``: about 1 when the gyroscope is in rad/s and its axes match
    the magnetometer's, about 1/57.3 when it is in deg/s, about −1 when its
    sign is flipped. The hard iron comes out as ``h = c / k``. Only
    plausible magnetometer samples are used (a glitch,
    :func:`magnetometer_glitches`, is left out), and no interval longer than
    ``GAP_FACTOR`` median intervals (a gap, or the place of a masked glitch).

    Parameters
    ----------
    gyro : rad/s stream; mag : µT stream (raw or calibrated).
    max_rows : at most this many sample intervals are used (evenly spread).

    Returns
    -------
    k : float (nan when there is too little turning to tell)
    turned_rad : total turning seen, Σ|ω|Δt, rad
    hard_iron_ut : (3,) the fitted h (nan when k is 0 or nan)
    """
    g = magnetometer_glitches(mag) if mag.values.shape[1] >= 3 and len(mag) else None
    return _gyro_field_scale(gyro, mag if g is None or not g.any() else _subset(mag, ~g), max_rows)


def _gyro_field_scale(gyro: SensorStream, mag: SensorStream, max_rows: int = 20000) -> tuple[float, float, np.ndarray]:
    """:func:`gyro_field_scale` on a magnetometer stream already free of glitches."""
    t = mag.t_s
    sel = (t > gyro.t_s[0]) & (t < gyro.t_s[-1])
    t, m = t[sel], mag.values[sel, :3]
    nan3 = np.full(3, np.nan)
    if t.shape[0] < 50:
        return float("nan"), 0.0, nan3
    w = gyro.interp(t)[:, :3]
    dt = np.diff(t)[:, None]
    wd = 0.5 * (w[1:] + w[:-1]) * dt
    mm = 0.5 * (m[1:] + m[:-1])
    dm = np.diff(m, axis=0)
    if dt.max() > GAP_FACTOR * dt.min():  # (else no interval can be a gap; spares a median)
        gap = dt[:, 0] > GAP_FACTOR * float(np.median(dt))
        if gap.any():  # the field's change across a gap is not the rate at its two ends times the gap
            wd, mm, dm = wd[~gap], mm[~gap], dm[~gap]
    step = max(1, wd.shape[0] // max_rows)
    wd, mm, dm = wd[::step], mm[::step], dm[::step]
    turned = float(np.sum(np.linalg.norm(wd, axis=1))) * step
    n = wd.shape[0]
    a = np.zeros((n, 3, 4))
    a[:, :, 0] = -np.cross(wd, mm)
    wx, wy, wz = wd.T
    a[:, 0, 2], a[:, 0, 3] = -wz, wy
    a[:, 1, 1], a[:, 1, 3] = wz, -wx
    a[:, 2, 1], a[:, 2, 2] = -wy, wx
    a2 = a.reshape(-1, 4)
    with np.errstate(all="ignore"):
        sol, *_ = np.linalg.lstsq(a2, dm.reshape(-1), rcond=None)
    k = float(sol[0])
    if not np.isfinite(k):
        return float("nan"), turned, nan3
    return k, turned, (sol[1:] / k if k != 0 else nan3)


def _check_gyro_against_magnetometer(sensors: Mapping[str, SensorStream], rep: Report) -> None:
    """Refuse a gyroscope in deg/s (or one whose sign disagrees) that the median test cannot see.

    A calm walk in deg/s has a median rate of a few units, like a lively one in
    rad/s; the magnetometer tells them apart (:func:`gyro_field_scale`).
    """
    gyro = sensors.get(GYRO) or sensors.get(GYRO_UNCAL)
    mag = sensors.get(MAG_UNCAL) or sensors.get(MAG)
    if gyro is None or mag is None or len(gyro) < 50 or len(mag) < 50:
        return
    if gyro.values.shape[1] < 3 or mag.values.shape[1] < 3:
        return
    k, turned, _ = _gyro_field_scale(gyro, mag)
    if not np.isfinite(k) or turned < np.pi:  # less than half a turn in all: cannot tell
        return
    if 0.005 < k < 0.05:
        raise rep.error(
            f"{gyro.name}: expected rad/s, found rates {1 / k:.0f}x too large for the turning of the "
            f"magnetic field ({mag.name}): looks like deg/s"
        )
    if -1.5 < k < -0.5:
        rep.warn(
            f"{gyro.name}: its rotation has the opposite sign to the turning of the magnetic field "
            f"({mag.name}; scale {k:.2f}): check the axes and sign convention"
        )


def finish(
    sensors: Mapping[str, SensorStream | None],
    metadata: TraceMetadata,
    truth: GroundTruth | None,
    rep: Report,
    check: bool = True,
) -> Trace:
    """Assemble the Trace: drop empty streams, require samples, check units, mask magnetometer glitches.

    A magnetometer glitch (:func:`magnetometer_glitches`) is dropped from its
    stream with one warning that names the stream, where the glitch is
    (seconds from the trace's first sample, sample count) and why.

    Raises
    ------
    TraceError
        No stream holds a sample, or a unit check fails (:func:`check_units`).
    """
    clean = {k: s for k, s in sensors.items() if s is not None and len(s) > 0}
    if not clean:
        raise rep.error("expected sensor samples, found none")
    clean, metadata, truth = check_ranges(clean, metadata, truth, rep)
    if check:
        glitches = _check_units(clean, rep)
        if glitches:
            t0 = min(float(s.t_s[0]) for s in clean.values())
            for name, (g, level) in glitches.items():
                rep.warn(_glitch_warning(clean[name], g, level, t0))
                clean[name] = _subset(clean[name], ~g)
    return Trace(clean, metadata=metadata, truth=truth, warnings=tuple(rep.warnings))


def _fmt_found(v: Any) -> str:
    r = repr(v)
    return r if len(r) <= 40 else r[:37] + "..."


def check_ranges(
    sensors: Mapping[str, SensorStream],
    metadata: TraceMetadata,
    truth: GroundTruth | None,
    rep: Report,
) -> tuple[dict[str, SensorStream], TraceMetadata, GroundTruth | None]:
    """Refuse or drop values outside physical ranges, naming the field.

    - a stream with a time beyond ±``MAX_TIME_S`` is refused (no clock reads so);
    - samples (other than the magnetometer's) with a value beyond ±``MAX_VALUE`` are dropped, with a warning;
    - metadata ``lat_deg`` / ``lon_deg`` / ``alt_m`` that are not numbers in -90..90 / -180..180 /
      -12..100 km, and a ``start_utc`` outside the years ``START_YEARS``, are left unknown, with a warning;
    - truth points with ``x_m`` / ``y_m`` beyond ±``MAX_TRUTH_XY_M`` or ``lat_deg`` / ``lon_deg`` outside
      their ranges (or infinite) are dropped, with a warning (all of them: no truth).

    Raises
    ------
    TraceError
        A stream's times beyond ±``MAX_TIME_S``.
    """
    out: dict[str, SensorStream] = {}
    for name, st in sensors.items():
        tmax = float(np.max(np.abs(st.t_s))) if len(st) else 0.0
        if tmax > MAX_TIME_S:
            raise rep.error(f"{name}: expected times within ±{MAX_TIME_S:g} s (Unix seconds to the year 2286), "
                            f"found {tmax:.6g} s")
        if name not in (MAG, MAG_UNCAL) and len(st):
            with np.errstate(invalid="ignore"):
                bad = (np.abs(st.values) > MAX_VALUE).any(axis=1)
                if st.bias is not None:
                    bad |= (np.abs(st.bias) > MAX_VALUE).any(axis=1)
            if bad.any():
                nb = int(bad.sum())
                rep.warn(f"{name}: dropped {nb} sample{'s' * (nb != 1)} with a value beyond ±{MAX_VALUE:g} "
                         f"(not a physical reading)")
                st = _subset(st, ~bad)
                if len(st) == 0:
                    continue
        out[name] = st
    if not out:
        raise rep.error("expected sensor samples, found none within physical ranges")
    fix: dict[str, Any] = {}
    for f, (lo, hi) in _PLACE_RANGES.items():
        v = getattr(metadata, f)
        if v is None:
            continue
        ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and lo <= v <= hi
        if not ok:
            rep.warn(f"metadata {f}: expected a number from {lo:g} to {hi:g}, found {_fmt_found(v)}; left unknown")
            fix[f] = None
    if "lat_deg" in fix or "lon_deg" in fix:  # a place is both or neither
        fix["lat_deg"] = fix["lon_deg"] = None
    st_utc = metadata.start_utc
    if st_utc is not None and not (isinstance(st_utc, _dt.datetime) and START_YEARS[0] <= st_utc.year <= START_YEARS[1]):
        rep.warn(f"metadata start_utc: expected a date in the years {START_YEARS[0]}-{START_YEARS[1]}, "
                 f"found {_fmt_found(st_utc.isoformat() if isinstance(st_utc, _dt.datetime) else st_utc)}; left unknown")
        fix["start_utc"] = None
    if fix:
        metadata = dataclasses.replace(metadata, **fix)
    if truth is not None and len(truth.t_s):
        keep = np.ones(truth.t_s.shape[0], dtype=bool)
        limits = {"x_m": (-MAX_TRUTH_XY_M, MAX_TRUTH_XY_M), "y_m": (-MAX_TRUTH_XY_M, MAX_TRUTH_XY_M),
                  "lat_deg": _PLACE_RANGES["lat_deg"], "lon_deg": _PLACE_RANGES["lon_deg"]}
        for f, (lo, hi) in limits.items():
            v = getattr(truth, f)
            if v is None:
                continue
            with np.errstate(invalid="ignore"):
                bad = (v < lo) | (v > hi)  # NaN (no fix at this point) is left as it is
            if bad.any():
                nb = int(bad.sum())
                i = int(np.argmax(bad))
                rep.warn(f"truth {f}: expected values from {lo:g} to {hi:g}, found {float(v[i]):.6g} (at t={truth.t_s[i]:.3f} s); "
                         f"dropped {nb} truth point{'s' * (nb != 1)}")
                keep &= ~bad
        if not keep.all():
            if keep.any():
                truth = dataclasses.replace(
                    truth,
                    t_s=truth.t_s[keep],
                    **{f: getattr(truth, f)[keep] for f in ("x_m", "y_m", "lat_deg", "lon_deg", "floor")
                       if getattr(truth, f) is not None},
                    series={k: v[keep] for k, v in truth.series.items()},
                )
            else:
                rep.warn("truth: no point left within physical ranges; the trace has no truth")
                truth = None
    return out, metadata, truth


def _glitch_warning(s: SensorStream, g: np.ndarray, level: float, t0: float) -> str:
    """``'<stream>: masked a sensor glitch: N samples from A to B s after the trace start (|m| ..., why)'``."""
    edges = np.flatnonzero(np.diff(np.r_[0, g.view(np.int8), 0]))
    first, last = edges[0::2], edges[1::2] - 1
    span = [f"from {s.t_s[i] - t0:.2f} to {s.t_s[j] - t0:.2f} s" for i, j in zip(first.tolist(), last.tolist(), strict=True)]
    n = int(g.sum())
    if len(span) == 1:
        where = f"{n} sample{'s' * (n != 1)} {span[0]}"
    else:
        parts = [f"{sp} ({j - i + 1})" for sp, i, j in zip(span, first.tolist(), last.tolist(), strict=True)]
        where = f"{n} samples in {len(span)} stretches, " + ", ".join(parts[:3]) + (", ..." if len(span) > 3 else "")
    norm = _norm(_subset(s, g), use_bias=True)
    what = f"|m| {norm.min():.4g} to {norm.max():.4g} µT"
    if s.accuracy is not None:
        acc = np.unique(s.accuracy[g])
        what += f", accuracy {acc[0]:g}" + (f" to {acc[-1]:g}" if acc.size > 1 else "")
    return (
        f"{s.name}: masked a sensor glitch: {where} after the trace start ({what}; the rest of the stream reads a "
        f"median {level:.3g} µT; plausible: at most {MAG_MAX_UT:g} µT, and at the start within "
        f"{MAG_GLITCH_FACTOR:g}x of that median)"
    )
