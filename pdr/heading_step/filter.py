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
    KF_P11,
    KF_PSI,
    KF_REFUSED,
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
    P_KF_RESET,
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
    """Uninitialised: no north, the bias at its prior mean ``b0``, ``P = diag(π², σ_b0²)``."""
    fill(s, o, o + N_KF, 0.0)
    s[o + KF_B] = s[o + KF_B0] = p[P_KF_B0]
    s[o + KF_P00], s[o + KF_P11] = math.pi * math.pi, p[P_KF_P11_0]


@pyjit
def kf_predict(p, s, o, du, dt, extra):
    """``x = F x + B u`` with ``F = [[1, −dt], [0, 1]]``, ``B u = [Δu, 0]``; ``P = F P F' + Q``."""
    s[o + KF_PSI] = s[o + KF_PSI] + du - s[o + KF_B] * dt
    p00, p01, p11 = s[o + KF_P00], s[o + KF_P01], s[o + KF_P11]
    # Q = diag(q_h dt, q_b dt), plus the tumbling variance on the heading
    s[o + KF_P00] = p00 - 2.0 * dt * p01 + dt * dt * p11 + p[P_KF_QH] * dt + extra
    s[o + KF_P01] = p01 - dt * p11
    s[o + KF_P11] = p11 + p[P_KF_QB] * dt


@pyjit
def kf_update(p, s, o, z, r, dt):
    """Compass measurement ``z`` (rad) of variance ``R``: gated at ``gate_sigma``; True when used."""
    if s[o + KF_INIT] == 0.0:  # first fix of north: x0 = [z, b0], P0 = diag(R, σ_b0²)
        s[o + KF_PSI], s[o + KF_B] = z, s[o + KF_B0]
        s[o + KF_P00], s[o + KF_P01], s[o + KF_P11] = r, 0.0, p[P_KF_P11_0]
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
    k0, k1 = s[o + KF_P00] / s_, s[o + KF_P01] / s_  # K = P H' S⁻¹
    s[o + KF_PSI], s[o + KF_B] = s[o + KF_PSI] + k0 * nu, s[o + KF_B] + k1 * nu  # x = x + K ν
    p00, p01, p11 = s[o + KF_P00], s[o + KF_P01], s[o + KF_P11]
    s[o + KF_P00], s[o + KF_P01], s[o + KF_P11] = (1.0 - k0) * p00, (1.0 - k0) * p01, p11 - k1 * p01  # P = (I − K H) P
    s[o + KF_USED] = 1.0
    return True




@pyjit
def rts_run(xs, ps, xp, pp, dt, sx, sp):
    """Rauch–Tung–Striebel backward over K filter nodes (:func:`pdr.heading.fusion.rts_smooth`), into ``sx``, ``sp``.

    ``xs``, ``xp`` (K, 2) posterior and prior states ``[ψ, b]``; ``ps``, ``pp`` (K, 3) their
    covariances ``(P00, P01, P11)``; ``dt`` (K,) node intervals, s. ``C_k = P_k F_k+1' (P⁻_k+1)⁻¹``,
    ``x̂_k = x_k + C_k (x̂_k+1 − x⁻_k+1)``, ``P̂_k = P_k + C_k (P̂_k+1 − P⁻_k+1) C_k'`` (2 × 2, in scalars).
    """
    k = xs.shape[0]
    if k == 0:
        return
    for j in range(2):
        sx[k - 1, j] = xs[k - 1, j]
    for j in range(3):
        sp[k - 1, j] = ps[k - 1, j]
    for i in range(k - 2, -1, -1):
        a00, a01, a11 = ps[i, 0], ps[i, 1], ps[i, 2]
        d = dt[i + 1]
        m00, m01 = a00 - d * a01, a01  # P_k F' with F' = [[1, 0], [−d, 1]]
        m10, m11 = a01 - d * a11, a11
        q00, q01, q11 = pp[i + 1, 0], pp[i + 1, 1], pp[i + 1, 2]
        det = q00 * q11 - q01 * q01
        i00, i01, i11 = q11 / det, -q01 / det, q00 / det
        c00 = m00 * i00 + m01 * i01
        c01 = m00 * i01 + m01 * i11
        c10 = m10 * i00 + m11 * i01
        c11 = m10 * i01 + m11 * i11
        e0 = sx[i + 1, 0] - xp[i + 1, 0]
        e1 = sx[i + 1, 1] - xp[i + 1, 1]
        sx[i, 0] = xs[i, 0] + c00 * e0 + c01 * e1
        sx[i, 1] = xs[i, 1] + c10 * e0 + c11 * e1
        g00 = sp[i + 1, 0] - q00
        g01 = sp[i + 1, 1] - q01
        g11 = sp[i + 1, 2] - q11
        h00 = c00 * g00 + c01 * g01  # C G C'
        h01 = c00 * g01 + c01 * g11
        h10 = c10 * g00 + c11 * g01
        h11 = c10 * g01 + c11 * g11
        sp[i, 0] = a00 + h00 * c00 + h01 * c01
        sp[i, 1] = a01 + h00 * c10 + h01 * c11
        sp[i, 2] = a11 + h10 * c10 + h11 * c11
