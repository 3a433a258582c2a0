"""Validation shared by every reader: repair what can be repaired, with a
counted warning, and refuse the rest with a :class:`~pdr.errors.TraceError`
that names the file (and line), what was expected and what was found.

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

__all__ = ["Report", "make_stream", "check_units", "finish", "GAP_FACTOR"]

#: An interval longer than this many median intervals is reported as a gap.
GAP_FACTOR = 5.0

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
        nout = int((dt < 0).sum())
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
