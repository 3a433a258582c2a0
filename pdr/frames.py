"""Frames, rotations and angle helpers shared by every stage.

Conventions
-----------
- Device frame (Android): x to the right of the screen, y to the top of the
  screen, z out of the screen.
- World frame: ENU, x east, y north, z up.
- Accelerometer = specific force: at rest it points *up* in the world
  (lying flat, screen up: about +9.81 m/s² on device z).
- Heading / azimuth: clockwise from north, degrees in [0, 360) at the public
  API, radians inside. Which north is the caller's to say.
- Device heading: the azimuth of the horizontal projection of device +y
  (Android ``SensorManager.getOrientation`` azimuth).
- Walking heading (phone held in front): the azimuth of the horizontal
  projection of ``(+y) + (−z)``: device +y when the phone lies flat, device
  −z (the back camera) when it is held upright, and continuous in between.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "wrap_360_deg",
    "wrap_pi_rad",
    "angle_diff_deg",
    "circular_mean_deg",
    "world_from_device",
    "azimuth_of_world_rad",
    "azimuth_of_device_axis_rad",
    "device_heading_rad",
    "walking_heading_rad",
    "pitch_roll_rad",
    "dip_angle_deg",
    "horizontal_vector_ut",
    "azimuth_from_horizontal_rad",
    "calibrated_heading_rad",
    "WALK_AXIS_FLAT",
    "WALK_AXIS_UPRIGHT",
]

#: Walking direction of a phone lying flat in the hand, device frame.
WALK_AXIS_FLAT = np.array([0.0, 1.0, 0.0])
#: Walking direction of a phone held upright in front of the face (back camera), device frame.
WALK_AXIS_UPRIGHT = np.array([0.0, 0.0, -1.0])


def wrap_360_deg(a_deg: np.ndarray | float) -> np.ndarray | float:
    """Angle(s) wrapped into [0, 360) degrees.

    >>> float(wrap_360_deg(-10.0)), float(wrap_360_deg(360.0))
    (350.0, 0.0)
    """
    out = np.mod(a_deg, 360.0)
    # np.mod(-1e-15, 360) == 360.0 in floating point: fold it back.
    return np.where(out >= 360.0, 0.0, out) if isinstance(out, np.ndarray) else (0.0 if out >= 360.0 else out)


def _wrap_2pi_rad(a_rad: np.ndarray) -> np.ndarray:
    """Angles in [0, 2π): ``np.mod`` of a tiny negative angle gives 2π itself, folded to 0."""
    out = np.mod(a_rad, 2 * np.pi)
    return np.where(out >= 2 * np.pi, 0.0, out)


def wrap_pi_rad(a_rad: np.ndarray | float) -> np.ndarray | float:
    """Angle(s) wrapped into [−π, π) radians."""
    return np.mod(np.asarray(a_rad) + np.pi, 2 * np.pi) - np.pi


def angle_diff_deg(a_deg: np.ndarray | float, b_deg: np.ndarray | float) -> np.ndarray | float:
    """Signed smallest difference ``a − b`` in degrees, in [−180, 180).

    >>> float(angle_diff_deg(5.0, 355.0))
    10.0
    """
    return np.mod(np.asarray(a_deg) - np.asarray(b_deg) + 180.0, 360.0) - 180.0


def circular_mean_deg(a_deg: np.ndarray, axis: int | None = None) -> np.ndarray | float:
    """Circular mean of angles in degrees, in [0, 360)."""
    a = np.radians(np.asarray(a_deg))
    m = np.degrees(np.arctan2(np.sin(a).mean(axis=axis), np.cos(a).mean(axis=axis)))
    return wrap_360_deg(m)


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / n


def world_from_device(acc_mps2: np.ndarray, mag_ut: np.ndarray) -> np.ndarray:
    """Rotation matrices device -> world (ENU) from specific force and field.

    The construction of Android ``SensorManager.getRotationMatrix``:
    up = â, east = (m × a) / |m × a|, north = up × east. The tilt
    compensation of the paper's eq. 5 is the same projection.

    Parameters
    ----------
    acc_mps2 : (N, 3) or (3,) specific force in the device frame (gravity
        points along −acc, so acc points up at rest).
    mag_ut : (N, 3) or (3,) magnetic field in the device frame, µT.

    Returns
    -------
    (N, 3, 3) or (3, 3): rows are east, north, up expressed in the device
    frame, so ``R @ v_device = v_enu``. NaN where the field is parallel to
    gravity or a vector is zero.
    """
    a = np.asarray(acc_mps2, dtype=np.float64)
    m = np.asarray(mag_ut, dtype=np.float64)
    up = _unit(a)
    east = _unit(np.cross(m, a))
    north = np.cross(up, east)
    return np.stack([east, north, up], axis=-2)


def azimuth_of_world_rad(v_enu: np.ndarray) -> np.ndarray:
    """Azimuth (clockwise from north, radians in [0, 2π)) of world vectors' horizontal part."""
    v = np.asarray(v_enu)
    return _wrap_2pi_rad(np.arctan2(v[..., 0], v[..., 1]))


