"""The heading filter's nodes in the heading step: closing a node, and the estimate between nodes (compiled).

A node every ``fusion.dt_s``: the gyroscope's turn over it predicts (:func:`pdr.heading_step.kf_predict`),
the compass's accepted samples over it update (:func:`~pdr.heading_step.kf_update`), the rest stage's
move of the gyroscope's bias goes in (:func:`~pdr.heading_step.kf_rest_shift`, then
:func:`~pdr.heading_step.kf_rest`), and the node is logged for the
smoother. Between nodes each gyroscope sample's estimate is the last node's state carried on by the
gyroscope (:func:`estimate_row`).
"""

from __future__ import annotations

import math

import numpy as np

from pdr.heading_step.axis import axis_turn
from pdr.heading_step.filter import check_close, kf_predict, kf_rest, kf_rest_shift, kf_update, kf_var_after
from pdr.heading_step.jit import inner
from pdr.heading_step.layout import (
    CAL_GIVEN,
    CAL_OS,
    CAL_REFINED,
    CK_RUNNING,
    CO_A1,
    CO_CS,
    CO_CS_ALL,
    CO_G,
    CO_G_NODE,
    CO_HAVE_MAG,
    CO_LAST_NODE,
    CO_MAG_BAD,
    CO_MAG_OS,
    CO_N_FIN,
    CO_N_MAG,
    CO_N_OK,
    CO_NODE,
    CO_NODE_END,
    CO_NODES_LOGGED,
    CO_REST_D,
    CO_REST_ON,
    CO_ROT,
    CO_SESSION,
    CO_SN,
    CO_SN_ALL,
    CO_T0,
    CO_T_FIX,
    CO_T_NODE,
    CO_TUMBLE,
    FIRST_GUESS_VAR,
    KF_B,
    KF_INIT,
    KF_PSI,
    KF_S,
    KF_USED,
    N_G_END,
    N_INIT,
    N_PSI,
    N_PSI_P,
    N_RHO,
    N_RUNNING,
    N_S,
    N_S_P,
    N_SESSION,
    N_T_END,
    N_USED,
    O_CK,
    O_CO,
    O_KF,
    O_RF,
    P_ACC_SCALE,
    P_ALL_ROWS,
    P_DT,
    P_MIN_FRAC,
    P_OFF,
    P_REF_ON,
    P_SIG_C2,
    P_TUMBLE_K2,
    R_ACC_DEG,
    R_CAL,
    R_DEV_DEG,
    R_DEV_RAD,
    R_DISTURBED,
    R_G,
    R_HEAD_DEG,
    R_HEAD_RAD,
    R_NODE,
    R_SESSION,
    R_T,
    R_UX,
    R_UY,
    R_UZ,
    R_VALID,
    RF_ACCEPTED,
    TWO_PI,
)


@inner
def _log_filter(st, nodes, log, col_psi, col_s):
    """The filter's state into row ``log`` of ``nodes``: ``[ψ, b, P00, P01, P11]`` from ``col_psi``, ``[s, P02, P12, P22]`` from ``col_s``."""
    for i in range(5):
        nodes[log, col_psi + i] = st[O_KF + KF_PSI + i]
    for i in range(4):
        nodes[log, col_s + i] = st[O_KF + KF_S + i]


