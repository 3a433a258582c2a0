"""Conventions of pdr.frames, each checked by an independent construction."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pdr.frames import (
    angle_diff_deg,
    circular_mean_deg,
    device_heading_rad,
    pitch_roll_rad,
    walking_heading_rad,
    world_from_device,
    wrap_360_deg,
)

G = 9.80665
# a field with dip 54.6 deg, magnetic north = world +y (ENU)
B_ENU = 51.4 * np.array([0.0, np.cos(np.radians(54.6)), -np.sin(np.radians(54.6))])


def _sensors(rot: Rotation) -> tuple[np.ndarray, np.ndarray]:
    """Specific force and field in the device frame for attitudes rot (device -> ENU)."""
    acc = rot.inv().apply(np.array([0.0, 0.0, G]))
    mag = rot.inv().apply(B_ENU)
    return acc, mag


def test_world_from_device_matches_rotation():
    rot = Rotation.random(500, random_state=1)
    acc, mag = _sensors(rot)
    r = world_from_device(acc, mag)
    np.testing.assert_allclose(r, rot.as_matrix(), atol=1e-9)


def test_device_heading_is_azimuth_of_device_y():
    rot = Rotation.random(2000, random_state=2)
    acc, mag = _sensors(rot)
    y_world = rot.apply(np.array([0.0, 1.0, 0.0]))
    keep = np.abs(y_world[:, 2]) < 0.95  # azimuth of a near-vertical axis is ill-defined
    expected = np.degrees(np.arctan2(y_world[:, 0], y_world[:, 1]))
    got = np.degrees(device_heading_rad(acc, mag))
    assert np.abs(angle_diff_deg(got, expected)[keep]).max() < 1e-6


def test_flat_phone_pointing_east_heads_90():
    # yaw of -90 deg about up turns device +y from north to east
    rot = Rotation.from_euler("z", -90, degrees=True)
    acc, mag = _sensors(rot)
    assert acc[2] == pytest.approx(G)
    assert float(np.degrees(device_heading_rad(acc, mag))) == pytest.approx(90.0)
    assert float(np.degrees(walking_heading_rad(acc, mag))) == pytest.approx(90.0)


def test_walking_heading_continuous_from_flat_to_upright():
    yaw_deg = 37.0
    pitches = np.linspace(0, 90, 91)
    # heading yaw (clockwise) = rotation of -yaw about up; then pitch the top edge up about device x
    rot = Rotation.from_euler("z", -yaw_deg, degrees=True) * Rotation.from_euler("x", pitches[:, None], degrees=True)
    acc, mag = _sensors(rot)
    got = np.degrees(walking_heading_rad(acc, mag))
    np.testing.assert_allclose(angle_diff_deg(got, yaw_deg), 0.0, atol=1e-6)
    pitch, roll = pitch_roll_rad(acc)
    np.testing.assert_allclose(np.degrees(pitch), pitches, atol=1e-6)
    np.testing.assert_allclose(roll, 0.0, atol=1e-9)


def test_heading_vectors_file(vectors_dir):
    d = np.loadtxt(vectors_dir / "heading_vectors.csv", delimiter=",", comments="#", skiprows=6)
    got = np.degrees(walking_heading_rad(d[:, 0:3], d[:, 3:6]))
    assert np.abs(angle_diff_deg(got, d[:, 7])).max() < 1e-3
    flat = d[:, 6] == 0
    got_dev = np.degrees(device_heading_rad(d[flat, 0:3], d[flat, 3:6]))
    assert np.abs(angle_diff_deg(got_dev, d[flat, 7])).max() < 1e-3


def test_roll_sign_right_edge_down():
    # roll about device y by +30 deg (right-handed) lowers the right edge (+x)
    rot = Rotation.from_euler("y", 30, degrees=True)
    acc, _ = _sensors(rot)
    pitch, roll = pitch_roll_rad(acc)
    assert float(np.degrees(roll)) == pytest.approx(30.0)
    assert rot.apply([1.0, 0, 0])[2] < 0


def test_angle_helpers():
    assert float(wrap_360_deg(-1e-15)) == 0.0
    assert float(wrap_360_deg(725.0)) == pytest.approx(5.0)
    np.testing.assert_allclose(angle_diff_deg(np.array([350.0, 10.0]), np.array([10.0, 350.0])), [-20.0, 20.0])
    assert float(circular_mean_deg(np.array([350.0, 10.0]))) == pytest.approx(0.0, abs=1e-9)


def test_calibration_does_not_import_compass():
    """DESIGN stage order: calibration -> compass; no stage imports a later one (the shared eq. 5
    helpers live in pdr.frames, and pdr.compass re-exports the same objects)."""
    import ast
    from pathlib import Path

    import pdr.calibration
    import pdr.compass
    import pdr.frames

    for f in Path(pdr.calibration.__file__).parent.glob("*.py"):
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
            mods = [a.name for a in node.names] if isinstance(node, ast.Import) else (
                [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            assert not any(m == "pdr.compass" or m.startswith("pdr.compass.") for m in mods), f
    for name in ("dip_angle_deg", "horizontal_vector_ut", "azimuth_from_horizontal_rad", "calibrated_heading_rad"):
        assert getattr(pdr.compass, name) is getattr(pdr.frames, name)


def test_headings_never_reach_360():
    # np.mod of a tiny negative angle is 2π itself; the API promises [0, 360)
    acc, mag = np.array([0.0, 0.0, 9.81]), np.array([1e-15, 30.0, -40.0])
    h = float(device_heading_rad(acc, mag))
    assert 0.0 <= h < 2 * np.pi
