"""Attitude from the accelerometer (and gyroscope): gravity, pitch, roll.

Conventions (DESIGN.md, :mod:`pdr.frames`): Android device frame (x right of
the screen, y top of the screen, z out of the screen); the accelerometer
measures *specific force*, which at rest points up: lying flat, screen up,
about (0, 0, +9.81) m/s². The "gravity" returned here is that at-rest
specific force (pointing up, the sign of Android's ``TYPE_GRAVITY``), so it
can be passed wherever :mod:`pdr.frames` expects ``acc_mps2``.

Pitch and roll follow :func:`pdr.frames.pitch_roll_rad`: pitch = ``asin(g_y / |g|)``
(positive when the top edge is raised; Android ``getOrientation`` reports the
opposite sign), roll = ``atan2(-g_x, g_z)`` (positive when the right edge is
lowered, as ``getOrientation``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pdr.errors import ConfigError, TraceError
from pdr.frames import pitch_roll_rad

__all__ = [
    "G0_MPS2",
    "GyroBias",
    "GyroBiasConfig",
    "gyro_bias_replay",
    "TiltConfig",
    "TiltFilter",
    "gravity_gyro_aided",
    "tilt_replay",
    "gyro_heading_rate",
    "heading_sweep_rad",
    "pitch_roll_deg",
    "pitch_roll_rad",
]


def _check_acc(acc_mps2: np.ndarray, name: str = "acc_mps2") -> np.ndarray:
    a = np.asarray(acc_mps2, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 3:
        raise TraceError(f"{name}: expected an (N, 3) array, found shape {a.shape}")
    return a


def pitch_roll_deg(acc_mps2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pitch and roll in degrees (:func:`pdr.frames.pitch_roll_rad` conventions).

    Top edge raised 30°, right edge lowered 20°:

    >>> p, r = pitch_roll_deg(np.array([[-2.9058, 4.905, 7.9830]]))
    >>> round(float(p[0]), 1), round(float(r[0]), 1)
    (30.0, 20.0)
    """
    p, r = pitch_roll_rad(acc_mps2)
    return np.degrees(p), np.degrees(r)


