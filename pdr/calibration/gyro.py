r"""Hard iron from the gyroscope: how the field turns in the device frame (method ``gyro-hard-iron``).

A field fixed in the world, read through a constant hard iron ``h``, turns in
the device frame as the device turns::

    dm/dt = −ω × (m − h)                                  (ω: body rate, rad/s)

Integrated exactly over a window ``[t_a, t_b]`` of the samples::

    m(t_b) − m(t_a) = −k ∫ ω × m dt + (∫ ω dt) × c,       c = k h

which is linear in the gyroscope scale ``k`` and ``c``; least squares over
non-overlapping windows (trapezoids on the magnetometer's clock, the
gyroscope interpolated onto it) gives ``k`` (≈ 1 when the two sensors agree:
rad/s, same axes and sign) and ``h = c / k``. No turn in place and no model
field are needed: ordinary walking (the hand's wobble and the corridors'
turns) suffices, as long as the device turned about at least two axes (the
component of ``h`` along the only axis turned about is unobservable; the
covariance says so). Optionally the gyroscope's own bias ``b`` is fitted too
(the term ``b × ∫(m − h) dt``, linear in ``b`` and ``d = −b × h``).

Indoor field gradients (the phone carried through a changing field) and
disturbances break the model for a while; windows are Huber-weighted
(iteratively reweighted least squares) and the worst ``trim`` of them are
then dropped before the last, unweighted fit (whose covariance is reported).

Soft iron is not modelled (``S = I``): with a distortion ``A`` the field turns
as ``−A [ω]× A⁻¹ (m − h)``, so a few % of soft iron biases ``h`` by a few % of
the field at most.

References
----------
Lead's finding (``pdr.io._validate.gyro_field_scale``), extended with the
integrated form, robust weights, gyro bias and covariance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pdr.errors import CalibrationError

__all__ = ["GyroHardIronFit", "fit_gyro_hard_iron", "gyro_on_mag_times", "turning_residual_pct"]


@dataclass(frozen=True)
class GyroHardIronFit:
    """Result of :func:`fit_gyro_hard_iron`.

    Attributes
    ----------
    hard_iron_ut : (3,) float, µT — ``h = c / k``.
    scale : float — ``k`` (≈ 1 for a gyroscope in rad/s agreeing with the magnetometer).
    hard_iron_sigma_ut : (3,) float, µT — 1-σ of ``h`` per axis from the fit's covariance.
    turned_rad : float — total turning seen, Σ over windows of ``|∫ω dt|``, rad.
    residual_ut : float — RMS residual per axis of the kept windows, µT.
    residual_pct : float — RMS residual / RMS field change per window, % (how much of the field's
        turning the model leaves unexplained).
    n_windows, n_used : int — windows formed, windows in the final fit.
    gyro_bias_radps : (3,) float or None — the fitted gyroscope bias, when fitted.
    """

    hard_iron_ut: np.ndarray
    scale: float
    hard_iron_sigma_ut: np.ndarray
    turned_rad: float
    residual_ut: float
    residual_pct: float
    n_windows: int
    n_used: int
    gyro_bias_radps: np.ndarray | None = None


def gyro_on_mag_times(t_s: np.ndarray, gyro_t_s: np.ndarray, gyro_radps: np.ndarray) -> np.ndarray:
    """The gyroscope linearly interpolated onto the magnetometer's times, (N, 3) rad/s (NaN outside its span)."""
    gt = np.asarray(gyro_t_s, dtype=np.float64)
    g = np.asarray(gyro_radps, dtype=np.float64)
    t = np.asarray(t_s, dtype=np.float64)
    out = np.column_stack([np.interp(t, gt, g[:, i]) for i in range(3)])
    out[(t < gt[0]) | (t > gt[-1])] = np.nan
    return out


