r"""The heading step's layout: every index of its parameter, state and output vectors, and the packing of the options.

Plain Python (no compiler): ``par`` (float64, :data:`N_PAR`) holds the configuration, ``P_*`` indices then
the refiner's block at :data:`PO_RF` (``RP_*``). ``st`` (float64, :data:`N_ST`) holds one block per stage at
``O_TL`` (tilt, ``TL_*``), ``O_BI`` (bias, ``BI_*``), ``O_KF`` (filter, ``KF_*``), ``O_CK`` (field check,
``CK_*``, with its two histograms), ``O_RF`` (refiner, ``RF_*``), ``O_CO`` (the core: gyro integral, node
sums, ``CO_*``) and ``O_IN`` (intake, ``IN_*``). ``None`` is NaN for times; flags are 0.0 / 1.0. ``q``
(cap, 5): the reorder buffer, rows ``(t, kind, x, y, z)`` sorted by (time, kind, arrival); ``out``
(cap + 16, :data:`N_ROW`): the rows an intake call writes (``R_*`` columns); ``nodes`` (n, :data:`N_NODE`):
the closed filter nodes (``N_*`` columns).

Units: times s, accelerometer m/s², gyroscope rad/s, field µT, angles rad unless ``_DEG``.
"""

from __future__ import annotations

import math

import numpy as np

ACC, GYRO, MAG, MAG_UNCAL = 0, 1, 2, 3  # event kinds
#: Equal times go gyroscope, accelerometer, magnetometer, raw magnetometer (then arrival): a gyroscope sample closes
#: the interval that ends at its time (the tilt is turned up to it), so that an accelerometer sample of that time meets
#: the tilt of its own instant, not of the sample before (at 5 rad/s and 100 Hz, 3° apart)
TIE_ORDER = (GYRO, ACC, MAG, MAG_UNCAL)
TIE_RANK = (1, 0, 2, 3)  # the place of each kind (by its number) in TIE_ORDER
G0_MPS2 = 9.80665
MIN_START_ACC_MPS2 = 2.0
SESSION_CONFIRM = 3  # samples beyond a long gap that start a new session (fewer: strays)
#: Largest |(x, y, z)| of a sample by kind (acc m/s², gyro rad/s, mag and mag_uncal µT): physical
#: ranges with room (accelerometers read to ~160 m/s², gyroscopes ~35 rad/s, magnetometers ~5000 µT)
SAMPLE_LIMITS = (200.0, 50.0, 5000.0, 5000.0)
SAMPLE_LIMITS2 = (40000.0, 2500.0, 25e6, 25e6)
FIRST_GUESS_VAR = math.radians(90.0) ** 2  # variance of a first north from a refused compass
TWO_PI = 2.0 * math.pi
B0 = math.radians(60.0)  # pdr.frames.UPRIGHT_BLEND_START_DEG
BW = math.radians(90.0 - 60.0)  # UPRIGHT_BLEND_END_DEG − START
SIN_B0 = math.sin(B0)
#: |up · axis| above which the tracked axis is steep (elevation above 64°): its azimuth then depends on the tilt
#: by 1 / cos(elevation), so its turn is taken through the most level device axis (:func:`axis.axis_turned`);
#: level again below LEVEL_SIN (53°), so that an axis about as steep as the first does not change over at
#: every sample (each change keeps the tilt's error of that instant)
STEEP_SIN = 0.9
LEVEL_SIN = 0.8
TOTAL_BIN_UT, TOTAL_BINS = 0.5, 500  # running field-strength histogram: 0..250 µT
DIP_BIN_DEG, DIP_BINS = 0.5, 360  # running dip histogram: −90..90°
MODEL_FIT_MIN = 0.10  # the model's dip band must have held this share of the samples, else running
#: At the start (P_START_WIDE_S) the strength and dip bands are this many times wider: the building's field, not yet
#: learnt, passes; a magnet beside the phone (|B| tens to hundreds of µT off) still fails
START_BAND_SCALE = 3.0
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
 P_TILT_LP, P_FIELD_TURN_DEG, P_FIELD_TAU, P_TILT_BLEND, P_FIELD_TURN_COS, P_ACC_SCALE, P_CK_TOL_D_MODEL,
 P_KF_B0, P_TURN_SCALE, P_ALL_ROWS, P_START_WIDE_S, P_KF_REST_R2, P_KF_S0, P_KF_QS) = range(P_S + 9, P_S + 9 + 46)  # P_KF_B0: the bias's prior mean, rad/s
