"""Stages 1 and 2 of the heading step: the gyro-aided tilt and the gyroscope bias (compiled)."""

from __future__ import annotations

import math

import numpy as np

from pdr.heading_step.jit import alloc, fill, pyjit
from pdr.heading_step.layout import (
    ACC,
    BI_ACC_DEV,
    BI_BX,
    BI_BY,
    BI_BZ,
    BI_CX,
    BI_CY,
    BI_CZ,
    BI_DLP,
    BI_SINCE,
    BI_SX,
    BI_T_PREV,
    BI_T_SNAP,
    BI_WLX,
    BI_WLY,
    BI_WLZ,
    G0_MPS2,
    GYRO,
    MIN_START_ACC_MPS2,
    N_BI,
    N_TL,
    P_BIAS_ACC,
    P_BIAS_MIN_S,
    P_BIAS_RATE2,
    P_BIAS_TAU,
    P_TILT_BAND,
    P_TILT_BLEND,
    P_TILT_LP,
    P_TILT_MAX_DT,
    P_TILT_RATE2,
    P_TILT_TAU,
    REST_LP_TAU_S,
    START_MEAN_LP,
    TL_A1X,
    TL_A1Y,
    TL_A1Z,
    TL_A2X,
    TL_A2Y,
    TL_A2Z,
    TL_ACC_DEV,
    TL_C,
    TL_GX,
    TL_GY,
    TL_GZ,
    TL_KX,
    TL_KY,
    TL_KZ,
    TL_M,
    TL_N,
    TL_READY,
    TL_S,
    TL_T0,
    TL_T_ACC,
    TL_T_GYRO,
    TL_TURN,
    TL_W2,
)


@pyjit
def tilt_reset(s, o):
    """Forget the tilt (no gravity yet)."""
    fill(s, o, o + N_TL, 0.0)
    s[o + TL_T_ACC] = np.nan
    s[o + TL_T_GYRO] = np.nan
    s[o + TL_ACC_DEV] = np.inf


