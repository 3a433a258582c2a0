"""Batches that go on, outputs that never overwrite an input, fallbacks that are said (issue 9, items 6-8).

- ``pdr evaluate`` / ``pdr profile`` over good and bad files: every good one is scored or
  fitted, the bad ones are listed with their reasons at the end, exit 2 after the rest.
- Every command refuses an output path that is one of its inputs.
- The reader's repairs, the pipeline's warnings and a refused online calibration are
  ``warning: FILE: ...`` lines on stderr, each once.
"""

from __future__ import annotations

import dataclasses
import json
import re
import shutil

import numpy as np
import pytest
from _track_helpers import run_cli as _run

from pdr.resources import maps_dir, traces_dir
from pdr.trace import GYRO, Trace

HALL = traces_dir() / "hall_hand.pdr.zip"
POCKET = traces_dir() / "office_pocket.pdr.zip"
REPAIR = "accelerometer: dropped 3 rows with a duplicate timestamp (lines 10-12)"
COMPASS = ("the compass was refused almost everywhere (field strength or dip far from the expected): "
           "the heading's north is unreliable; calibrate the magnetometer")


@pytest.fixture(scope="module")
def bad(tmp_path_factory):
    """Bad files: empty, garbage bytes, a walk without truth, a walk without an accelerometer."""
    from pdr.io import read_trace
    from pdr.io.native import write_trace

    d = tmp_path_factory.mktemp("bad")
    empty = d / "empty.txt"
    empty.write_bytes(b"")
    garbage = d / "garbage.bin"
    garbage.write_bytes(np.random.default_rng(9).integers(0, 256, 4000, dtype=np.uint8).tobytes())
    tr = read_trace(HALL)
    no_truth = d / "no_truth.pdr.zip"
    write_trace(Trace(dict(tr.sensors), tr.metadata, None), no_truth)
    no_acc = d / "no_acc.pdr.zip"
    write_trace(Trace({GYRO: tr[GYRO]}, tr.metadata, tr.truth), no_acc)
    return {"empty": empty, "garbage": garbage, "no_truth": no_truth, "no_acc": no_acc}


@pytest.fixture(scope="module")
def repaired(tmp_path_factory):
    """The hall walk as a reader would give it after dropping rows: one warning in ``Trace.warnings``."""
    from pdr.io import read_trace
    from pdr.io.native import write_trace

    p = tmp_path_factory.mktemp("rep") / "repaired.pdr.zip"
    write_trace(dataclasses.replace(read_trace(HALL), warnings=(REPAIR,)), p)
    return p


def _errors(err):
    return [ln for ln in err.splitlines() if ln.startswith("error:")]


# ----------------------------------------------------------------------------- item 6: batches


def test_evaluate_scores_every_good_trace_and_lists_the_bad_ones(bad, capsys):
    argv = ["evaluate", HALL, bad["empty"], POCKET, bad["garbage"], bad["no_truth"], bad["no_acc"]]
    code, out, err = _run(argv, capsys)
    assert code == 2
    assert "pooled (2 traces)" in out  # both good walks scored, in spite of the four bad files
    errs = _errors(err)
    assert len(errs) == 5
    assert errs[0] == f"error: {bad['empty']}: empty file, expected a recording"
    assert errs[1].startswith(f"error: {bad['garbage']}: unknown trace format")
    assert errs[2] == (f"error: {bad['no_truth']}: expected a trace with ground truth (positions or steps), "
                       "found none")
    assert errs[3].startswith(f"error: {bad['no_acc']}: ") and "accelerometer" in errs[3]
    assert errs[4] == "error: 4 of 6 traces failed (listed above); 2 scored"
    # the failures come last: after every warning
    assert err.splitlines()[-5:] == errs


def test_evaluate_json_lists_failures(bad, capsys):
    code, out, err = _run(["evaluate", bad["garbage"], HALL, bad["empty"], POCKET, "--json"], capsys)
    assert code == 2
    d = json.loads(out)
    assert d["pooled"]["traces"] == 2 and [r["name"] for r in d["traces"]] == [str(HALL), str(POCKET)]
    assert [f["file"] for f in d["failures"]] == [str(bad["garbage"]), str(bad["empty"])]
    assert all(set(f) == {"file", "error"} for f in d["failures"])
    assert d["failures"][1]["error"] == "empty file, expected a recording"  # the file is its own field
    assert "\n" not in d["failures"][0]["error"]


def test_evaluate_all_good_is_exit_0_with_no_failures(capsys):
    code, out, err = _run(["evaluate", HALL, POCKET, "--json"], capsys)
    assert code == 0 and json.loads(out)["failures"] == [] and not _errors(err)


