"""The error budget (``pdr evaluate --budget``): the steps walked again with the truth's heading, stride or both.

Each case is built so that every variant's error is known by hand (trigonometry on a straight
walk), independently of :mod:`pdr.pipeline.budget`; and on a simulated walk the ``tracked``
variant is the evaluation's own error, and both truths leave only the steps' timing.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from _track_helpers import run_cli

from pdr.errors import ConfigError
from pdr.pipeline.budget import BUDGET_VARIANTS, error_budget, truth_steps
from pdr.pipeline.evaluate import evaluate
from pdr.position.track import TrackResult, dead_reckon
from pdr.resources import traces_dir
from pdr.trace import ACC, GroundTruth, SensorStream, Trace

HALL = traces_dir() / "hall_hand.pdr.zip"


def _trace(t, x, y):
    return Trace({ACC: SensorStream(ACC, t, np.tile([0, 0, 9.81], (t.size, 1)))},
                 truth=GroundTruth(t_s=t, x_m=x, y_m=y))


def _track(ts, heading_deg, stride_m):
    x, y = dead_reckon(np.radians(heading_deg), stride_m, (0.0, 0.0))
    return TrackResult(ts, x, y, np.asarray(heading_deg, float), np.asarray(stride_m, float), "grid", 0.0, (0.0, 0.0))


def test_a_straight_walk_splits_into_its_heading_and_its_stride_by_hand():
    # truth: due north (+y) at 1 m/s for 100 s, a waypoint every 10 s; pdr: a step every 0.5 s,
    # 10 % long (0.55 m) and 10° east of the truth
    t = np.arange(0.0, 101.0, 10.0)
    tr = _trace(t, np.zeros_like(t), t.copy())
    ts = np.arange(0.5, 100.01, 0.5)
    res = _track(ts, np.full(ts.size, 10.0), np.full(ts.size, 0.55))
    b = error_budget([tr], [res])
    d = t[1:]  # the truth's distance at each scored point, m (the start is not scored)
    a = math.radians(10.0)
    expect = {
        "tracked": d * math.hypot(1.1 * math.sin(a), 1.1 * math.cos(a) - 1.0),
        "heading offset removed": 0.1 * d,  # one offset is all of this heading's error
        "truth heading": 0.1 * d,  # the right direction, 10 % long
        "truth stride": d * 2.0 * math.sin(a / 2.0),  # the right length, 10° off: the chord of the angle
        "truth heading + stride": np.zeros_like(d),
    }
    for v in BUDGET_VARIANTS:
        st = b.pooled[v]
        assert st["n"] == d.size
        assert st["mean_m"] == pytest.approx(float(np.mean(expect[v])), abs=1e-6), v
        assert st["p75_m"] == pytest.approx(float(np.percentile(expect[v], 75)), abs=1e-6), v
    assert b.traces[0][1]["heading_offset_deg"] == pytest.approx(-10.0, abs=1e-9)
    # the tracked variant is the evaluation's own error
    assert b.pooled["tracked"]["mean_m"] == pytest.approx(evaluate([tr], [res]).pooled["mean_m"], abs=1e-12)


def test_the_truths_step_keeps_the_last_direction_where_the_truth_stands_still():
    # truth: east 10 m in 10 s, stands still 10 s, then north 10 m in 10 s
    t = np.array([0.0, 10.0, 20.0, 30.0])
    tr = _trace(t, np.array([0.0, 10.0, 10.0, 10.0]), np.array([0.0, 0.0, 0.0, 10.0]))
    ts = np.arange(1.0, 30.01, 1.0)
    res = _track(ts, np.zeros(ts.size), np.ones(ts.size))
    h, s = truth_steps(tr, res)
    assert np.allclose(h[:10], 90.0) and np.allclose(s[:10], 1.0)
    assert np.allclose(s[10:20], 0.0) and np.allclose(h[10:20], 90.0)  # still: the last direction
    assert np.allclose(h[20:], 0.0) and np.allclose(s[20:], 1.0)
    # before the truth first moves: the first direction it moves in
    tr2 = _trace(np.array([0.0, 5.0, 15.0]), np.array([0.0, 0.0, -10.0]), np.zeros(3))
    h2, s2 = truth_steps(tr2, _track(np.arange(1.0, 15.01, 1.0), np.zeros(15), np.ones(15)))
    assert np.allclose(h2, 270.0) and np.allclose(s2[:5], 0.0) and np.allclose(s2[5:], 1.0)


def test_the_offset_removed_keeps_what_changes_along_the_walk():
    # truth due north at 1 m/s; pdr's heading +10° for the first half, -10° for the second: the walk's
    # mean error is 0, so removing it changes nothing, and the truth's heading removes it all
    t = np.arange(0.0, 101.0, 10.0)
    tr = _trace(t, np.zeros_like(t), t.copy())
    ts = np.arange(0.5, 100.01, 0.5)
    h = np.where(ts <= 50.0, 10.0, -10.0)
    b = error_budget([tr], [_track(ts, h, np.full(ts.size, 0.5))])
    assert b.traces[0][1]["heading_offset_deg"] == pytest.approx(0.0, abs=1e-9)
    assert b.pooled["heading offset removed"]["mean_m"] == pytest.approx(b.pooled["tracked"]["mean_m"], abs=1e-9)
    assert b.pooled["truth heading"]["mean_m"] == pytest.approx(0.0, abs=1e-9)


def test_a_corner_inside_a_step_is_walked_as_its_chord_and_both_truths_land_on_the_truth():
    # truth: east 10.5 m in 10.5 s, then north 10.5 m; steps at whole seconds: step 11 holds the corner
    t = np.array([0.0, 10.5, 21.0])
    tr = _trace(t, np.array([0.0, 10.5, 10.5]), np.array([0.0, 0.0, 10.5]))
    ts = np.arange(1.0, 21.01, 1.0)
    res = _track(ts, np.zeros(ts.size), np.ones(ts.size))
    h, s = truth_steps(tr, res)
    assert s[10] == pytest.approx(math.sqrt(0.5), abs=1e-12)  # the chord from (10, 0) to (10.5, 0.5)
    assert h[10] == pytest.approx(45.0, abs=1e-9)
    x, y = dead_reckon(np.radians(h), s, (0.0, 0.0))
    assert np.allclose(x, np.interp(ts, t, tr.truth.x_m), atol=1e-9)
    assert np.allclose(y, np.interp(ts, t, tr.truth.y_m), atol=1e-9)


def test_the_walks_offset_is_weighted_by_the_truths_step_lengths():
    # truth: north 10 m in 10 s, stands 10 s, north 10 m in 10 s; pdr heads 20° east while the truth
    # stands (steps of no length in the truth) and 10° east while it walks: the offset is the walking one
    t = np.array([0.0, 10.0, 20.0, 30.0])
    tr = _trace(t, np.zeros(4), np.array([0.0, 10.0, 10.0, 20.0]))
    ts = np.arange(1.0, 30.01, 1.0)
    hd = np.where((ts > 10.0) & (ts <= 20.0), 20.0, 10.0)
    b = error_budget([tr], [_track(ts, hd, np.ones(ts.size))])
    assert b.traces[0][1]["heading_offset_deg"] == pytest.approx(-10.0, abs=1e-9)


def test_a_trace_without_positions_in_its_truth_is_left_out_and_named():
    t = np.arange(0.0, 21.0, 10.0)
    good = _trace(t, np.zeros_like(t), t.copy())
    steps_only = Trace({ACC: SensorStream(ACC, t, np.tile([0, 0, 9.81], (t.size, 1)))},
                       truth=GroundTruth(t_s=np.zeros(0), events={"step_t_s": np.arange(0.5, 20.0, 0.5)}))
    ts = np.arange(1.0, 20.01, 1.0)
    res = _track(ts, np.zeros(ts.size), np.ones(ts.size))
    b = error_budget([steps_only, good], [res, res], names=["steps.csv", "walk.txt"])
    assert b.skipped == ("steps.csv",) and [n for n, _ in b.traces] == ["walk.txt"]
    assert b.pooled["tracked"]["n"] == 2 and "1 trace left out" in b.table()


def test_a_track_that_is_not_its_steps_sum_is_refused():
    t = np.arange(0.0, 21.0, 10.0)
    tr = _trace(t, np.zeros_like(t), t.copy())
    ts = np.arange(1.0, 20.01, 1.0)
    import dataclasses

    moved = _track(ts, np.zeros(ts.size), np.ones(ts.size))
    moved = dataclasses.replace(moved, x_m=moved.x_m + 0.5)  # a positioner that moved the steps
    with pytest.raises(ConfigError, match="not its steps|steps summed"):
        error_budget([tr], [moved])


def test_a_map_matched_track_is_refused():
    t = np.arange(0.0, 21.0, 10.0)
    tr = _trace(t, np.zeros_like(t), t.copy())
    ts = np.arange(1.0, 20.01, 1.0)
    import dataclasses

    res = dataclasses.replace(_track(ts, np.zeros(ts.size), np.ones(ts.size)), positioner_report=object())
    with pytest.raises(ConfigError, match="map-matched"):
        error_budget([tr], [res])


def test_pdr_evaluate_budget_on_a_walk(capsys):
    code, out, err = run_cli(["evaluate", HALL, "--budget", "--json"], capsys)
    assert code == 0, err
    d = json.loads(out)
    pooled = d["budget"]["pooled"]
    assert set(pooled) == set(BUDGET_VARIANTS)
    assert pooled["tracked"]["p75_m"] == pytest.approx(d["pooled"]["p75_m"], abs=1e-9)
    # every step's end on the truth: only the steps' timing is left, well under the track's own error
    assert pooled["truth heading + stride"]["mean_m"] < 0.5 * pooled["tracked"]["mean_m"]
    assert [r["name"] for r in d["budget"]["traces"]] == [r["name"] for r in d["traces"]]
    code, out, err = run_cli(["evaluate", HALL, "--budget"], capsys)
    assert code == 0 and "error budget" in out and "truth heading + stride" in out


def test_pdr_evaluate_budget_plot_draws_each_variants_cdf(tmp_path, capsys):
    code, out, err = run_cli(["evaluate", HALL, "--budget", "--plot", tmp_path / "figs"], capsys)
    assert code == 0, err
    fig = tmp_path / "figs" / "error_budget.png"
    assert fig.is_file() and fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    code, out, err = run_cli(["evaluate", HALL, "--plot", tmp_path / "nobudget"], capsys)
    assert code == 0 and not (tmp_path / "nobudget" / "error_budget.png").exists()


def test_no_budget_figure_when_no_point_is_scored(tmp_path, capsys):
    # the hall walk with its truth cut to its first point: a track, a budget of no points, no curve to draw
    import dataclasses

    from pdr.io import read_trace
    from pdr.io.native import write_trace

    tr = read_trace(HALL)
    t = tr.truth
    one = dataclasses.replace(t, t_s=t.t_s[:1], x_m=t.x_m[:1], y_m=t.y_m[:1],
                              floor=None if t.floor is None else t.floor[:1], series={}, events={})
    path = tmp_path / "one_point.pdr.zip"
    write_trace(Trace(dict(tr.sensors), tr.metadata, one), path)
    code, out, err = run_cli(["evaluate", path, "--budget", "--plot", tmp_path / "figs"], capsys)
    assert code == 0, err
    assert (tmp_path / "figs").is_dir() and not (tmp_path / "figs" / "error_budget.png").exists()


def test_pdr_evaluate_budget_with_match_is_one_clear_error(capsys):
    code, out, err = run_cli(["evaluate", HALL, "--budget", "--match"], capsys)
    assert code == 2 and out == ""
    assert "--budget" in err and "--match" in err and "Traceback" not in err
