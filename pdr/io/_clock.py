"""The timestamps of one sensor stream: corrupt lines dropped, stray lines sorted, restarts refused.

Used by :func:`pdr.io._validate.make_stream` on every stream, in the file's
order. Two faults look alike at first sight, a clock going back:

- an isolated corrupt line (t = 1e20, t = 0, 1e6 s after the rest): a few
  samples far from both neighbours, which agree with each other, and outside
  the time span of the rest of the stream; dropped with a warning naming the
  line (or sample) and the value (:func:`clock_outliers`);
- a restart (two recordings run together): the clock goes back and stays
  back over a stretch of samples; refused. A few stray lines (inside the
  span) are sorted into place.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np

from pdr.errors import TraceError

__all__ = ["MAX_BACK_JUMP_S", "MAX_OUTLIER_RUN", "clock_outliers", "clock_tolerance", "repair_clock"]

#: Samples out of order by up to this much (or 50 sample intervals) are sorted, and so are a
#: few stray ones; a stretch of samples further back (a restarted clock) is refused.
MAX_BACK_JUMP_S = 1.0

#: At most this many consecutive samples make an isolated timestamp outlier (a corrupt line or
#: a few); a longer stretch on another clock is a restart.
MAX_OUTLIER_RUN = 3


class Report(Protocol):
    """What :func:`repair_clock` needs of a reader's report (:class:`pdr.io._validate.Report`)."""

    def warn(self, msg: str) -> None:
        """Record a repair."""

    def error(self, msg: str, line: int | None = None, path: str | None = None) -> TraceError:
        """A TraceError naming the file."""


def clock_tolerance(dt: np.ndarray) -> float:
    """How far apart in time two neighbouring samples may be and still agree: 1 s or 50 intervals."""
    pos = dt[dt > 0]
    return max(MAX_BACK_JUMP_S, 50.0 * float(np.median(pos)) if pos.size else 0.0)


