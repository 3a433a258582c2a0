"""run_pipeline = finish_track(prepare_track(...)); one preparation serves several positioners and biases."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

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
    """prepare_track = calibration, motion -> heading -> start -> step input, each stage fed only the earlier results."""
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


def test_the_motion_stage_hands_on_the_strides_and_the_position_stage_imports_no_stage():
    """Each step's stride is the motion stage's; the position stage reads results, never another stage's modules."""
    import ast

    import pdr.position
    from pdr.motion.prepare import prepare_motion
    from pdr.motion.stride import StrideProfile, stride_lengths

    tr, _ = _walk()
    cfg = PipelineConfig(stride_model="frequency")
    motion = prepare_motion(tr, cfg)
    np.testing.assert_array_equal(motion.stride_m, stride_lengths(motion.steps, StrideProfile.default("frequency")))
    assert motion.floor_changes is None and motion.floor_notes == {}  # no barometer
    stages = ("pdr.motion", "pdr.calibration", "pdr.heading", "pdr.pipeline", "pdr.heading_step")
    for f in sorted(Path(pdr.position.__file__).parent.glob("*.py")):
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
            mods = [a.name for a in node.names] if isinstance(node, ast.Import) else (
                [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            assert not [m for m in mods if m.startswith(stages)], f.name


def test_a_recording_without_a_raw_magnetometer_loads_no_calibration_fit():
    """pdr.calibration loads its names on first use: the pipeline on an OS-calibrated stream needs no fit."""
    import subprocess
    import sys

    code = (
        "import dataclasses, json, sys\n"
        "from pdr.io import read_trace\nfrom pdr.resources import traces_dir\n"
        "from pdr.pipeline.run import run_pipeline\n"
        "tr = read_trace(traces_dir() / 'hall_hand.pdr.zip')\n"
        "tr = dataclasses.replace(tr, sensors={k: v for k, v in tr.sensors.items() if k != 'magnetometer_uncalibrated'})\n"
        "run_pipeline(tr)\n"
        "print(json.dumps(sorted(m for m in sys.modules if m.startswith('pdr.calibration'))))\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300)
    loaded = set(json.loads(r.stdout.splitlines()[-1]))
    assert "pdr.calibration" in loaded
    assert not loaded & {"pdr.calibration.fit", "pdr.calibration.data", "pdr.calibration.shape_fits",
                         "pdr.calibration.simulate"}, loaded
    # and every public name still loads from the package
    import pdr.calibration as cal
    from pdr.calibration import MagCalibration, fit_calibration
    from pdr.calibration.fit import fit_calibration as fit_direct
    from pdr.calibration.model import MagCalibration as model_direct

    assert fit_calibration is fit_direct and MagCalibration is model_direct
    assert set(cal.__all__) <= set(dir(cal))
    for name in cal.__all__:
        assert getattr(cal, name) is not None
    with pytest.raises(AttributeError, match="no_such_name"):
        cal.no_such_name  # noqa: B018
