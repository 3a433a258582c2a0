"""One sensor stream as a reader found it, repaired or refused (:func:`make_stream`), and the reader's :class:`Report`.

What is repaired and what refused is listed in :mod:`pdr.io._validate`, which re-exports these names.
"""

from __future__ import annotations

import numpy as np

from pdr.errors import TraceError
from pdr.io._clock import MAX_BACK_JUMP_S, repair_clock
from pdr.trace import (
    SensorStream,
)

__all__ = ["GAP_FACTOR", "Report", "make_stream"]


#: An interval longer than this many median intervals is reported as a gap.
GAP_FACTOR = 5.0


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
    good = np.isfinite(t) & _finite_rows(v)
    if bias is not None:
        bias = np.asarray(bias, dtype=np.float64)
        good &= _finite_rows(bias)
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


def _finite_rows(v: np.ndarray) -> np.ndarray:
    """Which rows of ``v`` (N, k) are finite throughout (one pass when all are, the usual case)."""
    fin = np.isfinite(v)
    return np.ones(v.shape[0], dtype=bool) if fin.all() else fin.all(axis=1)


def subset_stream(s: SensorStream, keep: np.ndarray) -> SensorStream:
    return SensorStream(
        s.name,
        s.t_s[keep],
        s.values[keep],
        bias=None if s.bias is None else s.bias[keep],
        accuracy=None if s.accuracy is None else s.accuracy[keep],
    )
