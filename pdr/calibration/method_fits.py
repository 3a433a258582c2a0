"""Each method's fit on the samples: the paper's 2-D pipelines and conic2d, the sphere, the ellipsoid; and auto's choice.

The least-squares shapes are :mod:`pdr.calibration.shape_fits`; :func:`pdr.calibration.fit.fit_calibration`
judges the result and refuses or accepts it.
"""

from __future__ import annotations

import numpy as np

from pdr.calibration.model import MagCalibration
from pdr.calibration.quality import (
    ExpectedField,
    Tolerances,
    sphere_coverage,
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

__all__ = ["PLANAR_RATIO"]


_MIN_SAMPLES = {"2d": 20, "sphere": 20, "ellipsoid": 50}
#: Below this ratio of the smallest to the largest principal spread, the data lie in one plane.
PLANAR_RATIO = 0.30


def _planarity(m: np.ndarray) -> float:
    sv = np.linalg.svd(m - m.mean(axis=0), compute_uv=False)
    return float(sv[-1] / sv[0]) if sv[0] > 0 else 0.0


def _blockdiag2(b: np.ndarray) -> np.ndarray:
    s = np.eye(3)
    s[:2, :2] = b
    return s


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


def fit_shape(method: str, m: np.ndarray, a: np.ndarray | None, exp: ExpectedField | None):
    """The fit of ``method`` (2-D, sphere or ellipsoid) on the samples: (calibration, notes)."""
    if method in ("paper-hard-iron", "paper-sensor", "paper-hv", "conic2d"):
        return _fit_2d(method, m, a, exp)
    if method == "sphere":
        return _fit_sphere(m, a, exp)
    _need(m.shape[0], "ellipsoid", "ellipsoid")
    c, s, big = fit_ellipsoid(m)
    return MagCalibration("ellipsoid", c, s, azimuth_input="tilt", field_ut=big), ()


def choose_method(m: np.ndarray, a: np.ndarray | None, exp: ExpectedField | None, tol: Tolerances) -> tuple[str, tuple]:
    """Auto's choice from the data's shape: ellipsoid, sphere or conic2d, with the note that says why."""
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
