"""Which north the pipeline's heading is in, with and without a declination."""

from __future__ import annotations

import numpy as np

from pdr.floorplan import load_floorplan
from pdr.frames import angle_diff_deg
from pdr.io import read_trace
from pdr.pipeline.run import PipelineConfig, run_pipeline
from pdr.resources import maps_dir, traces_dir


def test_map_north_applies_even_without_declination():
    tr = read_trace(traces_dir() / "office_pocket.pdr.zip")
    fp = load_floorplan(maps_dir() / "office.geojson")
    assert fp.map_north_deg != 0
    with_decl = run_pipeline(tr, PipelineConfig(), fp)
    without = run_pipeline(tr, PipelineConfig(declination=None), fp)
    assert with_decl.heading_reference == without.heading_reference == "grid"
    decl = with_decl.info["declination_deg"]
    # the two differ by the declination only, not by the map's north angle as well
    d = angle_diff_deg(without.heading_deg, with_decl.heading_deg)
    np.testing.assert_allclose(np.median(d), -decl, atol=0.5)
    assert any("no declination" in w for w in without.info["warnings"])
    assert not any("no declination" in w for w in with_decl.info.get("warnings", []))
