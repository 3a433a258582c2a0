"""A fit's quality on its samples (field, dip, residual, coverage, the gyroscope's turning), and :func:`assess_calibration`.

Re-exported by :mod:`pdr.calibration.fit`, which fits and then judges with :func:`measure_quality`.
"""

from __future__ import annotations

import numpy as np

from pdr.calibration.model import CalibrationQuality, MagCalibration
from pdr.calibration.quality import (
    ExpectedField,
    Tolerances,
    circle_coverage,
    judge,
    robust_spread,
    sphere_coverage,
    turning_error_deg,
)
from pdr.errors import CalibrationError

__all__ = ["as_expected", "assess_calibration"]


def as_expected(expected) -> ExpectedField | None:  # noqa: ANN001
    """Accept an :class:`ExpectedField`, a :class:`pdr.geomag.EarthField`, a number (µT) or None."""
    if expected is None or isinstance(expected, ExpectedField):
        return expected
    if hasattr(expected, "inclination_deg") and hasattr(expected, "total_ut"):
        return ExpectedField.from_earth_field(expected)
    if isinstance(expected, (int, float)):
        return ExpectedField(total_ut=float(expected))
    raise CalibrationError(f"expected field: expected ExpectedField, EarthField or µT, found {type(expected).__name__}")


def check_inputs(mag_ut, acc_mps2) -> tuple[np.ndarray, np.ndarray | None]:  # noqa: ANN001
    """The samples as float arrays: (N, 3) finite µT, and m/s² on the same time base (or None); else CalibrationError."""
    m = np.asarray(mag_ut, dtype=np.float64)
    if m.ndim != 2 or m.shape[1] != 3:
        raise CalibrationError(f"mag_ut: expected an (N, 3) array of µT, found shape {m.shape}")
    bad = ~np.all(np.isfinite(m), axis=1)
    if bad.any():
        raise CalibrationError(
            f"mag_ut: {int(bad.sum())} of {m.shape[0]} samples are NaN or infinite, expected finite values"
        )
    a = None
    if acc_mps2 is not None:
        a = np.asarray(acc_mps2, dtype=np.float64)
        if a.shape != m.shape:
            raise CalibrationError(f"acc_mps2: expected shape {m.shape} (same time base as mag), found {a.shape}")
        bad = ~np.all(np.isfinite(a), axis=1) | (np.linalg.norm(a, axis=1) < 1e-6)
        if bad.any():
            raise CalibrationError(
                f"acc_mps2: {int(bad.sum())} of {a.shape[0]} samples are NaN, infinite or zero, expected finite values"
            )
    return m, a


TILT_TRUST_RATE_RADPS = 1.0  # the dip is judged on samples turning slower than this (a trustworthy tilt)
_TILT_TRUST_MIN = 30  # fewest such samples for a dip to be judged at all


def measure_quality(
    cal: MagCalibration, m: np.ndarray, a: np.ndarray | None, expected: ExpectedField | None, tol: Tolerances,
    notes: tuple[str, ...] = (), tilt_ok: np.ndarray | None = None, t_s: np.ndarray | None = None,
    gyro_radps: np.ndarray | None = None,
) -> CalibrationQuality:
    """The quality of ``cal`` on samples ``m`` (and ``a``): its measures, judged against ``expected`` and ``tol``."""
    from pdr.frames import dip_angle_deg, horizontal_vector_ut

    mc = cal.apply(m)
    two_d = cal.azimuth_input != "tilt"
    if two_d:
        hv = cal.horizontal_ut(m, a)
        radius = np.hypot(hv[:, 0], hv[:, 1])
        field = cal.field_ut if np.isfinite(cal.field_ut) else float(np.median(radius))
        resid = float(np.sqrt(np.mean((radius - field) ** 2)) / field * 100.0)
        circ = circle_coverage(np.arctan2(-hv[:, 0], hv[:, 1]))
        dip = spread = None
        kind = "horizontal"
    else:
        norm = np.linalg.norm(mc, axis=1)
        field = cal.field_ut if np.isfinite(cal.field_ut) else float(np.median(norm))
        resid = float(np.sqrt(np.mean((norm - field) ** 2)) / field * 100.0)
        if a is not None:
            hv = horizontal_vector_ut(mc, a)
            circ = circle_coverage(np.arctan2(-hv[:, 0], hv[:, 1]))
            d = dip_angle_deg(mc, a)
            if tilt_ok is not None and int(tilt_ok.sum()) < _TILT_TRUST_MIN:
                dip = spread = None  # all fast rotation: no trustworthy tilt to judge the dip with
                notes = notes + (f"dip not judged: fewer than {_TILT_TRUST_MIN} samples turn slower than "
                                 f"{TILT_TRUST_RATE_RADPS:g} rad/s (a calibration motion)",)
            else:
                dd = d if tilt_ok is None else d[tilt_ok]
                dip, spread = float(np.nanmedian(dd)), robust_spread(dd)
        else:
            circ = circle_coverage(np.arctan2(-mc[:, 0], mc[:, 1]))
            dip = spread = None
        kind = "total"
    sph = sphere_coverage(mc if not two_d else m - m.mean(axis=0))
    warnings: list[str] = []
    accepted, reasons, exp_f, exp_dip, ref = judge(field, kind, resid, dip, spread, expected, tol, warnings)
    turn_res, turn_err = _turning(cal, m, a, t_s, gyro_radps, two_d)
    if turn_res is not None and turn_res > tol.max_turning_residual_pct:
        reasons.append(f"the calibrated field does not turn as the gyroscope says: {turn_res:.1f} % of its "
                       f"change unexplained, beyond {tol.max_turning_residual_pct:g} % (a wrong hard iron, "
                       "or the field changed over the window)")
    if turn_err is not None and turn_err > tol.max_turning_error_deg:
        reasons.append(f"the calibrated heading does not turn as the gyroscope says: {turn_err:.1f}° RMS, "
                       f"beyond {tol.max_turning_error_deg:g}° (a wrong hard or soft iron, or the field "
                       "changed over the window)")
    accepted = not reasons
    return CalibrationQuality(
        residual_pct=resid,
        coverage=circ if two_d else sph,
        coverage_kind="circle" if two_d else "sphere",
        sphere_coverage=sph,
        circle_coverage=circ,
        field_ut=float(field),
        field_kind=kind,
        dip_deg=dip,
        dip_spread_deg=spread,
        expected_field_ut=exp_f,
        expected_dip_deg=exp_dip,
        reference=ref,
        accepted=accepted,
        reasons=tuple(reasons),
        n_samples=int(m.shape[0]),
        notes=notes,
        warnings=tuple(warnings),
        turning_residual_pct=turn_res,
        turning_error_deg=turn_err,
    )