# P_START_WIDE_S: for this long after the first north (and before it) the strength and dip bands are START_BAND_SCALE times wider
# P_TURN_SCALE: the gyroscope's turn about the vertical is multiplied by it (a phone's scale error; 1: as measured)
# P_KF_REST_R2: the variance of the rest stage's word that the filter's residual bias is 0, (rad/s)² (0: not taken)
# P_KF_S0: the prior variance of the heading's drift per radian turned, (rad/rad)² (0: no such drift)
# P_KF_QS: that drift's random walk, (rad/rad)²/s (with P_KF_S0 > 0 only)
PO_RF = P_KF_QS + 1  # the refiner's parameter block
(RP_WINDOW, RP_MAX_GAP, RP_AGE, RP_CAP, RP_EVERY, RP_MIN_BINS, RP_MIN_TURN_DEG, RP_MAX_SCALE,
 RP_MAX_SIGMA, RP_GATE, RP_PRIOR_ON, RP_PRIOR) = range(12)  # RP_PRIOR: 3
N_RP = RP_PRIOR + 3
N_PAR = PO_RF + N_RP
CAL_3D, CAL_SENSOR_XY, CAL_HORIZONTAL = 0, 1, 2  # P_CAL_MODE

# --- st: state, one block per stage -----------------------------------------------------------
(TL_GX, TL_GY, TL_GZ, TL_READY, TL_T_ACC, TL_T_GYRO, TL_W2, TL_TURN, TL_C, TL_S, TL_KX, TL_KY, TL_KZ,
 TL_ACC_DEV, TL_A1X, TL_A1Y, TL_A1Z, TL_A2X, TL_A2Y, TL_A2Z, TL_N, TL_T0, TL_M) = range(23)  # TL_A1/A2: the inertial low-pass
N_TL = 23  # TL_N, TL_T0, TL_M: the start's sample count, first time, and count since its mean (tilt_correct's start)
#: The tilt's start, in units of the inertial low-pass's time constant (``inertial_tau_s``): for START_MEAN_LP the
#: low-pass is the mean of the samples so far and the tilt is that mean (β = 1); after it the tilt's gain is never
#: below 1 / (samples since), a running mean of the low-pass, until its own gain is the larger
START_MEAN_LP = 1.0
(BI_BX, BI_BY, BI_BZ, BI_T_PREV, BI_SINCE, BI_ACC_DEV, BI_WLX, BI_WLY, BI_WLZ, BI_DLP, BI_CX, BI_CY, BI_CZ,
 BI_SX, _BI_SY, _BI_SZ, BI_T_SNAP) = range(17)  # BI_WL*, BI_DLP: the stillness test's low-passes; BI_C*, BI_S*: the bias learnt, not yet committed
N_BI = 17
#: The low-pass of the gyroscope stage's stillness test (|ω| and | |a| − g |), s: a few samples, so that one
#: noisy sample does not break a still stretch (at 285 Hz a resting sensor's |ω| and | |a| − g | cross
#: their bands on ~1 % of the samples); far shorter than ``still_min_s``, so no motion passes as still
REST_LP_TAU_S = 0.1
KF_PSI, KF_B, KF_P00, KF_P01, KF_P11, KF_INIT, KF_USED, KF_REFUSED, KF_B0, KF_S, KF_P02, KF_P12, KF_P22 = range(13)
N_KF = 13  # KF_B0: the bias's prior mean in force (P_KF_B0 until the gyroscope's rest stage learns a bias, then 0)
# KF_S: the heading's drift per radian turned (any axis), rad/rad, and its covariances with ψ, b and itself
CK_N, CK_N_CLOSED, CK_REF_B, CK_REF_B_ON, CK_REF_D, CK_REF_D_ON, CK_RUNNING, CK_N_DIP, CK_HIST_B = range(9)  # CK_N(_DIP): counts of the histograms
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
 CO_TOT_OK, CO_HAD_RAW, CO_FX, _CO_FY, _CO_FZ, CO_F_ON, CO_F_T, CO_T_FIX, CO_R_REF, CO_T_REF, CO_ROT, CO_REST_D, CO_REST_ON) = range(44)  # CO_F*: the gyro-turned field; CO_T_FIX: the first north's time
N_CO = 44  # CO_ROT: radians turned in the open node; CO_REST_D, CO_REST_ON: the rest stage's shift of the
# filter's bias since the last node, and whether it moved (filter.kf_rest at the node's close). CO_R_REF, CO_T_REF: a steep axis's level device axis (0: none, 1–3: x, y, z) and the angle to it (axis.axis_turned)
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
# the first N_ESTIMATE columns are what HeadingProvider.update reads (in the order it reads them)
(R_T, R_HEAD_DEG, R_DEV_DEG, R_ACC_DEG, R_DISTURBED, R_CAL, R_HEAD_RAD, R_DEV_RAD, R_VALID, R_UX, R_UY, R_UZ,
 R_G, R_NODE, R_SESSION) = range(15)
