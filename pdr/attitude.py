"""Attitude from the accelerometer (and gyroscope): gravity, pitch, roll.

Conventions (DESIGN.md, :mod:`pdr.frames`): Android device frame (x right of
the screen, y top of the screen, z out of the screen); the accelerometer
measures *specific force*, which at rest points up: lying flat, screen up,
about (0, 0, +9.81) m/s². The "gravity" returned here is that at-rest
specific force (pointing up, the sign of Android's ``TYPE_GRAVITY``), so it
can be passed wherever :mod:`pdr.frames` expects ``acc_mps2``.

Pitch and roll follow :func:`pdr.frames.pitch_roll_rad`: pitch = ``asin(g_y / |g|)``
(positive when the top edge is raised; Android ``getOrientation`` reports the
opposite sign), roll = ``atan2(-g_x, g_z)`` (positive when the right edge is
lowered, as ``getOrientation``).
"""

from __future__ import annotations

import numpy as np

from pdr.errors import TraceError
from pdr.frames import pitch_roll_rad

__all__ = [
    "gravity_complementary",
    "gyro_heading_rate",
    "heading_sweep_rad",
    "pitch_roll_deg",
    "pitch_roll_rad",
]


def _check_acc(acc_mps2: np.ndarray, name: str = "acc_mps2") -> np.ndarray:
    a = np.asarray(acc_mps2, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 3:
        raise TraceError(f"{name}: expected an (N, 3) array, found shape {a.shape}")
    return a


def gravity_complementary(
    acc_mps2: np.ndarray, gyro_radps: np.ndarray, rate_hz: float, tau_s: float = 1.0
) -> np.ndarray:
    """Gyro-aided gravity: a complementary filter (sequential, one pass).

    The gravity vector is fixed in the world, so in the device frame it turns
    opposite to the body rate ω: ``ġ = g × ω``. Each step predicts with the
    gyroscope and pulls toward the accelerometer with weight ``dt / (tau + dt)``:

    ``g_k = α (g_{k-1} + (g_{k-1} × ω_k) dt) + (1 − α) a_k``,  ``α = tau / (tau + dt)``

    so fast turns follow the gyroscope and the accelerometer's linear
    accelerations are averaged out over ``tau_s``.

    Parameters
    ----------
    acc_mps2 : (N, 3) float, m/s².
    gyro_radps : (N, 3) float, rad/s, on the same time base.
    rate_hz : float
    tau_s : float
        Time constant, s.

    Returns
    -------
    (N, 3) float, m/s² (up-pointing at-rest specific force).
    """
    a = _check_acc(acc_mps2)
    w = _check_acc(gyro_radps, "gyro_radps")
    if w.shape != a.shape:
        raise TraceError(f"gyro_radps: expected shape {a.shape} (same time base), found {w.shape}")
    if not (np.isfinite(rate_hz) and rate_hz > 0) or tau_s <= 0:
        raise TraceError(f"expected rate_hz > 0 and tau_s > 0, found {rate_hz}, {tau_s}")
    dt = 1.0 / rate_hz
    alpha = tau_s / (tau_s + dt)
    out = np.empty_like(a)
    g = a[: max(1, min(len(a), int(rate_hz * 0.2)))].mean(axis=0) if len(a) else np.zeros(3)
    # Sequential by nature; plain floats keep the loop ~1 µs per sample.
    gx, gy, gz = (float(v) for v in g)
    for k in range(a.shape[0]):
        wx, wy, wz = w[k]
        # g + (g × ω) dt
        px = gx + (gy * wz - gz * wy) * dt
        py = gy + (gz * wx - gx * wz) * dt
        pz = gz + (gx * wy - gy * wx) * dt
        gx = alpha * px + (1 - alpha) * a[k, 0]
        gy = alpha * py + (1 - alpha) * a[k, 1]
        gz = alpha * pz + (1 - alpha) * a[k, 2]
        out[k] = (gx, gy, gz)
    return out


def pitch_roll_deg(acc_mps2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pitch and roll in degrees (:func:`pdr.frames.pitch_roll_rad` conventions).

    Top edge raised 30°, right edge lowered 20°:

    >>> p, r = pitch_roll_deg(np.array([[-2.9058, 4.905, 7.9830]]))
    >>> round(float(p[0]), 1), round(float(r[0]), 1)
    (30.0, 20.0)
    """
    p, r = pitch_roll_rad(acc_mps2)
    return np.degrees(p), np.degrees(r)


def gyro_heading_rate(gyro_radps: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Heading rate (clockwise positive, rad/s): the body rate about the up axis.

    ``dψ/dt = −ω · û``: a counter-clockwise turn about up (seen from above)
    lowers the azimuth.

    Parameters
    ----------
    gyro_radps : (N, 3) rad/s, device frame.
    up : (N, 3) the up direction in the device frame: unit vectors or the
        up-pointing specific force (low-passed accelerometer, m/s²);
        normalised here.

    Returns
    -------
    (N,) float, rad/s (NaN where ``up`` is zero).

    >>> float(gyro_heading_rate(np.array([[0.0, 0.0, 0.5]]), np.array([[0.0, 0.0, 9.81]]))[0])
    -0.5
    """
    u = np.asarray(up, dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    return -np.einsum("ij,ij->i", np.asarray(gyro_radps, dtype=np.float64), u)


def heading_sweep_rad(gyro_radps: np.ndarray, gravity_mps2: np.ndarray, t_s: np.ndarray) -> np.ndarray:
    """Heading change (radians, clockwise positive, 0 at the start) from the gyroscope alone.

    The body rate about the vertical (:func:`gyro_heading_rate`, ``−ω · ĝ``
    with ĝ the up-pointing gravity unit vector), integrated over time
    (trapezoids; non-finite rates count as 0). Independent of the
    magnetometer, so it measures how much of the circle a recording turned
    through without trusting any magnetic fit (drift: the gyro bias, typically
    well under 1°/min for a phone's calibrated gyroscope).

    Parameters
    ----------
    gyro_radps : (N, 3) rad/s, device frame.
    gravity_mps2 : (N, 3) up-pointing specific force (low-passed).
    t_s : (N,) s.

    Returns
    -------
    (N,) float, rad.
    """
    w = _check_acc(gyro_radps, "gyro_radps")
    g = _check_acc(gravity_mps2, "gravity_mps2")
    t = np.asarray(t_s, dtype=np.float64)
    if w.shape != g.shape or t.shape != (w.shape[0],):
        raise TraceError(f"heading sweep: expected gyro, gravity (N, 3) and t (N,), found {w.shape}, {g.shape}, {t.shape}")
    rate = gyro_heading_rate(w, g)
    rate = np.where(np.isfinite(rate), rate, 0.0)
    if t.size < 2:
        return np.zeros(t.size)
    return np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(t))])
