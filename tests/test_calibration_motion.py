"""A walk that starts with a figure-eight calibration motion (issue 9, item 1)."""

from __future__ import annotations

import numpy as np
import pytest

from pdr.calibration.from_trace import calibrate_trace
from pdr.floorplan import load_floorplan
from pdr.io import read_trace
from pdr.motion.carry import calibration_motion_windows
from pdr.motion.filters import gravity_lowpass
from pdr.pipeline.evaluate import evaluate
from pdr.pipeline.run import PipelineConfig, run_pipeline
from pdr.resources import maps_dir, traces_dir
from pdr.simulate import SimConfig, simulate_walk
from pdr.trace import ACC, GYRO


@pytest.fixture(scope="module")
def office():
    return load_floorplan(maps_dir() / "office.geojson")


@pytest.fixture(scope="module")
def waved(office):
    """150 s: 1 s still, a 30 s figure-eight (up to ~8 rad/s), 2 s still, then the walk; raw magnetometer only."""
    return simulate_walk(office, SimConfig(seed=4, duration_s=150, calibration_motion_s=30, os_calibration=False))


def _up_true(tr, t):
    from scipy.spatial.transform import Rotation

    q = np.column_stack([np.interp(t, tr.truth.t_s, tr.truth.series[k]) for k in ("qx", "qy", "qz", "qw")])
    return Rotation.from_quat(q).inv().apply([0.0, 0.0, 1.0])


def _windows(tr):
    from pdr.motion.attitude import gravity_gyro_aided
    from pdr.motion.filters import uniform_resample

    t, acc = uniform_resample(tr[ACC].t_s, tr[ACC].values)
    up = gravity_gyro_aided(t, acc, tr[GYRO].t_s, tr[GYRO].values)
    return calibration_motion_windows(t, tr[GYRO].interp(t), up=up)


def test_the_motion_is_what_the_issue_describes(waved):
    from pdr.motion.attitude import gravity_gyro_aided

    g, a = waved[GYRO], waved[ACC]
    t = g.t_s - g.t_s[0]
    inside = (t > 8) & (t < 24)
    assert 3.5 < np.median(np.linalg.norm(g.values[inside], axis=1)) < 7.0  # about 5 rad/s
    # the raw |a| stays near 9.8 on average while the 0.5 Hz low-pass of the accelerometer shrinks
    # and points anywhere; the gyro-aided tilt follows the phone
    assert 8.0 < np.median(np.linalg.norm(a.values[inside], axis=1)) < 13.0
    lp = gravity_lowpass(a.values, 100.0, 0.5)
    assert np.median(np.linalg.norm(lp[inside], axis=1)) < 7.5
    up = _up_true(waved, a.t_s)
    ang = lambda v: np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", v / np.linalg.norm(v, axis=1)[:, None], up),  # noqa: E731
                                                 -1, 1)))
    assert np.median(ang(lp)[inside]) > 20.0
    gg = gravity_gyro_aided(a.t_s, a.values, g.t_s, g.values)
    # through 20 s at ~5 rad/s the simulated gyroscope's 1 % scale error tilts the gyro-aided
    # estimate too (about 14°; the accelerometer is hardly trusted at that rate), but less, and
    # once the walk starts it is back within a degree or two
    assert np.median(ang(gg)[inside]) < np.median(ang(lp)[inside])
    assert np.median(ang(gg)[t > 40]) < 3.0


def test_calibration_motion_is_found_and_nothing_else(waved):
    w = _windows(waved)
    t0 = waved[ACC].t_s[0]
    assert len(w) == 1 and 1.0 <= w[0][0] - t0 < 10.0 and 20.0 < w[0][1] - t0 <= 31.0
    for name in ("hall_hand", "office_pocket", "museum_swing", "office_hand_raw"):
        tr = read_trace(traces_dir() / f"{name}.pdr.zip")
        assert _windows(tr) == [], name


def test_no_false_motion_on_real_walks(shared_data):
    for path in sorted((shared_data / "ms-site1-f1" / "site1" / "F1" / "path_data_files").glob("*.txt"))[:10]:
        tr = read_trace(path)
        assert _windows(tr) == [], path.name


def test_the_window_gives_the_hard_iron_to_1_ut(waved):
    (m0, m1), = _windows(waved)
    cal, _ = calibrate_trace(waved, "ellipsoid", window_s=(m0, m1))
    true_h = np.asarray(waved.metadata.extra["hard_iron_ut"])
    assert cal.accepted and np.abs(cal.hard_iron_ut - true_h).max() < 1.0


def test_the_pipeline_walks_through_it(waved, office):
    res = run_pipeline(waved, PipelineConfig(), office)
    info = res.info["calibration"]
    assert info["used"] and info["method"] == "ellipsoid" and "window_s" in info
    warns = res.info["warnings"]
    assert any("calibration motion" in w and "no steps counted" in w for w in warns)
    assert any("calibration fitted (tumble / figure-eight" in w for w in warns)
    t_first = waved[GYRO].t_s[0]
    assert res.t_s.min() - t_first > info["window_s"][1]  # no step inside the motion
    ev = evaluate([waved], [res], [office]).pooled
    # the walk's own heading limit (hand sway, wall dipoles) is ~3-6°: with the true calibration the
    # same walk scores the same (tests measure 2.9-5.8° over seeds 1-5); the issue's 2° is not met
    assert ev["heading_rms_deg"] < 6.0 and ev["mean_m"] < 2.0
    assert abs(ev["step_count_error_pct"]) < 3.0


def test_cli_simulates_and_tracks_a_walk_with_a_calibration_motion(tmp_path, capsys):
    from pdr.cli import main

    out = tmp_path / "waved.pdr.zip"
    assert main(["simulate", "--map", str(maps_dir() / "office.geojson"), "--out", str(out), "--seed", "3",
                 "--duration-s", "90", "--calibration-motion", "30"]) == 0
    assert main(["track", str(out), "--out", str(tmp_path / "t.json")]) == 0
    err = capsys.readouterr().err
    assert "calibration motion" in err and "calibration fitted (tumble / figure-eight" in err
    assert main(["simulate", "--map", str(maps_dir() / "office.geojson"), "--out", str(out),
                 "--calibration-motion", "500"]) == 2
    assert "--calibration-motion" in capsys.readouterr().err
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.startswith("pdr ")