def turning_residual_pct(t_s: np.ndarray, mag_cal_ut: np.ndarray, gyro_radps: np.ndarray,
                         window_s: float = 0.5, min_turn_deg: float = 10.0) -> float | None:
    """How much of a calibrated field's change the gyroscope's turning does not explain, %.

    A calibrated field (``m = m_cal``, hard iron removed) turns in the device frame as
    ``dm/dt = −ω × m``; over non-overlapping windows of ``window_s`` that turned at least
    ``min_turn_deg``: ``r = Δm + ∫ ω × m dt`` (trapezoids). Returns ``100 · RMS|r| / RMS|Δm|``.
    Independent of any model of the field: a hard-iron error ``e`` leaves ``r ≈ ∫ ω dt × e``,
    about ``|e| / |B|`` of the change (so 10 % for an error of a tenth of the field); the
    magnetometer's noise and a lag between the two sensors add a few %.

    Parameters
    ----------
    t_s : (N,) s, increasing — the magnetometer's times.
    mag_cal_ut : (N, 3) µT — the calibrated field, device frame.
    gyro_radps : (N, 3) rad/s on ``t_s`` (NaN where unknown: those windows are left out).
    window_s, min_turn_deg : float

    Returns
    -------
    float, %, or None when fewer than 5 windows turned enough.

    Examples
    --------
    >>> t = np.arange(0, 10, 0.02); w = np.tile([0.0, 0.0, 1.0], (t.size, 1))
    >>> m = np.column_stack([30 * np.cos(t), -30 * np.sin(t), np.full(t.size, -20.0)])
    >>> round(turning_residual_pct(t, m, w), 1)
    0.0
    >>> round(turning_residual_pct(t, m + [5.0, 0.0, 0.0], w))
    17
    """
    t = np.asarray(t_s, dtype=np.float64)
    m = np.asarray(mag_cal_ut, dtype=np.float64)
    w = np.asarray(gyro_radps, dtype=np.float64)
    if t.size < 10 or m.shape != (t.size, 3) or w.shape != (t.size, 3):
        return None
    fin = np.isfinite(w).all(axis=1) & np.isfinite(m).all(axis=1)
    w0 = np.where(fin[:, None], w, 0.0)
    m0 = np.where(fin[:, None], m, 0.0)
    dt = np.diff(t)
    med = float(np.median(dt))
    trap = lambda v: np.concatenate([np.zeros((1, 3)), np.cumsum(0.5 * (v[1:] + v[:-1]) * dt[:, None], axis=0)])  # noqa: E731
    cwm, cw = trap(np.cross(w0, m0)), trap(w0)
    b = _windows(t, window_s)
    i0, i1 = b[:-1], b[1:]
    bad = np.concatenate([[0], np.cumsum((dt > 5.0 * med) | ~fin[1:] | ~fin[:-1])])
    ok = (i1 > i0) & (bad[i1] == bad[i0])
    i0, i1 = i0[ok], i1[ok]
    turned = np.degrees(np.linalg.norm(cw[i1] - cw[i0], axis=1))
    sel = turned >= min_turn_deg
    if int(sel.sum()) < 5:
        return None
    i0, i1 = i0[sel], i1[sel]
    dm = m0[i1] - m0[i0]
    r = dm + (cwm[i1] - cwm[i0])
    den = float(np.sqrt(np.mean(np.einsum("ij,ij->i", dm, dm))))
    if not den > 0:
        return None
    return float(100.0 * np.sqrt(np.mean(np.einsum("ij,ij->i", r, r))) / den)


def _skew_cols(w: np.ndarray) -> np.ndarray:
    """(n, 3, 3) matrices ``[w]×`` with ``[w]× c = w × c``."""
    s = np.zeros((w.shape[0], 3, 3))
    s[:, 0, 1], s[:, 0, 2] = -w[:, 2], w[:, 1]
    s[:, 1, 0], s[:, 1, 2] = w[:, 2], -w[:, 0]
    s[:, 2, 0], s[:, 2, 1] = -w[:, 1], w[:, 0]
    return s