def clock_outliers(t_s: np.ndarray, tol_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Isolated timestamps of a stream in the file's order: corrupt ones and stray ones.

    The stream is cut where neighbouring times differ by more than ``tol_s``.
    A piece of at most ``MAX_OUTLIER_RUN`` samples is *isolated* when the
    samples on either side of it agree with each other (within ``tol_s``),
    or when it is the first or the last piece. An isolated sample is
    *corrupt* when it lies outside the time span ``[lo, hi]`` of the rest of
    the stream by more than ``tol_s`` (t = 1e20, t = 0 on a unix clock, 1e6 s
    after the rest); the first piece may lie before ``lo`` and the last after
    ``hi`` by up to ``max(tol_s, hi - lo)``, as a real gap does. An isolated
    sample inside the span is a stray line (sorted into place, and left out
    of the restart test's running maximum). Long pieces are never isolated:
    a clock that goes back and stays back is a restart. At most a quarter of
    the stream can be isolated.

    Parameters
    ----------
    t_s : (N,) float, s, in the file's order (finite).
    tol_s : float, s, how far apart neighbours may be and still agree.

    Returns
    -------
    corrupt : (N,) bool, the samples to drop.
    isolated : (N,) bool, the corrupt and the stray samples.

    Examples
    --------
    >>> t = np.r_[np.arange(10.0), 1e20, np.arange(10.0, 20.0)]
    >>> corrupt, iso = clock_outliers(t, 1.5)
    >>> np.flatnonzero(corrupt).tolist(), np.flatnonzero(iso).tolist()
    ([10], [10])
    """
    t = np.asarray(t_s, dtype=np.float64)
    n = t.shape[0]
    none = np.zeros(n, dtype=bool)
    with np.errstate(over="ignore", invalid="ignore"):
        cut = np.flatnonzero(~(np.abs(np.diff(t)) <= tol_s))
    if cut.size == 0:
        return none, none
    starts = np.r_[0, cut + 1]
    ends = np.r_[cut, n - 1]
    length = ends - starts + 1
    first, last = starts == 0, ends == n - 1
    with np.errstate(over="ignore", invalid="ignore"):
        agree = np.abs(t[np.minimum(ends + 1, n - 1)] - t[np.maximum(starts - 1, 0)]) <= tol_s
    piece_iso = (length <= MAX_OUTLIER_RUN) & (first | last | agree)
    if not piece_iso.any():
        return none, none
    piece = np.repeat(np.arange(starts.size), length)
    iso = piece_iso[piece]
    if int(iso.sum()) > n // 4:
        return none, none
    rest = t[~iso]
    lo, hi = float(rest.min()), float(rest.max())
    gap = max(tol_s, hi - lo)
    below = np.where(first[piece], lo - gap, lo - tol_s)
    above = np.where(last[piece], hi + gap, hi + tol_s)
    corrupt = iso & ((t < below) | (t > above))
    return corrupt, iso


def _fmt(t_s: float) -> str:
    """A time for a message: to the millisecond, or in powers of ten when absurdly large."""
    return f"{t_s:.3f}" if abs(t_s) < 1e11 else f"{t_s:.4g}"


def repair_clock(name: str, t_s: np.ndarray, rep: Report, where: Callable[[int], str]) -> np.ndarray | None:
    """The order that repairs a stream's clock: corrupt samples dropped, stray ones sorted.

    Parameters
    ----------
    name : stream name, for messages.
    t_s : (N,) float, s, finite, in the file's order.
    rep : the reader's report (warnings; errors name its file).
    where : sample index -> ``'line 123'`` (or ``'sample 5'``) for messages.

    Returns
    -------
    (M,) int indices into ``t_s`` (the kept samples in time order), or None
    when nothing needs repair.

    Raises
    ------
    TraceError
        A clock that goes back over a stretch of samples (restarted or
        overlapping), or more corrupt timestamps than can be dropped (at
        least 20, or 1 % of the samples).
    """
    t = np.asarray(t_s, dtype=np.float64)
    n = t.shape[0]
    tol_s = clock_tolerance(np.diff(t))
    corrupt, iso = clock_outliers(t, tol_s)
    lim = max(20, 0.01 * n)
    idx = None
    nbad = int(corrupt.sum())
    if nbad:
        bad = np.flatnonzero(corrupt)
        rest = t[~corrupt]
        if nbad >= lim:
            raise rep.error(
                f"{name}: expected timestamps that increase, found {nbad} samples far from their neighbours "
                f"and outside the rest of the stream (the first at {where(bad[0])}: t={_fmt(t[bad[0]])} s): "
                f"too many to drop, a corrupt clock"
            )
        shown = "; ".join(f"{where(i)}: t={_fmt(t[i])} s" for i in bad[:3]) + ("; ..." if nbad > 3 else "")
        rep.warn(
            f"{name}: dropped {nbad} sample{'s' * (nbad != 1)} with a corrupt timestamp ({shown}), far from "
            f"{'its' if nbad == 1 else 'their'} neighbours and outside the rest of the stream "
            f"({_fmt(rest.min())} to {_fmt(rest.max())} s)"
        )
        idx = np.flatnonzero(~corrupt)
        t, iso = t[idx], iso[idx]
    dt = np.diff(t)
    if not (dt < 0).any():
        return idx
    # how far back the clock goes: a few samples swapped is repairable, a clock that restarts or
    # overlaps itself (two recordings run together) is not. A stray sample (``iso``) does not set
    # the running maximum that the others are compared with.
    with np.errstate(over="ignore", invalid="ignore"):  # garbage times near the float limit
        behind = np.maximum.accumulate(np.where(iso, -np.inf, t))[:-1] - t[1:]
    worst = int(np.argmax(behind))
    far = int((behind > tol_s).sum())  # a stray line is sorted; a stretch of the clock is not
    if far >= lim:
        raise rep.error(
            f"{name}: expected timestamps that increase (a few samples out of order are sorted), "
            f"found the clock going back up to {behind[worst]:.3f} s ({far} samples, the worst at "
            f"t={t[worst + 1]:.3f} s): a restarted or overlapping clock"
        )
    nout = int(((behind > 0) | (iso[:-1] & (dt < 0))).sum())
    rep.warn(f"{name}: {nout} sample{'s' * (nout != 1)} out of time order, sorted")
    order = np.argsort(t, kind="stable")
    return order if idx is None else idx[order]