def test_evaluate_all_bad(bad, capsys):
    code, out, err = _run(["evaluate", bad["empty"], bad["garbage"]], capsys)
    assert code == 2 and out == ""
    assert _errors(err)[-1] == "error: 2 of 2 traces failed (listed above); 0 scored"
    code, out, err = _run(["evaluate", bad["empty"], bad["garbage"], "--json"], capsys)
    d = json.loads(out)
    assert code == 2 and d["traces"] == [] and d["pooled"]["traces"] == 0 and len(d["failures"]) == 2


def test_evaluate_of_one_bad_file_is_one_line(bad, capsys):
    code, out, err = _run(["evaluate", bad["empty"]], capsys)
    assert code == 2 and out == ""
    assert err.strip().splitlines() == [f"error: {bad['empty']}: empty file, expected a recording"]


def test_evaluate_plots_the_scored_traces_named_by_their_place_on_the_command_line(bad, tmp_path, capsys):
    figs = tmp_path / "figs"
    code, _, err = _run(["evaluate", HALL, bad["empty"], POCKET, "--plot", figs], capsys)
    assert code == 2 and "wrote 5 figures" in err
    names = sorted(p.name for p in figs.iterdir())
    assert names == ["00_hall_hand_error.png", "00_hall_hand_track.png", "02_office_pocket_error.png",
                     "02_office_pocket_track.png", "error_cdf.png"]


def test_an_internal_error_in_one_trace_is_listed_and_exits_1(monkeypatch, capsys):
    import pdr.pipeline.run

    real = pdr.pipeline.run.run_pipeline

    def flaky(trace, *a, **k):
        if "office_pocket" in str(trace.metadata.path):
            raise RuntimeError("boom")
        return real(trace, *a, **k)

    monkeypatch.setattr(pdr.pipeline.run, "run_pipeline", flaky)
    code, out, err = _run(["evaluate", POCKET, HALL], capsys)
    assert code == 1 and "pooled (1 traces)" in out
    assert _errors(err)[0] == f"error: {POCKET}: internal error: RuntimeError: boom"


def test_profile_fits_on_the_walks_that_worked(bad, tmp_path, capsys):
    prof = tmp_path / "me.json"
    argv = ["profile", HALL, bad["empty"], POCKET, bad["garbage"], bad["no_truth"], "--out", prof]
    code, _, err = _run(argv, capsys)
    assert code == 2
    assert json.loads(prof.read_text())["fit"]["walks"] == 2
    assert "; 3 of 5 walks left out (listed below)" in err
    errs = _errors(err)
    assert [e.split(": ")[1] for e in errs[:3]] == [str(bad["empty"]), str(bad["garbage"]), str(bad["no_truth"])]
    assert "expected ground-truth positions, found none" in errs[2]
    assert errs[3] == "error: 3 of 5 walks failed (listed above); the profile is fitted on the other 2"
    # the phone's gyro yaw bias is learnt and said, with the evidence
    d = json.loads(prof.read_text())
    assert re.search(r"gyro yaw bias [+-]\d\.\d\d deg/s \(mean error, smoothed, \d+\.\d\d -> \d+\.\d\d m\)", err)
    assert d["fit"]["gyro_bias"]["mean_m"] <= d["fit"]["gyro_bias"]["mean_m_without"]
    assert re.search(r"gyro scale \d\.\d{3} \(\d+\.\d\d -> \d+\.\d\d m\)", err)  # and its scale
    assert d["fit"]["gyro_scale"]["mean_m"] <= d["fit"]["gyro_scale"]["mean_m_without"]
    # strides only (no pipeline): the same walks are left out
    prof2 = tmp_path / "me2.json"
    code, _, err = _run([*argv[:-1], prof2, "--no-heading-offset", "--no-gyro-bias"], capsys)
    assert code == 2 and json.loads(prof2.read_text())["fit"]["walks"] == 2
    assert len(_errors(err)) == 4 and "gyro yaw bias" not in err and "gyro scale" not in err
    assert json.loads(prof2.read_text())["gyro_bias_deg_s"] == 0.0 and json.loads(prof2.read_text())["gyro_scale"] == 1.0


def test_profile_all_good_and_all_bad(bad, tmp_path, capsys):
    prof = tmp_path / "p.json"
    code, _, err = _run(["profile", HALL, POCKET, "--out", prof], capsys)
    assert code == 0 and not _errors(err) and "left out" not in err
    assert json.loads(prof.read_text())["fit"]["walks"] == 2
    none = tmp_path / "none.json"
    code, _, err = _run(["profile", bad["empty"], bad["no_acc"], "--out", none], capsys)
    assert code == 2 and not none.exists()
    assert _errors(err)[-1] == f"error: 2 of 2 walks failed (listed above); no profile fitted, {none} not written"