def _windows(t: np.ndarray, window_s: float) -> np.ndarray:
    """Boundary indices of non-overlapping windows of about ``window_s``."""
    edges = np.arange(t[0], t[-1] + 1e-12, window_s)
    b = np.unique(np.searchsorted(t, edges))
    b = b[b < t.size]
    if b[-1] != t.size - 1:
        b = np.r_[b, t.size - 1]
    return b


def _design(t: np.ndarray, m: np.ndarray, w: np.ndarray, window_s: float, fit_bias: bool):
    """Rows ``A x ≈ y`` per window: x = (k, c, [b, d]); y = Δm."""
    dt = np.diff(t)
    med = float(np.median(dt))
    # trapezoid cumulative integrals of ω × m, ω and m
    wm = np.cross(w, m)
    cum = [np.concatenate([np.zeros((1, 3)), np.cumsum(0.5 * (v[1:] + v[:-1]) * dt[:, None], axis=0)])
           for v in (wm, w, m)]
    b = _windows(t, window_s)
    i0, i1 = b[:-1], b[1:]
    ok = i1 > i0
    # a window spanning a gap (> 5 median intervals) breaks the trapezoids: left out
    gap = np.concatenate([[0], np.cumsum(dt > 5.0 * med)])
    ok &= gap[i1] == gap[i0]
    i0, i1 = i0[ok], i1[ok]
    f, wd, mi = (c[i1] - c[i0] for c in cum)
    y = m[i1] - m[i0]
    tw = t[i0]
    n = y.shape[0]
    cols = [(-f)[:, :, None], _skew_cols(wd)]
    if fit_bias:
        # −∫(ω − b) × (m − h) dt adds b × ∫(m − h) dt = −[∫m dt]× b + Δt d,  d = −b × h
        cols += [-_skew_cols(mi), (t[i1] - t[i0])[:, None, None] * np.eye(3)[None]]
    a = np.concatenate(cols, axis=2)
    return a, y, wd, n, tw


def _lstsq(a: np.ndarray, y: np.ndarray, wt: np.ndarray) -> np.ndarray:
    sw = np.sqrt(wt)[:, None, None]
    p = a.shape[2]
    sol, *_ = np.linalg.lstsq((a * sw).reshape(-1, p), (y * sw[:, :, 0]).reshape(-1), rcond=None)
    return sol


