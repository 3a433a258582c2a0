"""The sampling rules every stream obeys: its rate, and how large a uniform grid built from it may be.

:func:`robust_rate_hz` (the rate of a stream's timestamps, jitter and a few gaps averaged out) and
:func:`check_grid` (a uniform grid's size checked before it is allocated) serve the data model
(:mod:`pdr.sensor_stream`, :mod:`pdr.trace`) and the filters of the IMU streams above it
(:mod:`pdr.motion.filters`: resampling, the zero-phase Butterworth filter, gravity, running and
block means; they lived here until this release).
"""

from __future__ import annotations

import numpy as np

from pdr.errors import TraceError

__all__ = ["MAX_GRID_SAMPLES", "MAX_GRID_GROWTH", "MIN_INTERVAL_S", "robust_rate_hz", "check_grid"]

#: Largest uniform grid built, samples (50 M: 1.2 GB for three float64 columns).
MAX_GRID_SAMPLES = 50_000_000
#: Largest ratio of grid samples to the samples it is built from.
MAX_GRID_GROWTH = 10.0
#: Intervals shorter than this (s) are bursts or duplicates, not the sample rate (10 kHz).
MIN_INTERVAL_S = 1e-4


def robust_rate_hz(t_s: np.ndarray) -> float:
    """Sample rate from timestamps: 1 / the median of the intervals of at least :data:`MIN_INTERVAL_S`.

    The median ignores jitter and a few gaps; the floor ignores bursts of
    near-duplicate times (70 % of samples 1 µs apart do not make a 1 MHz stream).
    When no interval reaches the floor, the sample count over the span.

    Parameters
    ----------
    t_s : (N,) float, s, non-decreasing.

    Returns
    -------
    float
        Rate in Hz, ``nan`` when fewer than two distinct times exist.

    Examples
    --------
    >>> t = np.r_[0:1:0.02, 5:6:0.02]
    >>> round(robust_rate_hz(t), 6)
    50.0
    >>> t = np.arange(0, 10, 0.02)
    >>> t = np.sort(np.r_[t, t + 1e-6, t + 2e-6, t + 3e-6])  # 75 % of intervals 1 µs
    >>> round(robust_rate_hz(t), 1)
    50.0
    """
    t = np.asarray(t_s, dtype=np.float64)
    if t.size < 2:
        return float("nan")
    dt = np.diff(t)
    dt = dt[np.isfinite(dt) & (dt > 0)]
    if dt.size == 0:
        return float("nan")
    big = dt[dt >= MIN_INTERVAL_S]
    if big.size:
        return float(1.0 / np.median(big))
    span = float(t[-1] - t[0])
    return float((t.size - 1) / span) if span > 0 else float("nan")


def check_grid(name: str, span_s: float, rate_hz: float, n_from: int) -> int:
    """Size of a uniform grid over ``span_s`` at ``rate_hz``, checked before it is allocated.

    Parameters
    ----------
    name : str, what the grid is for (the stream), for the message.
    span_s : float, s, the time the grid covers.
    rate_hz : float, Hz.
    n_from : int, samples the grid is built from.

    Returns
    -------
    int, the number of grid samples.

    Raises
    ------
    TraceError
        The span or rate is not finite and positive, or the grid would exceed
        :data:`MAX_GRID_SAMPLES` or :data:`MAX_GRID_GROWTH` × ``n_from`` samples
        (a stray timestamp, a gap, a burst of near-duplicate times).
    """
    if not (np.isfinite(span_s) and span_s >= 0):
        raise TraceError(f"{name}: expected a finite time span, found {span_s!r} s")
    if not (np.isfinite(rate_hz) and rate_hz > 0):
        raise TraceError(f"{name}: expected a finite positive sample rate, found {rate_hz!r} Hz")
    size = span_s * rate_hz
    limit = min(float(MAX_GRID_SAMPLES), MAX_GRID_GROWTH * max(n_from, 1))
    if size + 1 > limit:
        raise TraceError(
            f"{name}: a uniform grid over {span_s:.6g} s at {rate_hz:.6g} Hz would hold {size:.4g} samples, "
            f"expected at most {limit:.4g} (50 M, or {MAX_GRID_GROWTH:g}× the {n_from} samples it is built from): "
            "a stray timestamp, a long gap or a burst of near-duplicate times"
        )
    return int(np.floor(size + 1e-9)) + 1
