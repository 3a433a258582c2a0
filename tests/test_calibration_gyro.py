"""Method ``gyro-hard-iron``: the hard iron from how the field turns with the gyroscope."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pdr.calibration import METHODS, MagCalibration, Tolerances, fit_calibration, simulate_turn_in_place
from pdr.calibration.gyro import fit_gyro_hard_iron
from pdr.errors import CalibrationError

H_TRUE = np.array([-48.0, 81.0, -292.0])
B_ENU = np.array([0.0, 28.0, -40.0])  # µT, magnetic north +y, field down


def rotating_phone(seed: int = 0, duration_s: float = 60.0, rate_hz: float = 50.0, amp_radps=(1.0, 1.0, 1.0),
                   mag_noise_ut: float = 0.4, gyro_noise_radps: float = 0.003):
    """Body rates (smooth sinusoids), attitudes integrated with scipy's Rotation, readings with known h."""
    rng = np.random.default_rng(seed)
    n = int(duration_s * rate_hz)
    t = np.arange(n) / rate_hz
    f = rng.uniform(0.05, 0.4, size=(3, 3))
    ph = rng.uniform(0, 2 * np.pi, size=(3, 3))
    w = np.column_stack([amp_radps[i] * np.sum(np.sin(2 * np.pi * f[i] * t[:, None] + ph[i]), axis=1) / 3
                         for i in range(3)])
    # R_{i+1} = R_i exp([ω dt]×) with ω at the interval's middle (body frame, device -> ENU)
    steps = Rotation.from_rotvec(0.5 * (w[1:] + w[:-1]) / rate_hz)
    rots = [Rotation.identity()]
    for s in steps:
        rots.append(rots[-1] * s)
    r = Rotation.concatenate(rots)
    mag = r.inv().apply(B_ENU) + H_TRUE + rng.normal(scale=mag_noise_ut, size=(n, 3))
    acc = r.inv().apply([0.0, 0.0, 9.81])
    gyro = w + rng.normal(scale=gyro_noise_radps, size=(n, 3))
    return t, mag, acc, gyro


def test_recovers_h_within_1_ut_and_scale_1():
    t, mag, _, gyro = rotating_phone(seed=1)
    fit = fit_gyro_hard_iron(t, mag, gyro)
    np.testing.assert_allclose(fit.hard_iron_ut, H_TRUE, atol=1.0)
    assert abs(fit.scale - 1.0) < 0.02
    assert np.all(fit.hard_iron_sigma_ut > 0) and np.all(fit.hard_iron_sigma_ut < 1.0)
    assert np.all(np.abs(fit.hard_iron_ut - H_TRUE) < 5 * fit.hard_iron_sigma_ut + 0.2)


def test_gyro_on_its_own_clock_is_interpolated():
    t, mag, _, gyro = rotating_phone(seed=2, rate_hz=100.0)
    # magnetometer at 50 Hz (every other sample), gyroscope at 100 Hz on its own times
    fit = fit_gyro_hard_iron(t[::2], mag[::2], gyro, gyro_t_s=t)
    np.testing.assert_allclose(fit.hard_iron_ut, H_TRUE, atol=1.0)


def test_method_returns_a_calibration_that_round_trips(tmp_path):
    t, mag, acc, gyro = rotating_phone(seed=3)
    cal = fit_calibration(mag, acc, method="gyro-hard-iron", gyro_radps=gyro, t_s=t,
                          expected=float(np.linalg.norm(B_ENU)))
    assert cal.method == "gyro-hard-iron" and "gyro-hard-iron" in METHODS
    np.testing.assert_allclose(cal.hard_iron_ut, H_TRUE, atol=1.0)
    np.testing.assert_array_equal(cal.soft_iron, np.eye(3))  # soft iron is not fitted
    q = cal.quality
    assert q.accepted and abs(q.field_ut - np.linalg.norm(B_ENU)) < 1.0
    assert abs(q.gyro_scale - 1.0) < 0.02 and q.gyro_turned_deg > 1000 and len(q.hard_iron_sigma_ut) == 3
    assert any("soft iron not fitted" in s for s in q.notes)
    back = MagCalibration.load(cal.save(tmp_path / "g.json"))
    assert back == cal
    assert back.quality.hard_iron_sigma_ut == q.hard_iron_sigma_ut and back.quality.gyro_scale == q.gyro_scale
    d = json.loads((tmp_path / "g.json").read_text())
    assert len(d["quality"]["hard_iron_sigma_ut"]) == 3


