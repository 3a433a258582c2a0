"""A simulated walk scores in its own frame without its plan, and says so (issue 19: no silently wrong frame)."""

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
    assert note and "elsewhere.geojson is not here: give --map" in note[0]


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
