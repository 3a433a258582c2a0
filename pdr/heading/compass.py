r"""Tilt-compensated magnetic azimuth, field strength and dip (the paper's eqs. 1, 2, 5, 12-13).

All headings here are **magnetic** (clockwise from magnetic north); turn them
into true / grid / map headings with :mod:`pdr.heading.reference`.

Frames: Android device frame (x right of the screen, y top of the screen, z
out of the screen); the accelerometer gives the at-rest specific force,
pointing up. The *levelled device frame* used for horizontal vectors is the
device frame turned by −roll and −pitch so that it is level: its x is the
horizontal "right" of the device, its y the horizontal "forward" (the
projection of device +y), its z up.

Eq. 5 in the Android device frame (derivation)
----------------------------------------------
The paper writes eq. 5 in aerospace body axes (x forward, y right, z down):
with pitch θ (nose up positive) and roll φ (right side down positive), the
level-frame field is ``Ry(θ) Rx(φ) H``, whose horizontal rows are

    Xh = Hx cosθ + Hy sinθ sinφ + Hz sinθ cosφ,    Yh = Hy cosφ − Hz sinφ

(Xh forward, Yh right), and the azimuth clockwise from north is
``atan2(−Yh, Xh)`` (the field points north: forward = H cosψ, right = −H sinψ).
Android's axes relate to those by forward = +y, right = +x, down = −z, and
the pitch ``asin(a_y/|a|)`` (top edge up positive: minus Android ``getOrientation``'s
pitch) and roll ``atan2(−a_x, a_z)`` of :func:`pdr.frames.pitch_roll_rad` are exactly θ and φ:
at rest the aerospace specific force is ``g (sinθ, −sinφ cosθ, −cosφ cosθ)``
(forward, right, down), i.e. Android ``a = g (−sinφ cosθ, sinθ, cosφ cosθ)``.
Substituting Hx→m_y, Hy→m_x, Hz→−m_z:

    h_fwd   = m_y cosθ + m_x sinθ sinφ − m_z sinθ cosφ
    h_right = m_x cosφ + m_z sinφ
    h_up    = m_y sinθ − m_x cosθ sinφ + m_z cosθ cosφ

and the device heading (eq. 2 / 12 in this project's convention) is

    ψ = atan2(−h_right, h_fwd)         (clockwise from north, of device +y).

Lying flat (θ = φ = 0) this is ``atan2(−m_x, m_y)``: the paper's eq. 2 with its
axes mapped onto Android's. The same numbers come from the cross-product
construction of Android ``getRotationMatrix`` (:func:`pdr.frames.device_heading_rad`);
both are tested against ``scipy.spatial.transform.Rotation``. The trig-free form
used by :func:`tilt_compensated_heading_rad` writes ``sinθ = a_y/|a|``,
``cosθ = sqrt(a_x² + a_z²)/|a|``, ``sinφ = −a_x/sqrt(a_x² + a_z²)``,
``cosφ = a_z/sqrt(a_x² + a_z²)``.

References
----------
D. Lee, J. Oh, "A Study on magnetic sensor calibration for indoor smartphone
position tracking" (eqs. 1, 2, 5, 12, 13). T. Ozyagcilar, "Implementing a
Tilt-Compensated eCompass using Accelerometer and Magnetometer Sensors",
Freescale AN4248 (2012).
"""

from __future__ import annotations

import numpy as np

from pdr.errors import TraceError
from pdr.frames import (  # eq. 5 helpers live in pdr.frames so that calibration need not import compass
    azimuth_from_horizontal_rad,
    calibrated_heading_rad,
    device_heading_rad,
    dip_angle_deg,
    horizontal_vector_ut,
    walking_heading_rad,
)

__all__ = [
    "field_strength_ut",
    "dip_angle_deg",
    "levelled_field_ut",
    "horizontal_vector_ut",
    "azimuth_from_horizontal_rad",
    "tilt_compensated_heading_rad",
    "calibrated_heading_rad",
    "planar_heading_rad",
    "device_heading_rad",
    "walking_heading_rad",
    "disturbance_flags",
    "field_disturbance",
]


def _vec3(a: np.ndarray, name: str) -> np.ndarray:
    v = np.asarray(a, dtype=np.float64)
    if v.shape[-1:] != (3,):
        raise TraceError(f"{name}: expected (N, 3) or (3,) vectors, found shape {v.shape}")
    return v


def field_strength_ut(mag_ut: np.ndarray) -> np.ndarray:
    """Field strength ``A = sqrt(Hx² + Hy² + Hz²)`` per sample (the paper's eq. 1), µT.

    >>> float(field_strength_ut(np.array([3.0, 4.0, 12.0])))
    13.0
    """
    m = _vec3(mag_ut, "mag_ut")
    return np.sqrt(np.einsum("...i,...i->...", m, m))


