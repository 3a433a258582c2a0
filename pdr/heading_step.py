r"""The heading step, written once and compiled: every causal heading stage, one event at a time.

The stages of DESIGN.md "Causal core, batch on top", as plain functions over float64 arrays and
scalars (``@njit(cache=True)``, no Python objects inside), in the order an event meets them:

1. **tilt** (:class:`pdr.motion.attitude.TiltFilter`): gyro-aided gravity, ``g ← R(−ω Δt) g`` per gyroscope
   sample, ``g ← g + β (a − g)`` per accelerometer sample;
2. **gyroscope bias** (:class:`pdr.motion.attitude.GyroBias`): ``b ← b + α (ω − b)`` on still samples;
3. **hard-iron refinement** (:class:`pdr.calibration.online.HardIronRefiner`): windows of
   ``Δm = −k ∫ω × m dt + (∫ω dt) × c`` in 27 direction bins, solved every ``solve_every_s``;
4. **compass and field check**: ``m_cal = S (m_raw − h)``, the azimuth of the walking axis
   (:func:`pdr.frames.walking_axis_device`) about the tilt's up, strength and dip against the
   model's or the running medians (:func:`check_update`, :func:`check_close`);
5. **heading filter** (:class:`pdr.heading.fusion.HeadingFilter`): the two-state Kalman filter at nodes
   every ``fusion.dt_s``, between nodes the heading follows the gyroscope;
6. **intake**: the reorder buffer (``reorder_window_s``), late samples, strays and sessions.

:class:`pdr.HeadingProvider` calls :func:`provider_call` once per ``update`` call;
:func:`pdr.heading.batch.replay_heading` calls :func:`batch_run`, the very same :func:`intake_push`
in one compiled loop over the whole recording's merged event stream. So batch = streaming, by
construction. With ``NUMBA_DISABLE_JIT=1`` in the environment numba leaves every function as
the Python written here: the readable (and ~100× slower) path, with the same numbers.

State layout
------------
``par`` (float64, :data:`N_PAR`): the configuration, ``P_*`` indices then the refiner's block at
:data:`PO_RF` (``RP_*``). ``st`` (float64, :data:`N_ST`): one block per stage at ``O_TL`` (tilt,
``TL_*``), ``O_BI`` (bias, ``BI_*``), ``O_KF`` (filter, ``KF_*``), ``O_CK`` (field check, ``CK_*``,
with its two histograms), ``O_RF`` (refiner, ``RF_*``), ``O_CO`` (the core: gyro integral, node
sums, ``CO_*``) and ``O_IN`` (intake, ``IN_*``). ``None`` is NaN for times; flags are 0.0 / 1.0.
``q`` (cap, 5): the reorder buffer, rows ``(t, kind, x, y, z)`` sorted by (time, kind, arrival);
``out`` (cap + 16, :data:`N_ROW`): the rows an intake call writes (``R_*`` columns).

Units: times s, accelerometer m/s², gyroscope rad/s, field µT, angles rad unless ``_DEG``.
Every index constant lives in this file: numba's cache is keyed on this file alone.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


def _compiled(**options):  # noqa: ANN003, ANN202
    """``njit(cache=True)``; where numba finds no writable cache folder at all, compiled per process instead.

    numba writes its cache beside this file (``__pycache__``), or where that folder is read-only
    (a system site-packages) in its user cache folder (``$NUMBA_CACHE_DIR``, else ``~/.cache/numba``);
    with neither writable it refuses ``cache=True`` at decoration, and then the step is compiled
    in every process rather than not at all.
    """

    def deco(f):  # noqa: ANN001, ANN202
        try:
            return njit(cache=True, nogil=True, **options)(f)
        except RuntimeError:  # "cannot cache function ...: no locator available"
            return njit(cache=False, nogil=True, **options)(f)

    return deco


# The per-event functions allocate nothing and run without numba's reference counting (_nrt=False):
# with it every call between compiled functions counts the references of each array it passes
# (atomic operations, ~50–100 ns a call here, most of an event's cost). The few that allocate
# (the entry points) keep it.
_jit = _compiled(_nrt=False)  # called from Python too
_inner = _compiled(_nrt=False, no_cpython_wrapper=True, no_cfunc_wrapper=True)  # from compiled code only
_once = _compiled(_nrt=False, no_cpython_wrapper=True, no_cfunc_wrapper=True, inline="always")  # one call site
_alloc = _compiled()  # allocates arrays: reference counting on



ACC, GYRO, MAG, MAG_UNCAL = 0, 1, 2, 3  # event kinds; also the order of equal times
G0_MPS2 = 9.80665
MIN_START_ACC_MPS2 = 2.0
SESSION_CONFIRM = 3  # samples beyond a long gap that start a new session (fewer: strays)
FIRST_GUESS_VAR = math.radians(90.0) ** 2  # variance of a first north from a refused compass
TWO_PI = 2.0 * math.pi
B0 = math.radians(60.0)  # pdr.frames.UPRIGHT_BLEND_START_DEG
BW = math.radians(90.0 - 60.0)  # UPRIGHT_BLEND_END_DEG − START
SIN_B0 = math.sin(B0)
TOTAL_BIN_UT, TOTAL_BINS = 0.5, 500  # running field-strength histogram: 0..250 µT
DIP_BIN_DEG, DIP_BINS = 0.5, 360  # running dip histogram: −90..90°
MODEL_FIT_MIN = 0.10  # the model's dip band must have held this share of the samples, else running
N_BINS = 27  # refiner direction bins: 3 × 3 × 3 sign patterns
BIN_EDGE = 0.38  # |u_i| above this counts as + or −

# --- par: configuration ------------------------------------------------------------------------
(P_TILT_TAU, P_TILT_BAND, P_TILT_RATE2, P_TILT_MAX_DT,
 P_BIAS_ON, P_BIAS_RATE2, P_BIAS_ACC, P_BIAS_MIN_S, P_BIAS_TAU,
 P_REF_ON, P_CAL_ON, P_CAL_MODE, P_H0, _P_H0Y, _P_H0Z, P_S) = range(16)  # P_S: 9 (row-major S)
(P_HC, _P_HCY, P_HM, _P_HM1, _P_HM2, _P_HM3,  # 2-D block: centre (2), matrix (2 × 2)
 P_AXIS_ON, P_AXIS, _P_AY, _P_AZ, P_USE_RAW, P_OS_ONLY,
 P_KF_QH, P_KF_QB, P_KF_G2, P_KF_RESET, P_KF_P11_0,
 P_CK_TOL_B, P_CK_TOL_D, P_CK_MODEL_B, P_CK_MODEL_B_ON, P_CK_MODEL_D, P_CK_MODEL_D_ON, P_CK_WARMUP,
 P_DT, P_MIN_FRAC, P_SIG_C2, P_TUMBLE_W, P_TUMBLE_K2, P_OFF, P_WINDOW, P_MAX_GAP,
 P_ALL_ROWS) = range(P_S + 9, P_S + 9 + 33)
PO_RF = P_ALL_ROWS + 1  # the refiner's parameter block
(RP_WINDOW, RP_MAX_GAP, RP_AGE, RP_CAP, RP_EVERY, RP_MIN_BINS, RP_MIN_TURN_DEG, RP_MAX_SCALE,
 RP_MAX_SIGMA, RP_GATE, RP_PRIOR_ON, RP_PRIOR) = range(12)  # RP_PRIOR: 3
N_RP = RP_PRIOR + 3
N_PAR = PO_RF + N_RP
CAL_3D, CAL_SENSOR_XY, CAL_HORIZONTAL = 0, 1, 2  # P_CAL_MODE

# --- st: state, one block per stage -----------------------------------------------------------
(TL_GX, TL_GY, TL_GZ, TL_READY, TL_T_ACC, TL_T_GYRO, TL_W2, TL_TURN, TL_C, TL_S, TL_KX, TL_KY, TL_KZ,
 TL_ACC_DEV) = range(14)
N_TL = 14
BI_BX, BI_BY, BI_BZ, BI_T_PREV, BI_SINCE, BI_ACC_DEV = range(6)
N_BI = 6
KF_PSI, KF_B, KF_P00, KF_P01, KF_P11, KF_INIT, KF_USED, KF_REFUSED = range(8)
N_KF = 8
CK_N, CK_N_CLOSED, CK_REF_B, CK_REF_B_ON, CK_REF_D, CK_REF_D_ON, CK_RUNNING, CK_HIST_B = range(8)
CK_HIST_D = CK_HIST_B + TOTAL_BINS
N_CK = CK_HIST_D + DIP_BINS
(RF_X, _RF_X1, _RF_X2, _RF_X3, RF_X_ON, RF_H, _RF_H1, _RF_H2, RF_H_ON, RF_SCALE, RF_SIG, _RF_S1, _RF_S2,
 RF_SIG_ON, RF_S2, RF_S2_ON, RF_N_ROWS, RF_SOLVES, RF_ACCEPTED, RF_T_SOLVE, RF_T_PREV, RF_ORIGIN, RF_WIN,
 RF_ACC6) = range(24)
RF_M_START = RF_ACC6 + 6
RF_M_LAST = RF_M_START + 3
RF_VOID = RF_M_LAST + 3
RF_PREV = RF_VOID + 1  # 6: ω × m and ω of the previous sample
RF_NN = RF_PREV + 6  # 27 × 16 normal matrices
RF_RR = RF_NN + N_BINS * 16  # 27 × 4
RF_YY = RF_RR + N_BINS * 4
RF_CNT = RF_YY + N_BINS
RF_TURN = RF_CNT + N_BINS
RF_TBIN = RF_TURN + N_BINS
RF_SC = RF_TBIN + N_BINS  # scratch of a solve (96): [n | I] 32, n 16, r 4, x 4, n⁻¹ 16, a row 12
N_RF = RF_SC + 96
(CO_H, _CO_H1, _CO_H2, CO_WL, _CO_WL1, _CO_WL2, CO_G, CO_T0, CO_NODE, CO_NODE_END, CO_G_NODE, CO_T_NODE,
 CO_CS, CO_SN, CO_CS_ALL, CO_SN_ALL, CO_N_MAG, CO_N_OK, CO_N_FIN, CO_TUMBLE, CO_HAVE_MAG, CO_SAW_OS,
 CO_MAG_OS, CO_A1, _CO_A1Y, _CO_A1Z, CO_MAG_BAD, CO_LAST_NODE, CO_NODES_LOGGED, CO_SESSION, CO_TOT_MAG,
 CO_TOT_OK, CO_HAD_RAW) = range(33)
N_CO = 33
(IN_NEWEST, IN_RELEASED, IN_LATE, IN_SESSIONS, IN_STRAYS, IN_N_JUMP, IN_QH, IN_QN, IN_JUMP) = range(9)
IN_WORK = IN_JUMP + 5 * SESSION_CONFIRM  # the samples one push is working through (≤ 8)
IN_REST = IN_WORK + 5 * 8  # room to move them
N_IN = IN_REST + 5 * 8
O_TL = 0
O_BI = O_TL + N_TL
O_KF = O_BI + N_BI
O_CK = O_KF + N_KF
O_RF = O_CK + N_CK
O_CO = O_RF + N_RF
O_IN = O_CO + N_CO
N_ST = O_IN + N_IN

# --- out rows (per gyroscope sample) and the node log -------------------------------------------
(R_T, R_HEAD_RAD, R_DEV_RAD, R_ACC_DEG, R_DISTURBED, R_VALID, R_CAL, R_UX, R_UY, R_UZ, R_G, R_NODE,
 R_SESSION, R_HEAD_DEG, R_DEV_DEG) = range(15)
N_ROW = 15
CAL_OS, CAL_REFINED, CAL_GIVEN = 0.0, 1.0, 2.0  # R_CAL: "os", "refined:gyro-hard-iron", the calibration's
(N_PSI, N_B, N_P00, N_P01, N_P11, N_PSI_P, N_B_P, N_P00_P, N_P01_P, N_P11_P, N_INIT, N_USED, N_T_END,
 N_G_END, N_SESSION, N_RUNNING) = range(16)
N_NODE = 16
Q_COLS = 5
OUT_SLACK = 16  # out rows beyond the reorder buffer's capacity (the last one: the newest estimate)


@_jit
def fill(a, start, stop, value):
    """``a[start:stop] = value``, as a loop (a slice assignment costs numba seconds to compile)."""
    for i in range(start, stop):
        a[i] = value


# === 1. tilt ====================================================================================
@_jit
def tilt_reset(s, o):
    """Forget the tilt (no gravity yet)."""
    fill(s, o, o + N_TL, 0.0)
    s[o + TL_T_ACC] = np.nan
    s[o + TL_T_GYRO] = np.nan
    s[o + TL_ACC_DEV] = np.inf


@_jit
def tilt_correct(p, s, o, t, ax, ay, az):
    """Accelerometer sample: ``g ← g + β (a − g)``, ``β = (1 − e^(−Δt/τ)) / (1 + (dev/σ_a)²) / (1 + |ω|²/ω₀²)``."""
    norm = math.sqrt(ax * ax + ay * ay + az * az)
    dev = norm - G0_MPS2
    s[o + TL_ACC_DEV] = dev if dev >= 0.0 else -dev
    if s[o + TL_READY] == 0.0:
        if norm > MIN_START_ACC_MPS2:  # a zero (or glitched) first sample does not start the tilt
            s[o + TL_GX], s[o + TL_GY], s[o + TL_GZ] = ax, ay, az
            s[o + TL_READY], s[o + TL_T_ACC] = 1.0, t
        return
    dt = t - s[o + TL_T_ACC]
    dt = 0.0 if dt < 0.0 else (1.0 if dt > 1.0 else dt)
    s[o + TL_T_ACC] = t
    da = dev / p[P_TILT_BAND]
    beta = -math.expm1(-dt / p[P_TILT_TAU]) / ((1.0 + da * da) * (1.0 + s[o + TL_W2] / p[P_TILT_RATE2]))
    s[o + TL_GX] += beta * (ax - s[o + TL_GX])
    s[o + TL_GY] += beta * (ay - s[o + TL_GY])
    s[o + TL_GZ] += beta * (az - s[o + TL_GZ])


@_jit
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
    gx, gy, gz = s[o + TL_GX], s[o + TL_GY], s[o + TL_GZ]
    kg = (kx * gx + ky * gy + kz * gz) * (1.0 - c)
    # R(−θ k) g = g cosθ − (k × g) sinθ + k (k·g)(1 − cosθ)
    s[o + TL_GX] = gx * c - (ky * gz - kz * gy) * sn + kx * kg
    s[o + TL_GY] = gy * c - (kz * gx - kx * gz) * sn + ky * kg
    s[o + TL_GZ] = gz * c - (kx * gy - ky * gx) * sn + kz * kg
    return dt


@_alloc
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
@_jit
def bias_reset(s, o):
    """Forget the bias."""
    fill(s, o, o + N_BI, 0.0)
    s[o + BI_T_PREV] = np.nan
    s[o + BI_SINCE] = np.nan
    s[o + BI_ACC_DEV] = np.inf


@_jit
def bias_correct(p, s, o, t, wx, wy, wz):
    """Gyroscope sample → ``ω − b`` (the bias before it); ``b ← b + α (ω − b)`` when still long enough."""
    ox, oy, oz = wx - s[o + BI_BX], wy - s[o + BI_BY], wz - s[o + BI_BZ]
    if s[o + BI_T_PREV] != s[o + BI_T_PREV]:
        dt = 0.0
    else:
        dt = t - s[o + BI_T_PREV]
        dt = 0.0 if dt < 0.0 else (1.0 if dt > 1.0 else dt)
    s[o + BI_T_PREV] = t
    still = (wx * wx + wy * wy + wz * wz) < p[P_BIAS_RATE2] and s[o + BI_ACC_DEV] < p[P_BIAS_ACC]
    if not still:
        s[o + BI_SINCE] = np.nan
        return ox, oy, oz
    if s[o + BI_SINCE] != s[o + BI_SINCE]:
        s[o + BI_SINCE] = t
    if t - s[o + BI_SINCE] >= p[P_BIAS_MIN_S] and dt > 0.0:
        a = -math.expm1(-dt / p[P_BIAS_TAU])
        s[o + BI_BX] += a * (wx - s[o + BI_BX])
        s[o + BI_BY] += a * (wy - s[o + BI_BY])
        s[o + BI_BZ] += a * (wz - s[o + BI_BZ])
    return ox, oy, oz


# === 3. hard-iron refinement ====================================================================
@_jit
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


@_inner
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


@_inner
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


@_inner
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


@_jit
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


# === 4. field check =============================================================================
# A calibrated sample is accepted when | |B| − B_ref | ≤ max_field_dev_ut and | dip − dip_ref | ≤
# max_dip_dev_deg. The references come from the World Magnetic Model (or a 3-D calibration's own
# field) when given; the samples seen so far fill running histograms of strength and dip, whose
# medians stand in where no model is given; after warmup_samples the running strength also
# replaces the model's where the two disagree by more than the band (a steel building, an OS
# calibration reading low: CK_RUNNING). The model's dip is kept (a scale error does not move the
# dip, a long disturbed stretch must not teach it), unless its band has held under 10 % of the
# samples: then the model does not fit the recording and the running dip stands in. The
# references move only at check_close (each filter node).
@_inner
def check_reset(p, s, o):
    """Forget the running histograms; the model's references in force."""
    fill(s, o, o + N_CK, 0.0)
    s[o + CK_N_CLOSED] = -1.0
    s[o + CK_REF_B], s[o + CK_REF_B_ON] = p[P_CK_MODEL_B], p[P_CK_MODEL_B_ON]
    s[o + CK_REF_D], s[o + CK_REF_D_ON] = p[P_CK_MODEL_D], p[P_CK_MODEL_D_ON]
    s[o + CK_RUNNING] = 1.0 - p[P_CK_MODEL_B_ON]