def azimuth_of_device_axis_rad(acc_mps2: np.ndarray, mag_ut: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Tilt-compensated azimuth of a device axis, clockwise from the field's north, radians in [0, 2π).

    ``up = â``, ``east = unit(m × a)``, ``north = up × east`` (Android
    getRotationMatrix); azimuth = ``atan2(axis·east, axis·north)``: the
    azimuth of the axis's horizontal projection.

    Parameters
    ----------
    acc_mps2 : (N, 3) or (3,) specific force, or any vector along up (a
        normalised gravity reaction works as well), device frame.
    mag_ut : (N, 3) or (3,) magnetic field, device frame, µT.
    axis : (3,) or (N, 3) device axis (need not be a unit vector).
    """
    a = np.asarray(acc_mps2, dtype=np.float64)
    m = np.asarray(mag_ut, dtype=np.float64)
    up = _unit(a)
    east = _unit(np.cross(m, a))
    north = np.cross(up, east)
    ax = np.broadcast_to(np.asarray(axis, dtype=np.float64), up.shape)
    e = np.einsum("...i,...i->...", east, ax)
    n = np.einsum("...i,...i->...", north, ax)
    return _wrap_2pi_rad(np.arctan2(e, n))


def device_heading_rad(acc_mps2: np.ndarray, mag_ut: np.ndarray) -> np.ndarray:
    """Tilt-compensated device heading (Android getOrientation azimuth), radians in [0, 2π).

    The azimuth of the horizontal projection of device +y, clockwise from
    the north of the field given (magnetic north for a magnetometer).
    Undefined (any value) when device +y is vertical.
    """
    return azimuth_of_device_axis_rad(acc_mps2, mag_ut, WALK_AXIS_FLAT)


def walking_heading_rad(acc_mps2: np.ndarray, mag_ut: np.ndarray) -> np.ndarray:
    """Heading of the walking direction for a phone held in front, radians in [0, 2π).

    The azimuth of the horizontal projection of device ``(+y) + (−z)``:
    equal to the device heading when the phone is flat, to the back camera's
    azimuth when it is upright, continuous for every pitch in between (both
    axes project onto the same forward direction when there is no roll).
    """
    return azimuth_of_device_axis_rad(acc_mps2, mag_ut, WALK_AXIS_FLAT + WALK_AXIS_UPRIGHT)


def pitch_roll_rad(acc_mps2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pitch and roll from specific force.

    pitch = rotation about device x, positive when the top edge (+y) is
    raised: ``asin(a_y / |a|)`` (Android ``getOrientation`` reports the
    opposite sign for pitch); roll = rotation about device y, positive
    (right-handed) when the right edge (+x) goes down: ``atan2(-a_x, a_z)``,
    as ``getOrientation``'s roll. Flat screen-up: (0, 0); upright: pitch π/2.

    Parameters
    ----------
    acc_mps2 : (N, 3) or (3,)

    Returns
    -------
    pitch_rad, roll_rad : arrays of shape (N,) or scalars.
    """
    a = np.asarray(acc_mps2, dtype=np.float64)
    g = np.linalg.norm(a, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        pitch = np.arcsin(np.clip(a[..., 1] / g, -1.0, 1.0))
    roll = np.arctan2(-a[..., 0], a[..., 2])
    return pitch, roll


# ---- magnetic vectors in the levelled device frame (eq. 5 of the seed paper; shared by
# calibration and compass, which re-exports them; derivation in the pdr.compass docstring) ----


def _vec3_checked(a: np.ndarray, name: str) -> np.ndarray:
    from pdr.errors import TraceError

    v = np.asarray(a, dtype=np.float64)
    if v.shape[-1:] != (3,):
        raise TraceError(f"{name}: expected (N, 3) or (3,) vectors, found shape {v.shape}")
    return v


def dip_angle_deg(mag_ut: np.ndarray, acc_mps2: np.ndarray) -> np.ndarray:
    """Dip (inclination) per sample: angle of the field below the horizontal, down positive, degrees.

    ``dip = asin(−(m · â) / |m|)`` with ``â`` the up-pointing specific force.

    >>> round(float(dip_angle_deg(np.array([0.0, 30.0, -40.0]), np.array([0.0, 0.0, 9.81]))), 3)
    53.13
    """
    m = _vec3_checked(mag_ut, "mag_ut")
    a = _vec3_checked(acc_mps2, "acc_mps2")
    with np.errstate(invalid="ignore", divide="ignore"):
        up = a / np.linalg.norm(a, axis=-1, keepdims=True)
        s = -np.einsum("...i,...i->...", m, up) / np.sqrt(np.einsum("...i,...i->...", m, m))
    return np.degrees(np.arcsin(np.clip(s, -1.0, 1.0)))


def horizontal_vector_ut(mag_ut: np.ndarray, acc_mps2: np.ndarray) -> np.ndarray:
    """The paper's horizontal magnetic vector (eq. 5) from field and specific force, (N, 2) µT.

    Columns: level right, level forward (the levelled device frame's x, y), so
    that :func:`azimuth_from_horizontal_rad` gives the device heading.
    Trig-free evaluation of eq. 5 (derivation: the :mod:`pdr.compass` docstring).
    """
    m = _vec3_checked(mag_ut, "mag_ut")
    a = _vec3_checked(acc_mps2, "acc_mps2")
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
    return _wrap_2pi_rad(np.arctan2(-h[..., 0], h[..., 1]))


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
        from pdr.errors import TraceError

        raise TraceError(
            f"expected mag_ut and acc_mps2 of the same (N, 3) shape, found {m_all.shape}, {a_all.shape}"
        )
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
