"""run_pipeline = finish_track(prepare_track(...)); one preparation serves several positioners and biases."""

from __future__ import annotations

import numpy as np

from pdr.floorplan import load_floorplan
from pdr.io import read_trace
from pdr.pipeline.run import PipelineConfig, finish_track, prepare_track, run_pipeline
from pdr.resources import maps_dir, traces_dir


def _walk():
    return read_trace(traces_dir() / "hall_hand.pdr.zip"), load_floorplan(maps_dir() / "hall.geojson")


def test_prepare_then_finish_is_run_pipeline():
    tr, fp = _walk()
    a = run_pipeline(tr, PipelineConfig(), fp)
    b = finish_track(prepare_track(tr, PipelineConfig(), fp))
    np.testing.assert_array_equal(a.x_m, b.x_m)
    np.testing.assert_array_equal(a.heading_deg, b.heading_deg)
    assert a.start_xy_m == b.start_xy_m and a.info == b.info


def test_one_preparation_two_positioners_and_a_bias():
    tr, fp = _walk()
    prep = prepare_track(tr, PipelineConfig(), fp)
    dr = finish_track(prep)
    mm = finish_track(prep, "map-match")
    assert mm.positioner_report is not None and dr.positioner_report is None
    biased = finish_track(prep, heading_offset_deg=10.0)
    d = (biased.heading_deg - dr.heading_deg + 180.0) % 360.0 - 180.0
    np.testing.assert_allclose(d, 10.0, atol=1e-9)
    # the bias turns the walk: after L metres straight the end moves by about L × 10° in radians
    assert np.hypot(biased.x_m[-1] - dr.x_m[-1], biased.y_m[-1] - dr.y_m[-1]) > 1.0
    noisy = finish_track(prep, heading_noise_deg=5.0, seed=1)
    again = finish_track(prep, heading_noise_deg=5.0, seed=1)
    np.testing.assert_array_equal(noisy.heading_deg, again.heading_deg)
    assert 2.0 < np.std((noisy.heading_deg - dr.heading_deg + 180) % 360 - 180) < 8.0
    assert "match" not in dr.info  # each result has its own info