@_inner
def check_update(p, s, o, total, dip):
    """One sample: ``| |B| − B_ref | ≤ tol_b`` and ``| dip − dip_ref | ≤ tol_d`` (and recorded)."""
    if total == total:
        i = int(total / TOTAL_BIN_UT)
        i = i if 0 <= i < TOTAL_BINS else (0 if i < 0 else TOTAL_BINS - 1)
        s[o + CK_HIST_B + i] += 1.0
        s[o + CK_N] += 1.0
        if dip == dip:
            j = int((dip + 90.0) / DIP_BIN_DEG)
            j = j if 0 <= j < DIP_BINS else (0 if j < 0 else DIP_BINS - 1)
            s[o + CK_HIST_D + j] += 1.0
    ok = s[o + CK_REF_B_ON] == 0.0 or abs(total - s[o + CK_REF_B]) <= p[P_CK_TOL_B]
    if s[o + CK_REF_D_ON] != 0.0:
        ok = ok and abs(dip - s[o + CK_REF_D]) <= p[P_CK_TOL_D]
    return ok


@_inner
def _hist_median(s, start, bins, width, lo):
    """Median (bin centre) of a histogram block, NaN when empty."""
    tot = 0.0
    for i in range(bins):
        tot += s[start + i]
    if tot == 0.0:
        return np.nan
    c = 0.0
    for i in range(bins):
        c += s[start + i]
        if c >= 0.5 * tot:
            return lo + (i + 0.5) * width
    return lo + (bins - 0.5) * width


