"""Stages 4 and 5 of the heading step: the field check and the heading filter (compiled)."""

from __future__ import annotations

import math

import numpy as np

from pdr.heading_step.jit import fill, inner, pyjit
from pdr.heading_step.layout import (
    CK_HIST_B,
    CK_HIST_D,
    CK_N,
    CK_N_CLOSED,
    CK_N_DIP,
    CK_REF_B,
    CK_REF_B_ON,
    CK_REF_D,
    CK_REF_D_ON,
    CK_RUNNING,
    DIP_BIN_DEG,
    DIP_BINS,
    KF_B,
    KF_B0,
    KF_INIT,
    KF_P00,
    KF_P01,
    KF_P02,
    KF_P11,
    KF_P12,
    KF_P22,
    KF_PSI,
    KF_REFUSED,
    KF_S,
    KF_USED,
    MODEL_FIT_MIN,
    N_CK,
    N_KF,
    P_CK_MODEL_B,
    P_CK_MODEL_B_ON,
    P_CK_MODEL_D,
    P_CK_MODEL_D_ON,
    P_CK_TOL_B,
    P_CK_TOL_D,
    P_CK_TOL_D_MODEL,
    P_CK_WARMUP,
    P_KF_B0,
    P_KF_G2,
    P_KF_P11_0,
    P_KF_QB,
    P_KF_QH,
    P_KF_QS,
    P_KF_RESET,
    P_KF_REST_R2,
    P_KF_S0,
    TOTAL_BIN_UT,
    TOTAL_BINS,
)


# A calibrated sample is accepted when | |B| − B_ref | ≤ max_field_dev_ut and | dip − dip_ref | ≤
# the dip band: P_CK_TOL_D, or P_CK_TOL_D_MODEL while the model's dip is in force (for the World
# Magnetic Model's dip FusionConfig.model_dip_band_deg, wider in the causal filter). The references
# come from the World Magnetic Model (or a 3-D calibration's own field) when given; the samples
# seen so far fill running histograms of strength and dip, whose medians stand in where no model
# is given; after warmup_samples the running strength also
# replaces the model's where the two disagree by more than the band (a steel building, an OS
# calibration reading low: CK_RUNNING). The model's dip is kept (a scale error does not move the
# dip, a long disturbed stretch must not teach it), unless its band has held under 10 % of the
# samples: then the model does not fit the recording and the running dip stands in. The
# references move only at check_close (each filter node).
@inner
def check_reset(p, s, o):
    """Forget the running histograms; the model's references in force."""
    fill(s, o, o + N_CK, 0.0)
    s[o + CK_N_CLOSED] = -1.0
    s[o + CK_REF_B], s[o + CK_REF_B_ON] = p[P_CK_MODEL_B], p[P_CK_MODEL_B_ON]
    s[o + CK_REF_D], s[o + CK_REF_D_ON] = p[P_CK_MODEL_D], p[P_CK_MODEL_D_ON]
    s[o + CK_RUNNING] = 1.0 - p[P_CK_MODEL_B_ON]


@inner
def check_update(p, s, o, total, dip, wide):
    """One sample: ``| |B| − B_ref | ≤ wide · tol_b`` and ``| dip − dip_ref | ≤ wide · tol_d`` (and recorded)."""
    if total == total:
        i = int(total / TOTAL_BIN_UT)
        i = i if 0 <= i < TOTAL_BINS else (0 if i < 0 else TOTAL_BINS - 1)
        s[o + CK_HIST_B + i] += 1.0
        s[o + CK_N] += 1.0
        if dip == dip:
            j = int((dip + 90.0) / DIP_BIN_DEG)
            j = j if 0 <= j < DIP_BINS else (0 if j < 0 else DIP_BINS - 1)
            s[o + CK_HIST_D + j] += 1.0
            s[o + CK_N_DIP] += 1.0
    ok = s[o + CK_REF_B_ON] == 0.0 or abs(total - s[o + CK_REF_B]) <= wide * p[P_CK_TOL_B]
    if s[o + CK_REF_D_ON] != 0.0:
        model = p[P_CK_MODEL_D_ON] != 0.0 and s[o + CK_REF_D] == p[P_CK_MODEL_D]  # the model's dip in force
        ok = ok and abs(dip - s[o + CK_REF_D]) <= wide * (p[P_CK_TOL_D_MODEL] if model else p[P_CK_TOL_D])
    return ok


@inner
def _hist_median(s, start, bins, width, lo, tot):
    """Median (bin centre) of a histogram block holding ``tot`` counts, NaN when empty."""
    if tot == 0.0:
        return np.nan
    c = 0.0
    for i in range(bins):
        c += s[start + i]
        if c >= 0.5 * tot:
            return lo + (i + 0.5) * width
    return lo + (bins - 0.5) * width


