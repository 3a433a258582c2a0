"""The core of the heading step: one event in time order through every stage (compiled)."""

from __future__ import annotations

import math

import numpy as np

from pdr.heading_step.axis import axis_turn, axis_turned, tracked_axis, unit_axis
from pdr.heading_step.filter import (
    check_reset,
    check_update,
    kf_reset,
)
from pdr.heading_step.jit import fill, inner
from pdr.heading_step.layout import (
    ACC,
    BI_ACC_DEV,
    BI_BX,
    BI_BY,
    BI_BZ,
    CAL_3D,
    CAL_SENSOR_XY,
    CO_A1,
    CO_CS,
    CO_CS_ALL,
    CO_F_ON,
    CO_F_T,
    CO_FX,
    CO_G,
    CO_H,
    CO_HAD_RAW,
    CO_HAVE_MAG,
    CO_LAST_NODE,
    CO_MAG_BAD,
    CO_MAG_OS,
    CO_N_FIN,
    CO_N_MAG,
    CO_N_OK,
    CO_NODE_END,
    CO_NODES_LOGGED,
    CO_R_REF,
    CO_REST_D,
    CO_REST_ON,
    CO_ROT,
    CO_SAW_OS,
    CO_SESSION,
    CO_SN,
    CO_SN_ALL,
    CO_T0,
    CO_T_FIX,
    CO_T_NODE,
    CO_T_REF,
    CO_TOT_MAG,
    CO_TOT_OK,
    CO_TUMBLE,
    CO_WL,
    GYRO,
    KF_B,
    KF_B0,
    KF_INIT,
    MAG,
    MAG_UNCAL,
    N_CO,
    O_BI,
    O_CK,
    O_CO,
    O_KF,
    O_RF,
    O_TL,
    P_ALL_ROWS,
    P_BIAS_ON,
    P_CAL_MODE,
    P_CAL_ON,
    P_DT,
    P_FIELD_TAU,
    P_FIELD_TURN_COS,
    P_FIELD_TURN_DEG,
    P_H0,
    P_HC,
    P_HM,
    P_KF_REST_R2,
    P_KF_S0,
    P_MAX_GAP,
    P_OS_ONLY,
    P_REF_ON,
    P_S,
    P_START_WIDE_S,
    P_TUMBLE_K2,
    P_TUMBLE_W,
    P_TURN_SCALE,
    P_USE_RAW,
    PO_RF,
    RF_H,
    START_BAND_SCALE,
    TL_ACC_DEV,
    TL_C,
    TL_GX,
    TL_GY,
    TL_GZ,
    TL_KX,
    TL_KY,
    TL_KZ,
    TL_READY,
    TL_S,
    TL_TURN,
    TWO_PI,
)
from pdr.heading_step.nodes import close_nodes, estimate_row
from pdr.heading_step.refine import refine_reset, refine_update
from pdr.heading_step.tilt import (
    bias_correct,
    bias_reset,
    compass_up,
    tilt_correct,
    tilt_predict,
    tilt_reset,
    turn_vector,
)


@inner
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


@inner
def _up_part(st, dx, dy, dz):
    """``d·û``: the change of the corrected gyroscope's heading rate when its bias moves by ``d`` (rad/s; 0 with no tilt)."""
    gx, gy, gz = st[O_TL + TL_GX], st[O_TL + TL_GY], st[O_TL + TL_GZ]
    g = math.sqrt(gx * gx + gy * gy + gz * gz)
    return (dx * gx + dy * gy + dz * gz) / g if g > 0.0 else 0.0


@inner
def _hand_over_prior(st, du):
    """The rest stage moved the gyroscope's bias so that its heading rate changed by ``du`` (``d·û``, rad/s): that much of the profile's prior is learnt.

    The filter's bias and the prior in force move by as much, the prior no further than 0 (then the
    rest stage has learnt all of it).
    """
    b0 = st[O_KF + KF_B0]
    nb0 = b0 + du
    nb0 = nb0 if nb0 * b0 > 0.0 else 0.0
    st[O_KF + KF_B] += nb0 - b0
    st[O_KF + KF_B0] = nb0