@_inner
def check_close(p, s, o):
    """A filter node ends: the references re-evaluated from the histograms (after the warm-up)."""
    n = s[o + CK_N]
    if n < p[P_CK_WARMUP] or n == s[o + CK_N_CLOSED]:
        return  # before the warm-up the model's; nothing new seen: the references stand
    s[o + CK_N_CLOSED] = n
    mb = _hist_median(s, o + CK_HIST_B, TOTAL_BINS, TOTAL_BIN_UT, 0.0)
    md = _hist_median(s, o + CK_HIST_D, DIP_BINS, DIP_BIN_DEG, -90.0)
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
            n_d = band = 0.0
            lo = max(int((model_d - p[P_CK_TOL_D] + 90.0) / DIP_BIN_DEG), 0)
            hi = min(int((model_d + p[P_CK_TOL_D] + 90.0) / DIP_BIN_DEG) + 1, DIP_BINS)
            for j in range(DIP_BINS):
                n_d += s[o + CK_HIST_D + j]
                if lo <= j < hi:
                    band += s[o + CK_HIST_D + j]
            if n_d > 0.0 and band < MODEL_FIT_MIN * n_d:
                s[o + CK_REF_D], running = md, 1.0
    elif md == md:
        s[o + CK_REF_D], s[o + CK_REF_D_ON] = md, 1.0
    else:
        s[o + CK_REF_D_ON] = 0.0
    s[o + CK_RUNNING] = running


