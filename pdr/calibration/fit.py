"""Fit a :class:`MagCalibration` from magnetometer (and accelerometer) samples, judge it, or refuse.

Methods (``method=``):

``none``            no correction.
``os``              the phone's own hard-iron estimate (Android ``MAG_UNCAL.bias``), median over the span.
``paper-hard-iron`` the paper's eqs. 3–4 on the sensor x, y; heading from x, y (eq. 2).
``paper-sensor``    pipeline (b): eqs. 3–4 + the two-pass soft iron (eqs. 6–11) on sensor x, y; eq. 13.
``paper-hv``        pipeline (a): eqs. 3–4, tilt (eq. 5), then eqs. 3–4 and 6–11 on the horizontal
                    vector (the z offset leaks into it under tilt, so its own centre is taken); eq. 12.
``conic2d``         direct ellipse fit of the horizontal vector (with an accelerometer) or of x, y.
``sphere``          4-parameter sphere (hard iron only). For a turn in place (data in one plane)
                    the centre along the plane's normal is fixed by the expected total field.
``ellipsoid``       full h and symmetric S (Li & Griffiths 2004); needs a 3-D tumble.
``gyro-hard-iron``  hard iron (and gyroscope scale) from how the field turns with the gyroscope
                    (:mod:`pdr.calibration.gyro`); S = I; needs the gyroscope and turning about two axes.
``auto``            gyro-hard-iron when a gyroscope is given and its fit passes its gates (turning,
                    scale, uncertainty of h); else ellipsoid when the data cover enough of the
                    sphere, else sphere, else (a turn in place) conic2d.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from pdr.calibration.assess import (
    TILT_TRUST_RATE_RADPS,
    as_expected,
    assess_calibration,
    check_inputs,
    measure_quality,
)
from pdr.calibration.method_fits import choose_method, fit_shape
from pdr.calibration.model import CalibrationQuality, MagCalibration
from pdr.calibration.quality import (
    Tolerances,
)
from pdr.errors import CalibrationError

__all__ = ["METHODS", "fit_calibration", "assess_calibration", "as_expected"]

METHODS = ("none", "os", "paper-hard-iron", "paper-hv", "paper-sensor", "conic2d", "sphere", "ellipsoid",
           "gyro-hard-iron", "auto")


def fit_calibration(
    mag_ut: np.ndarray,
    acc_mps2: np.ndarray | None = None,
    method: str = "auto",
    expected=None,  # noqa: ANN001 - ExpectedField | EarthField | float | None
    tolerances: Tolerances | None = None,
    os_bias_ut: np.ndarray | None = None,
    robust: bool = True,
    turn_coverage: float | None = None,
    gyro_radps: np.ndarray | None = None,
    t_s: np.ndarray | None = None,
) -> MagCalibration:
    """Fit, judge and return a calibration, or raise :class:`~pdr.errors.CalibrationError`.

    Parameters
    ----------
    mag_ut : (N, 3) float, raw (uncalibrated) magnetometer, µT, device frame.
    acc_mps2 : (N, 3) float or None
        Specific force on the same time base (gravity: low-pass it first for a
        walking phone, :func:`pdr.motion.filters.gravity_lowpass`). Needed for tilt
        compensation, dip and the methods ``paper-hv`` / horizontal ``conic2d``.
    method : one of :data:`METHODS`.
    expected : ExpectedField, pdr.geomag.EarthField, float µT or None
        The field the fit should find (the World Magnetic Model at the place and
        date). None: judged on the field's own consistency.
    tolerances : Tolerances
        Acceptance limits (defaults ±10 %, ±5°).
    os_bias_ut : (N, 3) or (3,) float
        The OS's hard-iron estimate, for ``method="os"``.
    robust : bool
        For ``conic2d``, ``sphere`` and ``ellipsoid``: refit without the samples
        whose calibrated radius is more than 4 robust σ (and 2 % of the field)
        from the median — a disturbance coming or going, a knock — up to three
        times; the quality is that of the samples kept, and a fit that keeps
        fewer than 75 % is rejected.
    turn_coverage : float or None
        Fraction of the heading circle the recording turned through, measured
        without the magnetometer (:func:`pdr.motion.attitude.heading_sweep_rad` of the
        gyroscope). The 2-D coverage gate then uses the smaller of it and the
        fit's own coverage: a short arc can look wide around a wrongly fitted
        centre.
    gyro_radps : (N, 3) float or None
        Gyroscope, rad/s, on the magnetometer's times (interpolated onto them),
        for ``gyro-hard-iron`` (and ``auto``, which prefers it when it passes).
    t_s : (N,) float or None
        The magnetometer's times, s (needed with ``gyro_radps``).

    Returns
    -------
    MagCalibration with :attr:`~MagCalibration.quality` attached.

    Raises
    ------
    CalibrationError
        Too few samples, NaN, constant or coplanar data, a short arc (with the
        coverage found), no ellipsoid solution; or a fit rejected by the
        quality checks (saying by how much and which option relaxes it) unless
        ``tolerances.accept_any_field``.

    Examples
    --------
    >>> from pdr.calibration import simulate_turn_in_place
    >>> sim = simulate_turn_in_place(seed=1, tumble=True)
    >>> cal = fit_calibration(sim.mag_ut, sim.acc_mps2, method="ellipsoid", expected=sim.expected)
    >>> bool(np.allclose(cal.hard_iron_ut, sim.hard_iron_ut, atol=1.0))
    True
    """
    tol = tolerances or Tolerances()
    exp = as_expected(expected)
    if method not in METHODS:
        raise CalibrationError(f"method: expected one of {', '.join(METHODS)}, found {method!r}")
    m, a = check_inputs(mag_ut, acc_mps2)
    n = m.shape[0]
    if n == 0:
        raise CalibrationError("no magnetometer samples in the span")
    # the dip is judged only where the tilt can be trusted: samples turning slowly
    slow = gw = tt = None
    if gyro_radps is not None and t_s is not None:
        gw = np.asarray(gyro_radps, dtype=np.float64)
        tt = np.asarray(t_s, dtype=np.float64)
        if gw.shape != (n, 3) or tt.shape != (n,):
            gw = tt = None
    if gw is not None and a is not None:
        slow = np.linalg.norm(gw[:, :3], axis=1) < TILT_TRUST_RATE_RADPS
    notes: tuple[str, ...] = ()
    if method == "none":
        # the raw stream as recorded: never refused; what its checks find is said, as warnings
        cal = MagCalibration.identity()
        q = measure_quality(cal, m, a, exp, tol, tilt_ok=slow)
        return cal.with_quality(dataclasses.replace(q, accepted=True, reasons=(), warnings=q.warnings + q.reasons))
    if method == "os":
        if os_bias_ut is None:
            raise CalibrationError("os: the trace has no OS bias estimate (Android MAG_UNCAL.bias), expected one")
        b = np.asarray(os_bias_ut, dtype=np.float64).reshape(-1, 3)
        b = b[np.all(np.isfinite(b), axis=1)]
        if b.shape[0] == 0:
            raise CalibrationError("os: the OS bias estimate holds no finite values")
        cal = MagCalibration("os", np.median(b, axis=0), np.eye(3), azimuth_input="tilt")
        if len(np.unique(b, axis=0)) > 1:
            notes = (f"the OS bias changed within the span ({len(np.unique(b, axis=0))} values); median taken",)
        return cal.with_quality(measure_quality(cal, m, a, exp, tol, notes, slow, tt, gw))

    spread = float(np.max(m.max(axis=0) - m.min(axis=0)))
    if spread < 1.0:
        raise CalibrationError(
            f"{method}: the field is constant over the span (range {spread:.2f} µT over {n} samples); "
            "turn the phone through a full circle"
        )
    extra: dict = {}
    auto_gyro = False
    gate_reason = None
    if method == "gyro-hard-iron" or (method == "auto" and gyro_radps is not None):
        from pdr.calibration.gyro import fit_gyro_hard_iron, gyro_calibration, gyro_gate

        if gyro_radps is None or t_s is None:
            raise CalibrationError("gyro-hard-iron: expected gyroscope samples (rad/s) and the magnetometer's "
                                   "times, found none (the trace has no gyroscope?)")
        gfit = fit_gyro_hard_iron(t_s, m, gyro_radps)
        why = gyro_gate(gfit, tol)
        if method == "gyro-hard-iron" or why is None:
            gtol = tol
            if why is not None and tol.report_only:  # the fit as it came out, its gate a reason
                gate_reason = why
                gtol = dataclasses.replace(tol, min_turn_deg=0.0, max_gyro_scale_error=np.inf,
                                           max_hard_iron_sigma_ut=np.inf)
            cal, notes, extra = gyro_calibration(m, t_s, gyro_radps, gtol, gfit)
            auto_gyro = method == "auto"
            notes = (("auto: the gyroscope fit passes -> gyro-hard-iron",) if auto_gyro else ()) + notes
            method = "gyro-hard-iron"
        else:
            notes = (f"auto: {why} -> not gyro-hard-iron",)
    if method == "auto":
        method, more = choose_method(m, a, exp, tol)
        notes = notes + more
    if method != "gyro-hard-iron":
        cal, more = fit_shape(method, m, a, exp)
    else:
        more = ()
    notes = notes + more
    keep_i = np.arange(n)
    if robust and method in ("conic2d", "sphere", "ellipsoid"):
        for _ in range(3):
            keep = _inliers(cal, m, a)
            if keep.all() or keep.mean() < 0.5:
                break
            m, a = m[keep], None if a is None else a[keep]
            keep_i = keep_i[keep]
            cal, more = fit_shape(method, m, a, exp)
        if m.shape[0] < n:
            drop = n - m.shape[0]
            notes = notes + (f"robust refit: {drop} of {n} samples ({drop / n * 100:.1f} %) left out as outliers",)
    q = measure_quality(cal, m, a, exp, tol, notes, None if slow is None else slow[keep_i],
                 None if tt is None else tt[keep_i], None if gw is None else gw[keep_i])
    if extra:
        q = dataclasses.replace(q, **extra)
    if gate_reason is not None:
        q = dataclasses.replace(q, accepted=False, reasons=(gate_reason,) + q.reasons)
    if turn_coverage is not None:
        q = dataclasses.replace(q, turn_coverage=float(turn_coverage))
    if any("turn in place" in x for x in q.notes):  # a ring: judged by the circle it covers
        q = dataclasses.replace(q, coverage=q.circle_coverage, coverage_kind="circle")
    if m.shape[0] < 0.75 * n:
        q = dataclasses.replace(q, accepted=False, reasons=q.reasons + (
            f"{(n - m.shape[0]) / n * 100:.0f} % of the samples do not fit one field (a changing disturbance)",))
    if method != "gyro-hard-iron":  # its own gates (turning, scale, σ of h) replace the coverage
        short = _coverage_gate(cal, q, tol)
        if short is not None:
            if not tol.report_only:
                raise CalibrationError(short)
            q = dataclasses.replace(q, accepted=False, reasons=(short,) + q.reasons)
    cal = cal.with_quality(q)
    if auto_gyro and not q.accepted and not tol.accept_any_field:
        # the gyroscope fit is judged like the others; a geometric fit that passes is taken instead
        try:
            other = fit_calibration(mag_ut, acc_mps2, "auto", expected, dataclasses.replace(tol, report_only=False),
                                    os_bias_ut, robust, turn_coverage)
        except CalibrationError:
            other = None
        if other is not None:
            q2 = other.quality
            return other.with_quality(dataclasses.replace(q2, notes=(
                "auto: gyro-hard-iron rejected (" + "; ".join(r.split(" (relax")[0] for r in q.reasons)
                + ") -> the geometric choice",) + q2.notes))
    if not q.accepted and not tol.accept_any_field and not tol.report_only:
        raise CalibrationError(
            f"calibration rejected (method {cal.method}, {q.coverage * 100:.0f} % {q.coverage_kind} coverage, "
            f"{n} samples): " + "; ".join(q.reasons)
        )
    return cal


def _inliers(cal: MagCalibration, m: np.ndarray, a: np.ndarray | None) -> np.ndarray:
    """Samples whose calibrated radius lies within 4 robust σ (at least 2 % of the field) of the median."""
    r = np.linalg.norm(cal.apply(m) if cal.azimuth_input == "tilt" else cal.horizontal_ut(m, a), axis=1)
    dev = r - np.median(r)
    lim = max(4.0 * 1.4826 * float(np.median(np.abs(dev))), 0.02 * float(np.median(r)))
    return np.abs(dev) <= lim


def _coverage_gate(cal: MagCalibration, q: CalibrationQuality, tol: Tolerances) -> str | None:
    """Why the fit covers too little of the circle / sphere (the refusal's message), or None."""
    two_d = cal.azimuth_input != "tilt"
    constrained = any("turn in place" in s for s in q.notes)
    if two_d or constrained:
        cov = q.circle_coverage if q.turn_coverage is None else min(q.circle_coverage, q.turn_coverage)
        if cov < tol.min_circle_coverage:
            by = "" if q.turn_coverage is None else f" (gyroscope: {q.turn_coverage * 100:.0f} %)"
            return (
                f"{cal.method}: short arc: the data cover {cov * 100:.0f} % of the heading circle{by}, "
                f"expected at least {tol.min_circle_coverage * 100:.0f} % (turn a full circle in place; "
                "or lower --min-coverage)"
            )
        return None
    need = tol.min_sphere_coverage_ellipsoid if cal.method == "ellipsoid" else tol.min_sphere_coverage_sphere
    if q.sphere_coverage < need:
        return (
            f"{cal.method}: the data cover {q.sphere_coverage * 100:.0f} % of the sphere of directions, "
            f"expected at least {need * 100:.0f} % (tumble the phone through all orientations; "
            "or use --method sphere / conic2d)"
        )
    return None