def fit_gyro_hard_iron(
    t_s: np.ndarray,
    mag_ut: np.ndarray,
    gyro_radps: np.ndarray,
    gyro_t_s: np.ndarray | None = None,
    window_s: float = 0.1,
    trim: float = 0.10,
    huber: float = 1.345,
    fit_gyro_bias: bool = False,
    cluster_s: float = 2.0,
) -> GyroHardIronFit:
    """Fit the hard iron ``h`` and the gyroscope scale ``k`` from how the field turns (module docstring).

    Parameters
    ----------
    t_s : (N,) s, increasing — the magnetometer's times.
    mag_ut : (N, 3) µT — raw magnetometer, device frame.
    gyro_radps : (N, 3) rad/s on ``t_s``, or (M, 3) on ``gyro_t_s`` (then interpolated onto ``t_s``).
    gyro_t_s : (M,) s or None.
    window_s : float — length of the integration windows, s.
    trim : float — fraction of the worst windows (largest residual) dropped before the final fit.
    huber : float — Huber threshold in robust σ of the window residuals.
    cluster_s : float — residuals within this many seconds are taken as correlated for the
        uncertainty of ``h`` (cluster-robust "sandwich" covariance; a field gradient walked through
        biases several windows alike); the larger of it and the ordinary covariance is reported.
    fit_gyro_bias : bool — fit a constant gyroscope bias too (off: a phone's calibrated gyroscope
        has its bias removed, and on the Microsoft walks fitting it changed nothing).

    Returns
    -------
    GyroHardIronFit

    Raises
    ------
    CalibrationError
        Shapes disagree, NaN, too few windows, or the system is singular (no turning).
    """
    t = np.asarray(t_s, dtype=np.float64)
    m = np.asarray(mag_ut, dtype=np.float64)
    if m.ndim != 2 or m.shape[1] != 3 or t.shape != (m.shape[0],):
        raise CalibrationError(f"gyro-hard-iron: expected t_s (N,) and mag_ut (N, 3), found {t.shape} and {m.shape}")
    g = np.asarray(gyro_radps, dtype=np.float64)
    if g.ndim != 2 or g.shape[1] < 3:
        raise CalibrationError(f"gyro-hard-iron: gyro_radps: expected an (N, 3) array of rad/s, found shape {g.shape}")
    if gyro_t_s is not None:
        g = gyro_on_mag_times(t, gyro_t_s, g[:, :3])
    elif g.shape[0] != m.shape[0]:
        raise CalibrationError(
            f"gyro-hard-iron: gyro_radps: expected {m.shape[0]} rows on the magnetometer's times "
            f"(or give gyro_t_s), found {g.shape[0]}"
        )
    g = g[:, :3]
    keep = np.all(np.isfinite(g), axis=1) & np.all(np.isfinite(m), axis=1) & np.isfinite(t)
    t, m, g = t[keep], m[keep], g[keep]
    if t.size >= 2 and not np.all(np.diff(t) > 0):
        raise CalibrationError("gyro-hard-iron: t_s: expected strictly increasing times, found repeats or steps back")
    a, y, wd, n, tw = _design(t, m, g, window_s, fit_gyro_bias) if t.size >= 2 else (None, None, None, 0, None)
    p = 10 if fit_gyro_bias else 4
    if n < 3 * p:
        raise CalibrationError(
            f"gyro-hard-iron: too few {window_s:g} s windows with both sensors: found {n}, expected at least {3 * p}"
        )
    turned = float(np.sum(np.linalg.norm(wd, axis=1)))
    wt = np.ones(n)
    sol = _lstsq(a, y, wt)
    for _ in range(6):  # Huber IRLS on the window residual's length
        r = np.linalg.norm(y - np.einsum("nij,j->ni", a, sol), axis=1)
        s = 1.4826 * float(np.median(r)) + 1e-12
        wt = np.minimum(1.0, huber * s / np.maximum(r, 1e-300))
        sol = _lstsq(a, y, wt)
    r = np.linalg.norm(y - np.einsum("nij,j->ni", a, sol), axis=1)
    used = r <= np.quantile(r, 1.0 - trim) if trim > 0 else np.ones(n, bool)
    au, yu = a[used], y[used]
    ones = np.ones(au.shape[0])
    sol = _lstsq(au, yu, ones)
    res = yu - np.einsum("nij,j->ni", au, sol)
    dof = max(res.size - p, 1)
    sigma2 = float(np.sum(res ** 2)) / dof
    ata = au.reshape(-1, p).T @ au.reshape(-1, p)
    try:
        inv = np.linalg.inv(ata)
    except np.linalg.LinAlgError:
        raise CalibrationError("gyro-hard-iron: singular fit: the device did not turn") from None
    cov = sigma2 * inv  # ordinary: σ² (AᵀA)⁻¹
    # sandwich: (AᵀA)⁻¹ (Σ_g s_g s_gᵀ) (AᵀA)⁻¹, s_g = Σ over cluster g of Aᵢᵀ rᵢ
    score = np.einsum("nij,ni->nj", au, res)
    grp = np.floor((tw[used] - tw[0]) / cluster_s).astype(int)
    sg = np.zeros((int(grp.max()) + 1, p))
    np.add.at(sg, grp, score)
    n_g = int(np.count_nonzero(np.any(sg != 0, axis=1)))
    cov_cl = inv @ (sg.T @ sg) @ inv * (n_g / max(n_g - 1, 1))
    k = float(sol[0])
    c = sol[1:4]
    if not np.isfinite(k) or abs(k) < 1e-9:
        raise CalibrationError(f"gyro-hard-iron: the field does not follow the gyroscope at all (scale {k:.3g})")
    h = c / k
    jac = np.zeros((3, p))  # h = c / k
    jac[:, 0] = -c / k ** 2
    jac[:, 1:4] = np.eye(3) / k
    sig = np.sqrt(np.clip(np.maximum(np.diag(jac @ cov @ jac.T), np.diag(jac @ cov_cl @ jac.T)), 0.0, None))
    rms_dm = float(np.sqrt(np.mean(yu ** 2))) + 1e-300
    rms_r = float(np.sqrt(np.mean(res ** 2)))
    return GyroHardIronFit(
        hard_iron_ut=h, scale=k, hard_iron_sigma_ut=sig, turned_rad=turned, residual_ut=rms_r,
        residual_pct=100.0 * rms_r / rms_dm, n_windows=n, n_used=int(used.sum()),
        gyro_bias_radps=None if not fit_gyro_bias else np.asarray(sol[4:7]),
    )