def test_deg_per_s_gyro_is_refused():
    t, mag, acc, gyro = rotating_phone(seed=4)
    with pytest.raises(CalibrationError, match=r"disagree.*deg/s"):
        fit_calibration(mag, acc, method="gyro-hard-iron", gyro_radps=np.degrees(gyro), t_s=t)
    with pytest.raises(CalibrationError, match=r"disagree.*opposite sign"):
        fit_calibration(mag, acc, method="gyro-hard-iron", gyro_radps=-gyro, t_s=t)


def test_too_little_turning_is_refused_saying_how_much():
    t, mag, acc, gyro = rotating_phone(seed=5, duration_s=20.0, amp_radps=(0.02, 0.02, 0.02))
    with pytest.raises(CalibrationError, match=r"too little turning: the gyroscope saw \d+° in all, expected at least 180°"):
        fit_calibration(mag, acc, method="gyro-hard-iron", gyro_radps=gyro, t_s=t)


def test_turning_about_one_axis_leaves_h_along_it_undetermined():
    t, mag, acc, gyro = rotating_phone(seed=6, amp_radps=(0.0, 0.0, 1.5))
    with pytest.raises(CalibrationError, match="undetermined along z"):
        fit_calibration(mag, acc, method="gyro-hard-iron", gyro_radps=gyro, t_s=t)


def test_no_gyroscope_is_refused():
    t, mag, acc, _ = rotating_phone(seed=7, duration_s=10.0)
    with pytest.raises(CalibrationError, match="expected gyroscope samples"):
        fit_calibration(mag, acc, method="gyro-hard-iron")


def test_auto_prefers_the_gyro_fit_and_falls_back_without_it():
    sim = simulate_turn_in_place(seed=1, tumble=True, soft_iron=None)
    cal = fit_calibration(sim.mag_ut, sim.acc_mps2, method="auto", expected=sim.expected,
                          gyro_radps=sim.gyro_radps, t_s=sim.t_s)
    assert cal.method == "gyro-hard-iron"
    np.testing.assert_allclose(cal.hard_iron_ut, sim.hard_iron_ut, atol=1.0)
    assert fit_calibration(sim.mag_ut, sim.acc_mps2, method="auto", expected=sim.expected).method == "ellipsoid"
    # a turn in place turns about one axis: auto says why and takes the geometric fit
    turn = simulate_turn_in_place(seed=1)
    cal = fit_calibration(turn.mag_ut, turn.acc_mps2, method="auto", expected=turn.expected,
                          gyro_radps=turn.gyro_radps, t_s=turn.t_s)
    assert cal.method != "gyro-hard-iron"
    assert any("not gyro-hard-iron" in s for s in cal.quality.notes)


def test_simulated_walk_hard_iron_within_3_ut():
    from pdr.calibration.from_trace import calibrate_trace
    from pdr.io import read_trace
    from pdr.resources import traces_dir

    tr = read_trace(traces_dir() / "hall_hand.pdr.zip")
    cal, _ = calibrate_trace(tr, method="gyro-hard-iron", tolerances=Tolerances(accept_any_field=True))
    assert np.max(np.abs(cal.hard_iron_ut - np.asarray(tr.metadata.extra["hard_iron_ut"]))) < 3.0


def test_cli_writes_the_gyro_fit(tmp_path, capsys):
    from pdr.cli import main
    from pdr.resources import traces_dir

    out = tmp_path / "cal.json"
    # the sample walk begins with a flat turn (no tumble): a 3-D fit is not applicable there ...
    rc = main(["calibrate", str(traces_dir() / "hall_hand.pdr.zip"), "--method", "gyro-hard-iron",
               "--accept-any-field", "--out", str(out)])
    assert rc == 2 and not out.exists()
    # ... unless the user names the window: the whole walk
    rc = main(["calibrate", str(traces_dir() / "hall_hand.pdr.zip"), "--method", "gyro-hard-iron",
               "--accept-any-field", "--calibration-window", "0:1000", "--out", str(out)])
    assert rc == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["method"] == "gyro-hard-iron" and abs(summary["gyro_scale"] - 1.0) < 0.05
    assert MagCalibration.load(out).method == "gyro-hard-iron"


def test_microsoft_walk_within_a_few_ut_of_android(shared_data):
    from pdr.calibration.from_trace import calibrate_trace
    from pdr.io import read_trace

    path = shared_data / "ms-site1-f1" / "site1" / "F1" / "path_data_files" / "5dd9e7aac5b77e0006b1732b.txt"
    assert path.is_file(), f"{path}: expected this ms-site1-f1 walk in ../shared/data"
    tr = read_trace(path)
    cal, inp = calibrate_trace(tr, method="gyro-hard-iron", tolerances=Tolerances(accept_any_field=True))
    android = np.median(inp.os_bias_ut, axis=0)
    assert np.max(np.abs(cal.hard_iron_ut - android)) < 3.0
    assert abs(cal.quality.gyro_scale - 1.0) < 0.1