def test_read_batch_keeps_the_order_and_the_good_files(bad):
    from pdr.commands._common import Failure, read_batch

    got = read_batch([HALL, bad["empty"], POCKET])
    assert [p for p, _ in got] == [str(HALL), str(bad["empty"]), str(POCKET)]
    assert isinstance(got[0][1], Trace) and isinstance(got[2][1], Trace)
    assert got[1][1] == Failure(str(bad["empty"]), "empty file, expected a recording")


# ----------------------------------------------------------------------------- item 7: outputs vs inputs


def _refused(code, out, err, opt, target, inp=None):
    assert code == 2 and out == ""
    assert err.strip().splitlines() == [f"error: {opt} {target}: refusing to write over the input {inp or target}"]


@pytest.fixture
def walk(tmp_path):
    p = tmp_path / "walk.pdr.zip"
    shutil.copy(HALL, p)
    return p


def test_track_refuses_to_write_over_its_inputs(walk, tmp_path, capsys):
    before = walk.read_bytes()
    _refused(*_run(["track", walk, "--out", walk], capsys), "--out", walk)
    # the same file under another name: a symbolic link, a path through '..'
    link = tmp_path / "link.json"
    link.symlink_to(walk)
    _refused(*_run(["track", walk, "--out", link], capsys), "--out", link, walk)
    (tmp_path / "sub").mkdir()
    dotted = tmp_path / "sub" / ".." / "walk.pdr.zip"
    _refused(*_run(["track", walk, "--out", dotted], capsys), "--out", dotted, walk)
    assert walk.read_bytes() == before
    # the other inputs: calibration, profile, map, device profile
    cal = tmp_path / "cal.json"
    cal.write_text("{}")
    _refused(*_run(["track", walk, "--calibration", cal, "--out", cal], capsys), "--out", cal)
    prof = tmp_path / "prof.json"
    prof.write_text("{}")
    _refused(*_run(["track", walk, "--profile", prof, "--out", prof], capsys), "--out", prof)
    plan = tmp_path / "plan.geojson"
    shutil.copy(maps_dir() / "hall.geojson", plan)
    _refused(*_run(["track", walk, "--map", plan, "--out", plan], capsys), "--out", plan)
    _refused(*_run(["track", walk, "--device-profile", walk], capsys), "--device-profile", walk)
    dev = tmp_path / "dev.json"
    code, out, err = _run(["track", walk, "--device-profile", dev, "--out", dev], capsys)
    assert code == 2 and err.strip() == f"error: --device-profile {dev}: refusing to write over --out {dev}, the same file"
    assert cal.read_text() == prof.read_text() == "{}" and walk.read_bytes() == before


def test_track_refuses_the_map_a_trace_brings_along(tmp_path, capsys):
    from pdr.io import read_trace
    from pdr.io.native import write_trace

    plan = tmp_path / "plan.geojson"
    shutil.copy(maps_dir() / "hall.geojson", plan)
    tr = read_trace(HALL)
    md = dataclasses.replace(tr.metadata, extra={**tr.metadata.extra, "map_file": str(plan)})
    walk = tmp_path / "w.pdr.zip"
    write_trace(Trace(dict(tr.sensors), md, tr.truth), walk)
    before = plan.read_bytes()
    # a trace names only shipped plans (any other comes from --map: a file is untrusted), so the
    # plan is an input here through --map
    _refused(*_run(["track", walk, "--map", plan, "--out", plan], capsys), "--out", plan)
    assert plan.read_bytes() == before


def test_calibrate_refuses_to_write_over_its_trace(walk, tmp_path, capsys):
    before = walk.read_bytes()
    _refused(*_run(["calibrate", walk, "--out", walk], capsys), "--out", walk)
    as_png = tmp_path / "walk.png"  # a recording is read by its content, whatever its name
    shutil.copy(HALL, as_png)
    _refused(*_run(["calibrate", as_png, "--out", tmp_path / "c.json", "--plot", as_png], capsys),
             "--plot", as_png)
    both = tmp_path / "both.png"
    code, _, err = _run(["calibrate", walk, "--out", both, "--plot", both], capsys)
    assert code == 2 and err.strip() == f"error: --plot {both}: refusing to write over --out {both}, the same file"
    assert walk.read_bytes() == before and as_png.read_bytes() == before and not both.exists()


