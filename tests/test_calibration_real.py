"""Calibration on real recordings: BROAD trial 33 (a magnet attached) and a Microsoft walk (Android's bias)."""

from __future__ import annotations

import numpy as np
import pytest

from pdr.calibration import Tolerances, assess_calibration, fit_calibration
from pdr.errors import CalibrationError
from pdr.frames import angle_diff_deg
from pdr.heading.compass import tilt_compensated_heading_rad

MS_WALKS = "ms-site1-f1/site1/F1/path_data_files"
HANGZHOU = (30.29326, 120.07541)  # centre of the site1 floor plan's bounding box


def _broad(shared_data, name):
    h5py = pytest.importorskip("h5py")
    from scipy.spatial.transform import Rotation

    with h5py.File(shared_data / "broad" / f"{name}.hdf5", "r") as f:
        mag, q, rate = f["imu_mag"][:], f["opt_quat"][:], float(f.attrs["sampling_rate"])
    ok = np.all(np.isfinite(q), axis=1)
    rot = Rotation.from_quat(np.where(ok[:, None], q, [1.0, 0, 0, 0])[:, [1, 2, 3, 0]])  # w first
    y = rot.apply([0.0, 1.0, 0.0])
    head = np.degrees(np.arctan2(y[:, 0], y[:, 1]))
    grav = rot.inv().apply([0.0, 0.0, 9.81])  # the optical reference's tilt
    ok &= np.abs(y[:, 2]) < 0.9
    return np.arange(len(mag)) / rate, mag, grav, head, ok


def test_broad_attached_magnet_is_calibrated_out_and_its_removal_flagged(shared_data):
    t, mag, grav, head, ok = _broad(shared_data, "33_disturbed_attached_magnet_2cm")
    stretch = (t >= 42.0) & (t <= 99.0)
    cal = fit_calibration(mag[stretch], grav[stretch], method="auto")
    assert cal.quality.accepted
    assert cal.hard_iron_ut[2] == pytest.approx(27.0, abs=4.0)  # SOURCE.txt: centre about (-3.2, 0.5, 24.5)
    steady = (t >= 45.0) & (t <= 96.0) & ok
    before = angle_diff_deg(np.degrees(tilt_compensated_heading_rad(mag[steady], grav[steady])), head[steady])
    after = angle_diff_deg(cal.heading_deg(mag[steady], grav[steady]), head[steady])
    rms = lambda e: float(np.sqrt(np.mean(e**2)))  # noqa: E731
    assert rms(before) > 40.0 and rms(after) < 10.0
    gone = (t >= 101.0) & (t <= 169.0)
    q = assess_calibration(cal, mag[gone], grav[gone])
    assert not q.accepted and any("from the expected" in r for r in q.reasons)


def test_microsoft_walk_hard_iron_near_androids_bias(shared_data):
    from pdr.calibration.from_trace import calibrate_trace
    from pdr.io import read_trace

    tr = read_trace(shared_data / MS_WALKS / "5dd9fd419191710006b570d8.txt")  # 100 % of the heading circle
    cal, inp = calibrate_trace(tr, method="sphere", lat_deg=HANGZHOU[0], lon_deg=HANGZHOU[1],
                               tolerances=Tolerances(accept_any_field=True))
    android = np.median(inp.os_bias_ut, axis=0)
    np.testing.assert_allclose(cal.hard_iron_ut[:2], android[:2], atol=6.0)
    assert inp.source == "magnetometer_uncalibrated" and inp.turn_coverage > 0.9


def test_microsoft_walk_without_a_turn_is_refused_for_coverage(shared_data):
    from pdr.calibration.from_trace import calibrate_trace
    from pdr.io import read_trace

    tr = read_trace(shared_data / MS_WALKS / "5dd9efa79191710006b5708e.txt")  # a short arc
    with pytest.raises(CalibrationError, match=r"5dd9efa79191710006b5708e\.txt: .*short arc.*gyroscope: \d+ %"):
        calibrate_trace(tr, method="sphere", lat_deg=HANGZHOU[0], lon_deg=HANGZHOU[1])
