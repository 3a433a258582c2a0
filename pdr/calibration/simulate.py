"""Seeded turns in place (the paper's calibration procedure) and 3-D tumbles, with known distortion.

A small generator for testing and comparing calibrations: the user holds the
phone at a fixed pitch and roll (with a little hand wobble) and turns on the
spot one or more full turns, stopping briefly at N, E, S and W (the paper's
procedure, Table 2 conditions); or tumbles it through all orientations.

Model of the readings (device frame, Android axes)::

    m = A (Rᵀ b_enu) + h + n_m,     a = Rᵀ (0, 0, g) + n_a

with ``R`` device→ENU, ``b_enu = (0, H, −Z)`` (magnetic north along +y, so
headings are magnetic), ``A`` the soft-iron distortion (symmetric, det 1,
axis ratio up to 1.3, eigen-axes rotated by 30°), ``h`` the hard iron.
Attitudes use Android's getOrientation angles: ``R = Rz(−ψ) Rx(θ) Ry(φ)``
(heading ψ clockwise, pitch θ raises the top edge, roll φ lowers the right edge).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pdr.calibration.quality import ExpectedField

__all__ = ["SimulatedTurn", "simulate_turn_in_place", "random_soft_iron", "attitude_matrices"]

G_MPS2 = 9.80665


@dataclass(frozen=True)
class SimulatedTurn:
    """A simulated calibration recording with its truth.

    Attributes
    ----------
    t_s : (N,) s
    mag_ut : (N, 3) raw magnetometer, µT
    acc_mps2 : (N, 3) specific force, m/s²
    heading_deg : (N,) true device heading (Android getOrientation azimuth), magnetic, degrees
    pitch_deg, roll_deg : (N,) true pitch and roll, degrees
    hard_iron_ut : (3,) the ``h`` used
    soft_iron_distortion : (3, 3) the ``A`` used (the ideal correction is ``A⁻¹`` up to scale)
    expected : ExpectedField (the undistorted field: total, dip, horizontal)
    gyro_radps : (N, 3) body rate, rad/s, device frame (Android axes, counter-clockwise positive),
        with white noise ``gyro_noise_radps``
    """

    t_s: np.ndarray
    mag_ut: np.ndarray
    acc_mps2: np.ndarray
    heading_deg: np.ndarray
    pitch_deg: np.ndarray
    roll_deg: np.ndarray
    hard_iron_ut: np.ndarray
    soft_iron_distortion: np.ndarray
    expected: ExpectedField
    gyro_radps: np.ndarray | None = None


def random_soft_iron(rng: np.random.Generator, max_ratio: float = 1.3, rotation_deg: float = 30.0) -> np.ndarray:
    """A symmetric soft-iron distortion with det 1, largest/smallest axis = ``max_ratio``.

    Eigen-axes turned by ``rotation_deg`` about a random axis.
    """
    from scipy.spatial.transform import Rotation

    d = np.array([1.0, np.sqrt(max_ratio), max_ratio])
    d = d / np.prod(d) ** (1.0 / 3.0)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    r = Rotation.from_rotvec(np.radians(rotation_deg) * axis).as_matrix()
    return r @ np.diag(d) @ r.T


def attitude_matrices(heading_deg: np.ndarray, pitch_deg: np.ndarray, roll_deg: np.ndarray) -> np.ndarray:
    """Device→ENU rotation matrices ``Rz(−ψ) Rx(θ) Ry(φ)`` from Android getOrientation angles, (N, 3, 3)."""
    from scipy.spatial.transform import Rotation

    ang = np.column_stack([-np.asarray(heading_deg), pitch_deg, roll_deg])
    return Rotation.from_euler("ZXY", ang, degrees=True).as_matrix()


def _turn_headings(rng: np.random.Generator, rate_hz: float, n_turns: float, turn_rate_dps: float,
                   stop_s: float) -> np.ndarray:
    start = float(rng.uniform(0, 360))
    seg = []
    step = turn_rate_dps / rate_hz
    pos = start
    quarters = int(round(n_turns * 4))
    for _ in range(quarters):
        seg.append(np.full(int(stop_s * rate_hz), pos))  # stop (the paper checks N, E, S, W)
        seg.append(pos + np.arange(1, int(round(90.0 / step)) + 1) * step)
        pos = seg[-1][-1]
    seg.append(np.full(int(stop_s * rate_hz), pos))
    return np.concatenate(seg)


def simulate_turn_in_place(
    seed: int = 0,
    field_ut: float | tuple[float, float] = (40.0, 45.0),
    dip_deg: float = 53.5,
    pitch_deg: float = 45.0,
    roll_deg: float = 30.0,
    hard_iron_ut: np.ndarray | float = 300.0,
    soft_iron: np.ndarray | float | None = 1.3,
    soft_iron_rotation_deg: float = 30.0,
    mag_noise_ut: float = 0.5,
    acc_noise_mps2: float = 0.05,
    rate_hz: float = 200.0,
    n_turns: float = 2.0,
    turn_rate_dps: float = 45.0,
    stop_s: float = 1.0,
    wobble_deg: float = 1.0,
    tumble: bool = False,
    duration_s: float = 60.0,
    gyro_noise_radps: float = 0.003,
) -> SimulatedTurn:
    """A seeded turn in place (or a 3-D tumble) with hard and soft iron.

    Parameters
    ----------
    seed : int
    field_ut : float or (lo, hi)
        Total field, µT (a range draws uniformly: the paper's Table 2 gives 40–45 and 60–65).
    dip_deg : float
        Inclination, degrees (Seoul ≈ 53.5°).
    pitch_deg, roll_deg : float
        Held attitude during the turn (Table 2: 45/30 and 45/45).
    hard_iron_ut : (3,) array or float
        ``h``; a float draws a random direction of that magnitude (default 300 µT).
    soft_iron : (3, 3) array, float (largest axis ratio) or None (none)
    soft_iron_rotation_deg : float
    mag_noise_ut, acc_noise_mps2 : float
        White noise σ per axis (0.5 µT, 0.05 m/s²).
    rate_hz : float
        Sample rate (the paper sampled about every 5 ms).
    n_turns, turn_rate_dps, stop_s : float
        Full turns, turning rate, dwell at each of N/E/S/W.
    wobble_deg : float
        Slow hand wobble of pitch and roll (σ-like amplitude, degrees).
    tumble : bool
        A 3-D tumble instead (random smooth orientations over ``duration_s``),
        covering ≥ 80 % of the sphere of directions.
    duration_s : float
        Tumble length.
    gyro_noise_radps : float
        White noise σ per axis of the gyroscope, rad/s (drawn after everything else, so the
        other outputs of a seed do not depend on it).

    Returns
    -------
    SimulatedTurn

    Examples
    --------
    >>> sim = simulate_turn_in_place(seed=3)
    >>> sim.mag_ut.shape[1], round(float(np.median(sim.pitch_deg)))
    (3, 45)
    """
    from scipy.spatial.transform import Rotation, Slerp

    rng = np.random.default_rng(seed)
    f = float(rng.uniform(*field_ut)) if isinstance(field_ut, tuple) else float(field_ut)
    dip = np.radians(dip_deg)
    b_enu = np.array([0.0, f * np.cos(dip), -f * np.sin(dip)])
    if np.ndim(hard_iron_ut) == 0:
        v = rng.normal(size=3)
        h = float(hard_iron_ut) * v / np.linalg.norm(v)
    else:
        h = np.asarray(hard_iron_ut, dtype=np.float64).reshape(3)
    if soft_iron is None:
        a_m = np.eye(3)
    elif np.ndim(soft_iron) == 0:
        a_m = random_soft_iron(rng, float(soft_iron), soft_iron_rotation_deg)
    else:
        a_m = np.asarray(soft_iron, dtype=np.float64).reshape(3, 3)
    if tumble:
        n = int(duration_s * rate_hz)
        k = max(8, int(duration_s / 1.5))
        keys = Rotation.random(k, random_state=int(rng.integers(2**31)))
        times = np.linspace(0, duration_s, k)
        t = np.arange(n) / rate_hz
        rot = Slerp(times, keys)(np.clip(t, 0, duration_s))
        rmat = rot.as_matrix()
        ang = rot.as_euler("ZXY", degrees=True)
        heading = np.mod(-ang[:, 0], 360.0)
        pitch, roll = ang[:, 1], ang[:, 2]
    else:
        heading = _turn_headings(rng, rate_hz, n_turns, turn_rate_dps, stop_s)
        n = heading.size
        t = np.arange(n) / rate_hz
        ph = rng.uniform(0, 2 * np.pi, 4)
        pitch = pitch_deg + wobble_deg * (0.7 * np.sin(2 * np.pi * 0.23 * t + ph[0]) + 0.3 * np.sin(2 * np.pi * 0.61 * t + ph[1]))
        roll = roll_deg + wobble_deg * (0.7 * np.sin(2 * np.pi * 0.19 * t + ph[2]) + 0.3 * np.sin(2 * np.pi * 0.53 * t + ph[3]))
        rmat = attitude_matrices(heading, pitch, roll)
        heading = np.mod(heading, 360.0)
    rt = np.transpose(rmat, (0, 2, 1))
    m_dev = rt @ b_enu
    acc = rt @ np.array([0.0, 0.0, G_MPS2])
    mag = m_dev @ a_m.T + h + rng.normal(scale=mag_noise_ut, size=(n, 3))
    acc = acc + rng.normal(scale=acc_noise_mps2, size=(n, 3))
    gyro = _body_rate_radps(rmat, t) + rng.normal(scale=gyro_noise_radps, size=(n, 3))
    return SimulatedTurn(
        t_s=t,
        mag_ut=mag,
        acc_mps2=acc,
        heading_deg=heading,
        pitch_deg=np.asarray(pitch, dtype=np.float64),
        roll_deg=np.asarray(roll, dtype=np.float64),
        hard_iron_ut=h,
        soft_iron_distortion=a_m,
        expected=ExpectedField(total_ut=f, dip_deg=float(dip_deg), horizontal_ut=f * float(np.cos(dip)),
                               source="simulation"),
        gyro_radps=gyro,
    )


def _body_rate_radps(rmat: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Body rate ω (device frame) of device→world matrices: ``R(t+dt) = R(t) exp([ω dt]×)``, (N, 3) rad/s.

    Each interval's rate is given to the sample at its middle's nearest end (central average inside).
    """
    from scipy.spatial.transform import Rotation

    rot = Rotation.from_matrix(rmat)
    rel = (rot[:-1].inv() * rot[1:]).as_rotvec() / np.diff(t)[:, None]
    w = np.empty((t.size, 3))
    w[0], w[-1] = rel[0], rel[-1]
    w[1:-1] = 0.5 * (rel[1:] + rel[:-1])
    return w
