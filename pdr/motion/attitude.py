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
    inertial_tau_s : float
        The accelerometer is low-passed in an almost inertial frame (two first-order stages turned
        with the gyroscope) over this long before it pulls the tilt, s; a linear acceleration that
        comes and goes (a translation back and forth, a walk's sway) then averages out (VQF's
        idea, Laidig & Seel 2023). 0: the raw sample pulls it.
    raw_agree_deg : float
        With ``inertial_tau_s``: the raw sample is blended in by ``1 / (1 + (angle / this)²)``, the
        angle between it and the low-passed direction (where they agree no linear acceleration pulls
        the raw sample, and it has no lag), deg. 0: the low-pass alone.
    """

    tau_s: float = 1.0
    acc_band_mps2: float = 1.0
    rate_scale_radps: float = 1.0
    max_gyro_dt_s: float = 0.2
    inertial_tau_s: float = 3.0
    raw_agree_deg: float = 4.0

    def __post_init__(self) -> None:
        for name in ("tau_s", "acc_band_mps2", "rate_scale_radps", "max_gyro_dt_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f"tilt.{name}: expected a finite number > 0, found {v!r}")
        v = self.inertial_tau_s
        if not (isinstance(v, (int, float)) and math.isfinite(v) and 0 <= v <= 60):
            raise ConfigError(f"tilt.inertial_tau_s: expected 0 (off) to 60 s, found {v!r}")
        v = self.raw_agree_deg
        if not (isinstance(v, (int, float)) and math.isfinite(v) and 0 <= v <= 90):
            raise ConfigError(f"tilt.raw_agree_deg: expected 0 (off) to 90 deg, found {v!r}")


class TiltFilter:
    """Causal gravity (tilt) from the accelerometer and the gyroscope, one sample at a time.

    The state ``g`` is the at-rest specific force in the device frame (pointing up, m/s²).
    Gravity is fixed in the world, so in the device frame it turns against the body rate:
    a gyroscope sample ``ω`` over ``Δt`` turns it exactly (Rodrigues)::

        g ← R(−ω Δt) g                                           (predict)

    and an accelerometer sample ``a`` pulls it toward the measured specific force::

        g ← g + β (a − g),   β = (1 − e^(−Δt_a/τ)) / (1 + ((|a| − g₀)/σ_a)²) / (1 + (|ω|/ω₀)²)

    with ``Δt_a`` the accelerometer interval, ``ω`` the latest body rate. Through a figure-eight at
    5 rad/s the accelerometer counts ~1/26 and the gyroscope carries the tilt; a 0.5 Hz low-pass of
    the accelerometer collapses there instead.

    The maths is the heading step's (:func:`pdr.heading_step.tilt_correct`,
    :func:`~pdr.heading_step.tilt_predict`, compiled); :func:`tilt_replay` runs the same functions
    over a recording in one compiled loop.

    Attributes
    ----------
    g : (3,) tuple of float or None
        Current gravity estimate, m/s² (None before the first accelerometer sample).
    """

    __slots__ = ("_step", "_par", "state")

    def __init__(self, config: TiltConfig | None = None) -> None:
        from pdr import heading_step as step

        cfg = config or TiltConfig()
        self._step = step
        self._par = step.set_tilt(step.new_par(), cfg.tau_s, cfg.acc_band_mps2, cfg.rate_scale_radps,
                                  cfg.max_gyro_dt_s, cfg.inertial_tau_s, cfg.raw_agree_deg)
        self.state = np.zeros(step.N_TL)
        self.reset()

    def reset(self) -> None:
        """Forget the state."""
        self._step.tilt_reset(self.state, 0)

    @property
    def ready(self) -> bool:
        """An accelerometer sample has started the tilt."""
        return bool(self.state[self._step.TL_READY])

    @property
    def g(self) -> tuple[float, float, float] | None:
        """Gravity estimate (at-rest specific force), m/s², device frame."""
        s = self._step
        return (float(self.state[s.TL_GX]), float(self.state[s.TL_GY]), float(self.state[s.TL_GZ])) if self.ready else None

    @property
    def acc_dev(self) -> float:
        """``| |a| − g₀ |`` of the last accelerometer sample, m/s² (inf before any)."""
        return float(self.state[self._step.TL_ACC_DEV])

    def correct(self, t_s: float, ax: float, ay: float, az: float) -> None:
        """Accelerometer sample (specific force, m/s²) at ``t_s``."""
        self._step.tilt_correct(self._par, self.state, 0, float(t_s), float(ax), float(ay), float(az))

    def predict(self, t_s: float, wx: float, wy: float, wz: float) -> float:
        """Gyroscope sample (rad/s) at ``t_s``: turn ``g``; returns the interval integrated, s."""
        return self._step.tilt_predict(self._par, self.state, 0, float(t_s), float(wx), float(wy), float(wz))


def tilt_replay(
    kind: np.ndarray, t_s: np.ndarray, xyz: np.ndarray, config: TiltConfig | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:class:`TiltFilter` over a time-ordered event sequence, in one compiled loop (the same step).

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
        The tilt has started (an accelerometer sample stronger than 2 m/s² has been seen).
    gyro_dt_s : (E,) float
        For gyroscope events, the interval integrated (as :meth:`TiltFilter.predict` returns).
    """
    k = np.ascontiguousarray(kind, dtype=np.int8)
    v = np.ascontiguousarray(xyz, dtype=np.float64)
    g, gdt = _tilt_run(k, t_s, v, config)
    strong = (k == 0) & (np.einsum("ij,ij->i", v, v) > MIN_START_ACC_MPS2**2)
    return g, np.cumsum(strong) > 0, gdt