def test_profile_refuses_to_write_over_any_of_its_walks(walk, tmp_path, capsys):
    before = walk.read_bytes()
    _refused(*_run(["profile", POCKET, walk, "--out", walk], capsys), "--out", walk)
    cal = tmp_path / "cal.json"
    cal.write_text("{}")
    _refused(*_run(["profile", walk, "--calibration", cal, "--out", cal], capsys), "--out", cal)
    assert walk.read_bytes() == before and cal.read_text() == "{}"


def test_map_refuses_to_draw_over_its_plan(tmp_path, capsys):
    plan = tmp_path / "plan.png"  # the check comes before the plan is read, whatever its name
    shutil.copy(maps_dir() / "hall.geojson", plan)
    _refused(*_run(["map", plan, "--plot", plan], capsys), "--plot", plan)
    venue = tmp_path / "museum.imdf"
    shutil.copytree(maps_dir() / "museum.imdf", venue)
    fig = venue / "unit.png"
    code, out, err = _run(["map", venue, "--plot", fig], capsys)
    assert code == 2 and err.strip() == f"error: --plot {fig}: refusing to write into the input folder {venue}"
    assert not fig.exists()


def test_evaluate_refuses_figures_over_or_into_its_inputs(walk, tmp_path, capsys):
    figs = tmp_path / "figs"
    figs.mkdir()
    cal = figs / "00_walk_track.png"  # an input where a figure would go
    cal.write_text("{}")
    _refused(*_run(["evaluate", walk, "--calibration", cal, "--plot", figs], capsys), "--plot", cal)
    assert cal.read_text() == "{}"
    venue = tmp_path / "museum.imdf"
    shutil.copytree(maps_dir() / "museum.imdf", venue)
    code, out, err = _run(["evaluate", walk, "--map", venue, "--plot", venue], capsys)
    assert code == 2 and err.strip() == f"error: --plot {venue}: refusing to write into the input folder {venue}"


def test_simulate_refuses_to_write_over_its_map(tmp_path, capsys):
    plan = tmp_path / "plan.pdr.zip"
    shutil.copy(maps_dir() / "office.geojson", plan)
    before = plan.read_bytes()
    _refused(*_run(["simulate", "--map", plan, "--out", plan], capsys), "--out", plan)
    assert plan.read_bytes() == before


def test_demo_refuses_to_write_over_its_trace_or_map(tmp_path, capsys):
    as_png = tmp_path / "walk.png"
    shutil.copy(HALL, as_png)
    before = as_png.read_bytes()
    _refused(*_run(["demo", "--trace", as_png, "--out", as_png], capsys), "--out", as_png)
    plan = tmp_path / "plan.svg"
    shutil.copy(maps_dir() / "hall.geojson", plan)
    _refused(*_run(["demo", "--map", plan, "--out", plan], capsys), "--out", plan)
    assert as_png.read_bytes() == before


def test_check_outputs_lets_new_files_beside_the_inputs_through(tmp_path):
    from pdr.commands._common import check_outputs

    a = tmp_path / "a.pdr.zip"
    a.write_bytes(b"x")
    check_outputs([("--out", tmp_path / "a.json"), ("--plot", None)], [a, None, tmp_path / "missing"])
    check_outputs([("--plot", tmp_path)], [a], folders=["--plot"])  # the folder holding an input: fine


# ----------------------------------------------------------------------------- item 8: fallbacks said


def _warnings(err):
    return [ln for ln in err.splitlines() if ln.startswith("warning:")]


def test_reader_repairs_are_warnings_in_every_command(repaired, tmp_path, capsys):
    line = f"warning: {repaired}: {REPAIR}"
    runs = {
        "track": ["track", repaired],
        "evaluate": ["evaluate", repaired, HALL],
        "profile": ["profile", repaired, "--out", tmp_path / "p.json"],
        "demo": ["demo", "--trace", repaired, "--out", tmp_path / "d.png"],
        "calibrate": ["calibrate", repaired, "--out", tmp_path / "c.json"],
        "info --json": ["info", repaired, "--json"],
    }
    for name, argv in runs.items():
        code, _, err = _run(argv, capsys)
        assert code == 0, (name, err)
        assert _warnings(err).count(line) == 1, (name, err)
    code, out, err = _run(["info", repaired], capsys)  # the table lists them itself
    assert code == 0 and REPAIR in out and REPAIR not in err


