"""Attitude: gravity by the gyro-aided complementary filter; pitch/roll conventions (low-pass gravity: test_signal)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pdr.errors import TraceError
from pdr.motion.attitude import gravity_gyro_aided, pitch_roll_deg

G = 9.80665


def _swaying_phone(rate_hz: float = 100.0, seconds: float = 20.0, seed: int = 0):
    """A phone turning about a tilted axis, plus 2 Hz walking bounce and noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(0, seconds, 1 / rate_hz)
    pitch = 30 + 10 * np.sin(2 * np.pi * 0.1 * t)
    roll = 10 * np.sin(2 * np.pi * 0.07 * t)
    yaw = 20 * t
    rot = Rotation.from_euler("ZXY", np.column_stack([-yaw, pitch, roll]), degrees=True)  # device -> ENU
    g_dev = rot.inv().apply([0, 0, G])
    bounce = rot.inv().apply(np.column_stack([0 * t, 0 * t, 2.0 * np.sin(2 * np.pi * 2.0 * t)]))
    acc = g_dev + bounce + rng.normal(scale=0.05, size=g_dev.shape)
    # body rates from the rotation sequence (finite differences of the attitude)
    drot = rot[:-1].inv() * rot[1:]
    gyro = np.vstack([drot.as_rotvec() * rate_hz, [0, 0, 0]])
    return t, acc, gyro, g_dev, pitch, roll


def _angle_err_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    c = np.einsum("ij,ij->i", a, b) / np.linalg.norm(a, axis=1) / np.linalg.norm(b, axis=1)
    return np.degrees(np.arccos(np.clip(c, -1, 1)))


def test_gyro_aided_gravity_follows_fast_turns_better_than_lowpass():
    from pdr.motion.filters import gravity_lowpass

    t, acc, gyro, g_dev, _, _ = _swaying_phone(seed=1)
    gc = gravity_gyro_aided(t, acc, t, gyro)
    err_c = np.median(_angle_err_deg(gc, g_dev)[200:])
    err_lp = np.median(_angle_err_deg(gravity_lowpass(acc, 100.0, 0.5), g_dev)[200:])
    assert err_c < 1.0 and err_c < err_lp


def test_pitch_roll_conventions():
    # top edge raised by 30° -> pitch +30; right edge lowered by 20° -> roll +20
    rot = Rotation.from_euler("ZXY", [0, 30, 20], degrees=True)
    acc = rot.inv().apply([0, 0, G])[None, :]
    p, r = pitch_roll_deg(acc)
    assert p[0] == pytest.approx(30.0) and r[0] == pytest.approx(20.0)


def test_bad_input_raises():
    with pytest.raises(TraceError, match="expected an \\(N, 3\\) array"):
        gravity_gyro_aided(np.zeros(10), np.zeros((10, 2)), np.zeros(9), np.zeros((9, 3)))


def test_heading_sweep_from_the_gyro_alone():
    from pdr.motion.attitude import heading_sweep_rad

    t, acc, gyro, g_dev, _, _ = _swaying_phone(seed=2)
    sweep = np.degrees(heading_sweep_rad(gyro, g_dev, t))
    # the simulated phone turns clockwise at 20°/s about the vertical; its rocking pitch and roll add
    # a little vertical rate of their own (roll rate × sin pitch), a few degrees over 20 s
    assert sweep[-1] == pytest.approx(20.0 * t[-1], rel=0.03)
    assert np.all(np.diff(sweep) > 0)
