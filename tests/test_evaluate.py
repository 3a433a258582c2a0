"""Evaluation protocol: known errors, ATE, drift, RTE-60, IPIN floors, steps, heading, walls."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from pdr.pipeline.evaluate import error_stats, evaluate, evaluate_one
from pdr.position.track import TrackResult
from pdr.trace import ACC, GroundTruth, SensorStream, Trace


def _trace(t, x, y, floor=None, series=None, events=None):
    return Trace(
        {ACC: SensorStream(ACC, t, np.tile([0, 0, 9.81], (t.size, 1)))},
        truth=GroundTruth(t_s=t, x_m=x, y_m=y, floor=floor, series=series or {}, events=events or {}),
    )


def _track(t, x, y, heading=None, ref="grid", start=(0.0, 0.0), t0=0.0, info=None, map_north_deg=None):
    h = np.zeros(t.size) if heading is None else heading
    return TrackResult(t, x, y, h, np.full(t.size, 1.0), ref, t0, start, info=info or {},
                       map_north_deg=map_north_deg)


def test_known_errors_and_protocol():
    # truth along x at 1 m/s for 100 s; the track runs 2% long
    t = np.arange(0.0, 101.0, 10.0)
    tr = _trace(t, t.copy(), np.zeros_like(t))
    ts = np.arange(0.5, 100.5, 0.5)
    res = _track(ts, 1.02 * ts, np.zeros_like(ts))
    m = evaluate_one(tr, res)
    expect = 0.02 * t[1:]  # start not scored
    assert np.allclose(m.err_m, expect, atol=0.011)
    assert m.stats["n"] == 10
    assert m.stats["ate_m"] == pytest.approx(np.sqrt(np.mean(expect**2)), abs=0.01)
    assert m.extra["drift_pct"] == pytest.approx(2.0, abs=0.02)
    # RTE-60: over any 60 s the track gains 1.2 m
    assert m.extra["rte60_m"] == pytest.approx(1.2, abs=0.02)
    assert m.extra["ipin_m"] == pytest.approx(np.percentile(expect, 75), abs=0.011)


def test_drift_is_the_error_at_the_last_point_not_the_worst():
    # truth along x; the track strays 5 m sideways mid-walk and comes back on the line at the end
    t = np.arange(0.0, 101.0, 10.0)
    tr = _trace(t, t.copy(), np.zeros_like(t))
    ts = np.arange(0.5, 100.5, 0.5)
    res = _track(ts, ts.copy(), 5.0 * np.sin(np.pi * ts / 100.0))
    m = evaluate_one(tr, res)
    assert max(m.err_m) == pytest.approx(5.0, abs=0.05)
    assert m.extra["drift_pct"] == pytest.approx(100.0 * m.err_m[-1] / 100.0, abs=1e-9)
    assert m.extra["drift_pct"] < 0.5


def test_rte_needs_60_s_and_ipin_floor_penalty():
    t = np.array([0.0, 10.0, 20.0, 30.0])
    tr = _trace(t, np.zeros(4), np.zeros(4), floor=np.array([0.0, 0.0, 1.0, 1.0]))
    res = _track(np.array([5.0, 25.0]), np.zeros(2), np.zeros(2))
    m = evaluate_one(tr, res)
    assert m.extra["rte60_m"] is None
    assert np.all(m.err_m == 0)
    # errors 0, 15, 15 -> P75 = 15
    assert m.extra["ipin_m"] == pytest.approx(15.0)


def test_step_heading_and_wall_metrics():
    from pdr.floorplan import FloorPlan

    t = np.arange(0.0, 11.0)
    series = {"walk_heading_true_deg": np.full(t.size, 40.0)}
    tr = _trace(t, t.copy(), np.zeros_like(t), series=series, events={"step_t_s": np.arange(0.5, 10, 0.5)})
    ts = np.arange(0.5, 10.5, 0.5)
    # grid heading with map north 30: truth in grid = 10 deg; the track says 13
    res = _track(
        ts, ts.copy(), np.zeros_like(ts), heading=np.full(ts.size, 13.0), map_north_deg=30.0
    )
    fp = FloorPlan.from_geometry(shapely.box(-1, -1, 5.2, 1), name="short room")
    m = evaluate_one(tr, res, fp)
    assert m.extra["steps"] == 20 and m.extra["steps_true"] == 19
    assert m.extra["step_count_error_pct"] == pytest.approx(100 / 19)
    assert m.extra["heading_mean_deg"] == pytest.approx(3.0)
    assert m.extra["heading_rms_deg"] == pytest.approx(3.0)
    # the track leaves the room at x = 5.2: the steps beyond cross a wall / leave the area
    assert m.extra["wall_crossings"] >= 1


def test_pooled_and_table():
    t = np.arange(0.0, 5.0)
    tr1 = _trace(t, t.copy(), np.zeros(5))
    tr2 = _trace(t, np.zeros(5), t.copy())
    r1 = _track(t[1:], t[1:] + 1.0, np.zeros(4))
    r2 = _track(t[1:], np.zeros(4), t[1:] + 3.0)
    ev = evaluate([tr1, tr2], [r1, r2], names=["a", "b"])
    all_e = np.r_[np.ones(4), np.full(4, 3.0)]
    assert ev.pooled["mean_m"] == pytest.approx(all_e.mean())
    assert ev.pooled["p75_m"] == pytest.approx(np.percentile(all_e, 75))
    assert ev.pooled["traces"] == 2
    txt = ev.table()
    assert "pooled (2 traces)" in txt and txt.count("\n") == 5
    d = ev.to_dict()
    assert [r["name"] for r in d["traces"]] == ["a", "b"]
    assert error_stats(np.array([]))["mean_m"] is None


def test_non_finite_errors_are_counted_never_dropped():
    s = error_stats(np.array([1.0, np.nan, 3.0]))
    assert s["n"] == 3 and s["n_nonfinite"] == 1 and s["mean_m"] is None
    assert error_stats(np.array([1.0, 3.0]))["mean_m"] == pytest.approx(2.0)


def test_non_finite_track_is_refused_not_scored():
    t = np.arange(0.0, 31.0, 10.0)
    tr = _trace(t, t.copy(), np.zeros_like(t))
    ts = np.arange(0.5, 30.5, 0.5)
    res = _track(ts, np.full(ts.size, np.nan), np.zeros_like(ts))
    with pytest.raises(RuntimeError, match="non-finite positions"):
        evaluate_one(tr, res)
