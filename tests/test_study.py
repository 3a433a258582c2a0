"""The end-to-end study (pdr.study.run, pdr study) and the runner it shares with evaluate / profile (pdr.study.runner)."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from pdr.cli import main
from pdr.errors import ConfigError
from pdr.study.report import summarize
from pdr.study.run import SensitivityConfig, StudyConfig, StudyTask, load_study_config, run_study, study_trace
from pdr.study.runner import TaskError, check_scheduler, run_tasks

IRON = ["--hard-iron", "25,-15,10", "--soft-iron", "1.1,0.05,0,0.05,0.9,0,0,0,1.0"]


@pytest.fixture(scope="module")
def walks(tmp_path_factory):
    """Two short simulated walks on the office plan (hard and soft iron), and a file that is no trace."""
    d = tmp_path_factory.mktemp("study") / "simulated"
    d.mkdir()
    for seed in (1, 2):
        assert main(["simulate", "--map", "maps/office.geojson", "--duration-s", "30", "--rate-hz", "50",
                     "--seed", str(seed), *IRON, "--out", str(d / f"walk{seed}.pdr.zip")]) == 0
    bad = d.parent / "broken.txt"
    bad.write_text("this is no recording\n")
    return d, bad


@pytest.fixture(scope="module")
def straight(tmp_path_factory):
    """A noise-free straight walk of 60 m due east in open space."""
    p = tmp_path_factory.mktemp("straight") / "straight.pdr.zip"
    assert main(["simulate", "--route", "0,0;60,0", "--rate-hz", "50", "--noise-free", "--stops", "0",
                 "--out", str(p)]) == 0
    return p


TINY = StudyConfig(calibrations=("os", "ellipsoid"), headings=("fusion",), declinations=(True, False),
                   map_matching=(False, True), particles=200,
                   sensitivity=SensitivityConfig(bias_deg=(0.0, 5.0, 10.0), noise_deg=(0.0, 10.0), noise_seeds=2))


def _tasks(walks, cfg=TINY):
    d, bad = walks
    paths = [str(d / "walk1.pdr.zip"), str(bad), str(d / "walk2.pdr.zip")]
    return [StudyTask(path=p, group="simulated", config=cfg) for p in paths]


def _summary(outcomes):
    return summarize(TINY, [o.value for o in outcomes if o.ok],
                     [{"file": str(i), "error": str(o.error)} for i, o in enumerate(outcomes) if not o.ok])


def test_three_ways_of_running_give_identical_results(walks):
    distributed = pytest.importorskip("distributed")
    tasks = _tasks(walks)
    one = run_study(tasks, jobs=1)
    two = run_study(tasks, jobs=2)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as lc:
        # by its address, as `pdr study --scheduler tcp://...` does (no client of this process's own)
        dask = run_study(tasks, scheduler=lc.scheduler_address)
    # the failing trace is reported (as itself, with its reason) and the others are studied
    for out in (one, two, dask):
        assert [o.ok for o in out] == [True, False, True]
        assert "unknown trace format" in str(out[1].error)
    a, b, c = (json.dumps(_summary(x), sort_keys=True, default=str) for x in (one, two, dask))
    assert a == b == c
    for x, y in zip(one, dask, strict=True):
        if x.ok:
            for cell in x.value.cells:
                np.testing.assert_array_equal(x.value.cells[cell].get("err_m"), y.value.cells[cell].get("err_m"))


def _boom(x):
    if x == 2:
        raise ValueError("two is refused")
    return x * x


def test_runner_keeps_the_order_and_returns_failures():
    for kw in ({"jobs": 1}, {"jobs": 2, "start_method": "spawn"}):
        out = run_tasks(_boom, [0, 1, 2, 3], **kw)
        assert [o.index for o in out] == [0, 1, 2, 3]
        assert [o.value for o in out] == [0, 1, None, 9]
        assert isinstance(out[2].error, ValueError) and "two is refused" in str(out[2].error)
    with pytest.raises(ConfigError, match="--jobs"):
        run_tasks(_boom, [1], jobs=0)
    assert TaskError("x").args == ("x",)


@pytest.mark.parametrize("address", ["localhost:8786", "http://h:1", "tcp://host", "tcp://:80", "tcp://h:99999"])
def test_bad_scheduler_address_is_refused(address):
    with pytest.raises(ConfigError, match="--scheduler: expected a Dask scheduler address"):
        check_scheduler(address)


def test_declination_off_is_a_constant_offset_of_the_declination_on_preparation(walks):
    from pdr.io import read_trace
    from pdr.pipeline.run import PipelineConfig, finish_track, prepare_track, run_pipeline

    path = walks[0] / "walk1.pdr.zip"
    tr = read_trace(path)
    from pdr.floorplan import load_floorplan
    from pdr.pipeline.run import resolve_map

    fp = load_floorplan(resolve_map(tr, path)[0])
    for heading in ("fusion", "compass"):
        cfg = PipelineConfig(calibration_method="sphere", heading_source=heading)
        prep = prepare_track(tr, cfg, fp)
        decl = prep.info["declination_deg"]
        assert abs(decl) > 1.0  # the walk's place has a declination worth testing
        off = finish_track(prep, heading_offset_deg=-decl)
        none = run_pipeline(tr, cfg.replace(declination=None), fp)
        np.testing.assert_allclose(off.x_m, none.x_m, atol=1e-9)
        np.testing.assert_allclose(off.y_m, none.y_m, atol=1e-9)


def test_refusals_are_counted_per_method_with_their_reasons(walks):
    from pdr.io import read_trace
    from pdr.pipeline.run import PipelineConfig, prepare_track

    tasks = [t for t in _tasks(walks) if t.path.endswith(".zip")]
    res = [study_trace(t) for t in tasks]
    s = summarize(TINY, res)
    # independently: what the pipeline records for each walk
    refused = {}
    for t in tasks:
        tr = read_trace(t.path)
        for m in TINY.calibrations:
            info = prepare_track(tr, PipelineConfig(calibration_method=m, heading_source="fusion")).info["calibration"]
            refused[m] = refused.get(m, 0) + (not info["used"])
    assert refused["ellipsoid"] == 2  # a walk covers too little of the sphere for an ellipsoid
    for m in TINY.calibrations:
        r = s["refusals"][m]
        assert (r["walks"], r["refused"]) == (2, refused[m])
        assert sum(v["count"] for v in r["reasons"].values()) >= r["refused"]
    assert any("sphere of directions" in k for k in s["refusals"]["ellipsoid"]["reasons"])
    # fallback "skip": the refused method's cells are left out, not scored as the OS stream
    skip = StudyConfig(**{**TINY.__dict__, "fallback": "skip"})
    r = study_trace(StudyTask(path=tasks[0].path, group="g", config=skip))
    assert all(c.get("skipped") for k, c in r.cells.items() if k[0] == "ellipsoid")
    assert all("stats" in c for k, c in r.cells.items() if k[0] == "os")


def test_sensitivity_slope_of_a_straight_walk(straight):
    from pdr.io import read_trace
    from pdr.pipeline.run import PipelineConfig, run_pipeline
    from pdr.position.track import truth_xy

    cfg = StudyConfig(calibrations=("os",), headings=("fusion",), declinations=(True,), map_matching=(False,),
                      sensitivity=SensitivityConfig(bias_deg=(0.0, 2.0, 4.0, 6.0, 8.0, 10.0), noise_deg=(0.0,)))
    r = study_trace(StudyTask(path=str(straight), group="straight", config=cfg))
    s = summarize(cfg, [r])["sensitivity"]["groups"]["straight"]
    # independently: the unbiased track turned about its start by each bias, scored at the last truth point
    tr = read_trace(straight)
    tt, txy, _, _ = truth_xy(tr, None)
    res = run_pipeline(tr, PipelineConfig(calibration_method="os", heading_source="fusion"))
    v = res.position_at(tt[-1:])[0] - txy[0]
    length = float(np.sum(np.hypot(*np.diff(txy, axis=0).T)))
    fin = []
    for b in np.radians(cfg.sensitivity.bias_deg):
        # a heading clockwise from north turned by +b: (x, y) -> (x cos b + y sin b, -x sin b + y cos b)
        w = np.array([v[0] * math.cos(b) + v[1] * math.sin(b), -v[0] * math.sin(b) + v[1] * math.cos(b)])
        fin.append(float(np.hypot(*(txy[0] + w - txy[-1]))))
    expect = 100.0 * np.polyfit(cfg.sensitivity.bias_deg, fin, 1)[0] / length
    assert s["final_pct_per_deg"] == pytest.approx(expect, rel=0.02)
    # ~1.75 %/deg for a track that ends on the truth; this one ends 5 m off (the simulated walk's own 3° heading
    # error), which the bias first partly cancels: 1.47 %/deg
    assert s["final_pct_per_deg"] == pytest.approx(100 * math.pi / 180, rel=0.2)
    assert s["mean_over_final"] == pytest.approx(0.5, abs=0.1)  # the mean error grows half as fast


def test_study_command_writes_a_self_contained_report_and_lists_the_failure(walks, tmp_path, capsys):
    d, bad = walks
    toml = tmp_path / "tiny.toml"
    toml.write_text('[grid]\ncalibration = ["os", "paper-hv"]\nheading = ["compass"]\nmap_matching = [false]\n'
                    '[sensitivity]\nbias_deg = [0, 10]\nnoise_deg = [0, 20]\nnoise_seeds = 1\n')
    out = tmp_path / "report"
    code = main(["study", str(d), str(bad), "--config", str(toml), "--out", str(out), "--jobs", "2"])
    err = capsys.readouterr().err
    assert code == 2
    assert f"error: {bad}: " in err and "1 of 3 traces failed" in err
    for f in ("report.md", "report.html", "results.json", "cdf_calibration.png", "sensitivity.png", "tracks.png"):
        assert (out / f).is_file(), f
    page = (out / "report.html").read_text()
    assert "data:image/png;base64," in page
    assert not re.search(r"(src|href)\s*=\s*[\"'](?!data:)", page)
    assert "http://" not in page and "https://" not in page and "<link" not in page and "<script" not in page
    res = json.loads((out / "results.json").read_text())
    assert res["failures"][0]["file"] == str(bad)
    assert res["command"].startswith("pdr study ") and res["versions"]["numpy"]
    assert {t["group"] for t in res["traces"]} == {"simulated"}
    assert [x["calibration"] for x in res["ranking"]["simulated"]["compass"]]  # the ranking is there
    md = (out / "report.md").read_text()
    assert "paper-hv *paper*" in md and "Refused calibrations" in md
    # no writing over an input
    assert main(["study", str(d), "--out", str(d)]) == 2
    assert "refusing to write" in capsys.readouterr().err


@pytest.mark.parametrize("text, what", [
    ("[grid\ncalibration = 1", "invalid TOML"),
    ('[grid]\ncalibration = ["os", "magic"]', "grid.calibration: expected one of"),
    ('[grid]\nheading = ["sun"]', "grid.heading: expected one of"),
    ('[gird]\n', "expected keys grid, options, sensitivity, found gird"),
    ('[sensitivity]\nbias_deg = [0]', "at least two biases"),
])
def test_bad_config_is_one_line_exit_2(walks, tmp_path, capsys, text, what):
    toml = tmp_path / "bad.toml"
    toml.write_text(text)
    with pytest.raises(ConfigError, match=re.escape(what)):
        load_study_config(toml)
    assert main(["study", str(walks[0]), "--config", str(toml), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(toml) in err and what.split(":")[-1].strip()[:10] in err


def test_bad_scheduler_is_one_line_exit_2(walks, tmp_path, capsys):
    assert main(["study", str(walks[0]), "--scheduler", "localhost", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--scheduler" in err and "tcp://HOST:PORT" in err


def test_the_library_prints_nothing(walks, capsys):
    run_study(_tasks(walks, StudyConfig(calibrations=("os",), headings=("compass",), declinations=(True,),
                                        map_matching=(False,))), jobs=1)
    out = capsys.readouterr()
    assert out.out == "" and out.err == ""


def test_evaluate_and_profile_with_jobs_print_the_same(walks, tmp_path, capsys):
    d, bad = walks
    files = [str(d / "walk1.pdr.zip"), str(bad), str(d / "walk2.pdr.zip")]
    got = []
    for jobs in ("1", "2"):
        code = main(["evaluate", *files, "--json", "--jobs", jobs])
        got.append((code, capsys.readouterr()))
    assert got[0][0] == got[1][0] == 2
    assert got[0][1].out == got[1][1].out and got[0][1].err == got[1][1].err
    got = []
    for jobs in ("1", "2"):
        p = tmp_path / f"prof{jobs}.json"
        code = main(["profile", *files, "--out", str(p), "--jobs", jobs])
        got.append((code, p.read_text(), capsys.readouterr().err.replace(str(p), "P")))
    assert got[0] == got[1]
    assert main(["evaluate", files[0], "--jobs", "0"]) == 2


@pytest.fixture(scope="module")
def eight_walk(tmp_path_factory):
    """A walk that begins with a figure-eight (as the IPIN logfiles do): no flat turn."""
    p = tmp_path_factory.mktemp("eight") / "eight.pdr.zip"
    assert main(["simulate", "--map", "maps/office.geojson", "--duration-s", "60", "--rate-hz", "50", "--seed", "3",
                 "--calibration-motion", "15", *IRON, "--out", str(p)]) == 0
    return p


def test_each_method_is_scored_on_its_own_data_as_fitted_and_as_a_user_gets_it(eight_walk):
    cfg = StudyConfig(calibrations=("none", "paper-hv", "ellipsoid", "os"), headings=("compass",),
                      declinations=(True,), map_matching=(False,),
                      sensitivity=SensitivityConfig(calibration="os", heading="compass", bias_deg=(0.0, 5.0),
                                                    noise_deg=(0.0,), noise_seeds=1))
    r = study_trace(StudyTask(path=str(eight_walk), group="g", config=cfg))
    assert "tumble / figure-eight" in r.calibration_data and r.heading_truth
    cell = lambda c: (c, "compass", True, False)  # noqa: E731
    # the paper's (a) needs a flat turn: not applicable, never scored with another method's numbers
    assert r.calibration["paper-hv"]["status"] == "not-applicable"
    assert "not_applicable" in r.cells_fitted[cell("paper-hv")]
    # the ellipsoid is fitted on the figure-eight and accepted; "none" is the raw stream, never refused
    assert r.calibration["ellipsoid"]["status"] == "accepted" and r.calibration["ellipsoid"]["window"]["kind"] == "tumble"
    assert r.calibration["none"]["status"] == "accepted"
    assert r.cells_fitted[cell("ellipsoid")] is r.cells[cell("ellipsoid")]
    # the raw field is no compass: clearly worse than the ellipsoid, in path and in heading
    e, n = r.cells[cell("ellipsoid")], r.cells[cell("none")]
    assert n["stats"]["median_m"] > 2 * e["stats"]["median_m"]
    assert n["heading"]["rms_deg"] > 3 * e["heading"]["rms_deg"]
    s = summarize(cfg, [r])
    names = [x["calibration"] for x in s["ranking"]["g"]["compass"]]
    assert "paper-hv" not in names and "ellipsoid" in names
    assert any(x["calibration"] == "paper-hv" for x in s["not_applicable"]["g"])


def test_study_format_reads_every_recording_as_named(walks, tmp_path, capsys):
    """``--format`` skips detection, as in the other commands: a wrong one fails each file with the reader's reason."""
    d, _ = walks
    toml = tmp_path / "tiny.toml"
    toml.write_text('[grid]\ncalibration = ["os"]\nheading = ["compass"]\nmap_matching = [false]\n'
                    '[sensitivity]\nbias_deg = [0, 10]\nnoise_deg = [0, 20]\nnoise_seeds = 1\n')
    code = main(["study", str(d), "--config", str(toml), "--format", "ipin", "--out", str(tmp_path / "wrong")])
    err = capsys.readouterr().err
    assert code == 2 and "2 of 2 traces failed" in err and "ipin" in err.lower()
    code = main(["study", str(d), "--config", str(toml), "--format", "pdr", "--out", str(tmp_path / "right")])
    assert code == 0, capsys.readouterr().err
