"""Step detection from the accelerometer.

A step is a peak of the band-passed acceleration signal: the magnitude of the
specific force ``|a|`` (orientation-free, works in a hand, a trouser pocket, a
bag) or its component along gravity (``signal="vertical"``). The detector

1. puts the samples on a uniform time base at the stream's own rate (any rate
   from about 20 Hz up; tested 25–200 Hz),
2. band-passes ``|a|`` between ``band_hz`` (zero-phase second-order
   Butterworth high- and low-pass, :func:`pdr.motion.filters.zero_phase_filter`), which removes
   gravity and the hand's jitter,
3. takes peaks at least ``min_period_s`` apart with a prominence of at least
   ``min_prominence_mps2``,
4. keeps only *walking runs*: at least ``min_run`` consecutive peaks whose
   intervals lie within ``[min_period_s, max_period_s]`` and change by less
   than a factor ``max_period_ratio`` from one step to the next. Standing
   still gives no peaks; picking the phone up or putting it down gives one
   to three isolated peaks, which do not form a run,
5. drops a run's first peak when it is much weaker than the run's steps (the
   push-off of gait initiation, before the first heel strike),
6. optionally (gyroscope given) drops steps taken while turning in place:
   the yaw rate (rotation about gravity) above ``turn_in_place_radps`` while
   the step is weak (peak-to-peak below ``turn_in_place_max_p2p_mps2``).

Per-step features feed the stride models (:mod:`pdr.motion.stride`): the period, the
peak-to-peak of the band-passed signal over the step (Weinberg), the mean
absolute band-passed acceleration over the step (Kim) and the variance.

References
----------
Brajdic, A., Harle, R. (2013). Walk detection and step counting on
unconstrained smartphones. UbiComp '13 (the Oxford step counter's authors).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from pdr.errors import ConfigError, TraceError
from pdr.motion.filters import gravity_lowpass, uniform_resample, zero_phase_filter

__all__ = [
    "StepConfig",
    "StepEvents",
    "detect_steps",
    "detect_steps_uniform",
    "detect_steps_trace",
    "find_peaks",
]


@dataclass(frozen=True)
class StepConfig:
    """Options of :func:`detect_steps`.

    Attributes
    ----------
    signal : {"magnitude", "vertical"}
        Which acceleration to use: ``|a|``, or the component along the
        low-passed gravity direction.
    band_hz : (float, float)
        Band-pass corner frequencies, Hz.
    min_period_s, max_period_s : float
        Shortest and longest step interval inside a walking run, s.
    min_prominence_mps2 : float
        Smallest peak prominence of the band-passed signal, m/s².
    min_run : int
        Fewest consecutive regular steps that make a walking run.
    max_period_ratio : float
        Largest ratio between consecutive step intervals inside a run.
    turn_in_place_radps : float
        Yaw rate above which a weak step counts as a turn in place, rad/s
        (used only when a gyroscope is given; ``inf`` disables).
    turn_in_place_max_p2p_mps2 : float
        Steps stronger than this peak-to-peak are kept whatever the yaw rate.
    first_step_min_ratio : float
        The first peak of a run is dropped when its peak-to-peak is below this
        fraction of the run's median: the push-off of gait initiation, not a
        heel strike (0 disables).
    """

    signal: str = "magnitude"
    band_hz: tuple[float, float] = (0.5, 3.0)
    min_period_s: float = 0.28
    max_period_s: float = 1.6
    min_prominence_mps2: float = 1.0
    min_run: int = 4
    max_period_ratio: float = 2.2
    turn_in_place_radps: float = 2.0
    turn_in_place_max_p2p_mps2: float = 2.5
    first_step_min_ratio: float = 0.6

    def __post_init__(self) -> None:
        if self.signal not in ("magnitude", "vertical"):
            raise ConfigError(f"steps.signal: expected 'magnitude' or 'vertical', found {self.signal!r}")
        lo, hi = self.band_hz
        if not (0 < lo < hi):
            raise ConfigError(f"steps.band_hz: expected 0 < low < high, found {self.band_hz}")
        if not (0 < self.min_period_s < self.max_period_s):
            raise ConfigError(
                f"steps: expected 0 < min_period_s < max_period_s, found {self.min_period_s}, {self.max_period_s}"
            )
        if self.min_run < 1:
            raise ConfigError(f"steps.min_run: expected >= 1, found {self.min_run}")

    @classmethod
    def from_dict(cls, d: dict) -> StepConfig:
        """Build from a mapping (unknown keys raise :class:`ConfigError`)."""
        names = {f.name for f in fields(cls)}
        bad = sorted(set(d) - names)
        if bad:
            raise ConfigError(
                f"steps: unknown option(s) {', '.join(bad)}; expected some of {', '.join(sorted(names))}"
            )
        d = dict(d)
        if "band_hz" in d:
            d["band_hz"] = tuple(float(v) for v in d["band_hz"])
        return cls(**d)


@dataclass(frozen=True)
class StepEvents:
    """Detected steps and their features.

    Attributes
    ----------
    t_s : (M,) float
        Time of each step (the acceleration peak), s, on the trace's clock.
    period_s : (M,) float
        Interval from the previous step, s (the first step of a run gets the
        next interval).
    p2p_mps2 : (M,) float
        Peak-to-peak of the band-passed signal between the previous valley and
        the peak, m/s² (Weinberg's ``a_max − a_min``).
    mean_abs_mps2 : (M,) float
        Mean absolute band-passed acceleration over the step, m/s² (Kim).
    var_mps2 : (M,) float
        Variance of the band-passed acceleration over the step, (m/s²)².
    run_id : (M,) int
        Index of the walking run each step belongs to.
    rate_hz : float
        Rate of the uniform base the detector worked on.
    """

    t_s: np.ndarray
    period_s: np.ndarray
    p2p_mps2: np.ndarray
    mean_abs_mps2: np.ndarray
    var_mps2: np.ndarray
    run_id: np.ndarray
    rate_hz: float

    def __len__(self) -> int:
        return int(self.t_s.shape[0])

    @property
    def frequency_hz(self) -> np.ndarray:
        """Step frequency ``1 / period_s``, Hz."""
        return 1.0 / self.period_s

    def subset(self, mask: np.ndarray) -> StepEvents:
        """The steps where ``mask`` is true."""
        return StepEvents(
            self.t_s[mask],
            self.period_s[mask],
            self.p2p_mps2[mask],
            self.mean_abs_mps2[mask],
            self.var_mps2[mask],
            self.run_id[mask],
            self.rate_hz,
        )


def find_peaks(s: np.ndarray, distance: int = 1, prominence: float = 0.0) -> np.ndarray:
    """Indices of peaks at least ``distance`` samples apart with at least ``prominence`` (numpy only).

    The same selection as ``scipy.signal.find_peaks(s, distance=..., prominence=...)``:
    local maxima (the middle of a flat top), then the higher of two peaks closer
    than ``distance`` wins, then a peak's prominence — its height above the
    higher of the lowest points on either side before a higher peak (or the
    signal's end) — must reach ``prominence``.

    Parameters
    ----------
    s : (N,) float.
    distance : int, samples (>= 1).
    prominence : float, in the unit of ``s``.

    Returns
    -------
    (M,) int array of indices, increasing.
    """
    s = np.asarray(s, dtype=np.float64)
    if s.size < 3:
        return np.zeros(0, dtype=np.int64)
    d = np.diff(s)
    # local maxima including plateaus: rise, (flat...), fall; take the plateau's middle
    sign = np.sign(d)
    nz = np.flatnonzero(sign != 0)
    if nz.size < 2:
        return np.zeros(0, dtype=np.int64)
    sg = sign[nz]
    turn = np.flatnonzero((sg[:-1] > 0) & (sg[1:] < 0))
    left = nz[turn] + 1  # first sample of the top
    right = nz[turn + 1]  # last sample of the top
    pk = (left + right) // 2
    if pk.size == 0:
        return pk.astype(np.int64)
    keep = np.ones(pk.size, dtype=bool)
    if prominence > 0:
        # prominence of every local maximum (a removed lower neighbour still bounds the search)
        keep &= _prominences(s, pk) >= prominence
    if distance > 1 and pk.size > 1:
        keep &= _far_enough(s[pk], pk, distance)
    return pk[keep].astype(np.int64)


def _far_enough(height: np.ndarray, pk: np.ndarray, distance: int) -> np.ndarray:
    """Which maxima survive the distance rule: highest first, each removes the lower ones closer than ``distance``.

    Only chains of maxima closer than ``distance`` to a neighbour need the greedy pass (a removal
    never reaches past its chain); the rest stand.
    """
    near = np.ones(pk.size, dtype=bool)
    close = np.diff(pk) < distance
    if not close.any():
        return near
    # chains: maximal runs of maxima linked by close gaps
    brk = np.flatnonzero(np.diff(np.r_[False, close, False].astype(np.int8)))
    pl = pk.tolist()
    for c0, c1 in zip(brk[0::2].tolist(), (brk[1::2] + 1).tolist(), strict=True):  # maxima c0 .. c1-1
        order = (c0 + np.argsort(height[c0:c1], kind="stable")[::-1]).tolist()
        for i in order:
            if not near[i]:
                continue
            j = i - 1
            while j >= c0 and pl[i] - pl[j] < distance:
                near[j] = False
                j -= 1
            j = i + 1
            while j < c1 and pl[j] - pl[i] < distance:
                near[j] = False
                j += 1
    return near


def _prominences(s: np.ndarray, pk: np.ndarray) -> np.ndarray:
    """Prominence of each local maximum ``pk`` of ``s`` (scipy's definition, no window).

    A maximum's base on each side is the lowest point between it and the nearest higher maximum
    that way (or the signal's end); the prominence is its height above the higher base.
    """
    # valleys between consecutive maxima, and before the first / after the last (closed intervals)
    bounds = np.r_[0, pk, s.size - 1]
    seg_min = np.minimum(np.minimum.reduceat(s, bounds[:-1]), s[bounds[1:]])
    vals = s[pk]
    left = _base_to_higher(vals, seg_min[:-1])
    right = _base_to_higher(vals[::-1], seg_min[:0:-1])[::-1]
    return vals - np.maximum(left, right)


def _base_to_higher(vals: np.ndarray, seg_min: np.ndarray) -> np.ndarray:
    """Per maximum ``i``, the lowest ``seg_min`` from just after the previous strictly higher maximum up to ``i``.

    ``seg_min[i]``: the lowest point between maxima ``i − 1`` and ``i``. Pointer jumping, all maxima
    at once: ``p[i]`` runs back over maxima no higher than ``i`` (each jump skips what the one it lands
    on already skipped), ``lo[i]`` the lowest point over the stretch skipped.
    """
    m = vals.size
    p = np.arange(-1, m - 1)
    lo = seg_min.astype(np.float64, copy=True)
    act = np.flatnonzero(p >= 0)
    while act.size:
        pa = p[act]
        go = vals[pa] <= vals[act]
        act, pa = act[go], pa[go]
        lo[act] = np.minimum(lo[act], lo[pa])
        p[act] = p[pa]
        act = act[p[act] >= 0]
    return lo


def _runs(t: np.ndarray, cfg: StepConfig) -> np.ndarray:
    """Run id per peak (−1 for peaks outside any walking run)."""
    m = t.size
    if m == 0:
        return np.zeros(0, dtype=np.int64)
    dt = np.diff(t)
    ok = (dt >= cfg.min_period_s) & (dt <= cfg.max_period_s)
    # regularity: an interval may not differ too much from its predecessor's
    if dt.size > 1:
        r = dt[1:] / dt[:-1]
        reg = (r <= cfg.max_period_ratio) & (r >= 1.0 / cfg.max_period_ratio)
        ok[1:] &= reg | ~ok[:-1]
    # link i -> i+1 when interval i is ok; runs = connected components
    brk = np.r_[True, ~ok]
    run = np.cumsum(brk) - 1
    counts = np.bincount(run)
    good = counts[run] >= cfg.min_run
    out = np.full(m, -1, dtype=np.int64)
    if good.any():
        _, out[good] = np.unique(run[good], return_inverse=True)
    return out


def detect_steps(
    t_s: np.ndarray,
    acc_mps2: np.ndarray,
    config: StepConfig | None = None,
    gyro_radps: np.ndarray | None = None,
    up: np.ndarray | None = None,
) -> StepEvents:
    """Detect steps in an accelerometer stream.

    Parameters
    ----------
    t_s : (N,) float, s, increasing.
    acc_mps2 : (N, 3) float
        Specific force in the device frame, m/s² (any orientation).
    config : StepConfig, optional
    gyro_radps : (N, 3) float, optional
        Angular rate on the same times, rad/s (enables the turn-in-place test).
    up : (N, 3) float, optional
        Unit up in the device frame on the same times (a gyro-aided tilt,
        :func:`pdr.motion.attitude.gravity_gyro_aided`): the axis of the yaw rate in the
        turn-in-place test. Default: a 0.3-Hz low-pass of the accelerometer.

    Returns
    -------
    StepEvents

    Raises
    ------
    TraceError
        Fewer than two seconds of samples, or a rate below 15 Hz.

    Examples
    --------
    >>> t = np.arange(0, 20, 0.01)
    >>> acc = np.c_[0 * t, 0 * t, 9.81 + 2.0 * np.sin(2 * np.pi * 1.8 * t)]
    >>> abs(len(detect_steps(t, acc)) - 36) <= 1
    True
    """
    cfg = config or StepConfig()
    t, a = _checked(t_s, acc_mps2)
    tu, au = uniform_resample(t, a)
    fs = 1.0 / (tu[1] - tu[0])
    gu = uu = None
    if gyro_radps is not None:
        gu = uniform_resample(t, np.asarray(gyro_radps, dtype=np.float64), fs)[1][: tu.size]
        if up is None:
            grav = gravity_lowpass(au, fs, 0.3)
            uu = grav / np.linalg.norm(grav, axis=1, keepdims=True)
    if up is not None:
        u = np.asarray(up, dtype=np.float64)
        uu = u if tu is t else np.column_stack([np.interp(tu, t, u[:, j]) for j in range(3)])
    return detect_steps_uniform(tu, au, fs, cfg, gu, uu)


def _checked(t_s: np.ndarray, acc_mps2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Times and acceleration as float arrays, checked: shape (N, 3), at least two seconds."""
    t = np.asarray(t_s, dtype=np.float64)
    a = np.asarray(acc_mps2, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 3 or a.shape[0] != t.shape[0]:
        raise TraceError(f"steps: expected acceleration of shape ({t.shape[0]}, 3), found {a.shape}")
    if t.size < 2 or t[-1] - t[0] < 2.0:
        raise TraceError(f"steps: expected at least 2 s of accelerometer samples, found {t.size} samples")
    return t, a


def detect_steps_uniform(
    t_s: np.ndarray,
    acc_mps2: np.ndarray,
    fs_hz: float,
    config: StepConfig | None = None,
    gyro_radps: np.ndarray | None = None,
    up: np.ndarray | None = None,
) -> StepEvents:
    """:func:`detect_steps` on a uniform clock at ``fs_hz`` (the motion stage's base clock): nothing resampled.

    ``gyro_radps`` and ``up`` on the same clock: the turn-in-place test runs when both are given.

    Raises
    ------
    TraceError
        Fewer than two seconds of samples, or a rate below 15 Hz.
    """
    cfg = config or StepConfig()
    tu, au = _checked(t_s, acc_mps2)
    fs = float(fs_hz)
    if fs < 15.0:
        raise TraceError(f"steps: expected an accelerometer rate of at least 15 Hz, found {fs:.1f} Hz")
    hi = min(cfg.band_hz[1], 0.45 * fs)
    if cfg.signal == "magnitude":
        raw = np.sqrt(np.einsum("ij,ij->i", au, au))
    else:
        g = gravity_lowpass(au, fs, 0.3)
        g /= np.linalg.norm(g, axis=1, keepdims=True)
        raw = np.einsum("ij,ij->i", au, g)
    s = zero_phase_filter(raw - raw.mean(), fs, cfg.band_hz[0], hi)
    peaks = find_peaks(s, max(1, int(cfg.min_period_s * fs)), cfg.min_prominence_mps2)
    tp = tu[peaks]
    run = _runs(tp, cfg)
    keep = run >= 0
    peaks, tp, run = peaks[keep], tp[keep], run[keep]
    m = peaks.size
    # step span: from the previous peak (or one period before the first of a run) to this peak
    period = np.empty(m)
    if m:
        period[1:] = np.diff(tp)
        first = np.r_[True, run[1:] != run[:-1]]
        nxt = np.r_[period[1:], np.nan]
        period[first] = nxt[first]
        # a one-step run cannot happen (min_run >= 1 with intervals); guard anyway
        period[~np.isfinite(period)] = (
            np.median(period[np.isfinite(period)]) if np.isfinite(period).any() else 0.5
        )
    start = np.maximum(peaks - np.round(period * fs).astype(np.int64), 0)
    # per-span statistics by cumulative sums (vectorised)
    c1 = np.r_[0.0, np.cumsum(np.abs(s))]
    c2 = np.r_[0.0, np.cumsum(s * s)]
    c0 = np.r_[0.0, np.cumsum(s)]
    n = np.maximum(peaks + 1 - start, 1)
    mean_abs = (c1[peaks + 1] - c1[start]) / n
    mean = (c0[peaks + 1] - c0[start]) / n
    var = np.maximum((c2[peaks + 1] - c2[start]) / n - mean * mean, 0.0)
    # the lowest point of each span [start, peak]: minimum.reduceat over the pairs (start_i, peak_i + 1)
    # (a pair's reduction is its own slice whatever the order of the pairs; one sample of room at the end)
    valley = (
        np.minimum.reduceat(np.r_[s, np.inf], np.column_stack([start, peaks + 1]).ravel())[0::2] if m else np.zeros(0)
    )
    p2p = s[peaks] - valley
    ev = StepEvents(tp, period, p2p, mean_abs, var, run, float(fs))
    drop = np.zeros(m, dtype=bool)
    if m and cfg.first_step_min_ratio > 0:
        first = np.r_[True, run[1:] != run[:-1]]
        med = np.array([np.median(p2p[run == r]) for r in run[first]])
        drop[np.flatnonzero(first)] = p2p[first] < cfg.first_step_min_ratio * med
    if gyro_radps is not None and up is not None and np.isfinite(cfg.turn_in_place_radps) and m:
        gu = np.asarray(gyro_radps, dtype=np.float64)[:, :3]
        grav = np.asarray(up, dtype=np.float64)
        yaw = np.abs(np.einsum("ij,ij->i", gu, grav[: gu.shape[0]]))
        cy = np.r_[0.0, np.cumsum(yaw)]
        pk = np.minimum(peaks, gu.shape[0] - 1)
        st = np.minimum(start, pk)
        yaw_mean = (cy[pk + 1] - cy[st]) / np.maximum(pk + 1 - st, 1)
        turning = (yaw_mean > cfg.turn_in_place_radps) & (p2p < cfg.turn_in_place_max_p2p_mps2)
        drop |= turning
    return ev.subset(~drop) if drop.any() else ev


def detect_steps_trace(trace, config: StepConfig | None = None, use_gyro: bool = True) -> StepEvents:
    """:func:`detect_steps` on a :class:`~pdr.trace.Trace` (its accelerometer, and gyroscope if present).

    Raises
    ------
    TraceError
        The trace has no accelerometer stream.
    """
    from pdr.trace import ACC, GYRO

    acc = trace[ACC]
    gyro = None
    if use_gyro and trace.has(GYRO):
        gyro = trace[GYRO].interp(acc.t_s)
    try:
        return detect_steps(acc.t_s, acc.values, config, gyro)
    except TraceError as e:
        raise TraceError(f"{trace.metadata.path or 'trace'}: {e}") from None