# === 5. heading filter ==========================================================================
@_jit
def kf_reset(p, s, o):
    """Uninitialised: no north, bias 0, ``P = diag(π², σ_b0²)``."""
    fill(s, o, o + N_KF, 0.0)
    s[o + KF_P00], s[o + KF_P11] = math.pi * math.pi, p[P_KF_P11_0]


@_jit
def kf_predict(p, s, o, du, dt, extra):
    """``x = F x + B u`` with ``F = [[1, −dt], [0, 1]]``, ``B u = [Δu, 0]``; ``P = F P F' + Q``."""
    s[o + KF_PSI] = s[o + KF_PSI] + du - s[o + KF_B] * dt
    p00, p01, p11 = s[o + KF_P00], s[o + KF_P01], s[o + KF_P11]
    # Q = diag(q_h dt, q_b dt), plus the tumbling variance on the heading
    s[o + KF_P00] = p00 - 2.0 * dt * p01 + dt * dt * p11 + p[P_KF_QH] * dt + extra
    s[o + KF_P01] = p01 - dt * p11
    s[o + KF_P11] = p11 + p[P_KF_QB] * dt


@_jit
def kf_update(p, s, o, z, r, dt):
    """Compass measurement ``z`` (rad) of variance ``R``: gated at ``gate_sigma``; True when used."""
    if s[o + KF_INIT] == 0.0:  # first fix of north: x0 = [z, 0], P0 = diag(R, σ_b0²)
        s[o + KF_PSI], s[o + KF_B] = z, 0.0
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


# === walking axis ===============================================================================
@_jit
def walk_axis_yz(uy):
    """:func:`pdr.frames.walking_axis_device` for a unit up: (axis_y, axis_z) (axis_x is 0)."""
    if uy <= SIN_B0:
        return 1.0, 0.0  # pitch at most 60°: device +y exactly
    sp = uy if uy <= 1.0 else 1.0
    tt = (math.asin(sp) - B0) / BW
    if tt <= 0.0:
        return 1.0, 0.0
    if tt >= 1.0:
        return 0.0, -1.0
    f = tt * tt * (3.0 - 2.0 * tt)
    fc = f * math.sqrt(max(1.0 - sp * sp, 0.0))
    s = fc / (fc + (1.0 - f) * sp)
    return 1.0 - s, 0.0 - s


@_inner
def _axis(p, uy):
    """The tracked device axis: the fixed one, or the walking axis at up ``(·, uy, ·)``."""
    if p[P_AXIS_ON] != 0.0:
        return p[P_AXIS], p[P_AXIS + 1], p[P_AXIS + 2]
    ay, az = walk_axis_yz(uy)
    return 0.0, ay, az


@_inner
def axis_turn(ux, uy, uz, ax, ay, az):
    """Clockwise angle about up from device +y's horizontal direction to the axis ``a``'s, rad."""
    if az == 0.0 and ax == 0.0:
        return 0.0
    # up·(y × a) with y × a = (a_z, 0, −a_x); y_h · a_h = a_y − u_y (u·a)
    return -math.atan2(ux * az - uz * ax, ay - uy * (ux * ax + uy * ay + uz * az))


@_alloc
def axis_turn_rows(u, a, out):
    """:func:`axis_turn` per row of unit ups ``u`` (N, 3) and axes ``a`` (N, 3)."""
    for i in range(u.shape[0]):
        out[i] = axis_turn(u[i, 0], u[i, 1], u[i, 2], a[i, 0], a[i, 1], a[i, 2])


@_once
def _axis_turned(p, st, px, py, pz, uy):
    """Azimuth change of the tracked axis over one gyroscope sample (exact kinematics, no yaw).

    The body turns by ``E = exp([ω Δt]×)`` (the tilt's turn of this sample); in the levelled
    frame of the previous up ``p`` the axis goes from ``a(p)`` to ``E a(u)``: the change is the
    clockwise angle about ``p`` between their horizontal parts (``−ω·û Δt`` for a horizontal axis).
    """
    ax0, ay0, az0 = _axis(p, py)
    ax1, ay1, az1 = _axis(p, uy)
    st[O_CO + CO_A1], st[O_CO + CO_A1 + 1], st[O_CO + CO_A1 + 2] = ax1, ay1, az1
    if st[O_TL + TL_TURN] != 0.0:  # Rodrigues: E a = a cosθ + (k × a) sinθ + k (k·a)(1 − cosθ)
        c, sn = st[O_TL + TL_C], st[O_TL + TL_S]
        kx, ky, kz = st[O_TL + TL_KX], st[O_TL + TL_KY], st[O_TL + TL_KZ]
        ka = (kx * ax1 + ky * ay1 + kz * az1) * (1.0 - c)
        bx = ax1 * c + (ky * az1 - kz * ay1) * sn + kx * ka
        by = ay1 * c + (kz * ax1 - kx * az1) * sn + ky * ka
        bz = az1 * c + (kx * ay1 - ky * ax1) * sn + kz * ka
    else:
        bx, by, bz = ax1, ay1, az1
    d0 = ax0 * px + ay0 * py + az0 * pz
    h0x, h0y, h0z = ax0 - d0 * px, ay0 - d0 * py, az0 - d0 * pz
    d1 = bx * px + by * py + bz * pz
    h1x, h1y, h1z = bx - d1 * px, by - d1 * py, bz - d1 * pz
    cr = px * (h0y * h1z - h0z * h1y) + py * (h0z * h1x - h0x * h1z) + pz * (h0x * h1y - h0y * h1x)
    return -math.atan2(cr, h0x * h1x + h0y * h1y + h0z * h1z)


# === the core: one event through the stages =====================================================
@_inner
def core_reset(p, st):
    """Every stage back to its start (a new recording or session)."""
    tilt_reset(st, O_TL)
    bias_reset(st, O_BI)
    kf_reset(p, st, O_KF)
    check_reset(p, st, O_CK)
    refine_reset(p, PO_RF, st, O_RF)
    keep = st[O_CO + CO_NODES_LOGGED], st[O_CO + CO_SESSION], st[O_CO + CO_TOT_MAG], st[O_CO + CO_TOT_OK], st[O_CO + CO_HAD_RAW]
    fill(st, O_CO, O_CO + N_CO, 0.0)
    st[O_CO + CO_NODES_LOGGED], st[O_CO + CO_SESSION], st[O_CO + CO_TOT_MAG], st[O_CO + CO_TOT_OK], st[O_CO + CO_HAD_RAW] = keep
    for i in range(3):
        st[O_CO + CO_H + i] = p[P_H0 + i]
    st[O_CO + CO_T0] = np.nan
    st[O_CO + CO_NODE_END] = np.inf
    st[O_CO + CO_A1 + 1] = 1.0
    st[O_CO + CO_LAST_NODE] = -1.0