@inner
def _gyro(p, st, t, x, y, z, out, r):
    """A gyroscope sample: bias, tilt, the axis's turn; True when an estimate row was written."""
    if p[P_BIAS_ON] != 0.0:
        if st[O_KF + KF_B0] == 0.0 and p[P_KF_REST_R2] == 0.0:  # no profile's prior, no hand-over: the rest stage alone
            x, y, z = bias_correct(p, st, O_BI, t, x, y, z)
        else:  # the rest stage's move of the bias goes to the profile's prior in force, else to the filter's residual
            bx, by, bz = st[O_BI + BI_BX], st[O_BI + BI_BY], st[O_BI + BI_BZ]
            x, y, z = bias_correct(p, st, O_BI, t, x, y, z)
            if st[O_TL + TL_READY] != 0.0 and (
                    st[O_BI + BI_BX] != bx or st[O_BI + BI_BY] != by or st[O_BI + BI_BZ] != bz):
                d = _up_part(st, st[O_BI + BI_BX] - bx, st[O_BI + BI_BY] - by, st[O_BI + BI_BZ] - bz)
                if st[O_KF + KF_B0] != 0.0:
                    _hand_over_prior(st, d)
                else:  # the default: at the node's close (nodes.close_nodes, filter.kf_rest)
                    st[O_CO + CO_REST_D] += d
                    st[O_CO + CO_REST_ON] = 1.0
    st[O_CO + CO_WL], st[O_CO + CO_WL + 1], st[O_CO + CO_WL + 2] = x, y, z
    ready = st[O_TL + TL_READY] != 0.0 and st[O_CO + CO_T0] == st[O_CO + CO_T0]
    px = py = pz = 0.0
    if ready:
        gx, gy, gz = st[O_TL + TL_GX], st[O_TL + TL_GY], st[O_TL + TL_GZ]
        inv = 1.0 / math.sqrt(gx * gx + gy * gy + gz * gz)
        px, py, pz = gx * inv, gy * inv, gz * inv  # up before this sample's turn
    dt = tilt_predict(p, st, O_TL, t, x, y, z)
    if st[O_CO + CO_F_ON] != 0.0 and st[O_TL + TL_TURN] != 0.0:  # the field, fixed in the world, turns as g does
        turn_vector(st, O_CO + CO_FX, st[O_TL + TL_C], st[O_TL + TL_S], st[O_TL + TL_KX], st[O_TL + TL_KY],
                    st[O_TL + TL_KZ])
    if st[O_TL + TL_READY] == 0.0:
        return False
    gx, gy, gz = st[O_TL + TL_GX], st[O_TL + TL_GY], st[O_TL + TL_GZ]
    inv = 1.0 / math.sqrt(gx * gx + gy * gy + gz * gz)
    ux, uy, uz = gx * inv, gy * inv, gz * inv
    if not ready:  # the first gyroscope sample with a tilt: the nodes start here
        st[O_CO + CO_T0], st[O_CO + CO_T_NODE] = t, t
        st[O_CO + CO_NODE_END] = t + p[P_DT]
        st[O_CO + CO_A1], st[O_CO + CO_A1 + 1], st[O_CO + CO_A1 + 2] = tracked_axis(p, uy)  # not steep yet (reset)
    else:
        st[O_CO + CO_G] += p[P_TURN_SCALE] * axis_turned(p, st, px, py, pz, ux, uy, uz)
        if p[P_KF_S0] > 0.0:  # the radians turned, for the filter's drift per radian turned
            st[O_CO + CO_ROT] += math.sqrt(x * x + y * y + z * z) * dt
        if p[P_TUMBLE_K2] > 0.0:
            wv = x * px + y * py + z * pz
            wh = math.sqrt(max(x * x + y * y + z * z - wv * wv, 0.0))  # rate about horizontal axes
            if wh > p[P_TUMBLE_W]:
                st[O_CO + CO_TUMBLE] += (wh - p[P_TUMBLE_W]) * dt
    if st[O_CO + CO_HAVE_MAG] == 0.0 and p[P_ALL_ROWS] == 0.0:
        return False
    estimate_row(p, st, t, ux, uy, uz, out, r)
    return True


@inner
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


@inner
def _turns_with_the_gyro(p, st, t, x, y, z, total):
    """Whether the field's direction is where the gyroscope turned it (within ``P_FIELD_TURN_DEG``).

    The tracked field ``f`` (device frame) is turned with every gyroscope sample as gravity is, and
    pulled toward each calibrated sample over ``P_FIELD_TAU``: a field fixed in the world stays
    where the turn puts it; a magnet carried with the phone (it does not turn) or steel passed by
    (the direction moves with no turn) leaves it by more than the band.
    """
    if st[O_CO + CO_F_ON] == 0.0:
        st[O_CO + CO_FX], st[O_CO + CO_FX + 1], st[O_CO + CO_FX + 2] = x, y, z
        st[O_CO + CO_F_ON], st[O_CO + CO_F_T] = 1.0, t
        return True
    fx, fy, fz = st[O_CO + CO_FX], st[O_CO + CO_FX + 1], st[O_CO + CO_FX + 2]
    fn = math.sqrt(fx * fx + fy * fy + fz * fz)
    c = (x * fx + y * fy + z * fz) / (total * fn) if fn > 0.0 else 1.0
    # the angle within the band: cos(angle) ≥ cos(band) (acos is monotonic; a band of 180° takes any)
    ok = c >= p[P_FIELD_TURN_COS] or p[P_FIELD_TURN_DEG] >= 180.0
    dt = t - st[O_CO + CO_F_T]
    dt = 0.0 if dt < 0.0 else (1.0 if dt > 1.0 else dt)
    a = -math.expm1(-dt / p[P_FIELD_TAU])
    st[O_CO + CO_FX] += a * (x - fx)
    st[O_CO + CO_FX + 1] += a * (y - fy)
    st[O_CO + CO_FX + 2] += a * (z - fz)
    st[O_CO + CO_F_T] = t
    return ok