@pyjit
def tilt_correct(p, s, o, t, ax, ay, az):
    """Accelerometer sample: ``g ← g + β (m − g)``, ``β = (1 − e^(−Δt/τ)) / (1 + (dev/σ_a)²) / (1 + |ω|²/ω₀²)``.

    ``m`` is the sample itself, or with ``inertial_tau_s`` > 0 (:data:`P_TILT_LP`) the direction of
    the accelerometer low-passed in an almost inertial frame, times g₀ (two first-order stages of
    ``τ/2`` each, their states turned with the gyroscope as ``g`` is: :func:`tilt_predict`). A linear
    acceleration is then averaged out where it comes and goes (a walk's sway, a translation back and
    forth), while gravity, fixed in that frame, stays; ``dev`` is 0 for ``m`` (its length is g₀),
    the raw sample's ``| |a| − g₀ |`` is kept for the gyroscope-bias stage's stillness.

    The start (with the low-pass; VQF's start, Laidig & Seel 2023): for the first
    :data:`START_MEAN_LP` × ``inertial_tau_s`` both stages are the mean of the samples so far
    (equal weights, turned with the gyroscope) and ``g`` is that mean (β = 1); after it β is never
    below 1 / (samples since), a running mean of ``m``, until its own weight is the larger (about
    ``tau_s`` later when the phone turns slowly, longer under fast rotation, where its own weight is
    small and the mean averages the low-pass's ripple and the start's residual). Started from the first
    sample instead, its linear acceleration (a step's, a calibration motion's) stayed in the tilt for
    seconds: on the Microsoft walks 5° in the first 3 s (median against the phone's own rotation
    vector), and a figure-eight at 5 rad/s started anywhere but at its one still phase kept 13–43°
    for half a minute.
    """
    norm = math.sqrt(ax * ax + ay * ay + az * az)
    dev = norm - G0_MPS2
    s[o + TL_ACC_DEV] = dev if dev >= 0.0 else -dev
    lp = p[P_TILT_LP]
    if s[o + TL_READY] == 0.0:
        if norm > MIN_START_ACC_MPS2:  # a zero (or glitched) first sample does not start the tilt
            s[o + TL_GX], s[o + TL_GY], s[o + TL_GZ] = ax, ay, az
            s[o + TL_A1X], s[o + TL_A1Y], s[o + TL_A1Z] = ax, ay, az
            s[o + TL_A2X], s[o + TL_A2Y], s[o + TL_A2Z] = ax, ay, az
            s[o + TL_READY], s[o + TL_T_ACC] = 1.0, t
            s[o + TL_N], s[o + TL_T0] = 1.0, t
        return
    dt = t - s[o + TL_T_ACC]
    dt = 0.0 if dt < 0.0 else (1.0 if dt > 1.0 else dt)
    s[o + TL_T_ACC] = t
    mx, my, mz = ax, ay, az
    start = lp > 0.0 and t - s[o + TL_T0] < START_MEAN_LP * lp
    if lp > 0.0:
        if start:  # the start: stage 1 the mean of the samples so far (turned as g is), stage 2 equal to it
            n = s[o + TL_N] + 1.0
            s[o + TL_N] = n
            a1, a2 = 1.0 / n, 1.0
        else:
            a1 = a2 = -math.expm1(-2.0 * dt / lp)
        s[o + TL_A1X] += a1 * (ax - s[o + TL_A1X])
        s[o + TL_A1Y] += a1 * (ay - s[o + TL_A1Y])
        s[o + TL_A1Z] += a1 * (az - s[o + TL_A1Z])
        s[o + TL_A2X] += a2 * (s[o + TL_A1X] - s[o + TL_A2X])
        s[o + TL_A2Y] += a2 * (s[o + TL_A1Y] - s[o + TL_A2Y])
        s[o + TL_A2Z] += a2 * (s[o + TL_A1Z] - s[o + TL_A2Z])
        n2 = math.sqrt(s[o + TL_A2X] ** 2 + s[o + TL_A2Y] ** 2 + s[o + TL_A2Z] ** 2)
        if n2 > MIN_START_ACC_MPS2:
            lx, ly, lz = s[o + TL_A2X] / n2, s[o + TL_A2Y] / n2, s[o + TL_A2Z] / n2
            w = 0.0
            if p[P_TILT_BLEND] > 0.0 and norm > MIN_START_ACC_MPS2:
                # where the raw sample points where the low-pass does, no linear acceleration pulls
                # it: it is taken (no lag); the further apart, the more the low-pass
                c = (ax * lx + ay * ly + az * lz) / norm
                ang = math.degrees(math.acos(c if c < 1.0 else 1.0)) if c > -1.0 else 180.0
                r = ang / p[P_TILT_BLEND]
                w = 1.0 / (1.0 + r * r)
            if w > 0.0:  # only for a sample longer than MIN_START_ACC_MPS2 (a zero sample: the low-pass alone)
                bx, by, bz = w * ax / norm + (1.0 - w) * lx, w * ay / norm + (1.0 - w) * ly, w * az / norm + (1.0 - w) * lz
            else:
                bx, by, bz = lx, ly, lz
            k = G0_MPS2 / math.sqrt(bx * bx + by * by + bz * bz)
            mx, my, mz, dev = bx * k, by * k, bz * k, w * dev
    da = dev / p[P_TILT_BAND]
    beta = -math.expm1(-dt / p[P_TILT_TAU]) / ((1.0 + da * da) * (1.0 + s[o + TL_W2] / p[P_TILT_RATE2]))
    if start:
        beta = 1.0  # the start: g is the low-pass's mean itself
    elif lp > 0.0:  # then a running mean of the low-pass (its ripple, the mean's residual) until β is the larger
        m = s[o + TL_M] + 1.0
        s[o + TL_M] = m
        beta = beta if beta * m > 1.0 else 1.0 / m
    s[o + TL_GX] += beta * (mx - s[o + TL_GX])
    s[o + TL_GY] += beta * (my - s[o + TL_GY])
    s[o + TL_GZ] += beta * (mz - s[o + TL_GZ])