def _tilt_run(kind: np.ndarray, t_s: np.ndarray, xyz: np.ndarray,
              config: TiltConfig | None) -> tuple[np.ndarray, np.ndarray]:
    """The compiled tilt over the events (:func:`tilt_replay` without the ``ready`` flags): gravity and gyro intervals."""
    from pdr import heading_step as step

    cfg = config or TiltConfig()
    k = np.ascontiguousarray(kind, dtype=np.int8)
    t = np.ascontiguousarray(t_s, dtype=np.float64)
    v = np.ascontiguousarray(xyz, dtype=np.float64)
    par = step.set_tilt(step.new_par(), cfg.tau_s, cfg.acc_band_mps2, cfg.rate_scale_radps, cfg.max_gyro_dt_s,
                        cfg.inertial_tau_s, cfg.raw_agree_deg)
    g = np.empty((t.size, 3))
    gdt = np.zeros(t.size)
    step.tilt_run(par, k, t, v, g, gdt)
    return g, gdt


@dataclass(frozen=True)
class GyroBiasConfig:
    """Options of :class:`GyroBias`.

    Attributes
    ----------
    still_rate_radps : float
        The phone counts as still while ``|ω|`` (low-passed over
        :data:`pdr.heading_step.REST_LP_TAU_S`, 0.1 s) stays below this, rad/s.
    still_acc_band_mps2 : float
        ... and ``| |a| − g |`` (low-passed the same way) below this, m/s².
    still_min_s : float
        Stillness must have lasted this long before the bias learns from it, s; what is learnt
        becomes the bias in steps of this, each once the stillness has lasted another ``still_min_s``
        (so the start of a motion is not taken as bias).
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
    ``| |a| − g |``, each low-passed over 0.1 s, below their bands for at least ``still_min_s``),
    0 otherwise; what is learnt takes effect in steps of ``still_min_s`` while the stillness lasts;
    the corrected rate is ``ω − b`` with the bias in effect before the sample. The maths is the heading step's
    (:func:`pdr.heading_step.bias_correct`, compiled).
    """

    __slots__ = ("cfg", "_step", "_par", "state")

    def __init__(self, config: GyroBiasConfig | None = None) -> None:
        from pdr import heading_step as step

        self.cfg = c = config or GyroBiasConfig()
        self._step = step
        self._par = step.set_bias(step.new_par(), c.still_rate_radps, c.still_acc_band_mps2, c.still_min_s, c.tau_s)
        self.state = np.zeros(step.N_BI)
        self.reset()

    def reset(self) -> None:
        """Forget the bias."""
        self._step.bias_reset(self.state, 0)

    @property
    def bias_radps(self) -> tuple[float, float, float]:
        """The bias now, rad/s."""
        s = self._step
        return float(self.state[s.BI_BX]), float(self.state[s.BI_BY]), float(self.state[s.BI_BZ])

    def accelerometer(self, ax: float, ay: float, az: float) -> None:
        """Note the latest accelerometer sample (m/s²) for the stillness test."""
        self.state[self._step.BI_ACC_DEV] = abs(math.sqrt(ax * ax + ay * ay + az * az) - G0_MPS2)

    def correct(self, t_s: float, wx: float, wy: float, wz: float) -> tuple[float, float, float]:
        """Gyroscope sample (rad/s) → bias-corrected rate; learns from it when still."""
        return self._step.bias_correct(self._par, self.state, 0, float(t_s), float(wx), float(wy), float(wz))


def gravity_gyro_aided(
    t_acc_s: np.ndarray, acc_mps2: np.ndarray, t_gyro_s: np.ndarray, gyro_radps: np.ndarray,
    config: TiltConfig | None = None,
) -> np.ndarray:
    """Gravity (at-rest specific force, up) at the accelerometer samples, from :class:`TiltFilter`.

    The causal gyro-aided tilt of the heading provider (:func:`tilt_replay`: the heading step's
    tilt, compiled) over the two streams merged in time order (equal times: gyroscope first, as the heading step orders
    them: ``pdr.heading_step.layout.TIE_ORDER``). Unlike a low-pass of the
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
    if not (np.isfinite(w).all() and np.isfinite(tg).all()):  # the usual case checked in one pass
        okw = np.isfinite(w).all(axis=1) & np.isfinite(tg)
        tg, w = tg[okw], w[okw]
    if ta.shape == tg.shape and ta.size > 1 and np.array_equal(ta, tg) and np.all(ta[1:] > ta[:-1]):
        # one clock, strictly increasing (a resampled trace): the merge is gyro, acc, gyro, acc, ...
        kind = np.tile(np.array([1, 0], dtype=np.int8), ta.size)
        v = np.empty((2 * ta.size, 3))
        v[0::2], v[1::2] = w, a
        g, _ = _tilt_run(kind, np.repeat(ta, 2), v, config)
        return g[1::2].copy()
    t = np.concatenate([tg, ta])  # equal times: the gyroscope first (a stable sort keeps this order)
    kind = np.concatenate([np.ones(tg.size, dtype=np.int8), np.zeros(ta.size, dtype=np.int8)])
    v = np.concatenate([w, a])
    order = np.argsort(t, kind="stable")
    g, _ = _tilt_run(kind[order], t[order], v[order], config)
    out = np.empty_like(a)
    acc_ev = kind[order] == 0
    out[order[acc_ev] - tg.size] = g[acc_ev]  # the accelerometer's events, by their place after the gyroscope's
    return out