@_once
def _close_nodes(p, st, t, nodes):
    """Close every filter node that ends before ``t``: predict, update with the node's compass sums."""
    dt = p[P_DT]
    while t > st[O_CO + CO_NODE_END]:
        log = int(st[O_CO + CO_NODES_LOGGED])
        kf_predict(p, st, O_KF, st[O_CO + CO_G] - st[O_CO + CO_G_NODE], dt, p[P_TUMBLE_K2] * st[O_CO + CO_TUMBLE] * st[O_CO + CO_TUMBLE])
        if log < nodes.shape[0]:
            for i in range(5):
                nodes[log, N_PSI_P + i] = st[O_KF + KF_PSI + i]
            nodes[log, N_RUNNING] = st[O_CK + CK_RUNNING]
        n_mag, n_ok = st[O_CO + CO_N_MAG], st[O_CO + CO_N_OK]
        frac = n_ok / n_mag if n_mag > 0.0 else 0.0
        if n_ok > 0.0 and frac >= p[P_MIN_FRAC]:
            cs, sn = st[O_CO + CO_CS], st[O_CO + CO_SN]
            z = math.atan2(sn, cs) + st[O_CO + CO_G]
            # R = σ_c² / f, inflated by 1 / R̄² (R̄: mean resultant length of compass − gyro)
            rbar = math.sqrt(cs * cs + sn * sn) / n_ok
            kf_update(p, st, O_KF, z, p[P_SIG_C2] / frac / max(rbar, 0.05) ** 2, dt)
        elif st[O_KF + KF_INIT] == 0.0 and st[O_CO + CO_N_FIN] > 0.0:
            # no north yet and the field check refuses: a first guess from the compass anyway
            z = math.atan2(st[O_CO + CO_SN_ALL], st[O_CO + CO_CS_ALL]) + st[O_CO + CO_G]
            kf_update(p, st, O_KF, z, FIRST_GUESS_VAR, dt)
            st[O_KF + KF_USED] = 0.0
        else:
            st[O_KF + KF_USED] = 0.0
        check_close(p, st, O_CK)
        if log < nodes.shape[0]:
            for i in range(5):
                nodes[log, N_PSI + i] = st[O_KF + KF_PSI + i]
            nodes[log, N_INIT], nodes[log, N_USED] = st[O_KF + KF_INIT], st[O_KF + KF_USED]
            nodes[log, N_T_END], nodes[log, N_G_END] = st[O_CO + CO_NODE_END], st[O_CO + CO_G]
            nodes[log, N_SESSION] = st[O_CO + CO_SESSION]
        st[O_CO + CO_NODES_LOGGED] = log + 1
        st[O_CO + CO_LAST_NODE] = log
        st[O_CO + CO_G_NODE], st[O_CO + CO_T_NODE] = st[O_CO + CO_G], st[O_CO + CO_NODE_END]
        st[O_CO + CO_NODE] += 1.0
        st[O_CO + CO_NODE_END] = st[O_CO + CO_T0] + (st[O_CO + CO_NODE] + 1.0) * dt
        st[O_CO + CO_CS] = st[O_CO + CO_SN] = st[O_CO + CO_CS_ALL] = st[O_CO + CO_SN_ALL] = 0.0
        st[O_CO + CO_N_MAG] = st[O_CO + CO_N_OK] = st[O_CO + CO_N_FIN] = 0.0
        st[O_CO + CO_TUMBLE] = 0.0


@_once
def _estimate(p, st, t, ux, uy, uz, out, r):
    """The estimate after a gyroscope sample, into row ``r`` of ``out`` (``R_*`` columns)."""
    tau = t - st[O_CO + CO_T_NODE]
    psi = st[O_KF + KF_PSI] + (st[O_CO + CO_G] - st[O_CO + CO_G_NODE]) - st[O_KF + KF_B] * tau + p[P_OFF]
    ax, ay, az = st[O_CO + CO_A1], st[O_CO + CO_A1 + 1], st[O_CO + CO_A1 + 2]
    dev = psi if (az == 0.0 and ax == 0.0) else psi - axis_turn(ux, uy, uz, ax, ay, az)
    if st[O_KF + KF_INIT] != 0.0:  # 1-σ after the last node
        pv = st[O_KF + KF_P00] - 2.0 * tau * st[O_KF + KF_P01] + tau * tau * st[O_KF + KF_P11] + p[P_KF_QH] * tau
        acc = math.degrees(math.sqrt(pv)) if pv > 0.0 else 0.0
        acc = acc if acc < 180.0 else 180.0
    else:
        acc = 180.0
    out[r, R_T], out[r, R_HEAD_RAD], out[r, R_DEV_RAD], out[r, R_ACC_DEG] = t, psi, dev, acc
    if p[P_ALL_ROWS] == 0.0:  # the provider's degrees (the batch keeps the unwrapped radians)
        h = math.degrees(psi % TWO_PI)  # [0, 360), 360 folded to 0
        d = math.degrees(dev % TWO_PI)
        out[r, R_HEAD_DEG] = 0.0 if h >= 360.0 else h
        out[r, R_DEV_DEG] = 0.0 if d >= 360.0 else d
    out[r, R_DISTURBED] = 1.0 if (st[O_CO + CO_MAG_BAD] != 0.0 or (st[O_KF + KF_INIT] != 0.0 and st[O_KF + KF_USED] == 0.0)) else 0.0
    out[r, R_VALID] = st[O_CO + CO_HAVE_MAG]
    if st[O_CO + CO_MAG_OS] != 0.0:
        out[r, R_CAL] = CAL_OS
    elif p[P_REF_ON] != 0.0 and st[O_RF + RF_ACCEPTED] > 0.0:
        out[r, R_CAL] = CAL_REFINED
    else:
        out[r, R_CAL] = CAL_GIVEN
    out[r, R_UX], out[r, R_UY], out[r, R_UZ] = ux, uy, uz
    out[r, R_G], out[r, R_NODE], out[r, R_SESSION] = st[O_CO + CO_G], st[O_CO + CO_LAST_NODE], st[O_CO + CO_SESSION]