@pyjit
def compass_up(p, s, o):
    """The unit up the compass is tilt-compensated with (and the field's dip judged by): ``(ux, uy, uz)``.

    With the inertial low-pass (``inertial_tau_s`` > 0) its direction, else ``g``'s. ``g`` takes the raw
    sample where it agrees with the low-pass (no lag for the gyroscope's turn about up), and with it a
    linear acceleration fixed in the device frame (the centripetal one of a phone turned about an axis off
    its centre, a hand's taps): a tilt of 1° there turns the compass by 1° × tan(dip) (2.5° at 68°), the
    same way for as long as the motion lasts. The low-pass, fixed in the almost inertial frame, averages
    such an acceleration out as the phone turns. Measured (issue 22): BROAD 1.60 → 1.55° (24, tapping,
    1.59 → 1.40; 07, fast rotation, 2.35 → 1.76), MS held out 3.85 → 3.83 m.
    """
    gx, gy, gz = s[o + TL_GX], s[o + TL_GY], s[o + TL_GZ]
    if p[P_TILT_LP] > 0.0:
        ax, ay, az = s[o + TL_A2X], s[o + TL_A2Y], s[o + TL_A2Z]
        if ax * ax + ay * ay + az * az > MIN_START_ACC_MPS2 * MIN_START_ACC_MPS2:
            gx, gy, gz = ax, ay, az
    inv = 1.0 / math.sqrt(gx * gx + gy * gy + gz * gz)
    return gx * inv, gy * inv, gz * inv


@pyjit
def tilt_predict(p, s, o, t, wx, wy, wz):
    """Gyroscope sample: ``g ← R(−ω Δt) g`` (Rodrigues); returns the interval integrated, s."""
    if s[o + TL_T_GYRO] != s[o + TL_T_GYRO]:  # none yet
        dt = 0.0
    else:
        dt = t - s[o + TL_T_GYRO]
        mx = p[P_TILT_MAX_DT]
        dt = 0.0 if dt < 0.0 else (mx if dt > mx else dt)
    s[o + TL_T_GYRO] = t
    w2 = wx * wx + wy * wy + wz * wz
    s[o + TL_W2] = w2
    if s[o + TL_READY] == 0.0 or dt == 0.0 or w2 == 0.0:
        s[o + TL_TURN] = 0.0
        return dt
    wn = math.sqrt(w2)
    th = wn * dt
    kx, ky, kz = wx / wn, wy / wn, wz / wn
    c, sn = math.cos(th), math.sin(th)
    s[o + TL_TURN], s[o + TL_C], s[o + TL_S], s[o + TL_KX], s[o + TL_KY], s[o + TL_KZ] = 1.0, c, sn, kx, ky, kz
    turn_vector(s, o + TL_GX, c, sn, kx, ky, kz)
    if p[P_TILT_LP] > 0.0:  # the low-pass states are fixed in the (almost) inertial frame too
        turn_vector(s, o + TL_A1X, c, sn, kx, ky, kz)
        turn_vector(s, o + TL_A2X, c, sn, kx, ky, kz)
    return dt


@pyjit
def turn_vector(s, i, c, sn, kx, ky, kz):
    """``s[i:i+3] ← R(−θ k) s[i:i+3]`` = ``v cosθ − (k × v) sinθ + k (k·v)(1 − cosθ)`` (Rodrigues)."""
    gx, gy, gz = s[i], s[i + 1], s[i + 2]
    kg = (kx * gx + ky * gy + kz * gz) * (1.0 - c)
    s[i] = gx * c - (ky * gz - kz * gy) * sn + kx * kg
    s[i + 1] = gy * c - (kz * gx - kx * gz) * sn + ky * kg
    s[i + 2] = gz * c - (kx * gy - ky * gx) * sn + kz * kg