@inner
def check_close(p, s, o):
    """A filter node ends: the references re-evaluated from the histograms (after the warm-up)."""
    n = s[o + CK_N]
    if n < p[P_CK_WARMUP] or n == s[o + CK_N_CLOSED]:
        return  # before the warm-up the model's; nothing new seen: the references stand
    s[o + CK_N_CLOSED] = n
    # the counts kept beside the histograms (whole numbers: the same sums, exactly, without a pass)
    mb = _hist_median(s, o + CK_HIST_B, TOTAL_BINS, TOTAL_BIN_UT, 0.0, n)
    md = _hist_median(s, o + CK_HIST_D, DIP_BINS, DIP_BIN_DEG, -90.0, s[o + CK_N_DIP])
    model_b, model_d = p[P_CK_MODEL_B], p[P_CK_MODEL_D]
    if p[P_CK_MODEL_B_ON] != 0.0 and abs(mb - model_b) <= p[P_CK_TOL_B]:
        s[o + CK_REF_B], s[o + CK_REF_B_ON], running = model_b, 1.0, 0.0
    else:
        s[o + CK_REF_B], s[o + CK_REF_B_ON], running = mb, 1.0, 1.0
    # the dip keeps the model's (a scale error does not move it, a disturbed stretch must not teach
    # it) unless the model's band has held under 10 % of the samples: then the running dip
    if p[P_CK_MODEL_D_ON] != 0.0:
        s[o + CK_REF_D], s[o + CK_REF_D_ON] = model_d, 1.0
        if md == md:
            n_d, band = s[o + CK_N_DIP], 0.0
            lo = max(int((model_d - p[P_CK_TOL_D_MODEL] + 90.0) / DIP_BIN_DEG), 0)
            hi = min(int((model_d + p[P_CK_TOL_D_MODEL] + 90.0) / DIP_BIN_DEG) + 1, DIP_BINS)
            for j in range(lo, hi):
                band += s[o + CK_HIST_D + j]
            if n_d > 0.0 and band < MODEL_FIT_MIN * n_d:
                s[o + CK_REF_D], running = md, 1.0
    elif md == md:
        s[o + CK_REF_D], s[o + CK_REF_D_ON] = md, 1.0
    else:
        s[o + CK_REF_D_ON] = 0.0
    s[o + CK_RUNNING] = running


# === 5. heading filter ==========================================================================
@pyjit
def kf_reset(p, s, o):
    """Uninitialised: no north, the bias at its prior mean ``b0``, ``P = diag(π², σ_b0², σ_s0²)``."""
    fill(s, o, o + N_KF, 0.0)
    s[o + KF_B] = s[o + KF_B0] = p[P_KF_B0]
    s[o + KF_P00], s[o + KF_P11], s[o + KF_P22] = math.pi * math.pi, p[P_KF_P11_0], p[P_KF_S0]


@pyjit
def kf_var_after(p, s, o, tau, rho):
    """The heading's variance ``τ`` s and ``ρ`` radians turned after the filter's state: ``a P a' + q_h τ``, ``a = [1, −τ, −ρ]``, rad²."""
    return (s[o + KF_P00] - 2.0 * tau * s[o + KF_P01] - 2.0 * rho * s[o + KF_P02] + tau * tau * s[o + KF_P11]
            + 2.0 * tau * rho * s[o + KF_P12] + rho * rho * s[o + KF_P22] + p[P_KF_QH] * tau)


@pyjit
def kf_predict(p, s, o, du, dt, extra, drho):
    """``x = F x + B u`` with ``F = [[1, −dt, −Δρ], [0, 1, 0], [0, 0, 1]]``, ``B u = [Δu, 0, 0]``; ``P = F P F' + Q``.

    ``x = [ψ, b, s]``: the heading, the gyroscope's residual yaw bias, and the heading's drift per
    radian turned (``Δρ``: the radians the phone turned over the interval, about any axis).
    """
    s[o + KF_PSI] = s[o + KF_PSI] + du - s[o + KF_B] * dt - s[o + KF_S] * drho
    p01, p11 = s[o + KF_P01], s[o + KF_P11]
    p02, p12, p22 = s[o + KF_P02], s[o + KF_P12], s[o + KF_P22]
    # Q = diag(q_h dt, q_b dt, q_s dt), plus the tumbling variance on the heading
    s[o + KF_P00] = kf_var_after(p, s, o, dt, drho) + extra
    s[o + KF_P01] = p01 - dt * p11 - drho * p12
    s[o + KF_P02] = p02 - dt * p12 - drho * p22
    s[o + KF_P11] = p11 + p[P_KF_QB] * dt
    s[o + KF_P22] = p22 + p[P_KF_QS] * dt