def _turning(cal: MagCalibration, m: np.ndarray, a: np.ndarray | None, t_s: np.ndarray | None,
             gyro_radps: np.ndarray | None, two_d: bool) -> tuple[float | None, float | None]:
    """The gyroscope checks of a fit: (turning residual % for 3-D, heading error deg for 2-D)."""
    if t_s is None or gyro_radps is None:
        return None, None
    t = np.asarray(t_s, dtype=np.float64)
    g = np.asarray(gyro_radps, dtype=np.float64)
    if t.shape[0] != m.shape[0] or g.shape != m.shape:
        return None, None
    if not two_d:
        from pdr.calibration.gyro import turning_residual_pct

        return turning_residual_pct(t, cal.apply(m), g), None
    if a is None:
        return None, None
    from pdr.motion.attitude import heading_sweep_rad

    fin = np.isfinite(g).all(axis=1)
    if fin.sum() < 10:
        return None, None
    sweep = heading_sweep_rad(np.where(fin[:, None], g, 0.0), a, t)
    turned = float(np.ptp(sweep[fin])) if fin.any() else 0.0
    if turned < np.radians(90.0):
        return None, None  # too little turning for the check to say anything
    err = turning_error_deg(cal.heading_rad(m, a), np.where(fin, sweep, np.nan), t)
    return None, (err if np.isfinite(err) else None)


def assess_calibration(
    cal: MagCalibration,
    mag_ut: np.ndarray,
    acc_mps2: np.ndarray | None = None,
    expected=None,  # noqa: ANN001
    tolerances: Tolerances | None = None,
) -> CalibrationQuality:
    """Judge an existing calibration on new samples (no refit): whether it still holds.

    Without an expected field the calibration's own fitted field and dip are
    the reference, so a change of the disturbance (a magnet removed, a new
    phone case) shows as a field or dip off by more than the tolerances, or
    a residual beyond ``max_residual_pct``.

    Returns
    -------
    CalibrationQuality (``accepted`` False with the reasons when it no longer holds).
    """
    tol = tolerances or Tolerances()
    m, a = check_inputs(mag_ut, acc_mps2)
    exp = as_expected(expected)
    if exp is None and np.isfinite(cal.field_ut):
        own_dip = None if cal.quality is None else cal.quality.dip_deg
        if cal.azimuth_input == "tilt":
            exp = ExpectedField(total_ut=cal.field_ut, dip_deg=own_dip, source="calibration")
        else:
            exp = ExpectedField(total_ut=float("nan"), horizontal_ut=cal.field_ut, source="calibration")
    probe = MagCalibration(cal.method, cal.hard_iron_ut, cal.soft_iron, cal.horizontal_center_ut,
                           cal.horizontal_matrix, cal.azimuth_input, float("nan"))
    return measure_quality(probe, m, a, exp, tol)