@_once
def _gyro(p, st, t, x, y, z, out, r):
    """A gyroscope sample: bias, tilt, the axis's turn; True when an estimate row was written."""
    if p[P_BIAS_ON] != 0.0:
        x, y, z = bias_correct(p, st, O_BI, t, x, y, z)
    st[O_CO + CO_WL], st[O_CO + CO_WL + 1], st[O_CO + CO_WL + 2] = x, y, z
    ready = st[O_TL + TL_READY] != 0.0 and st[O_CO + CO_T0] == st[O_CO + CO_T0]
    px = py = pz = 0.0
    if ready:
        gx, gy, gz = st[O_TL + TL_GX], st[O_TL + TL_GY], st[O_TL + TL_GZ]
        inv = 1.0 / math.sqrt(gx * gx + gy * gy + gz * gz)
        px, py, pz = gx * inv, gy * inv, gz * inv  # up before this sample's turn
    dt = tilt_predict(p, st, O_TL, t, x, y, z)
    if st[O_TL + TL_READY] == 0.0:
        return False
    gx, gy, gz = st[O_TL + TL_GX], st[O_TL + TL_GY], st[O_TL + TL_GZ]
    inv = 1.0 / math.sqrt(gx * gx + gy * gy + gz * gz)
    ux, uy, uz = gx * inv, gy * inv, gz * inv
    if not ready:  # the first gyroscope sample with a tilt: the nodes start here
        st[O_CO + CO_T0], st[O_CO + CO_T_NODE] = t, t
        st[O_CO + CO_NODE_END] = t + p[P_DT]
        st[O_CO + CO_A1], st[O_CO + CO_A1 + 1], st[O_CO + CO_A1 + 2] = _axis(p, uy)
    else:
        st[O_CO + CO_G] += _axis_turned(p, st, px, py, pz, uy)
        if p[P_TUMBLE_K2] > 0.0:
            wv = x * px + y * py + z * pz
            wh = math.sqrt(max(x * x + y * y + z * z - wv * wv, 0.0))  # rate about horizontal axes
            if wh > p[P_TUMBLE_W]:
                st[O_CO + CO_TUMBLE] += (wh - p[P_TUMBLE_W]) * dt
    if st[O_CO + CO_HAVE_MAG] == 0.0 and p[P_ALL_ROWS] == 0.0:
        return False
    _estimate(p, st, t, ux, uy, uz, out, r)
    return True


@_inner
def _horizontal(p, x, y, z, ux, uy, uz):
    """A 2-D calibration's horizontal vector (level right, forward), µT: ``S (m − h)``, then eq. 5 and its block."""
    dx, dy, dz = x - p[P_H0], y - p[P_H0 + 1], z - p[P_H0 + 2]
    mx = p[P_S] * dx + p[P_S + 1] * dy + p[P_S + 2] * dz
    my = p[P_S + 3] * dx + p[P_S + 4] * dy + p[P_S + 5] * dz
    mz = p[P_S + 6] * dx + p[P_S + 7] * dy + p[P_S + 8] * dz
    if p[P_CAL_MODE] == CAL_SENSOR_XY:
        return mx, my
    rxz2 = ux * ux + uz * uz
    rxz = math.sqrt(rxz2)
    g = math.sqrt(rxz2 + uy * uy)
    if not (rxz > 0.0 and g > 0.0):
        return np.nan, np.nan
    sp, cp = -ux / rxz, uz / rxz  # sin, cos roll
    sn, ct = uy / g, rxz / g  # sin, cos pitch
    hf = my * ct + sn * (mx * sp - mz * cp)
    hr = mx * cp + mz * sp
    hr, hf = hr - p[P_HC], hf - p[P_HC + 1]
    return p[P_HM] * hr + p[P_HM + 1] * hf, p[P_HM + 2] * hr + p[P_HM + 3] * hf


@_once
def _magnetometer(p, st, k, t, x, y, z):
    """A magnetometer sample: calibration (and refinement), compass, field check, the node's sums."""
    if st[O_TL + TL_READY] == 0.0 or st[O_CO + CO_T0] != st[O_CO + CO_T0]:
        return
    if k == MAG:  # one stream only (ProviderConfig.magnetometer)
        if p[P_USE_RAW] != 0.0:
            return
        st[O_CO + CO_SAW_OS] = 1.0
    elif p[P_USE_RAW] == 0.0 and (p[P_OS_ONLY] != 0.0 or st[O_CO + CO_SAW_OS] != 0.0):
        return
    st[O_CO + CO_HAVE_MAG] = 1.0
    st[O_CO + CO_MAG_OS] = 1.0 if k == MAG else 0.0
    if k == MAG_UNCAL:
        st[O_CO + CO_HAD_RAW] = 1.0
    gx, gy, gz = st[O_TL + TL_GX], st[O_TL + TL_GY], st[O_TL + TL_GZ]
    inv = 1.0 / math.sqrt(gx * gx + gy * gy + gz * gz)
    ux, uy, uz = gx * inv, gy * inv, gz * inv
    if p[P_CAL_MODE] != CAL_3D and k == MAG_UNCAL:
        # a 2-D calibration corrects the horizontal vector only (the paper's pipelines, conic2d):
        # heading and horizontal strength (no dip) from the calibration itself
        hr, hf = _horizontal(p, x, y, z, ux, uy, uz)
        total, dip = math.sqrt(hr * hr + hf * hf), np.nan
        ax, ay, az = _axis(p, uy)
        az0 = math.atan2(-hr, hf) % TWO_PI  # azimuth of device +y, [0, 2π)
        comp = (0.0 if az0 >= TWO_PI else az0) + axis_turn(ux, uy, uz, ax, ay, az)
        ok = math.isfinite(total) and math.isfinite(comp) and check_update(p, st, O_CK, total, dip)
    else:
        if k == MAG_UNCAL and (p[P_CAL_ON] != 0.0 or p[P_REF_ON] != 0.0):
            if p[P_REF_ON] != 0.0 and (x + y + z) * 0.0 == 0.0:
                if refine_update(p, PO_RF, st, O_RF, t, x, y, z, st[O_CO + CO_WL], st[O_CO + CO_WL + 1], st[O_CO + CO_WL + 2]):
                    for i in range(3):
                        st[O_CO + CO_H + i] = st[O_RF + RF_H + i]
            dx, dy, dz = x - st[O_CO + CO_H], y - st[O_CO + CO_H + 1], z - st[O_CO + CO_H + 2]
            x = p[P_S] * dx + p[P_S + 1] * dy + p[P_S + 2] * dz  # m = S (m_raw − h)
            y = p[P_S + 3] * dx + p[P_S + 4] * dy + p[P_S + 5] * dz
            z = p[P_S + 6] * dx + p[P_S + 7] * dy + p[P_S + 8] * dz
        total = math.sqrt(x * x + y * y + z * z)
        if not (total > 0.0 and math.isfinite(total)):
            st[O_CO + CO_MAG_BAD] = 1.0
            st[O_CO + CO_N_MAG] += 1.0
            st[O_CO + CO_TOT_MAG] += 1.0
            return
        sd = -(x * ux + y * uy + z * uz) / total
        dip = math.degrees(math.asin(sd if -1.0 <= sd <= 1.0 else (1.0 if sd > 0 else -1.0)))
        ok = check_update(p, st, O_CK, total, dip)
        # east = m × up (unnormalised), north = up × east; azimuth of the tracked axis
        ex, ey, ez = y * uz - z * uy, z * ux - x * uz, x * uy - y * ux
        nx, ny, nz = uy * ez - uz * ey, uz * ex - ux * ez, ux * ey - uy * ex
        ax, ay, az = _axis(p, uy)
        comp = math.atan2(ex * ax + ey * ay + ez * az, nx * ax + ny * ay + nz * az)
        ok = ok and comp == comp
    st[O_CO + CO_N_MAG] += 1.0
    st[O_CO + CO_TOT_MAG] += 1.0
    st[O_CO + CO_MAG_BAD] = 0.0 if ok else 1.0
    if comp == comp:
        rel = comp - st[O_CO + CO_G]
        cr, sr = math.cos(rel), math.sin(rel)
        st[O_CO + CO_N_FIN] += 1.0
        st[O_CO + CO_CS_ALL] += cr
        st[O_CO + CO_SN_ALL] += sr
        if ok:
            st[O_CO + CO_N_OK] += 1.0
            st[O_CO + CO_TOT_OK] += 1.0
            st[O_CO + CO_CS] += cr
            st[O_CO + CO_SN] += sr


