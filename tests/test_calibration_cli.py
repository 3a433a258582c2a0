"""``pdr calibrate``: CAL.json contents, methods, figure, and one-line errors with exit code 2."""

from __future__ import annotations

import datetime as dt
import json

import numpy as np
import pytest
from _calib_helpers import sim_trace_file

from pdr.calibration import MagCalibration, simulate_turn_in_place
from pdr.cli import main
from pdr.geomag import earth_field

SEOUL = earth_field(37.5665, 126.978, dt.date(2026, 12, 1))


@pytest.fixture(scope="module")
def turn_file(tmp_path_factory):
    sim = simulate_turn_in_place(seed=21, field_ut=SEOUL.total_ut, dip_deg=SEOUL.inclination_deg)
    return sim, sim_trace_file(tmp_path_factory.mktemp("cal"), sim)


def test_calibrate_writes_the_contract_json_and_figure(turn_file, tmp_path, capsys):
    sim, path = turn_file
    out, fig = tmp_path / "cal.json", tmp_path / "fig.png"
    assert main(["calibrate", str(path), "--out", str(out), "--plot", str(fig)]) == 0
    d = json.loads(out.read_text())
    assert d["method"] == "conic2d" and len(d["hard_iron_ut"]) == 3 and np.shape(d["soft_iron"]) == (3, 3)
    q = d["quality"]
    for key in ("residual_pct", "coverage", "field_ut", "dip_deg", "expected_field_ut", "expected_dip_deg",
                "accepted"):
        assert key in q
    assert q["accepted"] is True and q["reference"] == "self" and q["expected_field_ut"] is not None
    assert q["expected_field_ut"] == pytest.approx(SEOUL.horizontal_ut)
    assert fig.stat().st_size > 10_000
    summary = json.loads(capsys.readouterr().out)
    assert summary["input"] == "magnetometer_uncalibrated"
    cal = MagCalibration.load(out)
    from _calib_helpers import heading_rmse_deg

    assert heading_rmse_deg(cal, sim) < 1.0


@pytest.mark.parametrize("method", ["paper-hv", "paper-sensor", "paper-hard-iron", "sphere", "os", "none"])
def test_calibrate_methods(turn_file, tmp_path, method):
    _, path = turn_file
    out = tmp_path / f"{method}.json"
    assert main(["calibrate", str(path), "--out", str(out), "--method", method, "--accept-any-field"]) == 0
    d = json.loads(out.read_text())
    assert d["method"] == method
    if method == "os":
        sim = turn_file[0]
        np.testing.assert_allclose(d["hard_iron_ut"], sim.hard_iron_ut + [2.0, -1.0, 3.0])


