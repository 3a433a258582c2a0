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
- Walking heading (phone held in front, attitude ``R = Rz(−heading) Rx(pitch)
  Ry(roll)``, Android's Z-X-Y): the azimuth of the horizontal projection of
  :func:`walking_axis_device`: device +y up to 60° pitch (exact for any roll),
  device −z (the back camera) upright, blended C¹ in between.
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
    "walking_axis_device",
    "walking_heading_rad",
    "pitch_roll_rad",
    "dip_angle_deg",
    "horizontal_vector_ut",
    "azimuth_from_horizontal_rad",
    "calibrated_heading_rad",
    "WALK_AXIS_FLAT",
    "WALK_AXIS_UPRIGHT",
    "UPRIGHT_BLEND_START_DEG",
    "UPRIGHT_BLEND_END_DEG",
]

#: Walking direction of a phone lying flat in the hand, device frame.
WALK_AXIS_FLAT = np.array([0.0, 1.0, 0.0])
#: Walking direction of a phone held upright in front of the face (back camera), device frame.
WALK_AXIS_UPRIGHT = np.array([0.0, 0.0, -1.0])
#: Pitch (degrees, top edge raised) up to which the walking axis is exactly device +y: the
#: horizontal direction of +y is the walking direction for every roll, and at 60° its horizontal
#: part is still half its length (DESIGN.md: "below about 60° pitch").
UPRIGHT_BLEND_START_DEG = 60.0
#: Pitch (degrees) at which the walking axis is the back camera (device −z): upright in front of
#: the face, where +y is vertical and a roll is the same attitude as a turn of the walker.
UPRIGHT_BLEND_END_DEG = 90.0

_CHUNK_SAMPLES = 16384  # block length of the batch paths (cache-sized)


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


def walking_axis_device(up: np.ndarray) -> np.ndarray:
    """Device axis whose horizontal direction is the walking direction of a phone held in front.

    With the attitude ``R = Rz(−heading) Rx(pitch) Ry(roll)`` (DESIGN.md), device +y maps to
    ``Rz(−heading) (0, cos p, sin p)``: its horizontal direction is the walking direction for
    every roll, but it vanishes as the phone gets upright. Device −z (the back camera) is
    horizontal when upright, and points forward too when there is no roll. So::

        p = asin(u_y / |u|)                                  pitch, top edge raised
        t = clip((p − 60°) / (90° − 60°), 0, 1)
        f = t² (3 − 2 t)                                     smoothstep: C¹, f(60°) = 0, f(90°) = 1
        s = f cos p / (f cos p + (1 − f) sin p)              (s = 1 at p = 90°)
        axis = (1 − s) ŷ + s (−ẑ)

    ``s`` is the blend of +y and −z each divided by its horizontal length with no roll
    (``cos p`` and ``sin p``) with weights ``1 − f`` and ``f``: with no roll both give the same
    direction (any ``s`` is exact); with a roll ``r`` the result moves from the exact +y answer at
    60° to the −z answer (off by about ``−r``: at 90° a roll is a turn) as ``f`` does, roughly
    ``−r f(p)``. Compared with ``s = f`` this halves the roll error inside the blend (−10° instead
    of −21° at pitch 70°, roll 40°) and keeps the change per 0.5° of pitch under 1° up to ±38° of
    roll. ``s`` is 0 below 60°, C¹ at 60°, and reaches 1 at 90°. The heading of the axis is
    continuous in the attitude for pitch in (−90°, 90°] and roll in (−90°, 90°) (the horizontal
    part of the axis never vanishes there); a roll beyond ±90° near upright (screen turned away
    from the walker) is read as a turn, as it must be at 90°.

    A phone pitched down (``p < 0``, top edge lowered) is treated as flat-like: the axis stays
    +y, which is exact there as well for every pitch above −90° and every roll. Its only other
    candidate, ±z, would be a guess: held top edge down, gravity cannot tell a screen facing the
    walker from one facing away (180° apart), and no one walks holding a phone that way.
    ``UPRIGHT_BLEND_START_DEG`` and ``UPRIGHT_BLEND_END_DEG`` are the two pitch constants.

    References
    ----------
    Android ``SensorManager.getOrientation``: azimuth of device +y, rotation order Z-X-Y.

    Parameters
    ----------
    up : (N, 3) or (3,) float
        Up direction in the device frame, any length (specific force in m/s², a unit gravity
        reaction, ...).

    Returns
    -------
    (N, 3) or (3,) float
        Device-frame axis ``(0, 1 − s, −s)`` per sample (``|y| + |z| = 1``); exactly
        ``(0, 1, 0)`` where the pitch is at most 60°. NaN where ``up`` is zero.

    Raises
    ------
    TraceError
        When ``up`` is not a (N, 3) or (3,) array.

    Examples
    --------
    >>> walking_axis_device(np.array([0.0, 0.0, 9.81])).tolist()  # flat
    [0.0, 1.0, 0.0]
    >>> walking_axis_device(np.array([0.0, 9.81, 0.0])).tolist()  # upright
    [0.0, 0.0, -1.0]
    """
    u = _vec3_checked(up, "up")
    with np.errstate(invalid="ignore", divide="ignore"):
        inv_norm = 1.0 / np.sqrt(np.einsum("...i,...i->...", u, u))
        sin_p = np.clip(u[..., 1] * inv_norm, -1.0, 1.0)
        t = np.clip(
            (np.arcsin(sin_p) - np.radians(UPRIGHT_BLEND_START_DEG))
            / np.radians(UPRIGHT_BLEND_END_DEG - UPRIGHT_BLEND_START_DEG),
            0.0,
            1.0,
        )
        f = t * t * (3.0 - 2.0 * t)  # smoothstep
        cos_p = np.sqrt(np.maximum(1.0 - sin_p * sin_p, 0.0))
        fc = f * cos_p
        s = fc / (fc + (1.0 - f) * sin_p)
    # t = 0 (pitch ≤ 60°, also a pitch down): exactly +y; t = 1 (upright, cos p = 0): exactly −z
    s = np.where(t <= 0.0, 0.0, np.where(t >= 1.0, 1.0, s))
    out = np.empty(u.shape)
    out[..., 0] = 0.0 * s  # NaN where up is zero, as the other two
    out[..., 1] = 1.0 - s
    out[..., 2] = 0.0 - s  # not -s: +0.0 rather than -0.0 where flat
    return out


