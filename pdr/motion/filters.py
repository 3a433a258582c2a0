"""The IMU streams' filters: uniform resampling, the zero-phase Butterworth filter, gravity, running and block means.

The motion stage's tools, written once: :func:`uniform_resample` puts a stream on a uniform time
base, :func:`zero_phase_filter` is a zero-phase Butterworth filter (low-, high- or band-pass),
:func:`gravity_lowpass` the one low-pass gravity estimate (each caller choosing its cut-off: the
pipeline's ``gravity_cutoff_hz``, the step detector's 0.3 Hz, the calibration's 1 Hz),
:func:`centered_mean` and :func:`block_mean` the running and the block means of the analyses at a
few hertz. The stages above the motion stage (calibration, heading) import them from here; the
sampling rules every stream obeys (:func:`pdr.signal.robust_rate_hz`, :func:`pdr.signal.check_grid`)
stay below, with the data model.

numpy only: importing ``scipy.signal`` costs 1.5–3 s at start-up, more than
``pdr track`` takes for an hour of data, so nothing here imports it (the tests
compare against it).

Conventions (DESIGN.md, :mod:`pdr.frames`): Android device frame (x right of
the screen, y top of the screen, z out of the screen); the accelerometer
measures *specific force*, which at rest points up: lying flat, screen up,
about (0, 0, +9.81) m/s². The "gravity" returned by :func:`gravity_lowpass`
is that at-rest specific force (pointing up, the sign of Android's
``TYPE_GRAVITY``), so it can be passed wherever :mod:`pdr.frames` expects
``acc_mps2``.
"""

from __future__ import annotations

import numpy as np

from pdr.errors import TraceError
from pdr.signal import check_grid, robust_rate_hz

__all__ = ["uniform_resample", "zero_phase_filter", "gravity_lowpass", "centered_mean", "block_mean"]


