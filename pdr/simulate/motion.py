"""The walker: route -> path with rounded corners -> timeline of steps and standing -> motion.

Every quantity is an analytic function of time (see :mod:`pdr.simulate` for the model):
:func:`body_state` evaluates position, attitude (device -> ENU), the body rate in the device
frame and the specific force in ENU at any times, vectorized.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from pdr.simulate.config import GRAVITY_MPS2, SimConfig
from pdr.simulate.path import PathPieces, dedupe, random_route
from pdr.simulate.timeline import (
    STAND,
    START,
    STEP,
    Timeline,
    build_timeline,
    step_profile,
)

__all__ = [
    "STAND",
    "Carry",
    "PathPieces",
    "Timeline",
    "body_state",
    "build_timeline",
    "dedupe",
    "make_carry",
    "random_route",
    "to_device",
]

# ----------------------------------------------------------------------------------------------
# motion and attitude as functions of time


@dataclass(frozen=True)
class Carry:
    """Per-walk random choices of the carry: sway splines and constant offsets (radians)."""

    sway: Any  # CubicSpline of (yaw, pitch, roll) wander, rad, or None
    yaw_off: float
    pitch_off: float
    roll_off: float
    swing_amp: float  # leg (pocket) or arm (swing) swing amplitude, rad
    sync: float  # step-synchronous hand sway amplitude, rad
    tremor: Any = None  # CubicSpline of (yaw, pitch, roll) tremor, rad, knots every 1/25 s, or None


def make_carry(cfg: SimConfig, end_s: float, rng: np.random.Generator) -> Carry:
    """Draw the per-walk carry choices (sway, tremor, offsets) for ``cfg.carry`` over ``end_s`` seconds."""
    from scipy.interpolate import CubicSpline

    sway = None
    if cfg.carry == "hand" and cfg.sway_deg > 0:
        tk = np.arange(-1.0, end_s + 2.0, 0.7)
        vals = rng.standard_normal((len(tk), 3)) * np.radians(cfg.sway_deg) * np.array([1.0, 0.7, 0.5])
        sway = CubicSpline(tk, vals, axis=0)
    if cfg.carry == "hand":
        tremor = None
        if cfg.tremor_deg > 0:  # band-limited (≲ 12 Hz) random attitude jitter
            tk = np.arange(-1.0, end_s + 2.0, 0.04)
            tremor = CubicSpline(tk, rng.standard_normal((len(tk), 3)) * np.radians(cfg.tremor_deg), axis=0)
        pitch, roll = np.radians(cfg.pitch_deg), np.radians(cfg.roll_deg)
        return Carry(sway, 0.0, pitch, roll, 0.0, np.radians(0.3 * cfg.sway_deg), tremor)
    if cfg.carry == "pocket":
        off = rng.normal(0.0, np.radians([8.0, 4.0, 8.0]))
        return Carry(None, off[0], np.pi / 2 + off[1], off[2], np.radians(32.0) * cfg.stride_m / 0.7, 0.0)
    off = rng.normal(0.0, np.radians([5.0, 3.0, 5.0]))
    return Carry(None, off[0], off[1], -np.pi / 2 + off[2], np.radians(30.0) * cfg.stride_m / 0.7, 0.0)


@dataclass(frozen=True)
class State:
    x: np.ndarray  # map metres
    y: np.ndarray
    walk_az: np.ndarray  # walking direction / body facing, true azimuth, rad (unwrapped)
    R: np.ndarray  # (N, 3, 3) device -> ENU (R @ v_device = v_enu)
    quat: np.ndarray  # (N, 4) the same rotation, scalar first (w, x, y, z), w >= 0
    omega: np.ndarray  # (N, 3) body rate in the device frame, rad/s
    f_enu: np.ndarray  # (N, 3) specific force in ENU, m/s²
    z: np.ndarray | None = None  # (N,) height above the walk's start (stairs), m; None = a level walk


def body_state(tl: Timeline, carry: Carry, cfg: SimConfig, map_north_rad: float, t: np.ndarray) -> State:
    """Position, attitude, body rate and specific force of the walker and phone at times ``t`` (s)."""
    n_int = len(tl.t0)
    i = np.clip(np.searchsorted(tl.t0, t, side="right") - 1, 0, n_int - 1)
    T = tl.dur[i]
    u = np.clip((t - tl.t0[i]) / T, 0.0, 1.0)
    kind = tl.kind[i]
    stand = kind == STAND
    h, h1, h2 = step_profile(kind, u, tl.osc)
    L = tl.length[i]
    g = tl.g0[i] + L * h
    gd = L * h1 / T
    gdd = L * h2 / T**2
    x, y, az, k = tl.path.at(g)
    sm, sm1 = u * u * (3 - 2 * u), 6 * u * (1 - u)
    dyaw = tl.yaw1[i] - tl.yaw0[i]
    yaw = np.where(stand, tl.yaw0[i] + dyaw * sm, az) + map_north_rad
    yaw_rate = np.where(stand, dyaw * sm1 / T, k * gd)

    amp = np.select([kind == STEP, stand], [1.0, 0.0], 0.5)
    w = np.pi / T  # half-step angular frequency
    ph = np.pi * (tl.nstep[i] + u)
    s_half, c_half = np.sin(ph), np.cos(ph)
    c1, c2 = np.cos(2 * np.pi * u), np.cos(4 * np.pi * u)
    q = 0.15
    bounce = cfg.bounce_m * (1.0 if cfg.carry == "hand" else 1.5)
    z_dd = amp * bounce / 2 * ((2 * w) ** 2 * c1 + q * (4 * w) ** 2 * c2)
    lat_dd = -amp * 0.02 * w**2 * s_half
    # heel-strike jolt from the start of each step: vertical z = C e^(−τ/τ0) (1 − cos Ωτ)/2 (no velocity
    # step, so the mean vertical acceleration stays 0), attitude B e^(−τ/τ0) sin(Ωτ)
    tau = u * T
    om, tau0 = 2 * np.pi * 12.0, 0.03
    env = np.where(stand, 0.0, np.exp(-tau / tau0)) * np.where(kind == START, 0.5, 1.0)
    js, jc = np.sin(om * tau), np.cos(om * tau)
    jolt = cfg.impact_mps2 * (2.0 if cfg.carry == "pocket" else 1.0)
    gz, gz1, gz2 = (1 - jc) / 2, om * js / 2, om**2 * jc / 2
    z_dd = z_dd + jolt / (om**2 / 2) * env * (gz2 - 2 * gz1 / tau0 + gz / tau0**2)
    jb = np.radians(cfg.impact_deg) * (2.0 if cfg.carry == "pocket" else 1.0) * env
    par = np.where(np.mod(tl.nstep[i], 2.0) < 0.5, 1.0, -1.0)  # left / right foot

    # Euler angles of Rz(a) Rx(b) Ry(c) and their rates
    a = -(yaw + carry.yaw_off)
    a1 = -yaw_rate
    b = np.full_like(t, carry.pitch_off)
    c = np.full_like(t, carry.roll_off)
    b1 = np.zeros_like(t)
    c1r = np.zeros_like(t)
    fwd_rel = np.zeros_like(t)
    up_rel = np.zeros_like(t)
    if carry.sway is not None:
        sv, sd = carry.sway(t), carry.sway(t, 1)
        a, a1 = a - sv[:, 0], a1 - sd[:, 0]
        b, b1 = b + sv[:, 1], b1 + sd[:, 1]
        c, c1r = c + sv[:, 2], c1r + sd[:, 2]
    if carry.sync:
        s2 = np.sin(2 * np.pi * u)
        b = b + amp * carry.sync * s2
        b1 = b1 + amp * carry.sync * 2 * w * np.cos(2 * np.pi * u)
        c = c + amp * 1.3 * carry.sync * s_half
        c1r = c1r + amp * 1.3 * carry.sync * w * c_half
    if carry.swing_amp:
        sign, r = (1.0, 0.3) if cfg.carry == "pocket" else (-1.0, 0.6)
        th = sign * amp * carry.swing_amp * s_half
        th1 = sign * amp * carry.swing_amp * w * c_half
        th2 = -(w**2) * th
        b, b1 = b + th, b1 + th1
        fwd_rel = r * (th2 * np.cos(th) - th1**2 * np.sin(th))
        up_rel = r * (th2 * np.sin(th) + th1**2 * np.cos(th))
    b, b1 = b + jb * js, b1 + jb * (om * jc - js / tau0)
    if carry.tremor is not None:
        ang, rate = carry.tremor(t), carry.tremor(t, 1)
        a, a1 = a + ang[:, 0], a1 + rate[:, 0]
        b, b1 = b + ang[:, 1], b1 + rate[:, 1]
        c, c1r = c + ang[:, 2], c1r + rate[:, 2]
    c, c1r = c + 0.5 * par * jb * js, c1r + 0.5 * par * jb * (om * jc - js / tau0)
    wave = None
    if tl.calib is not None:
        wave = _calibration_motion(t, *tl.calib)
        if wave is not None:
            (da, db, dc), (da1, db1, dc1), _ = wave
            a, a1, b, b1, c, c1r = a + da, a1 + da1, b + db, b1 + db1, c + dc, c1r + dc1
    R, quat, (cb, sb, cc, sc) = zxy_rotation(a, b, c)
    omega = np.column_stack([b1 * cc - a1 * cb * sc, c1r + a1 * sb, b1 * sc + a1 * cb * cc])

    sy, cy = np.sin(yaw), np.cos(yaw)
    fwd = np.column_stack([sy, cy, np.zeros_like(t)])
    right = np.column_stack([cy, -sy, np.zeros_like(t)])
    a_f = gdd + fwd_rel
    a_r = gd**2 * k * (~stand) + lat_dd
    f_enu = a_f[:, None] * fwd + a_r[:, None] * right
    f_enu[:, 2] += GRAVITY_MPS2 + z_dd + up_rel
    if wave is not None:
        f_enu += wave[2]
    z = None
    if tl.rise is not None:  # a stairs step: z = z0 + r (u − sin 2πu / 2π), still at heel strike
        r = tl.rise[i]
        z = tl.z0[i] + r * (u - np.sin(2 * np.pi * u) / (2 * np.pi))
        f_enu[:, 2] += r * 2 * np.pi * np.sin(2 * np.pi * u) / T**2
    return State(x=x, y=y, walk_az=yaw, R=R, quat=quat, omega=omega, f_enu=f_enu, z=z)


def _calibration_motion(t: np.ndarray, t_start: float, t_end: float):  # noqa: ANN202
    """The figure-eight calibration motion at ``t``, zero outside ``[t_start, t_end]``.

    Returns the Euler-angle offsets (a, b, c), their rates, and the phone's own acceleration
    (ENU, m/s²).

    With the envelope ``env = sin²(π τ / T)`` (smooth at both ends): yaw and pitch wobble
    ``A env(τ) sin(ω τ + φ)`` (±69° at 0.3 Hz, ±57° at 0.5 Hz) while the phone rolls over and over
    about its long axis at up to 5 rad/s (``ċ = 5 env``), so the body rate is about 5 rad/s, the device
    points about most of the sphere and gravity turns round in the device frame (a 0.5 Hz low-pass
    of the accelerometer shrinks and turns away from up, as on real recordings); the phone is waved through a 0.15 m
    figure-eight (``p = env r (sin ω_f τ, ½ sin 2ω_f τ, 0)``, ω_f = 2π 0.8 Hz), which adds up to
    ~4 m/s² of its own acceleration. Returns None when no ``t`` falls inside.
    """
    T = t_end - t_start
    inside = (t >= t_start) & (t < t_end)
    if not inside.any():
        return None
    tau = np.where(inside, t - t_start, 0.0)
    q = np.pi / T
    env = np.where(inside, np.sin(q * tau) ** 2, 0.0)
    env1 = np.where(inside, q * np.sin(2 * q * tau), 0.0)
    env2 = np.where(inside, 2 * q * q * np.cos(2 * q * tau), 0.0)
    ang, rate = [], []
    for amp, f, ph in ((1.2, 0.3, 0.0), (1.0, 0.5, 0.5)):  # yaw and pitch wobble
        w = 2 * np.pi * f
        s_, c_ = np.sin(w * tau + ph), np.cos(w * tau + ph)
        ang.append(amp * env * s_)
        rate.append(amp * (env1 * s_ + env * w * c_))
    # the roll turns over and over (about the phone's long axis), at up to 5 rad/s
    w_roll = 5.0
    ang.append(np.where(inside, w_roll * (tau / 2 - np.sin(2 * q * tau) / (4 * q)), 0.0))  # ∫ w env dτ
    rate.append(w_roll * env)
    r, wf = 0.15, 2 * np.pi * 0.8
    acc = np.zeros((t.size, 3))
    for j, (k, amp) in enumerate(((1.0, 1.0), (2.0, 0.5))):
        s_, c_ = np.sin(k * wf * tau), np.cos(k * wf * tau)
        # p = env · r a sin(k ω τ): p'' = env'' s + 2 env' s' + env s''
        acc[:, j] = r * amp * (env2 * s_ + 2 * env1 * k * wf * c_ - env * (k * wf) ** 2 * s_)
    return tuple(ang), tuple(rate), acc


def zxy_rotation(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray, tuple]:
    """``Rz(a) Rx(b) Ry(c)`` (scipy ``from_euler("ZXY", ...)``): (N, 3, 3) matrices, w-first quaternions (w >= 0).

    Also returns ``(cos b, sin b, cos c, sin c)``. Six trigonometric evaluations: the half
    angles give the quaternion, and by the double-angle formulas the matrix.
    """
    wa, za = np.cos(a / 2), np.sin(a / 2)
    wb, xb = np.cos(b / 2), np.sin(b / 2)
    wc, yc = np.cos(c / 2), np.sin(c / 2)
    ca, sa = wa * wa - za * za, 2 * wa * za
    cb, sb = wb * wb - xb * xb, 2 * wb * xb
    cc, sc = wc * wc - yc * yc, 2 * wc * yc
    R = np.empty((len(a), 3, 3))
    sbsc, sbcc = sb * sc, sb * cc
    R[:, 0, 0], R[:, 0, 1], R[:, 0, 2] = ca * cc - sa * sbsc, -sa * cb, ca * sc + sa * sbcc
    R[:, 1, 0], R[:, 1, 1], R[:, 1, 2] = sa * cc + ca * sbsc, ca * cb, sa * sc - ca * sbcc
    R[:, 2, 0], R[:, 2, 1], R[:, 2, 2] = -cb * sc, sb, cb * cc
    # q = qz(a) qx(b) qy(c), each (cos θ/2, sin θ/2 · axis)
    w1, x1, y1, z1 = wa * wb, wa * xb, za * xb, za * wb  # qz qx
    q = np.column_stack([w1 * wc - y1 * yc, x1 * wc - z1 * yc, w1 * yc + y1 * wc, z1 * wc + x1 * yc])
    q *= np.where(q[:, :1] < 0, -1.0, 1.0)
    return R, q, (cb, sb, cc, sc)


def to_device(R: np.ndarray, v_enu: np.ndarray) -> np.ndarray:
    """ENU vectors (N, 3) in the device frame: R^T v."""
    return R[:, 0, :] * v_enu[:, 0:1] + R[:, 1, :] * v_enu[:, 1:2] + R[:, 2, :] * v_enu[:, 2:3]