@inner
def close_nodes(p, st, t, nodes):
    """Close every filter node that ends before ``t``: predict, update with the node's compass sums."""
    dt = p[P_DT]
    while t > st[O_CO + CO_NODE_END]:
        log = int(st[O_CO + CO_NODES_LOGGED])
        rest = st[O_CO + CO_REST_ON] != 0.0 and st[O_KF + KF_INIT] != 0.0  # the rest stage moved the bias in this node
        if rest:  # its shift of b is an input of this interval (so the smoother's prior has it too)
            kf_rest_shift(st, O_KF, st[O_CO + CO_REST_D])
        kf_predict(p, st, O_KF, st[O_CO + CO_G] - st[O_CO + CO_G_NODE], dt,
                   p[P_TUMBLE_K2] * st[O_CO + CO_TUMBLE] * st[O_CO + CO_TUMBLE], st[O_CO + CO_ROT])
        if log < nodes.shape[0]:
            _log_filter(st, nodes, log, N_PSI_P, N_S_P)
            nodes[log, N_RHO] = st[O_CO + CO_ROT]
            nodes[log, N_RUNNING] = st[O_CK + CK_RUNNING]
        rel, var, accepted = node_compass(p, st)
        if var == var:
            if st[O_KF + KF_INIT] == 0.0:  # the first north: the start's window counts from here
                st[O_CO + CO_T_FIX] = st[O_CO + CO_NODE_END]
            kf_update(p, st, O_KF, rel + st[O_CO + CO_G], var, dt)
            if not accepted:
                st[O_KF + KF_USED] = 0.0
        else:
            st[O_KF + KF_USED] = 0.0
        if rest:  # then its word on b, after the compass's
            kf_rest(p, st, O_KF)
        st[O_CO + CO_REST_D] = st[O_CO + CO_REST_ON] = 0.0
        check_close(p, st, O_CK)
        if log < nodes.shape[0]:
            _log_filter(st, nodes, log, N_PSI, N_S)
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
        st[O_CO + CO_TUMBLE] = st[O_CO + CO_ROT] = 0.0


@inner
def node_compass(p, st):
    """The open node's compass so far: (azimuth − gyro turn rad, its variance rad², accepted).

    The accepted samples where they are ``P_MIN_FRAC`` of the node: ``R = σ_c² / f``, inflated by
    ``1 / R̄²`` (R̄: mean resultant length of compass − gyro). Else, before the first north, every
    finite sample as a first guess (``FIRST_GUESS_VAR``). Else NaN, NaN: nothing to go on.
    """
    n_mag, n_ok = st[O_CO + CO_N_MAG], st[O_CO + CO_N_OK]
    frac = n_ok / n_mag if n_mag > 0.0 else 0.0
    if n_ok > 0.0 and frac >= p[P_MIN_FRAC]:
        cs, sn = st[O_CO + CO_CS], st[O_CO + CO_SN]
        rbar = math.sqrt(cs * cs + sn * sn) / n_ok
        return math.atan2(sn, cs), p[P_SIG_C2] / frac / max(rbar, 0.05) ** 2, True
    if st[O_KF + KF_INIT] == 0.0 and st[O_CO + CO_N_FIN] > 0.0:
        return math.atan2(st[O_CO + CO_SN_ALL], st[O_CO + CO_CS_ALL]), FIRST_GUESS_VAR, False
    return np.nan, np.nan, False


@inner
def estimate_row(p, st, t, ux, uy, uz, out, r):
    """The estimate after a gyroscope sample, into row ``r`` of ``out`` (``R_*`` columns)."""
    tau = t - st[O_CO + CO_T_NODE]
    rho = st[O_CO + CO_ROT]
    psi = (st[O_KF + KF_PSI] + (st[O_CO + CO_G] - st[O_CO + CO_G_NODE]) - st[O_KF + KF_B] * tau - st[O_KF + KF_S] * rho
           + p[P_OFF])
    if st[O_KF + KF_INIT] != 0.0:  # the filter's 1-σ after the last node
        pv = kf_var_after(p, st, O_KF, tau, rho)
    else:  # no north yet (σ 180): the open node's compass so far, as the first fix will take it
        rel, var, _ = node_compass(p, st)
        if var == var:
            psi = rel + st[O_CO + CO_G] + p[P_OFF]
        pv = 1e9
    ax, ay, az = st[O_CO + CO_A1], st[O_CO + CO_A1 + 1], st[O_CO + CO_A1 + 2]
    dev = psi if (az == 0.0 and ax == 0.0) else psi - axis_turn(ux, uy, uz, ax, ay, az)
    acc = p[P_ACC_SCALE] * math.degrees(math.sqrt(pv)) if pv > 0.0 else 0.0  # the σ calibrated (FusionConfig.accuracy_scale)
    acc = acc if acc < 180.0 else 180.0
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