@inner
def _kf_measure(s, o, j, nu, r):
    """``x = x + K ν``, ``P = (I − K H) P`` for a measurement of state ``j`` (0: ψ, 1: b) with innovation ``ν``, variance ``R``."""
    c0 = s[o + KF_P00] if j == 0 else s[o + KF_P01]  # P H' (column j of P)
    c1 = s[o + KF_P01] if j == 0 else s[o + KF_P11]
    c2 = s[o + KF_P02] if j == 0 else s[o + KF_P12]
    s_ = (c0 if j == 0 else c1) + r
    k0, k1, k2 = c0 / s_, c1 / s_, c2 / s_
    s[o + KF_PSI] += k0 * nu
    s[o + KF_B] += k1 * nu
    s[o + KF_S] += k2 * nu
    s[o + KF_P00] -= k0 * c0
    s[o + KF_P01] -= k0 * c1
    s[o + KF_P02] -= k0 * c2
    s[o + KF_P11] -= k1 * c1
    s[o + KF_P12] -= k1 * c2
    s[o + KF_P22] -= k2 * c2


@pyjit
def kf_update(p, s, o, z, r, dt):
    """Compass measurement ``z`` (rad) of variance ``R``: gated at ``gate_sigma``; True when used."""
    if s[o + KF_INIT] == 0.0:  # first fix of north: x0 = [z, b0, 0], P0 = diag(R, σ_b0², σ_s0²)
        s[o + KF_PSI], s[o + KF_B], s[o + KF_S] = z, s[o + KF_B0], 0.0
        s[o + KF_P00], s[o + KF_P01], s[o + KF_P11] = r, 0.0, p[P_KF_P11_0]
        s[o + KF_P02], s[o + KF_P12], s[o + KF_P22] = 0.0, 0.0, p[P_KF_S0]
        s[o + KF_INIT], s[o + KF_USED], s[o + KF_REFUSED] = 1.0, 1.0, 0.0
        return True
    nu = (z - s[o + KF_PSI] + math.pi) % (2.0 * math.pi) - math.pi  # ν wrapped to [−π, π)
    s_ = s[o + KF_P00] + r  # S = H P H' + R
    g2 = p[P_KF_G2]
    if nu * nu > g2 * s_:
        s[o + KF_REFUSED] += dt
        if s[o + KF_REFUSED] >= p[P_KF_RESET]:  # locked out: take the compass again
            s[o + KF_P00] += nu * nu
            s_ = s[o + KF_P00] + r
    if nu * nu > g2 * s_:
        s[o + KF_USED] = 0.0
        return False
    s[o + KF_REFUSED] = 0.0
    _kf_measure(s, o, 0, nu, r)
    s[o + KF_USED] = 1.0
    return True


@pyjit
def kf_rest_shift(s, o, shift):
    """The rest stage moved the gyroscope's bias: ``b`` moves by ``shift`` (rad/s), a known input.

    ``b`` is the bias left in the corrected gyroscope, so a correction that changes its heading
    rate by ``shift`` changes ``b`` by as much (an input of the interval, like the gyroscope's turn:
    the node applies it before its predict, so the smoother's prior has it). Then :func:`kf_rest`.
    """
    s[o + KF_B] += shift


@pyjit
def kf_rest(p, s, o):
    """The rest stage's word on the bias after :func:`kf_rest_shift`: ``b`` is measured 0.

    ``H = [0, 1, 0]``, variance ``R`` (:data:`P_KF_REST_R2`). Every commit of the rest stage is one
    such measurement. The commits of one still stretch are not independent (it averages over
    ``tau_s``, 2 s, and commits every ``still_min_s``, 0.5 s), so ``R`` is not the rest stage's own
    accuracy but a fitted constant: a longer rest tells more, and after n commits
    ``σ_b ≈ σ_r / √n`` (down to where the bias's random walk balances it: 0.01 °/s by default).
    """
    if p[P_KF_REST_R2] > 0.0:  # 0: the rest's word not taken (the provider then does not call this at all)
        _kf_measure(s, o, 1, -s[o + KF_B], p[P_KF_REST_R2])


@inner
def _inv_sym3(q00, q01, q02, q11, q12, q22):
    """Inverse of a covariance by blocks, packed ``(00, 01, 02, 11, 12, 22)``; a third state with no variance left: 0.

    ``A`` the upper 2 × 2, ``v = (q02, q12)``, Schur complement ``σ = q22 − v' A⁻¹ v``: with no drift
    state (``σ`` 0) the inverse is ``A⁻¹`` and zeros, and the smoother is the two-state one exactly.
    """
    det = q00 * q11 - q01 * q01
    i00, i01, i11 = q11 / det, -q01 / det, q00 / det
    w0, w1 = i00 * q02 + i01 * q12, i01 * q02 + i11 * q12  # A⁻¹ v
    sig = q22 - (q02 * w0 + q12 * w1)
    if not sig > 1e-12 * q22:
        return i00, i01, 0.0, i11, 0.0, 0.0
    return i00 + w0 * w0 / sig, i01 + w0 * w1 / sig, -w0 / sig, i11 + w1 * w1 / sig, -w1 / sig, 1.0 / sig


