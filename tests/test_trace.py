"""The Trace data model: rates, slicing, resampling, immutability, validation, summary."""

from __future__ import annotations

import dataclasses
import datetime as dt

import numpy as np
import pytest

from pdr.errors import TraceError
from pdr.trace import (
    ACC,
    GYRO,
    MAG,
    MAG_UNCAL,
    GroundTruth,
    SensorStream,
    Trace,
    TraceMetadata,
    estimate_rate_hz,
)


def _trace(rate=100.0, dur=10.0, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(0, dur, 1 / rate) + 1000.0
    acc = SensorStream(ACC, t, rng.normal([0, 0, 9.81], 0.1, (t.size, 3)))
    t2 = np.arange(0, dur, 0.02) + 1000.003
    mag = SensorStream(MAG, t2, rng.normal([20, 0, -40], 0.5, (t2.size, 3)))
    truth = GroundTruth(t_s=np.array([1000.0, 1005.0, 1009.0]), x_m=np.array([0.0, 5, 9]), y_m=np.zeros(3),
                        events={"step_t_s": np.array([1000.5, 1001.0, 1008.0])})
    md = TraceMetadata("pdr", "x", start_utc=dt.datetime(2024, 1, 1, tzinfo=dt.timezone.utc))
    return Trace({ACC: acc, MAG: mag}, md, truth, ("w",))


def test_rate_robust_to_jitter_and_gaps():
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.normal(0.01, 0.0005, 2000))
    t[1000:] += 3.0  # a 3 s gap
    assert estimate_rate_hz(t) == pytest.approx(100.0, rel=0.01)
    assert np.isnan(estimate_rate_hz(np.array([1.0])))
    assert np.isnan(estimate_rate_hz(np.array([1.0, 1.0])))


def test_slice_inclusive_and_truth_events():
    tr = _trace()
    s = tr.slice(1001.0, 1002.0)
    assert s[ACC].t_s[0] == pytest.approx(1001.0) and s[ACC].t_s[-1] == pytest.approx(1002.0)
    assert len(s[ACC]) == 101
    assert list(s.truth.events["step_t_s"]) == [1001.0]
    assert len(s.truth) == 0
    r = tr.slice_relative(1.0, 2.0)
    assert len(r[ACC]) == len(s[ACC])
    with pytest.raises(TraceError, match="before --t0"):
        tr.slice_relative(2.0, 1.0)


def test_resample_common_base():
    tr = _trace()
    t, v = tr.resample([ACC, MAG], rate_hz=50.0)
    assert t[0] >= 1000.003 and t[-1] <= tr[ACC].t_s[-1]
    assert np.allclose(np.diff(t), 0.02)
    assert v[ACC].shape == (t.size, 3) and v[MAG].shape == (t.size, 3)
    # linear interpolation reproduces a linear signal exactly
    lin = SensorStream(GYRO, np.array([0.0, 1.0, 2.0]), np.array([[0.0], [1.0], [2.0]]))
    assert np.allclose(lin.interp(np.array([0.25, 1.5])), [[0.25], [1.5]])


def test_resample_errors():
    tr = _trace()
    with pytest.raises(TraceError, match="expected a gyroscope stream, found only"):
        tr.resample([GYRO])
    a = SensorStream(ACC, np.array([0.0, 1.0]), np.zeros((2, 3)))
    b = SensorStream(MAG, np.array([5.0, 6.0]), np.zeros((2, 3)))
    with pytest.raises(TraceError, match="do not overlap"):
        Trace({ACC: a, MAG: b}).resample([ACC, MAG])


def test_immutable():
    tr = _trace()
    with pytest.raises(ValueError):
        tr[ACC].values[0, 0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        tr.warnings = ()
    with pytest.raises(TypeError):
        tr.sensors["x"] = tr[ACC]
    src = np.zeros((3, 3))
    s = SensorStream(ACC, np.arange(3.0), src)
    src[0, 0] = 5.0  # the stream holds a copy
    assert s.values[0, 0] == 0.0


def test_stream_and_truth_validation():
    with pytest.raises(TraceError, match=r"expected values of shape \(3, k\)"):
        SensorStream(ACC, np.arange(3.0), np.zeros((2, 3)))
    with pytest.raises(TraceError, match="bias has 2 rows"):
        SensorStream(MAG_UNCAL, np.arange(3.0), np.zeros((3, 3)), bias=np.zeros((2, 3)))
    with pytest.raises(TraceError, match="x_m and y_m"):
        GroundTruth(t_s=np.arange(2.0), x_m=np.zeros(2))
    with pytest.raises(TraceError, match="timezone-aware"):
        TraceMetadata(start_utc=dt.datetime(2024, 1, 1))


def test_summary_json_ready():
    import json

    tr = _trace()
    s = tr.summary()
    json.dumps(s)
    assert s["sensors"][ACC]["samples"] == 1000
    assert s["sensors"][ACC]["rate_hz"] == pytest.approx(100.0)
    assert s["truth"]["points"] == 3 and s["truth"]["kind"] == "map_xy_m"
    assert s["truth"]["events"] == {"step_t_s": 3}
    assert s["start_utc"].startswith("2024-01-01")
    assert s["warnings"] == ["w"]


def test_empty_trace_errors():
    tr = Trace({})
    with pytest.raises(TraceError, match="no samples"):
        _ = tr.t_start_s
