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
    return np.mod(np.arctan2(v[..., 0], v[..., 1]), 2 * np.pi)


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
    return np.mod(np.arctan2(e, n), 2 * np.pi)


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
    """Pitch and roll from specific force, Android getOrientation convention.

    pitch = rotation about device x: positive when the top edge (+y) is
    raised, i.e. ``asin(a_y / |a|)``; roll = rotation about device y:
    positive when the right edge (+x) is lowered... stated exactly:
    ``roll = atan2(-a_x, a_z)``. Flat screen-up: (0, 0); upright: pitch π/2.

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