def test_calibrate_time_window_and_short_arc_error(turn_file, tmp_path, capsys):
    _, path = turn_file
    rc = main(["calibrate", str(path), "--out", str(tmp_path / "c.json"), "--t0", "0", "--t1", "3.5"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err.count("\n") == 0
    assert str(path) in err and "short arc" in err and "% of the heading circle" in err


def test_calibrate_rejection_names_the_option(turn_file, tmp_path, capsys):
    _, path = turn_file
    out = tmp_path / "c.json"
    rc = main(["calibrate", str(path), "--out", str(out), "--method", "sphere", "--expected-field", "40",
               "--expected-dip", "54"])
    err = capsys.readouterr().err
    assert rc == 2 and "rejected" in err and "--dip-tolerance" in err and not out.exists()
    # the sphere through the turn takes the expected radius; a wrong one shows in the dip
    assert main(["calibrate", str(path), "--out", str(out), "--method", "sphere", "--expected-field", "40",
                 "--expected-dip", "54", "--accept-any-field"]) == 0
    assert json.loads(out.read_text())["quality"]["accepted"] is False


def test_calibrate_bad_input(tmp_path, capsys):
    assert main(["calibrate", str(tmp_path / "missing.txt"), "--out", str(tmp_path / "c.json")]) == 2
    assert main(["calibrate", str(tmp_path / "x"), "--out", "c.json", "--method", "magic"]) == 2
    sim = simulate_turn_in_place(seed=22)
    path = sim_trace_file(tmp_path, sim, name="noplace.pdr.zip", place=False, uncalibrated=False)
    rc = main(["calibrate", str(path), "--out", str(tmp_path / "c.json"), "--method", "os"])
    assert rc == 2 and "no OS bias" in capsys.readouterr().err
    assert main(["calibrate", str(path), "--out", str(tmp_path / "c.json"), "--calibration-window", "5:1"]) == 2
    assert "--calibration-window: expected 0 <= T0 < T1" in capsys.readouterr().err
    assert main(["calibrate", str(path), "--out", str(tmp_path / "c.json"), "--lat", "37"]) == 2


def test_calibrate_plot_extension_checked_before_the_fit(turn_file, tmp_path, capsys):
    out = tmp_path / "cal.json"
    code = main(["calibrate", str(turn_file[1]), "--out", str(out), "--plot", str(tmp_path / "f.xyz")])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "--plot" in err and "f.xyz" in err and ".png" in err and not out.exists()


@pytest.mark.parametrize(
    "opt,val", [("--gravity-cutoff", "0"), ("--gravity-cutoff", "nan"), ("--gravity-cutoff", "1000"),
                ("--expected-field", "-50"), ("--expected-field", "0"), ("--expected-field", "nan")],
)
def test_calibrate_range_options_name_the_option(turn_file, tmp_path, capsys, opt, val):
    code = main(["calibrate", str(turn_file), "--out", str(tmp_path / "c.json"), opt, val])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and f"{opt}: expected a number in (0," in err


def test_expected_field_refuses_non_positive():
    from pdr.calibration import ExpectedField
    from pdr.errors import ConfigError

    with pytest.raises(ConfigError, match="total_ut: expected a finite number"):
        ExpectedField(total_ut=float("nan"))


@pytest.fixture(scope="module")
def turn_and_walk(tmp_path_factory):
    """A separate calibration recording (two turns in place, then a short walk) and a walk with a figure-eight."""
    d = tmp_path_factory.mktemp("calfrom")
    turn, walk = d / "turn.pdr.zip", d / "walk.pdr.zip"
    iron = ["--hard-iron", "30,-20,10"]
    assert main(["simulate", "--route", "0,0;5,0", "--turn-in-place", "2", "--rate-hz", "50", "--stops", "0",
                 *iron, "--out", str(turn)]) == 0
    assert main(["simulate", "--route", "0,0;20,0;20,10", "--calibration-motion", "12", "--rate-hz", "50",
                 "--stops", "0", *iron, "--out", str(walk)]) == 0
    return turn, walk


def test_calibration_from_a_separate_recording(turn_and_walk, capsys):
    turn, walk = turn_and_walk
    capsys.readouterr()
    assert main(["track", str(walk), "--calibration-from", str(turn), "--online-calibration", "paper-hv"]) == 0
    out, err = capsys.readouterr()
    assert "calibration fitted (flat turn" in err and "applied to every walk" in err
    assert "ignored" not in err  # --online-calibration names the method fitted there: used (no device profile)
    assert json.loads(out)["steps"]
    assert main(["evaluate", str(walk), "--calibration-from", str(turn), "--online-calibration", "paper-hv"]) == 0
    assert "ignored" not in capsys.readouterr().err
    # the paper's (a) needs a flat turn: the walk's own figure-eight is not one
    assert main(["track", str(walk), "--calibration-from", str(walk), "--online-calibration", "paper-hv"]) == 2
    err = capsys.readouterr().err
    assert "not applicable: no flat turn in this recording" in err and len(err.strip().splitlines()) == 1
    assert main(["track", str(walk), "--calibration-from", str(turn), "--calibration", "x.json"]) == 2
    assert "expected one of them, found both" in capsys.readouterr().err


def test_a_named_window_and_the_field_reference(turn_and_walk, tmp_path, capsys):
    turn, walk = turn_and_walk
    out = tmp_path / "cal.json"
    assert main(["calibrate", str(walk), "--method", "ellipsoid", "--out", str(out)]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["status"] == "accepted" and s["window"].startswith("tumble / figure-eight")
    assert main(["calibrate", str(walk), "--method", "ellipsoid", "--calibration-window", "30:40",
                 "--out", str(out)]) == 2  # a stretch of walking: too little of the sphere
    assert "sphere of directions" in capsys.readouterr().err
    assert main(["track", str(walk), "--online-calibration", "ellipsoid", "--field-reference", "wmm"]) == 0
    assert main(["track", str(walk), "--field-reference", "magic"]) == 2