@alloc
def tilt_run(p, kinds, t, v, g_out, dt_out):
    """The tilt over a time-ordered event sequence (:func:`pdr.motion.attitude.tilt_replay`).

    Gravity after each event into ``g_out`` (0 before the first), and for gyroscope events the
    interval integrated into ``dt_out``.
    """
    tl = np.empty(N_TL)
    tilt_reset(tl, 0)
    for i in range(t.shape[0]):
        k = kinds[i]
        if k == ACC:
            tilt_correct(p, tl, 0, t[i], v[i, 0], v[i, 1], v[i, 2])
        elif k == GYRO:
            dt_out[i] = tilt_predict(p, tl, 0, t[i], v[i, 0], v[i, 1], v[i, 2])
        g_out[i, 0], g_out[i, 1], g_out[i, 2] = tl[TL_GX], tl[TL_GY], tl[TL_GZ]


# === 2. gyroscope bias ==========================================================================
@pyjit
def bias_reset(s, o):
    """Forget the bias."""
    fill(s, o, o + N_BI, 0.0)
    s[o + BI_T_PREV] = np.nan
    s[o + BI_SINCE] = np.nan
    s[o + BI_ACC_DEV] = np.inf
    s[o + BI_DLP] = np.inf


@pyjit
def bias_correct(p, s, o, t, wx, wy, wz):
    """Gyroscope sample → ``ω − b`` (the bias before it); ``c ← c + α (ω − c)`` when still long enough.

    Still: ``|ω|`` and the latest ``| |a| − g |``, each low-passed over :data:`REST_LP_TAU_S`, below
    their bands (a resting sensor's noise alone crosses them on single samples). The learnt ``c``
    becomes the bias ``b`` in steps of ``still_min_s``, each once the stillness has lasted another
    ``still_min_s`` after it: the start of a motion, seen as still until the low-pass rises, is
    dropped with the stretch.
    """
    ox, oy, oz = wx - s[o + BI_BX], wy - s[o + BI_BY], wz - s[o + BI_BZ]
    if s[o + BI_T_PREV] != s[o + BI_T_PREV]:
        dt = 0.0
        s[o + BI_WLX], s[o + BI_WLY], s[o + BI_WLZ] = wx, wy, wz
    else:
        dt = t - s[o + BI_T_PREV]
        dt = 0.0 if dt < 0.0 else (1.0 if dt > 1.0 else dt)
    s[o + BI_T_PREV] = t
    a = -math.expm1(-dt / REST_LP_TAU_S)
    s[o + BI_WLX] += a * (wx - s[o + BI_WLX])
    s[o + BI_WLY] += a * (wy - s[o + BI_WLY])
    s[o + BI_WLZ] += a * (wz - s[o + BI_WLZ])
    dev = s[o + BI_ACC_DEV]
    if s[o + BI_DLP] < np.inf:  # inf: no accelerometer sample yet
        s[o + BI_DLP] += a * (dev - s[o + BI_DLP])
    else:
        s[o + BI_DLP] = dev
    w2 = s[o + BI_WLX] * s[o + BI_WLX] + s[o + BI_WLY] * s[o + BI_WLY] + s[o + BI_WLZ] * s[o + BI_WLZ]
    still = w2 < p[P_BIAS_RATE2] and s[o + BI_DLP] < p[P_BIAS_ACC]
    if not still:
        s[o + BI_SINCE] = np.nan
        return ox, oy, oz
    if s[o + BI_SINCE] != s[o + BI_SINCE]:  # a still stretch begins: learn from the bias in force
        s[o + BI_SINCE] = s[o + BI_T_SNAP] = t
        for i in range(3):
            s[o + BI_CX + i] = s[o + BI_SX + i] = s[o + BI_BX + i]
    if t - s[o + BI_SINCE] >= p[P_BIAS_MIN_S] and dt > 0.0:
        a = -math.expm1(-dt / p[P_BIAS_TAU])
        s[o + BI_CX] += a * (wx - s[o + BI_CX])
        s[o + BI_CY] += a * (wy - s[o + BI_CY])
        s[o + BI_CZ] += a * (wz - s[o + BI_CZ])
    if t - s[o + BI_T_SNAP] >= p[P_BIAS_MIN_S]:  # still for another still_min_s: the older snapshot holds
        s[o + BI_T_SNAP] = t
        for i in range(3):
            s[o + BI_BX + i] = s[o + BI_SX + i]
            s[o + BI_SX + i] = s[o + BI_CX + i]
    return ox, oy, oz