def gyro_heading_rate(gyro_radps: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Heading rate (clockwise positive, rad/s): the body rate about the up axis.

    ``dψ/dt = −ω · û``: a counter-clockwise turn about up (seen from above)
    lowers the azimuth.

    Parameters
    ----------
    gyro_radps : (N, 3) rad/s, device frame.
    up : (N, 3) the up direction in the device frame: unit vectors or the
        up-pointing specific force (low-passed accelerometer, m/s²);
        normalised here.

    Returns
    -------
    (N,) float, rad/s (NaN where ``up`` is zero).

    >>> float(gyro_heading_rate(np.array([[0.0, 0.0, 0.5]]), np.array([[0.0, 0.0, 9.81]]))[0])
    -0.5
    """
    u = np.asarray(up, dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    return -np.einsum("ij,ij->i", np.asarray(gyro_radps, dtype=np.float64), u)


def heading_sweep_rad(gyro_radps: np.ndarray, gravity_mps2: np.ndarray, t_s: np.ndarray) -> np.ndarray:
    """Heading change (radians, clockwise positive, 0 at the start) from the gyroscope alone.

    The body rate about the vertical (:func:`gyro_heading_rate`, ``−ω · ĝ``
    with ĝ the up-pointing gravity unit vector), integrated over time
    (trapezoids; non-finite rates count as 0). Independent of the
    magnetometer, so it measures how much of the circle a recording turned
    through without trusting any magnetic fit (drift: the gyro bias, typically
    well under 1°/min for a phone's calibrated gyroscope).

    Parameters
    ----------
    gyro_radps : (N, 3) rad/s, device frame.
    gravity_mps2 : (N, 3) up-pointing specific force (low-passed).
    t_s : (N,) s.

    Returns
    -------
    (N,) float, rad.
    """
    w = _check_acc(gyro_radps, "gyro_radps")
    g = _check_acc(gravity_mps2, "gravity_mps2")
    t = np.asarray(t_s, dtype=np.float64)
    if w.shape != g.shape or t.shape != (w.shape[0],):
        raise TraceError(f"heading sweep: expected gyro, gravity (N, 3) and t (N,), found {w.shape}, {g.shape}, {t.shape}")
    rate = gyro_heading_rate(w, g)
    rate = np.where(np.isfinite(rate), rate, 0.0)
    if t.size < 2:
        return np.zeros(t.size)
    return np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(t))])


G0_MPS2 = 9.80665  # standard gravity, m/s²
MIN_START_ACC_MPS2 = 2.0  # the tilt starts from the first accelerometer sample stronger than this


@dataclass(frozen=True)
class TiltConfig:
    """Options of :class:`TiltFilter`.

    Attributes
    ----------
    tau_s : float
        Time constant of the accelerometer's pull on the gravity estimate when it is fully
        trusted, s.
    acc_band_mps2 : float
        Scale of the down-weighting by ``| |a| − g |``, m/s² (a sample 1 band off counts half).
    rate_scale_radps : float
        Scale of the down-weighting by the body rate ``|ω|``, rad/s (a phone waved at 5 rad/s
        feels centripetal accelerations of several m/s²).
    max_gyro_dt_s : float
        Longest gyroscope interval integrated, s (a longer gap is integrated over this long).
    """

    tau_s: float = 1.0
    acc_band_mps2: float = 1.0
    rate_scale_radps: float = 1.0
    max_gyro_dt_s: float = 0.2

    def __post_init__(self) -> None:
        for name in ("tau_s", "acc_band_mps2", "rate_scale_radps", "max_gyro_dt_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f"tilt.{name}: expected a finite number > 0, found {v!r}")


class TiltFilter:
    """Causal gravity (tilt) from the accelerometer and the gyroscope, one sample at a time.

    The state ``g`` is the at-rest specific force in the device frame (pointing up, m/s²).
    Gravity is fixed in the world, so in the device frame it turns against the body rate:
    a gyroscope sample ``ω`` over ``Δt`` turns it exactly (Rodrigues)::

        g ← R(−ω Δt) g                                           (predict)

    and an accelerometer sample ``a`` pulls it toward the measured specific force::

        g ← g + β (a − g),   β = (1 − e^(−Δt_a/τ)) / (1 + ((|a| − g₀)/σ_a)²) / (1 + (|ω|/ω₀)²)

    with ``Δt_a`` the accelerometer interval, ``ω`` the latest body rate. The weight depends on the
    samples only (never on the state), so the whole recursion is affine in ``g`` and
    :func:`tilt_replay` computes it for a whole recording with prefix scans, giving the same
    numbers. Through a figure-eight at 5 rad/s the accelerometer counts ~1/26 and the gyroscope
    carries the tilt; a 0.5 Hz low-pass of the accelerometer collapses there instead.

    Attributes
    ----------
    g : (3,) tuple of float or None
        Current gravity estimate, m/s² (None before the first accelerometer sample).
    """

    __slots__ = ("tau_s", "band", "rate2", "max_dt", "gx", "gy", "gz", "ready", "t_acc", "t_gyro", "w2", "turn",
                 "acc_dev")

    def __init__(self, config: TiltConfig | None = None) -> None:
        cfg = config or TiltConfig()
        self.tau_s, self.band, self.max_dt = cfg.tau_s, cfg.acc_band_mps2, cfg.max_gyro_dt_s
        self.rate2 = cfg.rate_scale_radps**2
        self.reset()

    def reset(self) -> None:
        """Forget the state."""
        self.gx = self.gy = self.gz = 0.0
        self.ready = False
        self.t_acc = self.t_gyro = None
        self.w2 = 0.0
        self.turn = None  # (cos θ, sin θ, kx, ky, kz) of the last gyroscope sample's turn, or None
        self.acc_dev = math.inf  # | |a| − g | of the last accelerometer sample, m/s²

    @property
    def g(self) -> tuple[float, float, float] | None:
        """Gravity estimate (at-rest specific force), m/s², device frame."""
        return (self.gx, self.gy, self.gz) if self.ready else None

    def correct(self, t_s: float, ax: float, ay: float, az: float) -> None:
        """Accelerometer sample (specific force, m/s²) at ``t_s``."""
        norm = math.sqrt(ax * ax + ay * ay + az * az)
        dev = norm - G0_MPS2
        self.acc_dev = dev if dev >= 0.0 else -dev
        if not self.ready:
            if norm > MIN_START_ACC_MPS2:  # a zero (or glitched) first sample does not start the tilt
                self.gx, self.gy, self.gz = ax, ay, az
                self.ready, self.t_acc = True, t_s
            return
        dt = t_s - self.t_acc
        dt = 0.0 if dt < 0.0 else (1.0 if dt > 1.0 else dt)
        self.t_acc = t_s
        da = dev / self.band
        beta = -math.expm1(-dt / self.tau_s) / ((1.0 + da * da) * (1.0 + self.w2 / self.rate2))
        self.gx += beta * (ax - self.gx)
        self.gy += beta * (ay - self.gy)
        self.gz += beta * (az - self.gz)

    def predict(self, t_s: float, wx: float, wy: float, wz: float) -> float:
        """Gyroscope sample (rad/s) at ``t_s``: turn ``g``; returns the interval integrated, s."""
        if self.t_gyro is None:
            dt = 0.0
        else:
            dt = t_s - self.t_gyro
            dt = 0.0 if dt < 0.0 else (self.max_dt if dt > self.max_dt else dt)
        self.t_gyro = t_s
        w2 = wx * wx + wy * wy + wz * wz
        self.w2 = w2
        if not self.ready or dt == 0.0 or w2 == 0.0:
            self.turn = None
            return dt
        wn = math.sqrt(w2)
        th = wn * dt
        kx, ky, kz = wx / wn, wy / wn, wz / wn
        c, s = math.cos(th), math.sin(th)
        self.turn = (c, s, kx, ky, kz)
        gx, gy, gz = self.gx, self.gy, self.gz
        kg = (kx * gx + ky * gy + kz * gz) * (1.0 - c)
        # R(−θ k) g = g cosθ − (k × g) sinθ + k (k·g)(1 − cosθ)
        self.gx = gx * c - (ky * gz - kz * gy) * s + kx * kg
        self.gy = gy * c - (kz * gx - kx * gz) * s + ky * kg
        self.gz = gz * c - (kx * gy - ky * gx) * s + kz * kg
        return dt


def tilt_replay(
    kind: np.ndarray, t_s: np.ndarray, xyz: np.ndarray, config: TiltConfig | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:class:`TiltFilter` over a time-ordered event sequence, vectorized (same numbers to ~1e-12).

    Parameters
    ----------
    kind : (E,) int
        0 accelerometer (``xyz`` m/s²), 1 gyroscope (``xyz`` rad/s), anything else: no effect.
    t_s : (E,) float, s, non-decreasing.
    xyz : (E, 3) float.
    config : TiltConfig, optional

    Returns
    -------
    g : (E, 3) float
        Gravity estimate after each event, m/s² (0 before the first accelerometer sample).
    ready : (E,) bool
        An accelerometer sample has been seen.
    gyro_dt_s : (E,) float
        For gyroscope events, the interval integrated (as :meth:`TiltFilter.predict` returns).
    """
    cfg = config or TiltConfig()
    kind = np.asarray(kind)
    t = np.asarray(t_s, dtype=np.float64)
    v = np.asarray(xyz, dtype=np.float64)
    e = kind.shape[0]
    is_acc, is_gyr = kind == 0, kind == 1
    # the first accelerometer sample stronger than MIN_START_ACC_MPS2 starts the tilt; weaker ones
    # before it are left out, as TiltFilter.correct leaves them
    strong = is_acc & (np.einsum("ij,ij->i", v, v) > MIN_START_ACC_MPS2**2)
    started = np.cumsum(strong) > 0
    is_acc = is_acc & started
    ready = started
    # gyroscope intervals and the latest |ω|² seen before each event
    gi = np.flatnonzero(is_gyr)
    gdt = np.zeros(e)
    if gi.size:
        d = np.diff(t[gi], prepend=t[gi[0]])
        gdt[gi] = np.minimum(np.maximum(d, 0.0), cfg.max_gyro_dt_s)
    w2 = np.where(is_gyr, np.einsum("ij,ij->i", v, v), 0.0)
    last_g = np.maximum.accumulate(np.where(is_gyr, np.arange(e), -1))
    w2_prev = np.where(last_g >= 0, w2[np.maximum(last_g, 0)], 0.0)
    # The recursion is g ← s R g + c with s R = (1 − β) I at an accelerometer event and a rotation
    # at a gyroscope event. Scalars commute with rotations, so with Q_k = R_k ⋯ R_1 (the product of
    # the gyroscope turns so far) and g = Q h:  h ← (1 − β) h + β Qᵀ a  (a scalar recursion), and
    # both are prefix scans: the rotations' products and the scalar-gain sums.
    ai = np.flatnonzero(is_acc)
    g = np.zeros((e, 3))
    if ai.size == 0:
        return g, ready, gdt
    first = ai[0]
    gi_r = gi[(gi > first) & (gdt[gi] > 0) & (w2[gi] > 0)]
    rot = np.broadcast_to(np.eye(3), (gi_r.size, 3, 3)).copy()
    if gi_r.size:
        wv = np.take(v, gi_r, axis=0)
        wn = np.sqrt(w2[gi_r])
        th = wn * gdt[gi_r]
        k = wv / wn[:, None]
        c, sn = np.cos(th), np.sin(th)
        # R(−θ k) = cosθ I − sinθ [k]× + (1 − cosθ) k kᵀ
        rot = k[:, :, None] * k[:, None, :] * (1.0 - c)[:, None, None]
        rot[:, 0, 0] += c
        rot[:, 1, 1] += c
        rot[:, 2, 2] += c
        rot[:, 0, 1] += sn * k[:, 2]
        rot[:, 0, 2] -= sn * k[:, 1]
        rot[:, 1, 2] += sn * k[:, 0]
        rot[:, 1, 0] -= sn * k[:, 2]
        rot[:, 2, 0] += sn * k[:, 1]
        rot[:, 2, 1] -= sn * k[:, 0]
    # Q after each turning gyroscope event, row-major, behind an identity row for "none yet"
    q9 = np.vstack([np.eye(3).reshape(1, 9), _rotation_prefix(rot).reshape(-1, 9)])
    # Q in force at every event: that of the last turning gyroscope event before or at it (+1: row)
    mark = np.zeros(e, dtype=np.int64)
    mark[gi_r] = np.arange(1, gi_r.size + 1)
    last_r = np.maximum.accumulate(mark)
    da_t = np.diff(t[ai], prepend=t[ai[0]])
    dt_a = np.minimum(np.maximum(da_t, 0.0), 1.0)
    va = np.take(v, ai, axis=0)
    na = np.sqrt(np.einsum("ij,ij->i", va, va))
    da = (na - G0_MPS2) / cfg.acc_band_mps2
    beta = -np.expm1(-dt_a / cfg.tau_s) / ((1.0 + da * da) * (1.0 + w2_prev[ai] / cfg.rate_scale_radps**2))
    beta[0] = 1.0  # the first sample initialises g = a
    qs = np.take(q9, last_r[ai], axis=0)
    ax_, ay_, az_ = va[:, 0], va[:, 1], va[:, 2]
    qt_a = np.empty_like(va)
    qt_a[:, 0] = qs[:, 0] * ax_ + qs[:, 3] * ay_ + qs[:, 6] * az_  # Qᵀ a
    qt_a[:, 1] = qs[:, 1] * ax_ + qs[:, 4] * ay_ + qs[:, 7] * az_
    qt_a[:, 2] = qs[:, 2] * ax_ + qs[:, 5] * ay_ + qs[:, 8] * az_
    h = _linear_scan(1.0 - beta, beta[:, None] * qt_a)  # h after each accelerometer event
    mark = np.full(e, -1)
    mark[ai] = np.arange(ai.size)
    last_a = np.maximum.accumulate(mark)
    # g changes only at accelerometer and gyroscope events; other events keep the one before
    ag = np.flatnonzero((is_acc | is_gyr) & ready)
    hv = np.take(h, last_a[ag], axis=0)
    qs = np.take(q9, last_r[ag], axis=0)
    hx, hy, hz = hv[:, 0], hv[:, 1], hv[:, 2]
    g_ag = np.empty_like(hv)
    g_ag[:, 0] = qs[:, 0] * hx + qs[:, 1] * hy + qs[:, 2] * hz  # g = Q h
    g_ag[:, 1] = qs[:, 3] * hx + qs[:, 4] * hy + qs[:, 5] * hz
    g_ag[:, 2] = qs[:, 6] * hx + qs[:, 7] * hy + qs[:, 8] * hz
    mark = np.full(e, -1)
    mark[ag] = np.arange(ag.size)
    last_ag = np.maximum.accumulate(mark)
    g = np.take(g_ag, np.maximum(last_ag, 0), axis=0)
    g[~ready] = 0.0
    return g, ready, gdt


def _rotation_prefix(r: np.ndarray) -> np.ndarray:
    """Products ``Q_k = R_k R_{k−1} ⋯ R_0`` of (N, 3, 3) matrices (later on the left).

    By pairwise doubling: work-efficient, about 2N products in 2 log₂ N numpy calls.
    """
    n = r.shape[0]
    if n <= 1:
        return r.copy()
    pair = r[1:n - n % 2:2] @ r[0:n - n % 2:2]  # R_{2i+1} R_{2i}
    sub = _rotation_prefix(pair)  # Q_{2i+1}
    out = np.empty_like(r)
    out[0] = r[0]
    out[1::2] = sub[: (n // 2)]
    if n > 2:
        out[2::2] = r[2::2] @ sub[: (n - 1) // 2]  # Q_{2i} = R_{2i} Q_{2i−1}
    return out


def _linear_scan(s: np.ndarray, c: np.ndarray) -> np.ndarray:
    """``x_k = s_k x_{k−1} + c_k`` from ``x_{−1} = 0``: s (N,) scalar gains, c (N, m).

    By pairwise doubling (associative: (s₁, c₁) then (s₂, c₂) = (s₂ s₁, s₂ c₁ + c₂)).
    """
    n = s.shape[0]
    if n <= 1:
        return c.copy()
    m = n - n % 2
    s1, s2 = s[0:m:2], s[1:m:2]
    ps = s2 * s1
    pc = s2[:, None] * c[0:m:2] + c[1:m:2]
    sub = _linear_scan(ps, pc)  # x at odd indices
    out = np.empty_like(c)
    out[0] = c[0]
    out[1::2] = sub[: n // 2]
    if n > 2:
        out[2::2] = s[2::2, None] * sub[: (n - 1) // 2] + c[2::2]
    return out


@dataclass(frozen=True)
class GyroBiasConfig:
    """Options of :class:`GyroBias`.

    Attributes
    ----------
    still_rate_radps : float
        The phone counts as still while ``|ω|`` stays below this, rad/s.
    still_acc_band_mps2 : float
        ... and the latest ``| |a| − g |`` below this, m/s².
    still_min_s : float
        Stillness must have lasted this long before the bias learns from it, s.
    tau_s : float
        Time constant of the bias average over still samples, s.
    """

    still_rate_radps: float = 0.015
    still_acc_band_mps2: float = 0.2
    still_min_s: float = 0.5
    tau_s: float = 2.0


class GyroBias:
    """Causal gyroscope bias from the still moments: ``b ← b + α (ω − b)`` while still.

    ``α = 1 − e^(−Δt/τ)`` on gyroscope samples that belong to a still stretch (``|ω|`` and
    ``| |a| − g |`` below their bands for at least ``still_min_s``), 0 otherwise; the corrected
    rate is ``ω − b`` with the bias as it was before the sample. The gain depends on the samples
    only, so :func:`gyro_bias_replay` gives the same numbers for a whole recording.
    """

    __slots__ = ("cfg", "bx", "by", "bz", "t_prev", "still_since", "acc_dev")

    def __init__(self, config: GyroBiasConfig | None = None) -> None:
        self.cfg = config or GyroBiasConfig()
        self.reset()

    def reset(self) -> None:
        """Forget the bias."""
        self.bx = self.by = self.bz = 0.0
        self.t_prev = None
        self.still_since = None
        self.acc_dev = math.inf

    def accelerometer(self, ax: float, ay: float, az: float) -> None:
        """Note the latest accelerometer sample (m/s²) for the stillness test."""
        self.acc_dev = abs(math.sqrt(ax * ax + ay * ay + az * az) - G0_MPS2)

    def correct(self, t_s: float, wx: float, wy: float, wz: float) -> tuple[float, float, float]:
        """Gyroscope sample (rad/s) → bias-corrected rate; learns from it when still."""
        cfg = self.cfg
        out = (wx - self.bx, wy - self.by, wz - self.bz)
        if self.t_prev is None:
            dt = 0.0
        else:
            dt = t_s - self.t_prev
            dt = 0.0 if dt < 0.0 else (1.0 if dt > 1.0 else dt)
        self.t_prev = t_s
        still = (wx * wx + wy * wy + wz * wz) < cfg.still_rate_radps**2 and self.acc_dev < cfg.still_acc_band_mps2
        if not still:
            self.still_since = None
            return out
        if self.still_since is None:
            self.still_since = t_s
        if t_s - self.still_since >= cfg.still_min_s and dt > 0.0:
            a = -math.expm1(-dt / cfg.tau_s)
            self.bx += a * (wx - self.bx)
            self.by += a * (wy - self.by)
            self.bz += a * (wz - self.bz)
        return out


def gyro_bias_replay(
    kind: np.ndarray, t_s: np.ndarray, xyz: np.ndarray, config: GyroBiasConfig | None = None
) -> np.ndarray:
    """:class:`GyroBias` over a time-ordered event sequence: the corrected gyroscope rows.

    Parameters
    ----------
    kind : (E,) int — 0 accelerometer, 1 gyroscope, others ignored.
    t_s : (E,) float, s.
    xyz : (E, 3) float.

    Returns
    -------
    (E, 3) float
        ``xyz`` with every gyroscope row replaced by its bias-corrected rate.
    """
    cfg = config or GyroBiasConfig()
    kind = np.asarray(kind)
    t = np.asarray(t_s, dtype=np.float64)
    v = np.asarray(xyz, dtype=np.float64)
    out = v.copy()
    gi = np.flatnonzero(kind == 1)
    if gi.size == 0:
        return out
    e = kind.shape[0]
    is_acc = kind == 0
    ai = np.flatnonzero(is_acc)
    va = np.take(v, ai, axis=0)
    dev_a = np.abs(np.sqrt(np.einsum("ij,ij->i", va, va)) - G0_MPS2)
    mark = np.full(e, -1)
    mark[ai] = np.arange(ai.size)
    la = np.maximum.accumulate(mark)[gi]
    dev_g = np.where(la >= 0, dev_a[np.maximum(la, 0)], np.inf)
    w = np.take(v, gi, axis=0)
    tg = t[gi]
    still = (np.einsum("ij,ij->i", w, w) < cfg.still_rate_radps**2) & (dev_g < cfg.still_acc_band_mps2)
    # start of each still run: the first still sample after a non-still one
    start = still & ~np.r_[False, still[:-1]]
    run_start = np.maximum.accumulate(np.where(start, np.arange(gi.size), 0))
    since = tg[run_start]
    dt = np.minimum(np.maximum(np.diff(tg, prepend=tg[0]), 0.0), 1.0)
    alpha = np.where(still & (tg - since >= cfg.still_min_s) & (dt > 0.0), -np.expm1(-dt / cfg.tau_s), 0.0)
    b = _linear_scan(1.0 - alpha, alpha[:, None] * w)  # bias after each gyroscope sample
    b_before = np.vstack([np.zeros((1, 3)), b[:-1]])
    out[gi] = w - b_before
    return out


def gravity_gyro_aided(
    t_acc_s: np.ndarray, acc_mps2: np.ndarray, t_gyro_s: np.ndarray, gyro_radps: np.ndarray,
    config: TiltConfig | None = None,
) -> np.ndarray:
    """Gravity (at-rest specific force, up) at the accelerometer samples, from :class:`TiltFilter`.

    The causal gyro-aided tilt of the heading provider (:func:`tilt_replay`) over the two streams
    merged in time order (equal times: accelerometer first). Unlike a low-pass of the
    accelerometer it keeps its length and direction through fast rotation (a calibration motion).

    Parameters
    ----------
    t_acc_s, acc_mps2 : (N,), (N, 3)
        Accelerometer times (s) and specific force (m/s²), device frame.
    t_gyro_s, gyro_radps : (M,), (M, 3)
        Gyroscope times (s) and rates (rad/s).
    config : TiltConfig, optional

    Returns
    -------
    (N, 3) float, m/s².
    """
    ta = np.asarray(t_acc_s, dtype=np.float64)
    a = _check_acc(acc_mps2)
    tg = np.asarray(t_gyro_s, dtype=np.float64)
    w = _check_acc(gyro_radps, "gyro_radps")
    okw = np.isfinite(w).all(axis=1) & np.isfinite(tg)
    tg, w = tg[okw], w[okw]
    t = np.concatenate([ta, tg])
    kind = np.concatenate([np.zeros(ta.size, dtype=np.int8), np.ones(tg.size, dtype=np.int8)])
    v = np.concatenate([a, w])
    order = np.argsort(t, kind="stable")
    g, _, _ = tilt_replay(kind[order], t[order], v[order], config)
    out = np.empty_like(a)
    out[order[kind[order] == 0]] = g[kind[order] == 0]
    return out
