"""The pipeline with a calibration and a chosen magnetometer, and with a few bad samples."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pdr.calibration.from_trace import calibrate_trace
from pdr.errors import ConfigError
from pdr.fusion import fuse_heading
from pdr.io import read_trace
from pdr.pipeline import PipelineConfig, run_pipeline
from pdr.resources import traces_dir
from pdr.trace import MAG, SensorStream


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
    t = np.arange(0, 60, 0.02)
    rate = np.zeros(t.size)
    rate[100] = np.nan
    r = fuse_heading(t, rate, np.full(t.size, np.radians(30.0)), np.ones(t.size, bool))
    assert np.isfinite(r.heading_rad).all()
    assert abs(np.degrees(r.heading_rad[-1]) - 30.0) < 1.0
