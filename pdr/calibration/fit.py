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
from pdr.calibration.shape_fits import (
    fit_circle_in_plane,
    fit_conic2d,
    fit_ellipsoid,
    fit_sphere,
    hard_iron_minmax,
    paper_soft_iron_2d,
)
from pdr.errors import CalibrationError

__all__ = ["METHODS", "fit_calibration", "assess_calibration", "as_expected"]

METHODS = ("none", "os", "paper-hard-iron", "paper-hv", "paper-sensor", "conic2d", "sphere", "ellipsoid",
           "gyro-hard-iron", "auto")
_MIN_SAMPLES = {"2d": 20, "sphere": 20, "ellipsoid": 50}
#: Below this ratio of the smallest to the largest principal spread, the data lie in one plane.
PLANAR_RATIO = 0.30


def as_expected(expected) -> ExpectedField | None:  # noqa: ANN001
    """Accept an :class:`ExpectedField`, a :class:`pdr.geomag.EarthField`, a number (µT) or None."""
    if expected is None or isinstance(expected, ExpectedField):
        return expected
    if hasattr(expected, "inclination_deg") and hasattr(expected, "total_ut"):
        return ExpectedField.from_earth_field(expected)
    if isinstance(expected, (int, float)):
        return ExpectedField(total_ut=float(expected))
    raise CalibrationError(f"expected field: expected ExpectedField, EarthField or µT, found {type(expected).__name__}")


def _check_inputs(mag_ut, acc_mps2) -> tuple[np.ndarray, np.ndarray | None]:  # noqa: ANN001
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


def _planarity(m: np.ndarray) -> float:
    sv = np.linalg.svd(m - m.mean(axis=0), compute_uv=False)
    return float(sv[-1] / sv[0]) if sv[0] > 0 else 0.0


def _blockdiag2(b: np.ndarray) -> np.ndarray:
    s = np.eye(3)
    s[:2, :2] = b
    return s


_TILT_TRUST_RATE_RADPS = 1.0  # the dip is judged on samples turning slower than this (a trustworthy tilt)
_TILT_TRUST_MIN = 30  # fewest such samples for a dip to be judged at all


def _quality(
    cal: MagCalibration, m: np.ndarray, a: np.ndarray | None, expected: ExpectedField | None, tol: Tolerances,
    notes: tuple[str, ...] = (), tilt_ok: np.ndarray | None = None, t_s: np.ndarray | None = None,
    gyro_radps: np.ndarray | None = None,
) -> CalibrationQuality:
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
                                 f"{_TILT_TRUST_RATE_RADPS:g} rad/s (a calibration motion)",)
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


def _need(n: int, kind: str, method: str) -> None:
    if n < _MIN_SAMPLES[kind]:
        raise CalibrationError(
            f"{method}: too few samples: found {n}, expected at least {_MIN_SAMPLES[kind]}"
        )


def _need_acc(a: np.ndarray | None, method: str) -> None:
    if a is None:
        raise CalibrationError(f"{method}: expected accelerometer samples for tilt compensation, found none")


def _area_scaled(b: np.ndarray, r: float, parts: dict) -> tuple[np.ndarray, float, dict]:
    # The paper keeps the major axis's length; rescale to the area-equivalent radius so that the
    # fitted field (and |m_cal|) is the geometric mean of the semi-axes, as for the other fits.
    k = float(np.sqrt(abs(np.linalg.det(b))))
    return b / k, r / k, parts


