"""The pipeline with a calibration and a chosen magnetometer, and with a few bad samples."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pdr.calibration.from_trace import calibrate_trace
from pdr.errors import ConfigError
from pdr.frames import angle_diff_deg as angle_diff
from pdr.io import read_trace
from pdr.pipeline.run import PipelineConfig, run_pipeline
from pdr.resources import traces_dir
from pdr.trace import GYRO, MAG, SensorStream


@pytest.fixture(scope="module")
def raw_walk():
    return read_trace(traces_dir() / "office_hand_raw.pdr.zip")


def test_a_calibration_is_applied_with_magnetometer_raw(raw_walk):
    cal, _ = calibrate_trace(raw_walk, "gyro-hard-iron")
    plain = run_pipeline(raw_walk, PipelineConfig(magnetometer="raw"))
    calibrated = run_pipeline(raw_walk, PipelineConfig(magnetometer="raw"), calibration=cal)
    assert calibrated.info["magnetometer"].startswith("calibration")
    assert not np.allclose(plain.heading_deg, calibrated.heading_deg)
    with pytest.raises(ConfigError, match="--magnetometer os: expected no --calibration"):
        run_pipeline(
            read_trace(traces_dir() / "hall_hand.pdr.zip"), PipelineConfig(magnetometer="os"), calibration=cal
        )


def test_zeros_at_the_start_of_the_magnetometer_do_not_spoil_a_compass_track():
    tr = read_trace(traces_dir() / "hall_hand.pdr.zip")
    m = tr[MAG]
    v = m.values.copy()
    v[:20] = 0.0  # Android often starts a stream with zeros
    bad = dataclasses.replace(tr, sensors={**tr.sensors, MAG: SensorStream(MAG, m.t_s, v)})
    res = run_pipeline(bad, PipelineConfig(heading_source="compass", magnetometer="os"))
    assert len(res) > 100 and np.isfinite(res.x_m).all() and np.isfinite(res.heading_deg).all()


def test_a_nan_gyro_rate_does_not_poison_the_fusion():
    tr = read_trace(traces_dir() / "hall_hand.pdr.zip")
    g = tr[GYRO]
    v = g.values.copy()
    v[100] = np.nan
    bad = dataclasses.replace(tr, sensors={**tr.sensors, GYRO: SensorStream(GYRO, g.t_s, v)})
    res = run_pipeline(bad, PipelineConfig())
    assert np.isfinite(res.heading_deg).all() and np.isfinite(res.x_m).all()
    ref = run_pipeline(tr, PipelineConfig())
    assert np.abs(angle_diff(res.heading_deg, ref.heading_deg)).max() < 1.0


def test_heading_offset_turns_every_step_clockwise():
    from pdr.frames import angle_diff_deg

    tr = read_trace(traces_dir() / "hall_hand.pdr.zip")
    base = run_pipeline(tr, PipelineConfig())
    turned = run_pipeline(tr, PipelineConfig(heading_offset_deg=10.0))
    np.testing.assert_allclose(angle_diff_deg(turned.heading_deg, base.heading_deg), 10.0, atol=1e-6)


@pytest.mark.parametrize("roll_deg", [0.0, 15.0])
def test_two_d_calibrations_drive_the_pipeline_like_a_3d_one(roll_deg):
    """The paper's 2-D pipelines through run_pipeline: the disturbance check must not refuse
    every sample (their 3-D m_cal keeps the vertical offset), and the turn from device +y
    onto the walking axis must have the right sign (with roll the two differ)."""
    from pdr.calibration.from_trace import calibrate_trace
    from pdr.floorplan import load_floorplan
    from pdr.pipeline.evaluate import evaluate_one
    from pdr.resources import maps_dir
    from pdr.simulate import SimConfig, simulate_walk

    fp = load_floorplan(maps_dir() / "office.geojson")
    cfg = SimConfig(seed=4, duration_s=90, pitch_deg=35, roll_deg=roll_deg, turn_in_place=2.0,
                    os_calibration=False, anomalies=0)  # fmt: skip
    tr = simulate_walk(fp, cfg)
    turn = tr.slice_relative(0.5, 20.0)
    means = {}
    for method in ("paper-hv", "gyro-hard-iron"):
        cal, _ = calibrate_trace(turn, method)
        res = run_pipeline(tr, PipelineConfig(), fp, calibration=cal)
        assert res.info["accepted_fraction"] > 0.9
        means[method] = evaluate_one(tr, res, fp).extra["heading_mean_deg"]
    assert abs(means["paper-hv"] - means["gyro-hard-iron"]) < 3.0
    if roll_deg == 0.0:
        assert abs(means["paper-hv"]) < 2.0
