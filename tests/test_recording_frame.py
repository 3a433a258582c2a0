"""A simulated walk scores in its own frame without its plan file, and says so (issue 19: no silently wrong frame).

It carries its plan inside (``map_geojson`` with its SHA-256): any command without ``--map`` uses that
copy; an edited copy is not used, and the walk then names its missing plan and ``--map``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from pdr.floorplan import load_floorplan
from pdr.pipeline.evaluate import evaluate_one
from pdr.pipeline.place import recorded_map_north_deg
from pdr.pipeline.run import PipelineConfig, run_pipeline
from pdr.resources import maps_dir
from pdr.simulate import SimConfig, simulate_walk


def _walk(tmp_path):
    plan = tmp_path / "elsewhere.geojson"
    plan.write_bytes((maps_dir() / "office.geojson").read_bytes())  # map north 28°
    fp = load_floorplan(plan)
    return simulate_walk(fp, SimConfig(seed=3, duration_s=90)), fp


def test_without_its_plan_the_walk_scores_as_with_it(tmp_path):
    tr, fp = _walk(tmp_path)
    assert recorded_map_north_deg(tr) == 28.0
    with_plan = run_pipeline(tr, PipelineConfig(), fp)
    without = run_pipeline(tr, PipelineConfig())
    assert without.heading_reference == with_plan.heading_reference == "grid"
    np.testing.assert_allclose(without.heading_deg, with_plan.heading_deg, atol=1e-9)
    e_with, e_without = evaluate_one(tr, with_plan, fp), evaluate_one(tr, without)
    np.testing.assert_allclose(e_without.err_m, e_with.err_m, atol=1e-6)
    assert np.mean(e_with.err_m) < 10.0
    note = [w for w in without.info["warnings"] if "map north the recording was made in (28°" in w]
    assert note and "elsewhere.geojson was not given (a path inside a recording is never opened): give --map" in note[0]


def test_only_a_simulated_walk_brings_a_map_north():
    tr, _ = _walk_shipped()
    real = dataclasses.replace(tr, metadata=dataclasses.replace(tr.metadata, source_format="sensorlogger"))
    assert recorded_map_north_deg(real) is None
    bad = dataclasses.replace(tr, metadata=dataclasses.replace(tr.metadata, extra={**tr.metadata.extra,
                                                                                  "map_north_deg": "28"}))
    assert recorded_map_north_deg(bad) is None
    assert run_pipeline(tr, PipelineConfig(map_north_deg=10.0)).info.get("map_north_deg") == 10.0


def _walk_shipped():
    fp = load_floorplan(maps_dir() / "office.geojson")
    return simulate_walk(fp, SimConfig(seed=1, duration_s=30)), fp


def _cli(argv, capsys):
    from pdr.cli import main

    code = main([str(a) for a in argv])
    return code, *capsys.readouterr()


def test_a_walk_carries_its_plan_and_scores_with_it_anywhere(tmp_path, capsys):
    """Simulated in one folder, evaluated from another with no --map: the plan it carries is used, as --map is."""
    import json
    import shutil

    made, other = tmp_path / "made", tmp_path / "other"
    made.mkdir(), other.mkdir()
    plan = made / "mine.geojson"
    plan.write_bytes((maps_dir() / "office.geojson").read_bytes())
    assert _cli(["simulate", "--map", plan, "--duration-s", "60", "--out", made / "w.pdr.zip"], capsys)[0] == 0
    shutil.move(made / "w.pdr.zip", other / "w.pdr.zip")
    shutil.rmtree(made)  # the plan's file is gone: only the copy inside the recording is left
    code, out, err = _cli(["evaluate", other / "w.pdr.zip", "--match", "--json"], capsys)
    assert code == 0, err
    carried = json.loads(out)["pooled"]
    assert "no floor plan" not in err and "dead reckoning" not in err
    keep = other / "plan.geojson"
    keep.write_bytes((maps_dir() / "office.geojson").read_bytes())
    code, out, _ = _cli(["evaluate", other / "w.pdr.zip", "--match", "--json", "--map", keep], capsys)
    named = json.loads(out)["pooled"]
    assert code == 0 and carried["mean_m"] == named["mean_m"] and carried["wall_crossings"] == named["wall_crossings"]


def test_an_edited_carried_plan_is_not_used(tmp_path, capsys):
    """A plan text that is not the one its hash was taken of is ignored; the walk says its plan is missing."""
    from pdr.io import read_trace
    from pdr.io.native import write_trace
    from pdr.pipeline.place import carried_plan

    tr, _ = _walk(tmp_path)
    assert carried_plan(tr) is not None and tr.metadata.extra["map_geojson"].startswith("{")
    extra = {**tr.metadata.extra, "map_geojson": tr.metadata.extra["map_geojson"].replace("28", "29", 1)}
    edited = dataclasses.replace(tr, metadata=dataclasses.replace(tr.metadata, extra=extra))
    assert carried_plan(edited) is None
    (tmp_path / "elsewhere.geojson").unlink()
    write_trace(edited, tmp_path / "e.pdr.zip")
    assert carried_plan(read_trace(tmp_path / "e.pdr.zip")) is None
    code, _, err = _cli(["evaluate", tmp_path / "e.pdr.zip"], capsys)
    assert code == 0 and "elsewhere.geojson" in err and "--map" in err
