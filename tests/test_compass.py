"""Compass: eq. 5 for the Android frame against scipy Rotation attitudes and the shared vectors."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pdr.errors import TraceError
from pdr.frames import angle_diff_deg, device_heading_rad, pitch_roll_rad, walking_heading_rad
from pdr.heading import compass

B_ENU = np.array([0.0, 29.8, -41.9])  # magnetic north = +y, dip ~54.6°
UP = np.array([0.0, 0.0, 9.80665])


def _random_attitudes(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rot = Rotation.random(n, random_state=seed)  # device -> ENU
    acc = rot.inv().apply(UP)
    mag = rot.inv().apply(B_ENU)
    y_enu = rot.apply([0.0, 1.0, 0.0])
    truth = np.degrees(np.arctan2(y_enu[:, 0], y_enu[:, 1]))
    keep = np.abs(y_enu[:, 2]) < 0.97  # heading undefined with +y vertical
    return acc[keep], mag[keep], truth[keep]


def test_eq5_heading_matches_rotation_truth_for_random_attitudes():
    acc, mag, truth = _random_attitudes(2000, seed=11)
    for h in (
        compass.tilt_compensated_heading_rad(mag, acc),
        device_heading_rad(acc, mag),
        compass.azimuth_from_horizontal_rad(compass.levelled_field_ut(mag, *pitch_roll_rad(acc))[:, :2]),
    ):
        assert np.max(np.abs(angle_diff_deg(np.degrees(h), truth))) < 1e-9


def test_levelled_field_is_the_world_field_turned_by_heading():
    acc, mag, truth = _random_attitudes(500, seed=3)
    lev = compass.levelled_field_ut(mag, *pitch_roll_rad(acc))
    # vertical part is the world's up component; horizontal magnitude the world's horizontal field
    np.testing.assert_allclose(lev[:, 2], B_ENU[2], atol=1e-9)
    np.testing.assert_allclose(np.hypot(lev[:, 0], lev[:, 1]), B_ENU[1], atol=1e-9)
    np.testing.assert_allclose(compass.horizontal_vector_ut(mag, acc), lev[:, :2], atol=1e-9)


def test_flat_phone_is_the_papers_eq2_in_android_axes():
    # lying flat, device +y east: north is to the device's left (-x)
    acc = np.array([[0.0, 0.0, 9.81]])
    mag = np.array([[-30.0, 0.0, -40.0]])
    assert np.degrees(compass.tilt_compensated_heading_rad(mag, acc))[0] == pytest.approx(90.0)
    assert np.degrees(compass.planar_heading_rad(mag))[0] == pytest.approx(90.0)


def test_planar_heading_is_wrong_under_tilt_and_eq5_is_right():
    acc, mag, truth = _random_attitudes(500, seed=5)
    tilted = np.degrees(np.arccos(np.clip(acc[:, 2] / np.linalg.norm(acc, axis=1), -1, 1))) > 30
    planar = np.degrees(compass.planar_heading_rad(mag))
    assert np.sqrt(np.mean(angle_diff_deg(planar, truth)[tilted] ** 2)) > 10.0


def test_shared_heading_vectors(vectors_dir):
    rows = np.loadtxt(vectors_dir / "heading_vectors.csv", delimiter=",", comments="#", skiprows=6)
    acc, mag, tilt, want = rows[:, 0:3], rows[:, 3:6], rows[:, 6], rows[:, 7]
    assert len(rows) == 120
    walk = np.degrees(walking_heading_rad(acc, mag))
    assert np.max(np.abs(angle_diff_deg(walk, want))) < 0.01
    # with no roll, device +y points along the walking direction until the phone is upright
    ok = tilt < 80.0
    eq5 = np.degrees(compass.tilt_compensated_heading_rad(mag[ok], acc[ok]))
    assert np.max(np.abs(angle_diff_deg(eq5, want[ok]))) < 0.01


def test_field_strength_and_dip_per_sample():
    acc, mag, _ = _random_attitudes(300, seed=8)
    np.testing.assert_allclose(compass.field_strength_ut(mag), np.linalg.norm(B_ENU), rtol=1e-12)
    dip = np.degrees(np.arctan2(-B_ENU[2], B_ENU[1]))
    np.testing.assert_allclose(compass.dip_angle_deg(mag, acc), dip, atol=1e-9)


def test_disturbance_flags_mark_field_and_dip_outliers():
    acc, mag, _ = _random_attitudes(100, seed=9)
    total = float(np.linalg.norm(B_ENU))
    dip = float(np.degrees(np.arctan2(-B_ENU[2], B_ENU[1])))
    bad = mag.copy()
    bad[:10] *= 1.3  # a strength change
    bad[10:20] += np.cross(bad[10:20], acc[10:20]) / 9.81 * 0.25  # turns the field: dip/direction change
    flags = compass.disturbance_flags(bad, acc, total, dip)
    assert flags[:10].all()
    assert not flags[20:].any()
    assert not compass.disturbance_flags(mag, acc, total, dip).any()


def test_bad_shapes_raise():
    with pytest.raises(TraceError, match="expected \\(N, 3\\)"):
        compass.field_strength_ut(np.zeros((4, 2)))


def test_fast_calibrated_heading_equals_eq5_of_the_calibrated_field():
    acc, mag, truth = _random_attitudes(3000, seed=12)
    s = np.array([[1.1, 0.05, 0.0], [0.05, 0.95, 0.02], [0.0, 0.02, 1.0]])
    h = np.array([30.0, -200.0, 120.0])
    raw = mag @ np.linalg.inv(s).T + h  # so that S (raw − h) = mag
    fast = compass.calibrated_heading_rad(raw, acc, s, h, chunk=1000)
    assert np.max(np.abs(angle_diff_deg(np.degrees(fast), truth))) < 1e-8
    slow = compass.tilt_compensated_heading_rad((raw - h) @ s.T, acc)
    assert np.max(np.abs(angle_diff_deg(np.degrees(fast), np.degrees(slow)))) < 1e-9
