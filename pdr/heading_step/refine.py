"""Stage 3 of the heading step: the online hard-iron refinement (compiled)."""

from __future__ import annotations

import math

import numpy as np

from pdr.heading_step.jit import fill, inner, pyjit
from pdr.heading_step.layout import (
    BIN_EDGE,
    N_BINS,
    N_RF,
    RF_ACC6,
    RF_ACCEPTED,
    RF_CNT,
    RF_H,
    RF_H_ON,
    RF_M_LAST,
    RF_M_START,
    RF_N_ROWS,
    RF_NN,
    RF_ORIGIN,
    RF_PREV,
    RF_RR,
    RF_S2,
    RF_S2_ON,
    RF_SC,
    RF_SCALE,
    RF_SIG,
    RF_SIG_ON,
    RF_SOLVES,
    RF_T_PREV,
    RF_T_SOLVE,
    RF_TBIN,
    RF_TURN,
    RF_VOID,
    RF_WIN,
    RF_X,
    RF_X_ON,
    RF_YY,
    RP_AGE,
    RP_CAP,
    RP_EVERY,
    RP_GATE,
    RP_MAX_GAP,
    RP_MAX_SCALE,
    RP_MAX_SIGMA,
    RP_MIN_BINS,
    RP_MIN_TURN_DEG,
    RP_PRIOR,
    RP_PRIOR_ON,
    RP_WINDOW,
)


@pyjit
def refine_reset(p, po, s, o):
    """Back to the prior (``RP_PRIOR`` when ``RP_PRIOR_ON``)."""
    fill(s, o, o + N_RF, 0.0)
    fill(s, o + RF_TBIN, o + RF_TBIN + N_BINS, -np.inf)
    s[o + RF_SCALE] = 1.0
    s[o + RF_T_SOLVE] = np.nan
    s[o + RF_T_PREV] = np.nan
    if p[po + RP_PRIOR_ON] != 0.0:
        s[o + RF_X] = 1.0
        for i in range(3):
            s[o + RF_X + 1 + i] = p[po + RP_PRIOR + i]
            s[o + RF_H + i] = p[po + RP_PRIOR + i]
        s[o + RF_X_ON] = s[o + RF_H_ON] = 1.0


@inner
def _solve4(s, c0):
    """``x = n⁻¹ r`` and ``n⁻¹`` for a 4 × 4 ``n`` (Gauss–Jordan, partial pivoting); False when singular.

    In the scratch at ``c0``: ``[n | I]`` (32) at c0, ``n`` (16, row-major) at c0 + 32, ``r`` (4) at
    c0 + 48; written: ``x`` (4) at c0 + 52, ``n⁻¹`` (16) at c0 + 56.
    """
    for i in range(4):
        for j in range(4):
            s[c0 + 8 * i + j] = s[c0 + 32 + 4 * i + j]
            s[c0 + 8 * i + 4 + j] = 1.0 if i == j else 0.0
    for c in range(4):
        piv = c
        for i in range(c + 1, 4):
            if abs(s[c0 + 8 * i + c]) > abs(s[c0 + 8 * piv + c]):
                piv = i
        d = s[c0 + 8 * piv + c]
        if d == 0.0 or d != d:
            return False
        if piv != c:
            for j in range(8):
                s[c0 + 8 * c + j], s[c0 + 8 * piv + j] = s[c0 + 8 * piv + j], s[c0 + 8 * c + j]
        for j in range(8):
            s[c0 + 8 * c + j] /= d
        for i in range(4):
            if i != c:
                f = s[c0 + 8 * i + c]
                if f != 0.0:
                    for j in range(8):
                        s[c0 + 8 * i + j] -= f * s[c0 + 8 * c + j]
    for i in range(4):
        acc = 0.0
        for j in range(4):
            s[c0 + 56 + 4 * i + j] = s[c0 + 8 * i + 4 + j]
            acc += s[c0 + 8 * i + 4 + j] * s[c0 + 48 + j]
        s[c0 + 52 + i] = acc
    return True