def test_a_refused_online_calibration_is_a_warning(capsys, tmp_path):
    code, out, err = _run(["track", HALL, "--online-calibration", "ellipsoid"], capsys)
    assert code == 0 and json.loads(out)["info"]["calibration"]["used"] is False
    w = [ln for ln in _warnings(err) if "--online-calibration" in ln]
    assert len(w) == 1
    assert w[0].startswith(f"warning: {HALL}: --online-calibration ellipsoid not applicable: no tumble / figure-eight")
    assert w[0].endswith("; the OS-calibrated stream is used")
    assert w[0].count(str(HALL)) == 1  # the file named once
    for argv in (["evaluate", HALL, POCKET], ["profile", HALL, POCKET, "--out", tmp_path / "p.json"]):
        code, _, err = _run([*argv, "--online-calibration", "ellipsoid"], capsys)
        assert code == 0, err
        for f in (HALL, POCKET):
            assert sum(ln.startswith(f"warning: {f}: --online-calibration ellipsoid ")
                       and (" refused: " in ln or " not applicable: " in ln) for ln in _warnings(err)) == 1, err


def test_an_ignored_online_calibration_is_a_warning(tmp_path, capsys):
    from pdr.calibration import MagCalibration

    cal = tmp_path / "cal.json"
    MagCalibration(method="sphere", hard_iron_ut=np.zeros(3), soft_iron=np.eye(3)).save(cal)
    code, _, err = _run(["track", HALL, "--calibration", cal, "--online-calibration", "sphere"], capsys)
    assert code == 0 and "warning: --online-calibration sphere ignored: --calibration given" in err
    # with no magnetometer used, even a method fitted on --calibration-from's recording is not applied
    code, _, err = _run(["track", HALL, "--calibration-from", HALL, "--online-calibration", "conic2d",
                         "--heading", "gyro"], capsys)
    assert code == 0 and "ignored: --heading gyro uses no magnetometer" in err, err


def test_pipeline_warnings_are_printed_once_per_file(monkeypatch, tmp_path, capsys):
    import pdr.pipeline.run

    real = pdr.pipeline.run.run_pipeline

    def compass_refused(*a, **k):
        res = real(*a, **k)
        res.info.setdefault("warnings", []).append(COMPASS)
        return res

    monkeypatch.setattr(pdr.pipeline.run, "run_pipeline", compass_refused)
    for argv, files in (
        (["track", HALL], [HALL]),
        (["evaluate", HALL, POCKET], [HALL, POCKET]),
        (["profile", HALL, POCKET, "--out", tmp_path / "p.json"], [HALL, POCKET]),
        (["demo", "--out", tmp_path / "d.png"], [HALL]),  # two runs of the same walk: said once
    ):
        code, _, err = _run(argv, capsys)
        assert code == 0, err
        for f in files:
            assert _warnings(err).count(f"warning: {f}: {COMPASS}") == 1, (argv, err)


def test_a_real_pipeline_warning_reaches_stderr(capsys):
    code, _, err = _run(["evaluate", HALL, "--declination", "none"], capsys)
    assert code == 0
    assert any(ln.startswith(f"warning: {HALL}: no declination") for ln in _warnings(err))


def test_run_warnings_text():
    from types import SimpleNamespace

    from pdr.commands._common import run_warnings

    tr = SimpleNamespace(warnings=("w.txt: line 5: dropped", "gyro: sorted"), metadata=SimpleNamespace(path="w.txt"))
    res = SimpleNamespace(refiner=None, info={
        "warnings": ["gyro: sorted", "the start point 1.00,2.00 lies outside the walkable area"],
        "magnetometer": "raw",
        "calibration": {"method": "auto", "used": False, "reason": "w.txt: too few samples"},
    })
    assert run_warnings(tr, res, "w.txt") == [
        "w.txt: line 5: dropped",
        "w.txt: gyro: sorted",
        "w.txt: the start point 1.00,2.00 lies outside the walkable area",
        "w.txt: the online calibration of the raw magnetometer (auto, chosen as no --calibration was given) "
        "refused: too few samples; the raw magnetometer is used without a calibration",
    ]
    res.info["calibration"]["used"] = True
    assert run_warnings(None, res, "w.txt")[-1].endswith("walkable area")



def test_reader_repairs_are_said_before_a_failure(repaired, tmp_path, capsys):
    from pdr.io import read_trace
    from pdr.io.native import write_trace

    tr = read_trace(repaired)
    p = tmp_path / "rep_no_acc.pdr.zip"
    write_trace(Trace({GYRO: tr[GYRO]}, tr.metadata, tr.truth, warnings=tr.warnings), p)
    code, _, err = _run(["track", p], capsys)
    lines = err.strip().splitlines()
    assert code == 2 and lines[0] == f"warning: {p}: {REPAIR}" and lines[-1].startswith("error:")
