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


def test_the_stages_chain_by_their_typed_results():
    """prepare_track = motion -> heading -> start -> step input, each stage fed only the earlier results."""
    from pdr.heading.estimate import estimate_heading
    from pdr.motion.prepare import prepare_motion
    from pdr.position.prepare import position_input, resolve_start

    tr, fp = _walk()
    cfg = PipelineConfig()
    prep = prepare_track(tr, cfg, fp)
    motion = prepare_motion(tr, cfg)
    assert motion.carry == "hand" and motion.axis_device is None and motion.t_s.shape == (len(motion.up),)
    np.testing.assert_allclose(np.linalg.norm(motion.up, axis=1), 1.0, atol=1e-12)
    from pdr.calibration.choose import choose_calibration

    cal, cal_info, _ = choose_calibration(tr, cfg)
    assert cal_info == prep.info.get("calibration")
    hd = estimate_heading(tr, motion, cfg, fp, cal)
    np.testing.assert_array_equal(hd.heading_rad, prep.heading.heading_rad)
    info: dict = {}
    start = resolve_start(tr, cfg, fp, float(motion.t_s[0]), info)
    assert start.frame == prep.frame and start.xy_m == prep.steps.start_xy_m
    from pdr.motion.stride import StrideProfile

    start2, st = position_input(tr, motion, hd, StrideProfile.default(cfg.stride_model), cfg, fp, None, {})
    assert start2 == start
    np.testing.assert_array_equal(st.t_s, prep.steps.t_s)
    np.testing.assert_array_equal(st.heading_rad, prep.steps.heading_rad)
    np.testing.assert_array_equal(st.stride_m, prep.steps.stride_m)


def test_a_pocket_walk_takes_the_motion_stages_axis_and_offsets():
    from pdr.motion.prepare import prepare_motion

    tr = read_trace(traces_dir() / "office_pocket.pdr.zip")
    motion = prepare_motion(tr, PipelineConfig())
    assert motion.carry == "pocket" and motion.axis_device is not None
    assert motion.step_offsets_rad.shape == (len(motion.steps),) and motion.pocket_offset_deg is not None
    prep = prepare_track(tr, PipelineConfig())
    assert prep.heading.carry == "pocket" and prep.info["pocket_offset_deg"] == motion.pocket_offset_deg
    assert prep.heading.axis_device == motion.axis_device
    hand = prepare_motion(tr, PipelineConfig(carry="hand"))
    assert hand.carry == "hand" and hand.axis_device is None and not hand.step_offsets_rad.any()