def uniform_resample(
    t_s: np.ndarray, values: np.ndarray, rate_hz: float | None = None, *, name: str = "resample"
) -> tuple[np.ndarray, np.ndarray]:
    """Samples on a uniform time base by linear interpolation.

    The grid's size is checked before it is allocated (:func:`check_grid`).

    Parameters
    ----------
    t_s : (N,) float, s, increasing.
    values : (N,) or (N, k) float.
    rate_hz : float, optional
        Default: :func:`robust_rate_hz` of ``t_s``.
    name : str
        The stream, for error messages.

    Returns
    -------
    t_u : (M,) float, s
    v_u : (M,) or (M, k)

    Raises
    ------
    TraceError
        Fewer than two samples, or the grid would be too large (:func:`check_grid`).
    """
    t = np.asarray(t_s, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    if t.ndim != 1 or t.size < 2:
        raise TraceError(f"{name}: expected at least 2 samples to resample, found {t.size}")
    if rate_hz is None:
        rate_hz = robust_rate_hz(t)
    n = check_grid(name, float(t[-1] - t[0]), float(rate_hz), int(t.size))
    dt = np.diff(t)
    if dt.size and np.all(np.abs(dt - 1.0 / rate_hz) < 1e-3 / rate_hz) and n == t.size:
        return t, v
    tu = t[0] + np.arange(n) / rate_hz
    if v.ndim == 1:
        return tu, np.interp(tu, t, v)
    return tu, np.column_stack([np.interp(tu, t, v[:, j]) for j in range(v.shape[1])])


def zero_phase_filter(
    x: np.ndarray,
    fs_hz: float,
    low_hz: float | None = None,
    high_hz: float | None = None,
    order: int = 2,
    axis: int = 0,
) -> np.ndarray:
    """Zero-phase Butterworth filter along ``axis`` (what ``sosfiltfilt`` of a Butterworth does), by FFT.

    The gain is the squared magnitude of the bilinear-transformed Butterworth
    filter of ``order``, ``|H(f)|² = 1 / (1 + (tan(πf/fs) / tan(πf_c/fs))^(2·order))``
    for a low-pass at ``high_hz`` (high-pass at ``low_hz``: the ratio inverted;
    both: band-pass as the product), applied forward-backward-equivalently with
    zero phase. The ends are padded by odd reflection (like ``sosfiltfilt``,
    about the mean of the first / last quarter period of the lowest corner, so
    one noisy end sample does not pull the output) so the circular FFT does not wrap. numpy only: ``pdr track`` does not pay for
    importing ``scipy.signal``.

    Parameters
    ----------
    x : (N,) or (N, k) float.
    fs_hz : float, sample rate.
    low_hz, high_hz : float or None, corner frequencies (Hz); None = that side open.
    order : int
    axis : int

    Returns
    -------
    ndarray, the shape of ``x``.

    Examples
    --------
    >>> t = np.arange(0, 10, 0.01)
    >>> y = zero_phase_filter(np.sin(2 * np.pi * 0.2 * t) + np.sin(2 * np.pi * 20 * t), 100.0, high_hz=2.0)
    >>> bool(np.abs(y - np.sin(2 * np.pi * 0.2 * t))[100:-100].max() < 0.01)
    True
    """
    a = np.moveaxis(np.asarray(x, dtype=np.float64), axis, 0)
    n = a.shape[0]
    if n < 3:
        return np.moveaxis(a.copy(), 0, axis)
    f_min = min(v for v in (low_hz, high_hz) if v is not None) if (low_hz or high_hz) else 1.0
    pad = int(min(n - 1, max(3 * fs_hz / f_min, 16)))
    # odd reflection about the mean of the first / last quarter period of the lowest corner
    k = int(min(n, max(1, 0.25 * fs_hz / f_min)))
    front = 2 * a[:k].mean(axis=0) - a[pad:0:-1]
    back = 2 * a[-k:].mean(axis=0) - a[-2 : -pad - 2 : -1]
    ext = np.concatenate([front, a, back], axis=0)
    m = ext.shape[0]
    nfft = _fast_len(m)
    f = np.fft.rfftfreq(nfft, 1.0 / fs_hz)
    w = np.tan(np.pi * np.minimum(f, 0.4999 * fs_hz) / fs_hz)
    gain = np.ones_like(f)
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        if high_hz is not None:
            gain /= 1.0 + _power(w / np.tan(np.pi * high_hz / fs_hz), 2 * order)
        if low_hz is not None:
            r = np.tan(np.pi * low_hz / fs_hz) / w  # inf at 0 Hz: no gain there
            gain /= 1.0 + _power(r, 2 * order)
    if ext.ndim == 1:
        spec = np.fft.rfft(ext, n=nfft)
        spec *= gain
        y = np.fft.irfft(spec, n=nfft)[pad : pad + n]
    else:
        # each column transformed as a contiguous row (the same numbers, a good deal faster than along axis 0)
        lines = np.ascontiguousarray(ext.reshape(m, -1).T)
        spec = np.fft.rfft(lines, n=nfft, axis=-1)
        spec *= gain
        y = np.ascontiguousarray(np.fft.irfft(spec, n=nfft, axis=-1)[:, pad : pad + n].T).reshape((n,) + ext.shape[1:])
    return np.moveaxis(y, 0, axis)


def _power(x: np.ndarray, k: int) -> np.ndarray:
    """``x ** k`` for a whole ``k >= 1`` by repeated squaring (a few multiplications, not ``pow`` per element)."""
    out = None
    sq = x
    while k:
        if k & 1:
            out = sq.copy() if out is None else out * sq
        k >>= 1
        if k:
            sq = sq * sq
    return out


def _fast_len(n: int) -> int:
    """Smallest 2^a 3^b 5^c >= n (a length numpy's pocketfft transforms fast)."""
    best = 1 << int(np.ceil(np.log2(max(n, 1))))
    p5 = 1
    while p5 < best:
        p35 = p5
        while p35 < best:
            q = p35 * (1 << max(0, int(np.ceil(np.log2(n / p35)))))
            best = min(best, q)
            p35 *= 3
        p5 *= 5
    return best


def gravity_lowpass(acc_mps2: np.ndarray, rate_hz: float, cutoff_hz: float) -> np.ndarray:
    """Gravity (at-rest specific force, pointing up) by low-pass filtering the accelerometer.

    A zero-phase second-order Butterworth low-pass at ``cutoff_hz``
    (:func:`zero_phase_filter`), for offline traces: the walking bounce at the
    step frequency (about 2 Hz) and above is removed, slow tilts are kept.

    Parameters
    ----------
    acc_mps2 : (N, 3) float
        Specific force, m/s², device frame, on a uniform time base.
    rate_hz : float
        Sample rate, Hz.
    cutoff_hz : float
        Cut-off frequency, Hz, below Nyquist (the pipeline uses its
        ``gravity_cutoff_hz``, 0.5 by default; the step detector 0.3; the
        calibration 1).

    Returns
    -------
    (N, 3) float
        Gravity as specific force, m/s², device frame.

    Raises
    ------
    TraceError
        Wrong shape, non-positive rate, or a cut-off at or above Nyquist.

    Examples
    --------
    >>> t = np.arange(0, 20, 0.01)
    >>> bounce = 2.0 * np.sin(2 * np.pi * 2.0 * t)
    >>> g = gravity_lowpass(np.c_[0 * t, 0 * t, 9.81 + bounce], 100.0, 0.5)
    >>> bool(np.abs(g[200:-200, 2] - 9.81).max() < 0.01)
    True
    """
    a = np.asarray(acc_mps2, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 3:
        raise TraceError(f"acc_mps2: expected an (N, 3) array, found shape {a.shape}")
    if not (np.isfinite(rate_hz) and rate_hz > 0):
        raise TraceError(f"rate_hz: expected a positive sample rate, found {rate_hz}")
    if not (0 < cutoff_hz < rate_hz / 2):
        raise TraceError(f"cutoff_hz: expected 0 < cutoff < {rate_hz / 2:g} Hz (Nyquist), found {cutoff_hz}")
    return zero_phase_filter(a, rate_hz, high_hz=cutoff_hz)


def centered_mean(x: np.ndarray, n: int) -> np.ndarray:
    """Running mean over ``n`` samples centred on each sample (shorter at the ends), along axis 0.

    Cumulative sums, O(N) for any ``n``; ``x`` (N,) or (N, k).

    >>> centered_mean(np.array([0.0, 0.0, 3.0, 0.0, 0.0]), 3).tolist()
    [0.0, 1.0, 1.0, 1.0, 0.0]
    """
    x = np.asarray(x, dtype=np.float64)
    n = max(int(n), 1)
    m = x.shape[0]
    c = np.concatenate([np.zeros((1,) + x.shape[1:]), np.cumsum(x, axis=0)])
    h = n // 2
    out = np.empty_like(x)
    # the full windows [i - h, i - h + n) by one slice difference, the shorter ones at the ends by index
    i_full = np.arange(h, m - n + h + 1)
    if i_full.size:
        out[h : m - n + h + 1] = (c[n:] - c[:-n]) / n
    ends = np.r_[np.arange(min(h, m)), np.arange(max(m - n + h + 1, h), m)]
    if ends.size:
        lo = np.clip(ends - h, 0, m)
        hi = np.clip(ends + n - h, 0, m)
        d = np.maximum(hi - lo, 1)
        out[ends] = (c[hi] - c[lo]) / (d if x.ndim == 1 else d[:, None])
    return out


def block_mean(x: np.ndarray, q: int) -> np.ndarray:
    """Means of consecutive blocks of ``q`` samples along axis 0 (a trailing partial block dropped).

    A signal on a uniform clock at ``fs`` becomes one at ``fs / q`` whose sample ``k`` stands at the
    middle of its block (index ``k q + (q − 1) / 2`` of the input); the mean is the decimation's
    low-pass (zero gain at multiples of ``fs / q``). For analyses that need a few hertz (the carry,
    the walking line, the calibration motions) on a 100-Hz stream.

    Parameters
    ----------
    x : (N,) or (N, k) float.
    q : int, samples per block (>= 1; 1 returns ``x`` as float64).

    Returns
    -------
    (N // q,) or (N // q, k) float.

    >>> block_mean(np.arange(7.0), 3).tolist()
    [1.0, 4.0]
    """
    a = np.asarray(x, dtype=np.float64)
    q = int(q)
    if q < 1:
        raise ValueError(f"block_mean: expected q >= 1, found {q}")
    if q == 1:
        return a
    n = a.shape[0] // q * q
    out = a[0:n:q] + a[1:n:q]
    for j in range(2, q):  # q strided adds: much faster than a mean over the middle axis of a reshape
        out += a[j:n:q]
    out /= q
    return out