def _fit_2d(
    method: str, m: np.ndarray, a: np.ndarray | None, expected: ExpectedField | None = None
) -> tuple[MagCalibration, tuple[str, ...]]:
    from pdr.frames import horizontal_vector_ut

    _need(m.shape[0], "2d", method)
    if method == "paper-hard-iron":
        off = hard_iron_minmax(m[:, :2])
        r = float(np.median(np.hypot(*(m[:, :2] - off).T)))
        return MagCalibration(method, np.r_[off, 0.0], np.eye(3), azimuth_input="sensor_xy", field_ut=r), ()
    if method == "paper-sensor":
        off = hard_iron_minmax(m[:, :2])
        b, r, parts = _area_scaled(*paper_soft_iron_2d(m[:, :2] - off))
        note = (f"paper soft iron: r={parts['r']:.1f} q={parts['q']:.1f} µT, θ={parts['theta_deg']:.1f}°, "
                f"ratios {parts['ratio1']:.3f}, {parts['ratio2']:.3f}",)
        return MagCalibration(method, np.r_[off, 0.0], _blockdiag2(b), azimuth_input="sensor_xy", field_ut=r), note
    if method == "paper-hv":
        _need_acc(a, method)
        # eqs. 3-4 on all three axes: under tilt the z offset would leak into the horizontal vector
        off = hard_iron_minmax(m)
        hv = horizontal_vector_ut(m - off, a)
        c = hard_iron_minmax(hv)
        b, r, parts = _area_scaled(*paper_soft_iron_2d(hv - c))
        note = (f"paper soft iron on the horizontal vector: r={parts['r']:.1f} q={parts['q']:.1f} µT, "
                f"θ={parts['theta_deg']:.1f}°, ratios {parts['ratio1']:.3f}, {parts['ratio2']:.3f}",)
        return MagCalibration(method, off, np.eye(3), c, b, azimuth_input="horizontal", field_ut=r), note
    if method == "conic2d":
        if a is not None:
            if expected is not None and _planarity(m) < PLANAR_RATIO:
                pre, _ = _fit_sphere(m, a, expected)
                h0 = pre.hard_iron_ut
                note = ("3-D centre first: sphere through the turn with the expected field's radius",)
            else:
                h0 = hard_iron_minmax(m)
                note = ("3-D centre first: (max + min) / 2 per axis",)
            hv = horizontal_vector_ut(m - h0, a)
            c, b, r = fit_conic2d(hv, radius="geometric")
            return MagCalibration(method, h0, np.eye(3), c, b, azimuth_input="horizontal", field_ut=r), note
        c, b, r = fit_conic2d(m[:, :2], radius="major")
        note = ("no accelerometer: conic fitted to the sensor x, y (right only for a phone held flat)",)
        return MagCalibration(method, np.r_[c, 0.0], _blockdiag2(b), azimuth_input="sensor_xy", field_ut=r), note
    raise AssertionError(method)


