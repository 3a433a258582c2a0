"""Simulated walks over two levels of maps/museum.imdf, up and down its stairs, with a barometer."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from _floorplan_helpers import MAPS

from pdr.errors import ConfigError
from pdr.floorplan import load_venue
from pdr.io import read_trace
from pdr.io.native import write_trace
from pdr.motion.floors import detect_floor_changes
from pdr.simulate import LevelWalk, SimConfig, simulate_levels_walk
from pdr.simulate.motion import body_state

VENUE = load_venue(MAPS / "museum.imdf")


def _walk(seed, levels=("G", "1", "G"), **kw):
    return simulate_levels_walk(VENUE, LevelWalk(levels), SimConfig(seed=seed, rate_hz=50, **kw))


def test_floor_from_the_barometer_matches_the_truth_on_10_seeds():
    for seed in range(10):
        levels = ("G", "1", "G") if seed % 2 else ("G", "1")
        tr = _walk(seed, levels)
        truth = tr.truth.floor
        s = tr.sensors["pressure"]
        fc = detect_floor_changes(s.t_s, s.values[:, 0], floor_height_m=4.0)
        # the truth's own changes of floor, by construction
        steps = np.diff(truth)
        assert fc.delta_floors.tolist() == steps[steps != 0].astype(int).tolist(), seed
        est = truth[0] + fc.floor_offset_at(tr.truth.t_s)
        right = float(np.mean(est == truth))
        assert right >= 0.98, (seed, right)


def test_walk_stays_on_each_level_plan_and_climbs_inside_the_stairs():
    tr = _walk(4)
    t = tr.truth
    xy = np.column_stack([t.x_m, t.y_m])
    stairs = next(r.polygon for r in VENUE.connector_rooms[0] if r.kind == "stairs")
    h = t.series["height_m"]
    for k, ordinal in enumerate(VENUE.ordinals):
        on = t.floor == ordinal
        assert on.any()
        assert not VENUE.levels[k].crossings(xy[on][::5]).any()
    moving = np.r_[False, np.abs(np.diff(h)) > 1e-9]
    import shapely
    assert shapely.contains_xy(stairs, xy[moving, 0], xy[moving, 1]).all()  # height changes only in the well
    assert h.max() == pytest.approx(4.0) and abs(h[-1]) < 1e-9
    # the floor switches half-way up: the truth floor is the level nearest in height
    assert np.array_equal(t.floor, np.where(h >= 2.0, 1.0, 0.0))
    dt = np.diff(t.t_s)[0]
    v = np.diff(h) / dt
    climb = np.abs(v) > 1e-6
    assert 0.1 < np.percentile(np.abs(v[climb]), 50) < 0.45  # stairs: 0.15-0.3 m/s vertical


def test_vertical_specific_force_is_the_second_derivative_of_the_height(monkeypatch):
    from pdr.simulate import levels as lv_mod

    # catch the walk's timeline, then compare f_z with and without the rise by finite differences
    cfg = SimConfig(seed=2, rate_hz=50)
    captured = {}
    real = lv_mod.LevelTruth.pressure_stream

    def spy(self, tl, carry, cfg_, mn, end):
        captured["tl"], captured["carry"] = tl, carry
        return real(self, tl, carry, cfg_, mn, end)

    monkeypatch.setattr(lv_mod.LevelTruth, "pressure_stream", spy)
    simulate_levels_walk(VENUE, LevelWalk(("G", "1")), cfg)
    tl, carry = captured["tl"], captured["carry"]
    t = np.arange(0.0, tl.end_s, 0.001)
    a = body_state(tl, carry, cfg, 0.0, t)
    b = body_state(dataclasses.replace(tl, rise=None), carry, cfg, 0.0, t)
    zdd = np.gradient(np.gradient(a.z, t), t)
    extra = a.f_enu[:, 2] - b.f_enu[:, 2]
    assert np.abs(extra).max() > 1.0  # the stairs bump is there (the test can fail)
    inner = slice(5, -5)
    assert np.abs(zdd[inner] - extra[inner]).max() < 0.05


def test_pressure_and_truth_floor_round_trip_through_the_native_format(tmp_path):
    tr = _walk(5)
    p = write_trace(tr, tmp_path / "levels.pdr.zip")
    back = read_trace(p)
    a, b = tr.sensors["pressure"], back.sensors["pressure"]
    assert np.array_equal(a.t_s, b.t_s) and np.array_equal(a.values, b.values)
    assert np.array_equal(tr.truth.floor, back.truth.floor)
    assert np.array_equal(tr.truth.series["height_m"], back.truth.series["height_m"])
    assert back.metadata.extra["levels"]["names"] == ["G", "1", "G"]
    # the barometer: 25 Hz, 0.01 hPa steps, about 0.12 hPa per metre of the climb
    assert abs(a.rate_hz - 25.0) < 0.1
    assert np.allclose(a.values * 100, np.round(a.values * 100), atol=1e-6)
    hi = a.values[np.interp(a.t_s, tr.truth.t_s, tr.truth.series["height_m"]) > 3.99, 0]
    lo = a.values[a.t_s < 20.0, 0]
    assert 0.35 < np.median(lo) - np.median(hi) < 0.6


def test_same_seed_same_walk_and_bad_levels_are_refused():
    a, b = _walk(7, ("G", "1")), _walk(7, ("G", "1"))
    assert np.array_equal(a.sensors["pressure"].values, b.sensors["pressure"].values)
    assert np.array_equal(a.sensors["accelerometer"].values, b.sensors["accelerometer"].values)
    with pytest.raises(ConfigError, match="names no level"):
        simulate_levels_walk(VENUE, LevelWalk(("G", "7")), SimConfig())
    with pytest.raises(ConfigError, match="follows itself"):
        simulate_levels_walk(VENUE, LevelWalk(("G", "G")), SimConfig())
    with pytest.raises(ConfigError, match="at least two levels"):
        LevelWalk(("G",))
    with pytest.raises(ConfigError, match="no --route"):
        simulate_levels_walk(VENUE, LevelWalk(("G", "1")), SimConfig(route=((0, -6), (5, -6))))
    hall = load_venue(MAPS / "hall.geojson")
    with pytest.raises(ConfigError, match="names no level|follows itself"):
        simulate_levels_walk(hall, LevelWalk(("0", "1")), SimConfig())


def test_cli_levels(tmp_path, capsys):
    from pdr.cli import main

    out = tmp_path / "w.pdr.zip"
    assert main(["simulate", "--map", str(MAPS / "museum.imdf"), "--levels", "G,1", "--out", str(out),
                 "--seed", "1", "--rate-hz", "50"]) == 0
    tr = read_trace(out)
    assert set(np.unique(tr.truth.floor)) == {0.0, 1.0} and "pressure" in tr.sensors
    assert main(["simulate", "--map", str(MAPS / "museum.imdf"), "--levels", "G,1", "--level", "G",
                 "--out", str(tmp_path / "x.pdr.zip")]) == 2
    assert "expected no --level" in capsys.readouterr().err