@_inner
def core_event(p, st, k, t, x, y, z, out, r, nodes):
    """One event in time order through the stages; True when it wrote an estimate into row ``r`` of ``out``."""
    if k <= GYRO and (x + y + z) * 0.0 != 0.0:
        return False  # a NaN or infinite accelerometer / gyroscope sample is left out (it would stay)
    if t > st[O_CO + CO_NODE_END]:
        _close_nodes(p, st, t, nodes)
    if k == ACC:
        tilt_correct(p, st, O_TL, t, x, y, z)
        st[O_BI + BI_ACC_DEV] = st[O_TL + TL_ACC_DEV]  # the same | |a| − g |, computed once
        return False
    if k == GYRO:
        return _gyro(p, st, t, x, y, z, out, r)
    _magnetometer(p, st, k, t, x, y, z)
    return False


# === 6. intake: reorder buffer, late samples, strays, sessions ===================================
@_inner
def _release(p, st, q, out, n_out, nodes, upto):
    """Process the buffered samples up to ``upto`` in (time, kind, arrival) order."""
    while st[O_IN + IN_QN] > 0 and q[int(st[O_IN + IN_QH]), 0] <= upto:
        h = int(st[O_IN + IN_QH])
        t = q[h, 0]
        st[O_IN + IN_QH] += 1.0
        st[O_IN + IN_QN] -= 1.0
        st[O_IN + IN_RELEASED] = t
        if core_event(p, st, int(q[h, 1]), t, q[h, 2], q[h, 3], q[h, 4], out, n_out, nodes):
            n_out += 1
    if st[O_IN + IN_QN] == 0:
        st[O_IN + IN_QH] = 0.0
    return n_out


@_once
def _accept(p, st, q, out, n_out, nodes, k, t, x, y, z):
    if p[P_WINDOW] == 0.0 and st[O_IN + IN_QN] == 0:
        st[O_IN + IN_RELEASED] = t  # in order, nothing held: straight through
        if t > st[O_IN + IN_NEWEST]:
            st[O_IN + IN_NEWEST] = t
        if core_event(p, st, k, t, x, y, z, out, n_out, nodes):
            n_out += 1
        return n_out
    qh, qn = int(st[O_IN + IN_QH]), int(st[O_IN + IN_QN])
    if qh + qn >= q.shape[0]:  # compact to the front
        for i in range(qn):
            for j in range(Q_COLS):
                q[i, j] = q[qh + i, j]
        qh = 0
        st[O_IN + IN_QH] = 0.0
    pos = qh + qn  # stable insertion: after every held sample of the same time and kind
    while pos > qh and (q[pos - 1, 0] > t or (q[pos - 1, 0] == t and q[pos - 1, 1] > k)):
        for j in range(Q_COLS):
            q[pos, j] = q[pos - 1, j]
        pos -= 1
    q[pos, 0], q[pos, 1], q[pos, 2], q[pos, 3], q[pos, 4] = t, k, x, y, z
    st[O_IN + IN_QN] = qn + 1
    if t > st[O_IN + IN_NEWEST]:
        st[O_IN + IN_NEWEST] = t
    return _release(p, st, q, out, n_out, nodes, st[O_IN + IN_NEWEST] - p[P_WINDOW])


@_jit
def intake_reset(p, st):
    """A fresh provider: every stage, the buffer and the counters."""
    fill(st, O_CO, O_CO + N_CO, 0.0)
    core_reset(p, st)
    fill(st, O_IN, O_IN + N_IN, 0.0)
    st[O_IN + IN_NEWEST] = st[O_IN + IN_RELEASED] = -np.inf
    st[O_IN + IN_SESSIONS] = 1.0


@_inner
def intake_push(p, st, q, out, n_out, nodes, k, t, x, y, z):
    """One sample as it arrives; returns the number of rows in ``out``.

    Dropped when late, held when far ahead (a new session or a stray), else buffered for
    ``reorder_window_s`` and released in time order through :func:`core_event`.
    """
    w = O_IN + IN_WORK  # st[w:w + 40]: the samples to work through (this one, or a session's held ones)
    st[w], st[w + 1], st[w + 2], st[w + 3], st[w + 4] = k, t, x, y, z
    nw, i = 1, 0
    max_gap = p[P_MAX_GAP]
    while i < nw:
        k, t, x, y, z = int(st[w + 5 * i]), st[w + 5 * i + 1], st[w + 5 * i + 2], st[w + 5 * i + 3], st[w + 5 * i + 4]
        i += 1
        if t < st[O_IN + IN_RELEASED]:
            st[O_IN + IN_LATE] += 1.0  # later than the reorder window: dropped
            continue
        nj = int(st[O_IN + IN_N_JUMP])
        if nj > 0:  # samples far ahead of the rest, held: a new session, or strays?
            if t > st[O_IN + IN_NEWEST] + max_gap:
                for j in range(5):
                    st[O_IN + IN_JUMP + 5 * nj + j] = st[w + 5 * (i - 1) + j]
                nj += 1
                st[O_IN + IN_N_JUMP] = nj
                if nj < SESSION_CONFIRM:
                    continue
                # a new session: what the buffer holds ends the old one, every stage starts again,
                # then the held samples go first, before the rest of the work
                n_rest = nw - i  # the rest goes behind the held samples (at most 8 in all)
                rest = O_IN + IN_REST
                for j in range(5 * n_rest):
                    st[rest + j] = st[w + 5 * i + j]
                for j in range(5 * nj):
                    st[w + j] = st[O_IN + IN_JUMP + j]
                for j in range(5 * n_rest):
                    st[w + 5 * nj + j] = st[rest + j]
                nw, i = nj + n_rest, 0
                st[O_IN + IN_N_JUMP] = 0.0
                n_out = _release(p, st, q, out, n_out, nodes, np.inf)
                core_reset(p, st)
                st[O_CO + CO_SESSION] += 1.0
                st[O_IN + IN_QN] = st[O_IN + IN_QH] = 0.0
                st[O_IN + IN_NEWEST] = st[O_IN + IN_RELEASED] = -np.inf
                st[O_IN + IN_SESSIONS] += 1.0
                continue
            st[O_IN + IN_STRAYS] += nj  # the stream went on where it was: they were strays
            st[O_IN + IN_N_JUMP] = 0.0
        if t > st[O_IN + IN_NEWEST] + max_gap and st[O_IN + IN_NEWEST] > -np.inf:
            for j in range(5):
                st[O_IN + IN_JUMP + j] = st[w + 5 * (i - 1) + j]
            st[O_IN + IN_N_JUMP] = 1.0
            continue
        n_out = _accept(p, st, q, out, n_out, nodes, k, t, x, y, z)
    return n_out