@inner
def _refine_add_row(p, po, s, o, t):
    """A window closed (its last sample at ``t``): its three equations into their direction bin."""
    f0, f1, f2 = s[o + RF_ACC6], s[o + RF_ACC6 + 1], s[o + RF_ACC6 + 2]
    w0, w1, w2 = s[o + RF_ACC6 + 3], s[o + RF_ACC6 + 4], s[o + RF_ACC6 + 5]
    # a = [−f | [wd]×] (3 × 4, row-major), y = m_end − m_start
    a = o + RF_SC + 80  # s[a:a + 12]
    s[a], s[a + 1], s[a + 2], s[a + 3] = -f0, 0.0, -w2, w1
    s[a + 4], s[a + 5], s[a + 6], s[a + 7] = -f1, w2, 0.0, -w0
    s[a + 8], s[a + 9], s[a + 10], s[a + 11] = -f2, -w1, w0, 0.0
    y0 = s[o + RF_M_LAST] - s[o + RF_M_START]
    y1 = s[o + RF_M_LAST + 1] - s[o + RF_M_START + 1]
    y2 = s[o + RF_M_LAST + 2] - s[o + RF_M_START + 2]
    turn = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    if s[o + RF_X_ON] != 0.0:
        x0, x1, x2, x3 = s[o + RF_X], s[o + RF_X + 1], s[o + RF_X + 2], s[o + RF_X + 3]
        e0 = y0 - (s[a] * x0 + s[a + 1] * x1 + s[a + 2] * x2 + s[a + 3] * x3)
        e1 = y1 - (s[a + 4] * x0 + s[a + 5] * x1 + s[a + 6] * x2 + s[a + 7] * x3)
        e2 = y2 - (s[a + 8] * x0 + s[a + 9] * x1 + s[a + 10] * x2 + s[a + 11] * x3)
        r2 = e0 * e0 + e1 * e1 + e2 * e2
        g = p[po + RP_GATE]
        if s[o + RF_S2_ON] != 0.0 and s[o + RF_N_ROWS] >= 30 and r2 > g * g * s[o + RF_S2]:
            return  # gated out
        if s[o + RF_S2_ON] == 0.0:
            s[o + RF_S2], s[o + RF_S2_ON] = r2, 1.0
        else:
            s2 = s[o + RF_S2]
            s[o + RF_S2] = s2 + 0.02 * (min(r2, 9.0 * s2) - s2)
    s[o + RF_N_ROWS] += 1.0
    if not turn > 0.0:
        return  # no turning: the window says nothing about h
    # the bin: per-axis sign pattern of the rotation axis, u and −u folded together
    q0 = 1 if w0 / turn > BIN_EDGE else (-1 if w0 / turn < -BIN_EDGE else 0)
    q1 = 1 if w1 / turn > BIN_EDGE else (-1 if w1 / turn < -BIN_EDGE else 0)
    q2 = 1 if w2 / turn > BIN_EDGE else (-1 if w2 / turn < -BIN_EDGE else 0)
    if q0 < 0 or (q0 == 0 and (q1 < 0 or (q1 == 0 and q2 < 0))):
        q0, q1, q2 = -q0, -q1, -q2
    b = (q0 + 1) * 9 + (q1 + 1) * 3 + (q2 + 1)
    tb = s[o + RF_TBIN + b]
    lam = math.exp(-(t - tb) / p[po + RP_AGE]) if tb > -np.inf else 0.0
    for i in range(4):  # n_b ← λ n_b + aᵀa, r_b ← λ r_b + aᵀy
        for j in range(4):
            aa = s[a + i] * s[a + j] + s[a + 4 + i] * s[a + 4 + j] + s[a + 8 + i] * s[a + 8 + j]
            s[o + RF_NN + b * 16 + i * 4 + j] = lam * s[o + RF_NN + b * 16 + i * 4 + j] + aa
        s[o + RF_RR + b * 4 + i] = lam * s[o + RF_RR + b * 4 + i] + (s[a + i] * y0 + s[a + 4 + i] * y1 + s[a + 8 + i] * y2)
    s[o + RF_YY + b] = lam * s[o + RF_YY + b] + (y0 * y0 + y1 * y1 + y2 * y2)
    s[o + RF_CNT + b] = lam * s[o + RF_CNT + b] + 1.0
    s[o + RF_TURN + b] = lam * s[o + RF_TURN + b] + turn
    s[o + RF_TBIN + b] = t