@inner
def _band_scale(p, st, t):
    """The strength and dip bands' factor at ``t``: :data:`START_BAND_SCALE` before the first north and ``P_START_WIDE_S`` after it, else 1."""
    if p[P_START_WIDE_S] > 0.0 and (st[O_KF + KF_INIT] == 0.0 or t - st[O_CO + CO_T_FIX] < p[P_START_WIDE_S]):
        return START_BAND_SCALE
    return 1.0


@inner
def _magnetometer(p, st, rf, k, t, x, y, z):
    """A magnetometer sample: calibration (and refinement), compass, field check, the node's sums.

    ``rf`` None: the refinement is compiled out (the batch of a recording it is off for: less to compile).
    """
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
    ux, uy, uz = compass_up(p, st, O_TL)  # the low-pass's direction (tilt.compass_up says why)
    if p[P_CAL_MODE] != CAL_3D and k == MAG_UNCAL:
        # a 2-D calibration corrects the horizontal vector only (the paper's pipelines, conic2d):
        # heading and horizontal strength (no dip) from the calibration itself
        hr, hf = _horizontal(p, x, y, z, ux, uy, uz)
        total, dip = math.sqrt(hr * hr + hf * hf), np.nan
        ax, ay, az = tracked_axis(p, uy)
        az0 = math.atan2(-hr, hf) % TWO_PI  # azimuth of device +y, [0, 2π)
        comp = (0.0 if az0 >= TWO_PI else az0) + axis_turn(ux, uy, uz, ax, ay, az)
        ok = math.isfinite(total) and math.isfinite(comp) and check_update(p, st, O_CK, total, dip, _band_scale(p, st, t))
    else:
        if k == MAG_UNCAL and (p[P_CAL_ON] != 0.0 or p[P_REF_ON] != 0.0):
            if rf is not None:  # None: pruned before typing (numba's dead-branch pruning), nothing compiled
                if p[P_REF_ON] != 0.0 and (x + y + z) * 0.0 == 0.0 and refine_update(
                        p, PO_RF, st, O_RF, t, x, y, z, st[O_CO + CO_WL], st[O_CO + CO_WL + 1], st[O_CO + CO_WL + 2]):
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
        ok = check_update(p, st, O_CK, total, dip, _band_scale(p, st, t))
        if p[P_FIELD_TURN_DEG] > 0.0:
            ok = _turns_with_the_gyro(p, st, t, x, y, z, total) and ok
        # east = m × up (unnormalised), north = up × east; azimuth of the tracked axis
        ex, ey, ez = y * uz - z * uy, z * ux - x * uz, x * uy - y * ux
        nx, ny, nz = uy * ez - uz * ey, uz * ex - ux * ez, ux * ey - uy * ex
        ir = int(st[O_CO + CO_R_REF])  # a steep axis: its level device axis's azimuth and the angle to it (axis_turned)
        ax, ay, az = unit_axis(ir) if ir != 0 else tracked_axis(p, uy)
        comp = math.atan2(ex * ax + ey * ay + ez * az, nx * ax + ny * ay + nz * az) + st[O_CO + CO_T_REF]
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


@inner
def core_event(p, st, rf, k, t, x, y, z, out, r, nodes):
    """One event in time order through the stages; True when it wrote an estimate into row ``r`` of ``out``.

    ``rf``: None when the hard-iron refinement is off (then not compiled), else any array.
    """
    if k <= GYRO and (x + y + z) * 0.0 != 0.0:
        return False  # a NaN or infinite accelerometer / gyroscope sample is left out (it would stay)
    if t > st[O_CO + CO_NODE_END]:
        if t > st[O_CO + CO_NODE_END] + p[P_MAX_GAP]:
            # a gap longer than a session's (a clock that jumped, e.g. a far-future sample released
            # last): the stages start again at t, never stepped node by node through the gap
            core_reset(p, st)
            st[O_CO + CO_SESSION] += 1.0
        else:
            close_nodes(p, st, t, nodes)
    if k == ACC:
        tilt_correct(p, st, O_TL, t, x, y, z)
        st[O_BI + BI_ACC_DEV] = st[O_TL + TL_ACC_DEV]  # the same | |a| − g |, computed once
        return False
    if k == GYRO:
        return _gyro(p, st, t, x, y, z, out, r)
    _magnetometer(p, st, rf, k, t, x, y, z)
    return False


