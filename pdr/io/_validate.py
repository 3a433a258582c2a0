"""Validation shared by every reader: repair what can be repaired, refuse the rest.

A repair comes with a counted warning; a refusal is a
:class:`~pdr.errors.TraceError` that names the file (and line), what was
expected and what was found.

Per sensor stream (:func:`make_stream`):

- rows with NaN or inf in time or values are dropped (counted);
- samples out of time order are sorted (stable; counted);
- samples with a timestamp equal to the previous one are dropped, the
  first kept (counted);
- gaps longer than 5 median sample intervals are reported (count, longest);
- an empty stream is left out (the reader decides whether that is an error).

Over the trace (:func:`finish`): at least one stream with samples, and unit
sanity (:func:`check_units`): a magnetometer whose median field strength is
about 1000x or 0.01x the plausible 20-70 µT "looks like nT" / "looks like
gauss"; an accelerometer with median ``|a|`` about 1 "looks like g"; a
gyroscope whose median rate is tens of units "looks like deg/s".
"""

from __future__ import annotations

import zipfile
import zlib
from collections.abc import Mapping

import numpy as np

from pdr.errors import TraceError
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

__all__ = ["ZIP_ERRORS", "Report", "make_stream", "check_units", "finish", "gyro_field_scale", "GAP_FACTOR"]

#: What a damaged zip archive can raise from :mod:`zipfile` (beyond BadZipFile: an unsupported
#: version or compression, an "encrypted" flag, a truncated member, a broken deflate stream).
ZIP_ERRORS = (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError, RuntimeError, OSError, ValueError)

#: An interval longer than this many median intervals is reported as a gap.
GAP_FACTOR = 5.0

#: Samples out of order by up to this much (or 50 sample intervals) are sorted, and so are a
#: few stray ones; a stretch of samples further back (a restarted clock) is refused.
MAX_BACK_JUMP_S = 1.0

#: Plausible median magnetic field strength, µT (Earth 20-70; hard iron and
#: indoor disturbance may raise the raw field to a few hundred).
MAG_RANGE_UT = (1.5, 4000.0)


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
) -> SensorStream | None:
    """A clean :class:`SensorStream` from raw columns, repairs recorded in ``rep``.

    Parameters
    ----------
    name : stream name.
    t_s : (N,) float, s.
    values : (N, k) float.
    rep : the reader's report.
    bias, accuracy : optional (N, 3) and (N,).

    Returns
    -------
    SensorStream, or None when no valid sample is left.
    """
    t = np.asarray(t_s, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    if v.ndim == 1:
        v = v.reshape(-1, 1)
    if t.shape[0] == 0:
        return None
    good = np.isfinite(t) & np.isfinite(v).all(axis=1)
    if bias is not None:
        bias = np.asarray(bias, dtype=np.float64)
        good &= np.isfinite(bias).all(axis=1)
    if not good.all():
        nbad = int((~good).sum())
        rep.warn(f"{name}: dropped {nbad} row{'s' * (nbad != 1)} with NaN/inf values")
        t, v = t[good], v[good]
        bias = None if bias is None else bias[good]
        accuracy = None if accuracy is None else np.asarray(accuracy)[good]
    if t.shape[0] == 0:
        return None
    dt = np.diff(t)
    if (dt < 0).any():
        # how far back the clock goes: a few samples swapped is repairable, a clock that
        # restarts or overlaps itself (two recordings run together) is not
        with np.errstate(over="ignore", invalid="ignore"):  # garbage times near the float limit
            behind = np.maximum.accumulate(t)[:-1] - t[1:]
        pos = dt[dt > 0]
        tol_s = max(MAX_BACK_JUMP_S, 50.0 * float(np.median(pos)) if pos.size else 0.0)
        worst = int(np.argmax(behind))
        far = int((behind > tol_s).sum())  # a stray line is sorted; a stretch of the clock is not
        if far >= max(20, 0.01 * t.shape[0]):
            raise rep.error(
                f"{name}: expected timestamps that increase (a few samples out of order are sorted), "
                f"found the clock going back up to {behind[worst]:.3f} s ({far} samples, the worst at "
                f"t={t[worst + 1]:.3f} s): a restarted or overlapping clock"
            )
        nout = int((behind > 0).sum())
        rep.warn(f"{name}: {nout} sample{'s' * (nout != 1)} out of time order, sorted")
        order = np.argsort(t, kind="stable")
        t, v = t[order], v[order]
        bias = None if bias is None else bias[order]
        accuracy = None if accuracy is None else np.asarray(accuracy)[order]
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
    v = s.values[:, :3]
    if use_bias and s.bias is not None:
        v = v - s.bias
    with np.errstate(over="ignore", invalid="ignore"):
        return float(np.median(np.linalg.norm(v, axis=1)))


def check_units(sensors: Mapping[str, SensorStream], rep: Report) -> None:
    """Refuse streams whose magnitudes say the unit is wrong.

    Raises
    ------
    TraceError
        Magnetometer median ``|m|`` outside 1.5-4000 µT (naming nT or gauss),
        accelerometer median ``|a|`` near 1 (g) or outside 3-30 m/s²,
        gyroscope median ``|w|`` above 15 rad/s (deg/s).
    """
    for name in (MAG, MAG_UNCAL):
        s = sensors.get(name)
        if s is None or len(s) == 0 or s.values.shape[1] < 3:
            continue
        med = _median_norm(s, use_bias=True)
        if med > MAG_RANGE_UT[1]:
            raise rep.error(
                f"{name}: expected a field of 20-70 µT (raw up to a few hundred), found a median |m| of "
                f"{med:.4g}: looks like nT (1000x µT)"
            )
        if med < MAG_RANGE_UT[0]:
            unit = "gauss (0.01x µT)" if med > 0.05 else "tesla or mT, far below µT"
            raise rep.error(
                f"{name}: expected a field of 20-70 µT, found a median |m| of {med:.4g}: looks like {unit}"
            )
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
    _check_gyro_against_magnetometer(sensors, rep)


def gyro_field_scale(gyro: SensorStream, mag: SensorStream, max_rows: int = 20000) -> tuple[float, float, np.ndarray]:
    """How the gyroscope's rate explains the turning of the field in the device frame.

    A field fixed in the world turns in the device frame as
    ``dm/dt = −ω × (m − h)`` (h: the phone's hard iron, constant). Fitting
    ``Δm ≈ k · (−ω Δt × m) + (ω Δt) × c`` by least squares (c = k h) gives the
    scale ``k``: about 1 when the gyroscope is in rad/s and its axes match
    the magnetometer's, about 1/57.3 when it is in deg/s, about −1 when its
    sign is flipped. The hard iron comes out as ``h = c / k``.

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
    k, turned, _ = gyro_field_scale(gyro, mag)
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
    """Assemble the Trace: drop empty streams, require samples, check units.

    Raises
    ------
    TraceError
        No stream holds a sample, or a unit check fails.
    """
    clean = {k: s for k, s in sensors.items() if s is not None and len(s) > 0}
    if not clean:
        raise rep.error("expected sensor samples, found none")
    if check:
        check_units(clean, rep)
    return Trace(clean, metadata=metadata, truth=truth, warnings=tuple(rep.warnings))