# === entry points ===============================================================================
_NO_NODES = (0, N_NODE)


@_alloc
def provider_call(p, st, q, out, t, mask, ax, ay, az, gx, gy, gz, mx, my, mz, rx, ry, rz):
    """``HeadingProvider.update`` / ``push`` / ``flush``: the samples of one call, in the order acc, gyro, mag, mag_uncal.

    ``mask`` bits: 1 acc, 2 gyro, 4 mag, 8 mag_uncal; 16: end of input (the buffer released, held
    strays dropped). Returns the rows written into ``out`` (the newest copied into its last row as
    well); −1: the buffer is full (nothing done; grow ``q`` and ``out``); −2: ``t`` is not finite.
    """
    nodes = np.empty(_NO_NODES)
    if mask & 16:
        st[O_IN + IN_STRAYS] += st[O_IN + IN_N_JUMP]
        st[O_IN + IN_N_JUMP] = 0.0
        return _release(p, st, q, out, 0, nodes, np.inf)
    if not math.isfinite(t):
        return -2
    if int(st[O_IN + IN_QN]) + 2 * OUT_SLACK > q.shape[0]:
        return -1
    n = 0
    if mask & 1:
        n = intake_push(p, st, q, out, n, nodes, ACC, t, ax, ay, az)
    if mask & 2:
        n = intake_push(p, st, q, out, n, nodes, GYRO, t, gx, gy, gz)
    if mask & 4:
        n = intake_push(p, st, q, out, n, nodes, MAG, t, mx, my, mz)
    if mask & 8:
        n = intake_push(p, st, q, out, n, nodes, MAG_UNCAL, t, rx, ry, rz)
    if n > 0:  # the newest estimate also in the last row (update() reads that one only)
        last = out.shape[0] - 1
        for c in range(N_ROW):
            out[last, c] = out[n - 1, c]
    return n


@_alloc
def batch_run(p, st, kinds, t, v, rows, nodes):
    """The whole recording's events (time-ordered) through :func:`intake_push`, in one loop.

    Every row an event writes goes straight into ``rows`` (one per gyroscope sample once the tilt
    is ready: ``rows`` needs at least as many rows as there are gyroscope events), every closed
    filter node into ``nodes``. Returns (rows written, nodes closed); nodes beyond ``nodes``' length
    are counted but not written (call again with more room). ``par`` must have ``P_WINDOW`` 0 (the
    events are in order) and ``P_ALL_ROWS`` 1.
    """
    q = np.empty((2 * OUT_SLACK, Q_COLS))  # never used with P_WINDOW 0
    nr = 0
    for i in range(t.shape[0]):
        nr = intake_push(p, st, q, rows, nr, nodes, int(kinds[i]), t[i], v[i, 0], v[i, 1], v[i, 2])
    nr = _release(p, st, q, rows, nr, nodes, np.inf)
    return nr, int(st[O_CO + CO_NODES_LOGGED])


# === packing the configuration (plain Python) ==================================================
def new_par() -> np.ndarray:
    """A parameter vector of zeros (every stage off); fill it with :func:`set_tilt` and the like."""
    return np.zeros(N_PAR)


def set_tilt(par: np.ndarray, tau_s: float, acc_band_mps2: float, rate_scale_radps: float,
             max_gyro_dt_s: float) -> np.ndarray:
    """The tilt's options (:class:`pdr.motion.attitude.TiltConfig`) into ``par``; returns ``par``."""
    par[P_TILT_TAU], par[P_TILT_BAND] = float(tau_s), float(acc_band_mps2)
    par[P_TILT_RATE2], par[P_TILT_MAX_DT] = float(rate_scale_radps) ** 2, float(max_gyro_dt_s)
    return par


def set_bias(par: np.ndarray, still_rate_radps: float, still_acc_band_mps2: float, still_min_s: float,
             tau_s: float) -> np.ndarray:
    """The gyroscope bias's options (:class:`pdr.motion.attitude.GyroBiasConfig`) into ``par``, switched on."""
    par[P_BIAS_ON], par[P_BIAS_RATE2] = 1.0, float(still_rate_radps) ** 2
    par[P_BIAS_ACC], par[P_BIAS_MIN_S], par[P_BIAS_TAU] = float(still_acc_band_mps2), float(still_min_s), float(tau_s)
    return par


def set_refine(rp: np.ndarray, window_s: float, max_gap_s: float, age_s: float, bin_cap: float,
               solve_every_s: float, min_bins: int, min_turn_deg: float, max_scale_error: float,
               max_sigma_ut: float, gate: float, prior_hard_iron_ut=None) -> np.ndarray:  # noqa: ANN001
    """The refiner's options (:class:`pdr.calibration.online.RefineConfig`) into its block ``rp``."""
    rp[RP_WINDOW], rp[RP_MAX_GAP], rp[RP_AGE], rp[RP_CAP] = window_s, max_gap_s, age_s, bin_cap
    rp[RP_EVERY], rp[RP_MIN_BINS], rp[RP_MIN_TURN_DEG] = solve_every_s, min_bins, min_turn_deg
    rp[RP_MAX_SCALE], rp[RP_MAX_SIGMA], rp[RP_GATE] = max_scale_error, max_sigma_ut, gate
    if prior_hard_iron_ut is not None:
        rp[RP_PRIOR_ON] = 1.0
        rp[RP_PRIOR:RP_PRIOR + 3] = np.asarray(prior_hard_iron_ut, dtype=np.float64).reshape(3)
    return rp


def set_filter(par: np.ndarray, sigma_heading_deg_per_sqrt_s: float, sigma_bias_deg_s_per_sqrt_s: float,
               gate_sigma: float, reset_after_s: float, initial_bias_sigma_deg_s: float) -> np.ndarray:
    """The heading filter's options (:class:`pdr.heading.fusion.FusionConfig`) into ``par``."""
    par[P_KF_QH] = math.radians(sigma_heading_deg_per_sqrt_s) ** 2
    par[P_KF_QB] = math.radians(sigma_bias_deg_s_per_sqrt_s) ** 2
    par[P_KF_G2] = float(gate_sigma) ** 2
    par[P_KF_RESET] = float(reset_after_s)
    par[P_KF_P11_0] = math.radians(initial_bias_sigma_deg_s) ** 2
    return par