def walking_heading_rad(acc_mps2: np.ndarray, mag_ut: np.ndarray) -> np.ndarray:
    """Heading of the walking direction for a phone held in front, radians in [0, 2π).

    The tilt-compensated azimuth (:func:`azimuth_of_device_axis_rad`) of the per-sample axis
    :func:`walking_axis_device` of the up direction ``acc_mps2``: the device heading (+y) up to
    60° pitch whatever the roll, the back camera's azimuth (−z) upright, continuous in between.
    Clockwise from the north of the field given (magnetic north for a magnetometer). Long
    (N, 3) inputs are processed in cache-sized blocks (about 0.13 µs per sample on one core).

    Parameters
    ----------
    acc_mps2 : (N, 3) or (3,) specific force (or any vector along up), device frame.
    mag_ut : (N, 3) or (3,) magnetic field, device frame, µT.

    Returns
    -------
    (N,) or scalar float, radians in [0, 2π); NaN where a vector is zero or the field is vertical.

    Examples
    --------
    >>> acc = np.array([-4.903325, 0.0, 8.492808])  # flat, rolled 30° (right edge down)
    >>> mag = np.array([-4.552592, 4.411363, -51.007586])
    >>> round(float(np.degrees(walking_heading_rad(acc, mag))), 4)
    81.4799
    """
    a = np.asarray(acc_mps2, dtype=np.float64)
    m = np.asarray(mag_ut, dtype=np.float64)
    if a.ndim != 2 or a.shape != m.shape or a.shape[0] <= _CHUNK_SAMPLES:
        return azimuth_of_device_axis_rad(a, m, walking_axis_device(a))
    # the same elementwise maths in blocks that stay in cache: identical numbers, about twice as fast
    out = np.empty(a.shape[0])
    for i in range(0, a.shape[0], _CHUNK_SAMPLES):
        ai, mi = a[i : i + _CHUNK_SAMPLES], m[i : i + _CHUNK_SAMPLES]
        out[i : i + _CHUNK_SAMPLES] = azimuth_of_device_axis_rad(ai, mi, walking_axis_device(ai))
    return out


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
# calibration and compass, which re-exports them; derivation in the pdr.heading.compass docstring) ----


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
    Trig-free evaluation of eq. 5 (derivation: the :mod:`pdr.heading.compass` docstring).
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
