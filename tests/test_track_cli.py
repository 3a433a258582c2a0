"""pdr track / evaluate / profile through main([...]): outputs, contract, bad input (exit 2)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from _track_helpers import run_cli as _run  # noqa: E402

from pdr.resources import maps_dir  # noqa: E402
from pdr.trace import GYRO, Trace  # noqa: E402


def test_track_json_contract(walk_file, capsys):
    code, out, err = _run(["track", walk_file], capsys)
    assert code == 0, err
    d = json.loads(out)
    assert d["heading_reference"] == "true"
    assert len(d["steps"]) > 40
    s0 = d["steps"][0]
    # the DESIGN contract's keys, and each position's 1-σ uncertainty (no "floor": a one-level walk)
    assert set(s0) == {"t_s", "x_m", "y_m", "heading_deg", "stride_m", "sigma_m"}
    assert 0 <= s0["heading_deg"] < 360
    sig = [s["sigma_m"] for s in d["steps"]]
    assert 0 <= sig[0] <= sig[1] <= sig[-1] < 20 and sig[1] > 0  # (the first step, the push-off, moves nothing)
    # the walk closes its square: the last position is near the start
    assert np.hypot(d["steps"][-1]["x_m"], d["steps"][-1]["y_m"]) < 2.5


def test_track_csv_geojson_and_out(walk_file, capsys, tmp_path):
    code, out, _ = _run(["track", walk_file, "--output-format", "csv"], capsys)
    assert code == 0
    lines = out.strip().splitlines()
    assert lines[0] == "t_s,x_m,y_m,heading_deg,stride_m" and len(lines) > 40
    # no georeference (local metres): GeoJSON (lon/lat by RFC 7946) is refused
    code, out, err = _run(["track", walk_file, "--output-format", "geojson", "--heading", "compass"], capsys)
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert "--output-format geojson: expected a georeferenced track" in err
    dest = tmp_path / "t.json"
    code, out, err = _run(["track", walk_file, "--out", dest], capsys)
    assert code == 0 and out == "" and "steps" in err
    assert json.loads(dest.read_text())["steps"]


def test_profile_then_track_and_evaluate(walk_file, capsys, tmp_path):
    prof = tmp_path / "me.json"
    code, _, err = _run(["profile", walk_file, "--out", prof, "--model", "frequency"], capsys)
    assert code == 0, err
    d = json.loads(prof.read_text())
    assert d["model"] == "frequency" and d["fit"]["walks"] == 1
    code, out, err = _run(["evaluate", walk_file, "--profile", prof, "--json"], capsys)
    assert code == 0, err
    ev = json.loads(out)
    assert ev["pooled"]["traces"] == 1 and ev["pooled"]["mean_m"] < 1.5
    assert ev["traces"][0]["step_count_error_pct"] is not None
    code, out, err = _run(["evaluate", walk_file, "--plot", tmp_path / "figs"], capsys)
    assert code == 0, err
    assert "pooled (1 traces)" in out
    assert sorted(p.suffix for p in (tmp_path / "figs").iterdir()) == [".png"] * 3


def test_bad_input_is_one_line_and_exit_2(walk_file, capsys, tmp_path):
    from pdr.io import read_trace
    from pdr.io.native import write_trace

    tr = read_trace(walk_file)
    no_acc = tmp_path / "noacc.pdr.zip"
    write_trace(Trace({GYRO: tr[GYRO]}, tr.metadata, tr.truth), no_acc)
    code, out, err = _run(["track", no_acc], capsys)
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and "accelerometer" in err
    office = maps_dir() / "office.geojson"
    if office.is_file():
        code, _, err = _run(["track", walk_file, "--map", office, "--start", "1000,1000"], capsys)
        assert code == 2 and "outside" in err and len(err.strip().splitlines()) == 1
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    code, _, err = _run(["track", walk_file, "--profile", bad], capsys)
    assert code == 2 and "bad.json" in err
    code, _, err = _run(["track", walk_file, "--start", "a,b"], capsys)
    assert code == 2 and "--start" in err


def test_microsoft_trace_finds_its_map(shared_data, capsys):
    d = shared_data / "ms-site1-f1" / "site1" / "F1" / "path_data_files"
    f = sorted(d.glob("*.txt"))[0]
    code, out, err = _run(["track", f], capsys)
    assert code == 0, err
    res = json.loads(out)
    assert res["heading_reference"] == "grid" and res["frame"] == "map"
    assert res["info"]["map_north_deg"] == 0.0
    assert res["info"]["declination_deg"] == pytest.approx(-5.7, abs=0.3)  # Hangzhou, 2019
    # t_s on the truth's clock (unix seconds) and the start at the first waypoint
    assert res["start"]["t_s"] > 1.5e9
    # without the map the place is unknown (the format has none): magnetic, unless a place is given
    code, out, _ = _run(["track", f, "--no-map"], capsys)
    assert json.loads(out)["heading_reference"] == "magnetic"
    code, out, _ = _run(["track", f, "--no-map", "--place", "30.29,120.07"], capsys)
    assert json.loads(out)["heading_reference"] == "true"


def test_calibration_file_is_used(tmp_path, capsys):
    """--calibration CAL.json: the simulator's own (true) calibration beats the OS's hard iron alone."""
    from pdr.calibration import MagCalibration
    from pdr.floorplan import load_floorplan
    from pdr.io.native import write_trace
    from pdr.simulate import SimConfig, simulate_walk

    office = maps_dir() / "office.geojson"
    fp = load_floorplan(office)  # shipped with the project: its absence is a failure, not a skip
    tr = simulate_walk(fp, SimConfig(seed=1, duration_s=90), map_file="office.geojson")
    ex = tr.metadata.extra
    cal = MagCalibration(
        method="sphere", hard_iron_ut=np.array(ex["hard_iron_ut"]), soft_iron=np.array(ex["soft_iron"])
    )
    cal_path = tmp_path / "cal.json"
    cal.save(cal_path)
    walk = tmp_path / "sim.pdr.zip"
    write_trace(tr, walk)
    rms = {}
    for label, extra in (("os", []), ("cal", ["--calibration", cal_path])):
        code, out, err = _run(["evaluate", walk, "--map", office, "--json", *extra], capsys)
        assert code == 0, err
        rms[label] = json.loads(out)["pooled"]["heading_rms_deg"]
    assert rms["cal"] < rms["os"]
    code, out, _ = _run(["track", walk, "--map", office, "--calibration", cal_path], capsys)
    assert json.loads(out)["info"]["magnetometer"] == "calibration:sphere"


def test_shipped_simulated_walks_find_their_map_and_calibrate_a_raw_field(capsys):
    from pdr.resources import traces_dir

    pocket = traces_dir() / "office_pocket.pdr.zip"
    raw = traces_dir() / "office_hand_raw.pdr.zip"
    code, out, err = _run(["track", pocket], capsys)
    assert code == 0, err
    d = json.loads(out)
    assert d["heading_reference"] == "grid" and d["info"]["map_north_deg"] != 0.0
    code, out, err = _run(["evaluate", raw, "--json"], capsys)
    assert code == 0, err
    assert json.loads(out)["pooled"]["mean_m"] < 5.0  # the raw field was calibrated on the walk itself
    code, out, _ = _run(["track", raw], capsys)
    assert json.loads(out)["info"]["calibration"]["used"] is True


def test_non_finite_profile_offset_and_initial_heading_exit_2(walk_file, capsys, tmp_path):
    from pdr.motion.stride import StrideProfile

    d = json.loads(StrideProfile.default().to_json())
    d["heading_offset_deg"] = float("nan")
    p = tmp_path / "nanprof.json"
    p.write_text(json.dumps(d))
    for argv in (["track", walk_file, "--profile", p], ["evaluate", walk_file, "--profile", p]):
        code, out, err = _run(argv, capsys)
        assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
        assert "nanprof.json: heading_offset_deg: expected a finite number, found nan" in err
    for v in ("nan", "inf"):
        code, out, err = _run(["track", walk_file, "--heading", "gyro", "--initial-heading", v], capsys)
        assert code == 2 and out == "" and "--initial-heading" in err and len(err.strip().splitlines()) == 1


def test_evaluate_plot_must_be_a_folder(walk_file, capsys, tmp_path):
    f = tmp_path / "exists.txt"
    f.write_text("x")
    code, out, err = _run(["evaluate", walk_file, "--plot", f], capsys)
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert "--plot" in err and "expected a folder" in err


def test_geojson_is_lon_lat_and_zero_steps_is_a_point(capsys):
    from pdr.resources import traces_dir

    walk = traces_dir() / "hall_hand.pdr.zip"
    code, out, _ = _run(["track", walk, "--output-format", "geojson"], capsys)
    g = json.loads(out)
    line = g["features"][0]
    assert code == 0 and line["geometry"]["type"] == "LineString"
    lon, lat = np.asarray(line["geometry"]["coordinates"]).T
    assert np.all(np.abs(lat - 37.67) < 0.01) and np.all(np.abs(lon - 126.75) < 0.01)  # the hall's place
    code, out, _ = _run(["track", walk, "--output-format", "geojson", "--t1", "3"], capsys)
    g = json.loads(out)
    assert code == 0 and len(g["features"]) == 1
    f = g["features"][0]
    assert f["geometry"]["type"] == "Point" and len(f["geometry"]["coordinates"]) == 2
    assert f["properties"]["steps"] == 0 and "no steps" in f["properties"]["note"]