def _fit_sphere(m: np.ndarray, a: np.ndarray | None, expected: ExpectedField | None) -> tuple[MagCalibration, tuple]:
    from pdr.frames import dip_angle_deg

    _need(m.shape[0], "sphere", "sphere")
    ratio = _planarity(m)
    if ratio >= PLANAR_RATIO:
        c, r = fit_sphere(m)
        return MagCalibration("sphere", c, np.eye(3), azimuth_input="tilt", field_ut=r), ()
    if expected is None:
        raise CalibrationError(
            f"sphere: the data lie in one plane (spread ratio {ratio:.3f} < {PLANAR_RATIO}; a turn in place), "
            "so the centre along the turn axis is undetermined: give the place (the model's field fixes it) "
            "or use --method conic2d / paper-hv"
        )
    centre, normal, r_c = fit_circle_in_plane(m)
    big = expected.total_ut
    if not big > r_c:
        raise CalibrationError(
            f"sphere: the turn's circle radius {r_c:.1f} µT exceeds the expected total field {big:.1f} µT "
            f"({expected.source}); the centre along the turn axis cannot be fixed (use --method conic2d)"
        )
    d = float(np.sqrt(big * big - r_c * r_c))
    cands = [centre + d * normal, centre - d * normal]
    if a is not None and expected.dip_deg is not None:
        err = [abs(float(np.median(dip_angle_deg(m - h, a))) - expected.dip_deg) for h in cands]
        h = cands[int(np.argmin(err))]
    else:
        # without gravity: the field's vertical part points down (north hemisphere) -> unknown; keep the
        # candidate nearer the data's mean (the smaller offset)
        h = min(cands, key=lambda v: float(np.linalg.norm(v)))
    note = (f"turn in place: centre along the turn axis fixed by the expected field {big:.1f} µT ({expected.source})",)
    return MagCalibration("sphere", h, np.eye(3), azimuth_input="tilt", field_ut=big), note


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
        walking phone, :func:`pdr.signal.gravity_lowpass`). Needed for tilt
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
    m, a = _check_inputs(mag_ut, acc_mps2)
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
        slow = np.linalg.norm(gw[:, :3], axis=1) < _TILT_TRUST_RATE_RADPS
    notes: tuple[str, ...] = ()
    if method == "none":
        # the raw stream as recorded: never refused; what its checks find is said, as warnings
        cal = MagCalibration.identity()
        q = _quality(cal, m, a, exp, tol, tilt_ok=slow)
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
        return cal.with_quality(_quality(cal, m, a, exp, tol, notes, slow, tt, gw))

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
        method, more = _choose(m, a, exp, tol)
        notes = notes + more
    if method != "gyro-hard-iron":
        cal, more = _fit_method(method, m, a, exp)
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
            cal, more = _fit_method(method, m, a, exp)
        if m.shape[0] < n:
            drop = n - m.shape[0]
            notes = notes + (f"robust refit: {drop} of {n} samples ({drop / n * 100:.1f} %) left out as outliers",)
    q = _quality(cal, m, a, exp, tol, notes, None if slow is None else slow[keep_i],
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


def _fit_method(method: str, m: np.ndarray, a: np.ndarray | None, exp: ExpectedField | None):
    if method in ("paper-hard-iron", "paper-sensor", "paper-hv", "conic2d"):
        return _fit_2d(method, m, a, exp)
    if method == "sphere":
        return _fit_sphere(m, a, exp)
    _need(m.shape[0], "ellipsoid", "ellipsoid")
    c, s, big = fit_ellipsoid(m)
    return MagCalibration("ellipsoid", c, s, azimuth_input="tilt", field_ut=big), ()


def _inliers(cal: MagCalibration, m: np.ndarray, a: np.ndarray | None) -> np.ndarray:
    """Samples whose calibrated radius lies within 4 robust σ (at least 2 % of the field) of the median."""
    r = np.linalg.norm(cal.apply(m) if cal.azimuth_input == "tilt" else cal.horizontal_ut(m, a), axis=1)
    dev = r - np.median(r)
    lim = max(4.0 * 1.4826 * float(np.median(np.abs(dev))), 0.02 * float(np.median(r)))
    return np.abs(dev) <= lim


def _choose(m: np.ndarray, a: np.ndarray | None, exp: ExpectedField | None, tol: Tolerances) -> tuple[str, tuple]:
    ratio = _planarity(m)
    if ratio >= PLANAR_RATIO and m.shape[0] >= _MIN_SAMPLES["sphere"]:
        try:
            c, _ = fit_sphere(m)
            cov = sphere_coverage(m - c)
        except CalibrationError:
            cov = 0.0
        if cov >= tol.min_sphere_coverage_ellipsoid and m.shape[0] >= _MIN_SAMPLES["ellipsoid"]:
            try:
                fit_ellipsoid(m)
                return "ellipsoid", (f"auto: {cov * 100:.0f} % of the sphere covered -> ellipsoid",)
            except CalibrationError as e:
                return "sphere", (f"auto: ellipsoid failed ({e}) -> sphere",)
        if cov >= tol.min_sphere_coverage_sphere:
            return "sphere", (f"auto: {cov * 100:.0f} % of the sphere covered -> sphere",)
    return "conic2d", (f"auto: data close to one plane (spread ratio {ratio:.2f}) -> conic2d",)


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
    m, a = _check_inputs(mag_ut, acc_mps2)
    exp = as_expected(expected)
    if exp is None and np.isfinite(cal.field_ut):
        own_dip = None if cal.quality is None else cal.quality.dip_deg
        if cal.azimuth_input == "tilt":
            exp = ExpectedField(total_ut=cal.field_ut, dip_deg=own_dip, source="calibration")
        else:
            exp = ExpectedField(total_ut=float("nan"), horizontal_ut=cal.field_ut, source="calibration")
    probe = MagCalibration(cal.method, cal.hard_iron_ut, cal.soft_iron, cal.horizontal_center_ut,
                           cal.horizontal_matrix, cal.azimuth_input, float("nan"))
    return _quality(probe, m, a, exp, tol)
