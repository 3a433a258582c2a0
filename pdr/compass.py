r"""Tilt-compensated magnetic azimuth, field strength and dip (the paper's eqs. 1, 2, 5, 12-13).

All headings here are **magnetic** (clockwise from magnetic north); turn them
into true / grid / map headings with :mod:`pdr.reference`.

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
Android's ``getOrientation`` pitch = ``asin(a_y/|a|)`` and roll =
``atan2(−a_x, a_z)`` (:func:`pdr.frames.pitch_roll_rad`) are exactly θ and φ:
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
from pdr.frames import device_heading_rad, pitch_roll_rad, walking_heading_rad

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


def dip_angle_deg(mag_ut: np.ndarray, acc_mps2: np.ndarray) -> np.ndarray:
    """Dip (inclination) per sample: angle of the field below the horizontal, down positive, degrees.

    ``dip = asin(−(m · â) / |m|)`` with ``â`` the up-pointing specific force.

    >>> round(float(dip_angle_deg(np.array([0.0, 30.0, -40.0]), np.array([0.0, 0.0, 9.81]))), 3)
    53.13
    """
    m = _vec3(mag_ut, "mag_ut")
    a = _vec3(acc_mps2, "acc_mps2")
    with np.errstate(invalid="ignore", divide="ignore"):
        up = a / np.linalg.norm(a, axis=-1, keepdims=True)
        s = -np.einsum("...i,...i->...", m, up) / field_strength_ut(m)
    return np.degrees(np.arcsin(np.clip(s, -1.0, 1.0)))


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


def horizontal_vector_ut(mag_ut: np.ndarray, acc_mps2: np.ndarray) -> np.ndarray:
    """The paper's horizontal magnetic vector (eq. 5) from field and specific force, (N, 2) µT.

    Columns: level right, level forward (the levelled device frame's x, y), so
    that :func:`azimuth_from_horizontal_rad` gives the device heading.
    Trig-free evaluation of eq. 5 (module docstring).
    """
    m = _vec3(mag_ut, "mag_ut")
    a = _vec3(acc_mps2, "acc_mps2")
    ax, ay, az = a[..., 0], a[..., 1], a[..., 2]
    rxz2 = ax * ax + az * az
    with np.errstate(invalid="ignore", divide="ignore"):
        g = np.sqrt(rxz2 + ay * ay)
        rxz = np.sqrt(rxz2)
        inv = 1.0 / rxz
        sp, cp = -ax * inv, az * inv  # sin, cos roll
        st, ct = ay / g, rxz / g  # sin, cos pitch
    mx, my, mz = m[..., 0], m[..., 1], m[..., 2]
    h_fwd = my * ct + st * (mx * sp - mz * cp)
    h_right = mx * cp + mz * sp
    return np.stack([h_right, h_fwd], axis=-1)


def azimuth_from_horizontal_rad(h_ut: np.ndarray) -> np.ndarray:
    """Azimuth (clockwise from north, [0, 2π)) of device +y from a horizontal vector (eqs. 2, 12, 13).

    ``ψ = atan2(−h_right, h_fwd)``: the paper's ``atan2(Hy, Hx)`` with its axes
    mapped onto Android's.

    >>> round(float(np.degrees(azimuth_from_horizontal_rad(np.array([-20.0, 0.0])))), 6)
    90.0
    """
    h = np.asarray(h_ut, dtype=np.float64)
    return np.mod(np.arctan2(-h[..., 0], h[..., 1]), 2 * np.pi)


def tilt_compensated_heading_rad(mag_ut: np.ndarray, acc_mps2: np.ndarray) -> np.ndarray:
    """Tilt-compensated device heading by eq. 5 (Android getOrientation azimuth), radians in [0, 2π).

    Equal to :func:`pdr.frames.device_heading_rad` (the cross-product
    construction); undefined where device +y is vertical.
    """
    return azimuth_from_horizontal_rad(horizontal_vector_ut(mag_ut, acc_mps2))


def calibrated_heading_rad(
    mag_ut: np.ndarray,
    acc_mps2: np.ndarray,
    soft_iron: np.ndarray | None = None,
    hard_iron_ut: np.ndarray | None = None,
    chunk: int = 32768,
) -> np.ndarray:
    """Device heading of ``S (m − h)`` by eq. 5, the fast path (radians in [0, 2π)).

    Same result as ``tilt_compensated_heading_rad(S (m − h), a)``; both eq. 5
    components are multiplied by the same positive ``sqrt(a_x² + a_z²) |a|``,
    which leaves the azimuth unchanged and removes every division and square
    root but one::

        f = m_y (a_x² + a_z²) − a_y (m_x a_x + m_z a_z),   r = (m_x a_z − m_z a_x) |a|,   ψ = atan2(−r, f)

    Processed in chunks that stay in cache (≈ 8 M samples/s on one core).
    """
    m_all = np.asarray(mag_ut, dtype=np.float64)
    a_all = np.asarray(acc_mps2, dtype=np.float64)
    if m_all.ndim != 2 or m_all.shape[1] != 3 or a_all.shape != m_all.shape:
        raise TraceError(f"expected mag_ut and acc_mps2 of the same (N, 3) shape, found {m_all.shape}, {a_all.shape}")
    s_t = None if soft_iron is None else np.asarray(soft_iron, dtype=np.float64).T
    sh = None
    if hard_iron_ut is not None:
        h = np.asarray(hard_iron_ut, dtype=np.float64)
        sh = h if s_t is None else h @ s_t
    out = np.empty(m_all.shape[0])
    for i in range(0, m_all.shape[0], chunk):
        m = m_all[i : i + chunk]
        a = a_all[i : i + chunk]
        if s_t is not None:
            m = m @ s_t
        if sh is not None:
            m = m - sh
        mx, my, mz = m[:, 0], m[:, 1], m[:, 2]
        ax, ay, az = a[:, 0], a[:, 1], a[:, 2]
        rxz2 = ax * ax + az * az
        f = my * rxz2 - ay * (mx * ax + mz * az)
        r = (mx * az - mz * ax) * np.sqrt(rxz2 + ay * ay)
        np.arctan2(-r, f, out=out[i : i + chunk])
    return np.mod(out, 2 * np.pi, out=out)


def planar_heading_rad(mag_ut: np.ndarray) -> np.ndarray:
    """Heading from the sensor's own x, y values, no tilt compensation (the paper's eq. 13), radians.

    Right only when the phone lies flat; the paper's pipeline (b) uses it.
    """
    m = _vec3(mag_ut, "mag_ut")
    return azimuth_from_horizontal_rad(m[..., :2])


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
    a_ut = field_strength_ut(mag_ut)
    bad = ~(np.abs(a_ut - expected_total_ut) <= field_tolerance * expected_total_ut)
    if acc_mps2 is not None and expected_dip_deg is not None:
        dip = dip_angle_deg(mag_ut, acc_mps2)
        bad |= ~(np.abs(dip - expected_dip_deg) <= dip_tolerance_deg)
    return bad


def pitch_roll(acc_mps2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Alias of :func:`pdr.frames.pitch_roll_rad` (radians)."""
    return pitch_roll_rad(acc_mps2)