@inner
def _refine_solve(p, po, s, o, t):
    """Every ``solve_every_s``: the bins solved together; True when the solution passes and is taken."""
    if s[o + RF_T_SOLVE] == s[o + RF_T_SOLVE] and t - s[o + RF_T_SOLVE] < p[po + RP_EVERY]:
        return False
    s[o + RF_T_SOLVE] = t
    used = 0
    for b in range(N_BINS):
        if s[o + RF_CNT + b] > 0.5:
            used += 1
    if used < p[po + RP_MIN_BINS]:
        return False
    s[o + RF_SOLVES] += 1.0
    c0 = o + RF_SC
    n, r = c0 + 32, c0 + 48  # Σ w_b n_b (row-major), Σ w_b r_b
    fill(s, n, n + 20, 0.0)
    turn = rows = yy = 0.0
    for b in range(N_BINS):
        cnt = s[o + RF_CNT + b]
        if not cnt > 0.5:
            continue
        w = min(1.0, p[po + RP_CAP] / max(cnt, 1e-12))  # a bin counts at most bin_cap windows
        for i in range(4):
            for j in range(4):
                s[n + 4 * i + j] += w * s[o + RF_NN + b * 16 + i * 4 + j]
            s[r + i] += w * s[o + RF_RR + b * 4 + i]
        turn += w * s[o + RF_TURN + b]
        rows += w * cnt
        yy += w * s[o + RF_YY + b]
    if math.degrees(turn) < p[po + RP_MIN_TURN_DEG]:
        return False
    if not _solve4(s, c0):
        return False
    x, inv = c0 + 52, c0 + 56
    xr = xnx = 0.0
    for i in range(4):
        xr += s[x + i] * s[r + i]
        for j in range(4):
            xnx += s[x + i] * s[n + 4 * i + j] * s[x + j]
    ss = yy - 2.0 * xr + xnx
    sigma2 = max(ss, 0.0) / max(3.0 * rows - 4.0, 1.0)
    k = s[x]
    if not (math.isfinite(k) and abs(k - 1.0) <= p[po + RP_MAX_SCALE]):
        return False
    # h = c / k: J = [−c/k² | I/k], Σ_h = J (σ² n⁻¹) Jᵀ
    sig = c0  # the [n | I] scratch is free again: σ (3) at c0, J's row (4) at c0 + 4
    jac = c0 + 4
    smax = 0.0
    for i in range(3):
        fill(s, jac, jac + 4, 0.0)
        s[jac] = -s[x + 1 + i] / (k * k)
        s[jac + 1 + i] = 1.0 / k
        v = 0.0
        for a in range(4):
            for b in range(4):
                v += s[jac + a] * sigma2 * s[inv + 4 * a + b] * s[jac + b]
        si = math.sqrt(v) if v > 0.0 else (0.0 if v <= 0.0 else np.nan)
        s[sig + i] = si
        smax = si if (si > smax or si != si) else smax
    if not smax <= p[po + RP_MAX_SIGMA]:
        return False
    for i in range(4):
        s[o + RF_X + i] = s[x + i]
    s[o + RF_X_ON] = 1.0
    for i in range(3):
        s[o + RF_H + i] = s[x + 1 + i] / k
        s[o + RF_SIG + i] = s[sig + i]
    s[o + RF_H_ON] = s[o + RF_SIG_ON] = 1.0
    s[o + RF_SCALE] = k
    s[o + RF_ACCEPTED] += 1.0
    return True


@pyjit
def refine_update(p, po, s, o, t, mx, my, mz, wx, wy, wz):
    """One raw magnetometer sample (µT) with the latest gyroscope rate (rad/s); True when ``h`` changed."""
    if (mx + my + mz + wx + wy + wz) * 0.0 != 0.0:
        return False  # a NaN or infinite sample is left out (a NaN would poison its bin for good)
    cx, cy, cz = wy * mz - wz * my, wz * mx - wx * mz, wx * my - wy * mx  # ω × m
    changed = False
    if s[o + RF_T_PREV] != s[o + RF_T_PREV]:  # the first sample
        s[o + RF_ORIGIN], s[o + RF_WIN] = t, 0.0
        s[o + RF_M_START], s[o + RF_M_START + 1], s[o + RF_M_START + 2] = mx, my, mz
        fill(s, o + RF_ACC6, o + RF_ACC6 + 6, 0.0)
    else:
        win = math.floor((t - s[o + RF_ORIGIN]) / p[po + RP_WINDOW])
        if win != s[o + RF_WIN]:  # the window ends at the previous sample
            if s[o + RF_VOID] == 0.0:
                _refine_add_row(p, po, s, o, s[o + RF_T_PREV])
            changed = _refine_solve(p, po, s, o, s[o + RF_T_PREV])
            s[o + RF_WIN] = win
            for i in range(3):
                s[o + RF_M_START + i] = s[o + RF_M_LAST + i]
            fill(s, o + RF_ACC6, o + RF_ACC6 + 6, 0.0)
            s[o + RF_VOID] = 0.0
        dt = t - s[o + RF_T_PREV]
        if dt > p[po + RP_MAX_GAP]:
            s[o + RF_VOID] = 1.0
        h = 0.5 * dt  # trapezoids of ω × m and ω
        s[o + RF_ACC6] += (s[o + RF_PREV] + cx) * h
        s[o + RF_ACC6 + 1] += (s[o + RF_PREV + 1] + cy) * h
        s[o + RF_ACC6 + 2] += (s[o + RF_PREV + 2] + cz) * h
        s[o + RF_ACC6 + 3] += (s[o + RF_PREV + 3] + wx) * h
        s[o + RF_ACC6 + 4] += (s[o + RF_PREV + 4] + wy) * h
        s[o + RF_ACC6 + 5] += (s[o + RF_PREV + 5] + wz) * h
    s[o + RF_T_PREV] = t
    s[o + RF_M_LAST], s[o + RF_M_LAST + 1], s[o + RF_M_LAST + 2] = mx, my, mz
    s[o + RF_PREV], s[o + RF_PREV + 1], s[o + RF_PREV + 2] = cx, cy, cz
    s[o + RF_PREV + 3], s[o + RF_PREV + 4], s[o + RF_PREV + 5] = wx, wy, wz
    return changed


