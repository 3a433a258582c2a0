"""Dead reckoning, the track's contract, truth frames (walking direction: test_carry)."""

from __future__ import annotations

import numpy as np
import pytest

from pdr.errors import TraceError
from pdr.position.track import TrackResult, dead_reckon, local_xy_from_latlon, truth_xy
from pdr.trace import ACC, GroundTruth, SensorStream, Trace


def test_dead_reckon_square():
    h = np.radians(np.repeat([0.0, 90.0, 180.0, 270.0], 10))
    x, y = dead_reckon(h, np.full(40, 0.5), (2.0, 3.0))
    assert x[-1] == pytest.approx(2.0, abs=1e-9) and y[-1] == pytest.approx(3.0, abs=1e-9)
    assert x[19] == pytest.approx(7.0) and y[19] == pytest.approx(8.0)


def test_truth_frames():
    t = np.arange(5.0)
    lat = 48.0 + 1e-5 * t
    lon = 2.0 + 2e-5 * t
    tr = Trace(
        {ACC: SensorStream(ACC, t, np.zeros((5, 3)))}, truth=GroundTruth(t_s=t, lat_deg=lat, lon_deg=lon)
    )
    tt, xy, frame, origin = truth_xy(tr)
    assert frame == "local" and origin == (48.0, 2.0)
    x, y = local_xy_from_latlon(lat, lon, 48.0, 2.0)
    assert np.allclose(xy[:, 0], x) and y[1] == pytest.approx(1.113, abs=0.01)
    with pytest.raises(TraceError, match="ground-truth positions"):
        truth_xy(Trace({ACC: SensorStream(ACC, t, np.zeros((5, 3)))}))


def test_track_result_contract():
    r = TrackResult(
        t_s=np.r_[1.0, 2.0],
        x_m=np.r_[0.0, 0.0],
        y_m=np.r_[1.0, 2.0],
        heading_deg=np.r_[0.0, 0.0],
        stride_m=np.r_[1.0, 1.0],
        heading_reference="grid",
        start_t_s=0.0,
        start_xy_m=(0.0, 0.0),
    )
    d = r.to_dict()
    assert d["heading_reference"] == "grid"
    assert set(d["steps"][0]) == {"t_s", "x_m", "y_m", "heading_deg", "stride_m"}
    assert r.position_at(np.r_[0.5, 1.5])[:, 1].tolist() == [0.5, 1.5]


def test_walker_stands_still_before_the_first_step_and_at_pauses():
    from pdr.position.track import TrackResult

    r = TrackResult(
        t_s=np.r_[10.0, 10.5, 11.0, 20.0],
        x_m=np.zeros(4),
        y_m=np.r_[0.7, 1.4, 2.1, 2.8],
        heading_deg=np.zeros(4),
        stride_m=np.full(4, 0.7),
        heading_reference="grid",
        start_t_s=0.0,
        start_xy_m=(0.0, 0.0),
    )
    y = r.position_at(np.r_[5.0, 9.0, 9.5, 10.0, 10.25, 15.0, 19.0, 19.5, 25.0])[:, 1]
    np.testing.assert_allclose(y, [0.0, 0.0, 0.35, 0.7, 1.05, 2.1, 2.1, 2.45, 2.8])