@inner
def _mul3(a, b):
    """The product of two 3 × 3 matrices, each given row by row as 9 numbers."""
    return (a[0] * b[0] + a[1] * b[3] + a[2] * b[6], a[0] * b[1] + a[1] * b[4] + a[2] * b[7],
            a[0] * b[2] + a[1] * b[5] + a[2] * b[8],
            a[3] * b[0] + a[4] * b[3] + a[5] * b[6], a[3] * b[1] + a[4] * b[4] + a[5] * b[7],
            a[3] * b[2] + a[4] * b[5] + a[5] * b[8],
            a[6] * b[0] + a[7] * b[3] + a[8] * b[6], a[6] * b[1] + a[7] * b[4] + a[8] * b[7],
            a[6] * b[2] + a[7] * b[5] + a[8] * b[8])


@pyjit
def rts_run(xs, ps, xp, pp, dt, drho, sx, sp):
    """Rauch–Tung–Striebel backward over K filter nodes (:func:`pdr.heading.fusion.rts_smooth`), into ``sx``, ``sp``.

    ``xs``, ``xp`` (K, 3) posterior and prior states ``[ψ, b, s]``; ``ps``, ``pp`` (K, 6) their
    covariances ``(P00, P01, P02, P11, P12, P22)``; ``dt`` (K,) node intervals, s; ``drho`` (K,) the
    radians turned in each node. ``F_k = [[1, −dt_k, −Δρ_k], [0, 1, 0], [0, 0, 1]]``,
    ``C_k = P_k F_k+1' (P⁻_k+1)⁻¹``, ``x̂_k = x_k + C_k (x̂_k+1 − x⁻_k+1)``, ``P̂_k = P_k + C_k (P̂_k+1 − P⁻_k+1) C_k'``
    (3 × 3, in scalars; with no drift state, the two-state smoother).
    """
    k = xs.shape[0]
    if k == 0:
        return
    for j in range(3):
        sx[k - 1, j] = xs[k - 1, j]
    for j in range(6):
        sp[k - 1, j] = ps[k - 1, j]
    for i in range(k - 2, -1, -1):
        a00, a01, a02, a11, a12, a22 = ps[i, 0], ps[i, 1], ps[i, 2], ps[i, 3], ps[i, 4], ps[i, 5]
        d, r = dt[i + 1], drho[i + 1]
        # M = P_k F': column 0 is P's less d·column 1 and Δρ·column 2
        m00, m10, m20 = a00 - d * a01 - r * a02, a01 - d * a11 - r * a12, a02 - d * a12 - r * a22
        n00, n01, n02, n11, n12, n22 = _inv_sym3(pp[i + 1, 0], pp[i + 1, 1], pp[i + 1, 2], pp[i + 1, 3],
                                                 pp[i + 1, 4], pp[i + 1, 5])
        c = _mul3((m00, a01, a02, m10, a11, a12, m20, a12, a22), (n00, n01, n02, n01, n11, n12, n02, n12, n22))  # C = M N
        e0, e1, e2 = sx[i + 1, 0] - xp[i + 1, 0], sx[i + 1, 1] - xp[i + 1, 1], sx[i + 1, 2] - xp[i + 1, 2]
        for j in range(3):
            sx[i, j] = xs[i, j] + c[3 * j] * e0 + c[3 * j + 1] * e1 + c[3 * j + 2] * e2
        g00, g01, g02 = sp[i + 1, 0] - pp[i + 1, 0], sp[i + 1, 1] - pp[i + 1, 1], sp[i + 1, 2] - pp[i + 1, 2]
        g11, g12, g22 = sp[i + 1, 3] - pp[i + 1, 3], sp[i + 1, 4] - pp[i + 1, 4], sp[i + 1, 5] - pp[i + 1, 5]
        h = _mul3(c, (g00, g01, g02, g01, g11, g12, g02, g12, g22))  # H = C G, then P̂ = P + H C'
        for j, (r0, r1) in enumerate(((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))):
            sp[i, j] = ps[i, j] + h[3 * r0] * c[3 * r1] + h[3 * r0 + 1] * c[3 * r1 + 1] + h[3 * r0 + 2] * c[3 * r1 + 2]