def levelled_field_ut(mag_ut: np.ndarray, pitch_rad: np.ndarray, roll_rad: np.ndarray) -> np.ndarray:
    """The field in the levelled device frame (right, forward, up), µT: eq. 5 for Android axes.

    Parameters
    ----------
    mag_ut : (N, 3) float, device frame, µT.
    pitch_rad, roll_rad : (N,) float (:func:`pdr.frames.pitch_roll_rad`).

    Returns
    -------
    (N, 3) float: ``h_right, h_fwd, h_up`` (see the module docstring).
    """
    m = _vec3(mag_ut, "mag_ut")
    st, ct = np.sin(pitch_rad), np.cos(pitch_rad)
    sp, cp = np.sin(roll_rad), np.cos(roll_rad)
    mx, my, mz = m[..., 0], m[..., 1], m[..., 2]
    h_fwd = my * ct + mx * st * sp - mz * st * cp
    h_right = mx * cp + mz * sp
    h_up = my * st - mx * ct * sp + mz * ct * cp
    return np.stack([h_right, h_fwd, h_up], axis=-1)


def tilt_compensated_heading_rad(mag_ut: np.ndarray, acc_mps2: np.ndarray) -> np.ndarray:
    """Tilt-compensated device heading by eq. 5 (Android getOrientation azimuth), radians in [0, 2π).

    Equal to :func:`pdr.frames.device_heading_rad` (the cross-product
    construction); undefined where device +y is vertical.
    """
    return azimuth_from_horizontal_rad(horizontal_vector_ut(mag_ut, acc_mps2))


def planar_heading_rad(mag_ut: np.ndarray) -> np.ndarray:
    """Heading from the sensor's own x, y values, no tilt compensation (the paper's eq. 13), radians.

    Right only when the phone lies flat; the paper's pipeline (b) uses it.
    """
    m = _vec3(mag_ut, "mag_ut")
    return azimuth_from_horizontal_rad(m[..., :2])


def field_disturbance(
    mag_ut: np.ndarray,
    acc_mps2: np.ndarray | None,
    expected_total_ut: float,
    expected_dip_deg: float | None,
    field_tolerance_ut: float,
    dip_tolerance_deg: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Field strength and dip per sample, and where they leave the expected field's band.

    Parameters
    ----------
    mag_ut : (N, 3) calibrated field, µT.
    acc_mps2 : (N, 3) up-pointing specific force (any length: unit up vectors
        too), or None (no dip).
    expected_total_ut : float, µT.
    expected_dip_deg : float or None (the dip is then not tested), degrees.
    field_tolerance_ut : float
        Band on the field strength, ± µT.
    dip_tolerance_deg : float
        Band on the dip, ± degrees.

    Returns
    -------
    disturbed : (N,) bool
        True where the strength (:func:`field_strength_ut`) or the dip
        (:func:`dip_angle_deg`) is outside its band, or is not finite.
    total_ut : (N,) float, µT.
    dip_deg : (N,) float, degrees, down positive (NaN without ``acc_mps2``).
    """
    total = field_strength_ut(mag_ut)
    bad = ~(np.abs(total - expected_total_ut) <= field_tolerance_ut)
    if acc_mps2 is None:
        return bad, total, np.full(total.shape, np.nan)
    dip = dip_angle_deg(mag_ut, acc_mps2)
    if expected_dip_deg is not None:
        bad |= ~(np.abs(dip - expected_dip_deg) <= dip_tolerance_deg)
    return bad, total, dip


def disturbance_flags(
    mag_ut: np.ndarray,
    acc_mps2: np.ndarray | None,
    expected_total_ut: float,
    expected_dip_deg: float | None = None,
    field_tolerance: float = 0.10,
    dip_tolerance_deg: float = 5.0,
) -> np.ndarray:
    """True where a (calibrated) sample disagrees with the expected field: a disturbed reading.

    The paper's field-strength indicator (eq. 1, its "35–40 µT" band) with the
    band centred on the expected field (the World Magnetic Model at the place,
    or a calibration's own fitted field), plus the dip angle where the
    accelerometer and an expected dip are given.

    Parameters
    ----------
    mag_ut : (N, 3) calibrated field, µT.
    acc_mps2 : (N, 3) or None.
    expected_total_ut : float
    expected_dip_deg : float or None
    field_tolerance : float
        Relative band on the field strength (0.10 = ±10 %).
    dip_tolerance_deg : float

    Returns
    -------
    (N,) bool
    """
    return field_disturbance(
        mag_ut, acc_mps2, expected_total_ut, expected_dip_deg, field_tolerance * expected_total_ut, dip_tolerance_deg
    )[0]