def gyro_gate(fit: GyroHardIronFit, tol) -> str | None:  # noqa: ANN001 - Tolerances
    """Why a gyro fit cannot be used (the message of the refusal), or None when it can."""
    turned = np.degrees(fit.turned_rad)
    if turned < tol.min_turn_deg:
        return (f"gyro-hard-iron: too little turning: the gyroscope saw {turned:.0f}° in all, "
                f"expected at least {tol.min_turn_deg:.0f}° (walk, or turn the phone about two axes)")
    if not abs(fit.scale - 1.0) <= tol.max_gyro_scale_error:
        hint = (f" (looks like deg/s: 1/{1 / fit.scale:.0f})" if 0.005 < fit.scale < 0.05 else
                " (opposite sign: check the axes)" if fit.scale < 0 else "")
        return (f"gyro-hard-iron: the gyroscope and magnetometer disagree: the field turns {fit.scale:.3f}x "
                f"as the gyroscope says, expected 1 ± {tol.max_gyro_scale_error:g}{hint}")
    worst = float(np.max(fit.hard_iron_sigma_ut))
    if not worst <= tol.max_hard_iron_sigma_ut:
        ax = "xyz"[int(np.argmax(fit.hard_iron_sigma_ut))]
        return (f"gyro-hard-iron: hard iron undetermined along {ax}: 1-σ {worst:.1f} µT, expected at most "
                f"{tol.max_hard_iron_sigma_ut:g} µT (the device turned about one axis only, e.g. a turn in place; "
                "use --method sphere with the expected field)")
    return None


def gyro_calibration(m: np.ndarray, t_s: np.ndarray, gyro_radps: np.ndarray, tol, fit: GyroHardIronFit | None = None):  # noqa: ANN001, ANN201
    """A ``gyro-hard-iron`` :class:`MagCalibration` (S = I, field = median ``|m − h|``) and its quality extras.

    Raises
    ------
    CalibrationError
        Too little turning, gyroscope scale off by more than ``tol.max_gyro_scale_error``, or ``h`` too uncertain.
    """
    from pdr.calibration.model import MagCalibration

    fit = fit if fit is not None else fit_gyro_hard_iron(t_s, m, gyro_radps)
    why = gyro_gate(fit, tol)
    if why is not None:
        raise CalibrationError(why)
    field = float(np.median(np.linalg.norm(m - fit.hard_iron_ut, axis=1)))
    cal = MagCalibration("gyro-hard-iron", fit.hard_iron_ut, np.eye(3), azimuth_input="tilt", field_ut=field)
    extra = {
        "gyro_scale": fit.scale,
        "gyro_turned_deg": float(np.degrees(fit.turned_rad)),
        "gyro_residual_pct": fit.residual_pct,
        "hard_iron_sigma_ut": tuple(float(v) for v in fit.hard_iron_sigma_ut),
    }
    notes = (
        f"gyro-hard-iron: scale k = {fit.scale:.3f}, {np.degrees(fit.turned_rad):.0f}° turned, "
        f"h ± ({', '.join(f'{v:.2f}' for v in fit.hard_iron_sigma_ut)}) µT, {fit.n_used} of {fit.n_windows} "
        "windows kept; soft iron not fitted (identity)",
    )
    return cal, notes, extra