N_ESTIMATE = R_CAL + 1
N_ROW = 15
CAL_OS, CAL_REFINED, CAL_GIVEN = 0.0, 1.0, 2.0  # R_CAL: "os", "refined:gyro-hard-iron", the calibration's
(N_PSI, N_B, N_P00, N_P01, N_P11, N_PSI_P, N_B_P, N_P00_P, N_P01_P, N_P11_P, N_INIT, N_USED, N_T_END,
 N_G_END, N_SESSION, N_RUNNING, N_S, N_P02, N_P12, N_P22, N_S_P, N_P02_P, N_P12_P, N_P22_P, N_RHO) = range(25)
N_NODE = 25  # N_S…N_P22(_P): the drift per radian turned and its covariances (posterior, prior); N_RHO: radians turned
Q_COLS = 5
OUT_SLACK = 16  # out rows beyond the reorder buffer's capacity (the last one: the newest estimate)
N_EXTRA = 6  # after par and st in a provider's buffer: a third and fourth sample of one call
N_HEAD = N_PAR + N_ST + N_EXTRA  # where a provider's buffer's rows begin



# === packing the configuration (plain Python) ==================================================
def new_par() -> np.ndarray:
    """A parameter vector of zeros (every stage off; ``accuracy_deg`` the filter's own σ); fill it with :func:`set_tilt` and the like."""
    par = np.zeros(N_PAR)
    par[P_ACC_SCALE] = par[P_TURN_SCALE] = 1.0
    return par


def provider_buffer(cap: int) -> np.ndarray:
    """A provider's one array for :func:`pdr.heading_step.provider_call`, zeros.

    :data:`N_HEAD` values (parameters :data:`N_PAR`, state :data:`N_ST`, room for two samples
    :data:`N_EXTRA`), then (2 ``cap`` + :data:`OUT_SLACK`) rows of :data:`N_ROW`: a reorder buffer
    of ``cap`` samples, then its rows.
    """
    return np.zeros(N_HEAD + (2 * cap + OUT_SLACK) * N_ROW)


def provider_rows(buf: np.ndarray) -> np.ndarray:
    """The rows of a provider's buffer (:func:`provider_buffer`) as a (2 cap + :data:`OUT_SLACK`, :data:`N_ROW`) view."""
    return buf[N_HEAD:].reshape(-1, N_ROW)


def set_tilt(par: np.ndarray, tau_s: float, acc_band_mps2: float, rate_scale_radps: float,
             max_gyro_dt_s: float, inertial_tau_s: float = 0.0, raw_agree_deg: float = 0.0) -> np.ndarray:
    """The tilt's options (:class:`pdr.motion.attitude.TiltConfig`) into ``par``; returns ``par``."""
    par[P_TILT_TAU], par[P_TILT_BAND] = float(tau_s), float(acc_band_mps2)
    par[P_TILT_RATE2], par[P_TILT_MAX_DT] = float(rate_scale_radps) ** 2, float(max_gyro_dt_s)
    par[P_TILT_LP], par[P_TILT_BLEND] = float(inertial_tau_s), float(raw_agree_deg)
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
               gate_sigma: float, reset_after_s: float, initial_bias_sigma_deg_s: float,
               gyro_bias_deg_s: float = 0.0, rest_bias_sigma_deg_s: float = 0.0,
               initial_turn_drift_sigma_deg_per_rad: float = 0.0,
               sigma_turn_drift_deg_per_rad_per_sqrt_s: float = 0.0) -> np.ndarray:
    """The heading filter's options (:class:`pdr.heading.fusion.FusionConfig`) into ``par``."""
    par[P_KF_REST_R2] = math.radians(rest_bias_sigma_deg_s) ** 2
    par[P_KF_S0] = math.radians(initial_turn_drift_sigma_deg_per_rad) ** 2
    par[P_KF_QS] = math.radians(sigma_turn_drift_deg_per_rad_per_sqrt_s) ** 2 if par[P_KF_S0] > 0.0 else 0.0
    par[P_KF_B0] = math.radians(gyro_bias_deg_s)
    par[P_KF_QH] = math.radians(sigma_heading_deg_per_sqrt_s) ** 2
    par[P_KF_QB] = math.radians(sigma_bias_deg_s_per_sqrt_s) ** 2
    par[P_KF_G2] = float(gate_sigma) ** 2
    par[P_KF_RESET] = float(reset_after_s)
    par[P_KF_P11_0] = math.radians(initial_bias_sigma_deg_s) ** 2
    return par
