"""Map matching (pdr.position.mapmatch) and the vectorized wall test it runs on (pdr.floorplan.wallgrid)."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import box

from pdr.errors import ConfigError
from pdr.floorplan import FloorPlan, load_floorplan, load_venue
from pdr.floorplan.wallgrid import WallGrid
from pdr.position import POSITIONERS, StepInput
from pdr.position.mapmatch import (
    MAX_HISTORY_BYTES,
    MatchConfig,
    ParticleFilter,
    match_steps,
    systematic_resample,
)
from pdr.resources import maps_dir


def _l_corridor() -> FloorPlan:
    """An L of 2 m wide corridors: east along y 0..2 to x = 30, then north along x 28..30 to y = 30."""
    walk = shapely.union(box(0, 0, 30, 2), box(28, 0, 30, 30))
    return FloorPlan.from_geometry(walk, name="L")


def _l_steps(fp: FloorPlan, bias_deg: float = 0.0, stride_factor: float = 1.0, stride_m: float = 0.7) -> StepInput:
    """Steps along the L's centre line (29 m east, 28 m north), headings biased, strides scaled."""
    n1, n2 = int(28.0 / stride_m), int(28.0 / stride_m)
    h = np.r_[np.full(n1, 90.0), np.full(n2, 0.0)] + bias_deg
    t = 0.55 * np.arange(1, n1 + n2 + 1)
    return StepInput(t_s=t, heading_rad=np.radians(h), stride_m=np.full(n1 + n2, stride_m * stride_factor),
                     start_xy_m=(1.0, 1.0), start_t_s=0.0, heading_sigma_deg=np.full(n1 + n2, 5.0),
                     device_sigma_deg=np.full(n1 + n2, 5.0 * 0.38), floorplan=fp)  # a filter σ of 5°, calibrated


def _true_xy(stride_m: float = 0.7) -> np.ndarray:
    n1 = int(28.0 / stride_m)
    east = np.column_stack([1.0 + stride_m * np.arange(1, n1 + 1), np.ones(n1)])
    north = np.column_stack([np.full(n1, east[-1, 0]), 1.0 + stride_m * np.arange(1, n1 + 1)])
    return np.vstack([east, north])


# -- the wall grid ------------------------------------------------------------------------------

def test_wall_grid_agrees_with_shapely_on_a_shipped_plan():
    fp = load_floorplan(maps_dir() / "office.geojson")
    rng = np.random.default_rng(3)
    a = fp.random_walkable_point(rng, 5000)
    ang = rng.uniform(0, 2 * np.pi, len(a))
    b = a + rng.uniform(0, 3.5, len(a))[:, None] * np.column_stack([np.sin(ang), np.cos(ang)])  # some > max_len
    ref = shapely.intersects(fp.wall_lines, shapely.linestrings(np.stack([a, b], axis=1)))
    got = fp.wall_grid(2.5).hits(a, b)
    assert ref.sum() > 200
    np.testing.assert_array_equal(got, ref)


coord = st.floats(-3, 3, allow_nan=False).map(lambda v: round(v * 4) / 4)  # a coarse lattice: many touches


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(coord, coord, coord, coord), min_size=1, max_size=6),
       st.tuples(coord, coord, coord, coord))
def test_wall_grid_touching_and_collinear_cases_match_shapely(walls, seg):
    w = np.array(walls, dtype=float).reshape(-1, 2, 2)
    w = w[np.hypot(*(w[:, 1] - w[:, 0]).T) > 0]
    if not len(w):
        return
    g = WallGrid(w, max_len_m=10.0)
    a = np.array([seg[:2]])
    b = np.array([seg[2:]])
    want = bool(shapely.intersects(shapely.multilinestrings(w), shapely.linestrings(np.stack([a, b], axis=1)))[0])
    assert bool(g.hits(a, b)[0]) == want


def test_segments_cross_is_crossings_for_consecutive_points():
    fp = load_floorplan(maps_dir() / "office.geojson")
    rng = np.random.default_rng(5)
    xy = np.cumsum(np.vstack([fp.random_walkable_point(rng), rng.normal(0, 0.8, (400, 2))]), axis=0)
    np.testing.assert_array_equal(fp.segments_cross(xy[:-1], xy[1:]), fp.crossings(xy))


def test_segments_cross_refuses_mismatched_shapes():
    fp = _l_corridor()
    with pytest.raises(ValueError, match="one shape"):
        fp.segments_cross([[0, 0]], [[1, 1], [2, 2]])


# -- the filter ---------------------------------------------------------------------------------

def test_systematic_resample_keeps_the_expected_counts():
    w = np.array([0.5, 0.25, 0.125, 0.125])
    counts = np.bincount(systematic_resample(w, np.random.default_rng(1)), minlength=4)
    np.testing.assert_array_equal(counts, [2, 1, 0, 1] if counts[2] == 0 else [2, 1, 1, 0])


def test_registered_and_configured_from_the_pipeline():
    from pdr.pipeline.config import PipelineConfig

    pf = POSITIONERS["map-match"]
    assert isinstance(pf, ParticleFilter)
    cfg = PipelineConfig(positioner="map-match", match=MatchConfig(n_particles=200, seed=4))
    assert pf.configure(cfg).config.n_particles == 200


def test_a_biased_walk_stays_in_the_corridor_and_the_offset_is_found():
    fp = _l_corridor()
    steps = _l_steps(fp, bias_deg=10.0)
    dr = POSITIONERS["dead-reckoning"].position(steps)
    dr_xy = np.column_stack([np.r_[1.0, dr.x_m], np.r_[1.0, dr.y_m]])
    assert fp.crossings(dr_xy).sum() > 10  # dead reckoning leaves the corridor
    pos, rep = match_steps(steps, MatchConfig(seed=1))
    xy = np.column_stack([np.r_[1.0, pos.x_m], np.r_[1.0, pos.y_m]])
    assert rep.crossings == 0 and fp.crossings(xy).sum() == 0
    assert rep.heading_offset_deg == pytest.approx(-10.0, abs=2.0)
    err = np.hypot(*(xy[1:] - _true_xy()).T)
    assert err.mean() < 1.0
    assert pos.sigma_m is not None and np.all(pos.sigma_m > 0) and pos.sigma_m.max() < 5


def test_a_long_stride_is_scaled_down_by_the_corner():
    fp = _l_corridor()
    pos, rep = match_steps(_l_steps(fp, stride_factor=1.15), MatchConfig(seed=2, scale_sigma=0.1))
    assert rep.stride_scale == pytest.approx(1 / 1.15, rel=0.05)


def test_the_same_seed_gives_the_same_track():
    fp = _l_corridor()
    steps = _l_steps(fp, bias_deg=6.0)
    a, _ = match_steps(steps, MatchConfig(seed=7, n_particles=300))
    b, _ = match_steps(steps, MatchConfig(seed=7, n_particles=300))
    c, _ = match_steps(steps, MatchConfig(seed=8, n_particles=300))
    np.testing.assert_array_equal(a.x_m, b.x_m)
    np.testing.assert_array_equal(a.y_m, b.y_m)
    assert not np.array_equal(a.x_m, c.x_m)


def test_a_lost_cloud_is_reseeded_with_a_warning_not_a_crash():
    fp = _l_corridor()
    steps = _l_steps(fp)
    # half-way along the east leg the headings turn 90° into the south wall for 15 steps
    h = np.degrees(steps.heading_rad)
    h[20:35] = 180.0
    pos, rep = match_steps(dataclasses.replace(steps, heading_rad=np.radians(h)), MatchConfig(seed=3))
    assert rep.reseeds and any("re-seeded" in w for w in rep.warnings)
    assert np.all(np.isfinite(pos.x_m)) and len(pos.x_m) == len(steps.t_s)


def test_a_wall_the_walk_goes_through_stays_a_reported_passage():
    # a straight corridor cut by a wall with no door: the walk goes on through it
    fp = FloorPlan.from_geometry(box(0, 0, 40, 2), walls=np.array([[[20.0, 0.0], [20.0, 2.0]]]))
    n = 50
    steps = StepInput(t_s=0.55 * np.arange(1, n + 1), heading_rad=np.full(n, math.pi / 2), stride_m=np.full(n, 0.7),
                      start_xy_m=(1.0, 1.0), start_t_s=0.0, heading_sigma_deg=np.full(n, 5.0),
                      device_sigma_deg=np.full(n, 5.0 * 0.38), floorplan=fp)  # a filter σ of 5°, calibrated
    pos, rep = match_steps(steps, MatchConfig(seed=0))
    assert pos.x_m[-1] > 30  # it went on, it did not stay behind the wall
    assert len(rep.passages) == 1 and rep.passages[0][0] == pytest.approx(20.0, abs=1.0)
    assert any("door" in w for w in rep.warnings)


def test_no_plan_gives_dead_reckoning_with_a_warning():
    steps = dataclasses.replace(_l_steps(_l_corridor()), floorplan=None)
    pos, rep = match_steps(steps)
    dr = POSITIONERS["dead-reckoning"].position(steps)
    np.testing.assert_allclose(pos.x_m, dr.x_m)
    assert "no floor plan" in rep.warnings[0]


def test_the_history_is_bounded_before_it_is_allocated():
    fp = _l_corridor()
    n = MAX_HISTORY_BYTES // (12 * 1_000_000) + 1
    steps = StepInput(t_s=np.arange(1.0, n + 1), heading_rad=np.zeros(n), stride_m=np.full(n, 0.7),
                      start_xy_m=(1.0, 1.0), start_t_s=0.0, floorplan=fp)
    with pytest.raises(ConfigError, match="particles"):
        match_steps(steps, MatchConfig(n_particles=1_000_000))


def test_a_walk_of_hours_shrinks_the_default_cloud_to_fit_its_history(monkeypatch):
    """The default size's cloud shrinks (warned) where its history would not fit; a cloud of another size is refused."""
    import pdr.position.mapmatch as mm

    fp = _l_corridor()
    m = 60
    steps = StepInput(t_s=np.arange(1.0, m + 1), heading_rad=np.zeros(m), stride_m=np.full(m, 0.7),
                      start_xy_m=(1.0, 1.0), start_t_s=0.0, floorplan=fp)
    monkeypatch.setattr(mm, "MAX_HISTORY_BYTES", m * mm.HISTORY_BYTES * 3000)  # room for 3,000 particles
    pos, rep = match_steps(steps, MatchConfig(seed=1))
    assert rep.n_particles == 3000 and len(pos.x_m) == m
    assert any("3,000 particles, not 5,000" in w for w in rep.warnings)
    with pytest.raises(ConfigError, match="use fewer particles"):
        match_steps(steps, MatchConfig(seed=1, n_particles=4000))
    assert not any("not 5,000" in w for w in match_steps(steps, MatchConfig(seed=1, n_particles=3000))[1].warnings)
    monkeypatch.setattr(mm, "MAX_HISTORY_BYTES", m * mm.HISTORY_BYTES * 1000)  # the smallest it shrinks to: still
    assert match_steps(steps, MatchConfig(seed=1))[1].n_particles == 1000
    monkeypatch.setattr(mm, "MAX_HISTORY_BYTES", m * mm.HISTORY_BYTES * 999)  # not even that
    with pytest.raises(ConfigError, match="use fewer particles"):
        match_steps(steps, MatchConfig(seed=1))


@pytest.mark.parametrize("field,value", [("n_particles", 5), ("crossing_weight", 1.5), ("scale_range", (1.2, 2.0)),
                                         ("heading_noise_deg", math.nan), ("lost_steps", 0)])
def test_bad_settings_are_refused(field, value):
    with pytest.raises(ConfigError, match=field):
        MatchConfig(**{field: value})


# -- floors ---------------------------------------------------------------------------------------

def test_a_two_level_walk_changes_floor_on_the_stairs():
    from pdr.pipeline.run import PipelineConfig, run_pipeline
    from pdr.simulate import SimConfig
    from pdr.simulate.levels import LevelWalk, simulate_levels_walk

    venue = load_venue(maps_dir() / "museum.imdf")
    tr = simulate_levels_walk(venue, LevelWalk(levels=("G", "1", "G")), SimConfig(seed=3))
    res = run_pipeline(tr, PipelineConfig(positioner="map-match"), venue.levels[0], venue=venue)
    assert res.floor is not None and set(np.unique(res.floor)) == {0.0, 1.0}
    truth_floor = np.interp(res.t_s, tr.truth.t_s, tr.truth.floor)
    assert np.mean(np.round(truth_floor) == res.floor) >= 0.97
    assert res.positioner_report.crossings <= 1
    d = res.to_dict()
    assert {"floor", "sigma_m"} <= set(d["steps"][0])


def test_particles_without_match_is_a_usage_error(walk_file, capsys):
    from pdr.cli import main

    assert main(["track", str(walk_file), "--particles", "300"]) == 2
    assert "--match" in capsys.readouterr().err
    assert main(["track", str(walk_file), "--seed", "3"]) == 2  # the options given are named, no other
    err = capsys.readouterr().err
    assert "found --seed 3 without it" in err and "None" not in err and "--particles " not in err.split("found")[1]


def test_track_cli_match_on_a_shipped_walk(tmp_path, capsys):
    from pdr.cli import main
    from pdr.resources import traces_dir

    out = tmp_path / "t.json"
    assert main(["track", str(traces_dir() / "hall_hand.pdr.zip"), "--match", "--out", str(out)]) == 0
    d = json.loads(out.read_text())
    assert d["info"]["match"]["crossings"] == 0
    assert len(d["steps"]) > 50


def test_without_a_start_the_particles_spread_over_the_plan_and_find_the_walk():
    fp = _l_corridor()
    steps = dataclasses.replace(_l_steps(fp), start_known=False, start_xy_m=(0.0, 0.0))
    pos, rep = match_steps(steps, MatchConfig(seed=0, n_particles=4000))
    assert any("spread over" in w for w in rep.warnings)
    # an L walked east then north fits the plan only one way: it ends at the top of the north leg
    assert np.hypot(pos.x_m[-1] - 29.0, pos.y_m[-1] - 29.0) < 3.0
    assert pos.start_xy_m is not None and fp.contains_xy(*pos.start_xy_m)


def test_profile_refuses_match(walk_file, tmp_path, capsys):
    from pdr.cli import main

    assert main(["profile", str(walk_file), "--match", "--out", str(tmp_path / "p.json")]) == 2
    assert "pdr profile" in capsys.readouterr().err


# -- the heading's accuracy, re-seeding, ambiguity --------------------------------------------------

def _east_steps(fp: FloorPlan, start: tuple[float, float], n: int, accuracy_deg: np.ndarray) -> StepInput:
    """``n`` steps of 0.7 m due east from ``start``, the heading exact, its stated accuracy given."""
    return StepInput(t_s=0.55 * np.arange(1, n + 1), heading_rad=np.full(n, math.pi / 2), stride_m=np.full(n, 0.7),
                     start_xy_m=start, start_t_s=0.0, heading_sigma_deg=np.hypot(accuracy_deg, 3.0),
                     device_sigma_deg=accuracy_deg, floorplan=fp)


def test_a_large_stated_accuracy_does_not_make_the_track_lag():
    # an open hall: nothing but the steps says how far the walker went; 20 steps with a 34° accuracy
    # (a heading filter without north yet), the heading itself exact. As white noise per step that σ
    # would make each particle zig-zag (on average cos-weighted forward: e^(-σ²/2) ≈ 0.73 of a step).
    fp = FloorPlan.from_geometry(box(0, 0, 40, 40), name="hall")
    acc = np.r_[np.full(20, 34.0), np.full(20, 3.0)]
    steps = _east_steps(fp, (5.0, 20.0), 40, acc)
    end_true = 5.0 + 0.7 * 40
    pos, _ = match_steps(steps, MatchConfig(seed=0))
    lagging, _ = match_steps(steps, MatchConfig(seed=0, accuracy_cap_deg=1e4))
    assert abs(pos.x_m[-1] - end_true) < 1.0
    assert end_true - lagging.x_m[-1] > 2.0  # the uncapped model lags: what the cap is for


def _dead_end_beside_the_corridor() -> FloorPlan:
    """Corridor A (y 0..2, x 0..50, then north along x 48..50 to y 30) and, above it behind a wall, a
    dead end B (y 3..5, x 0..20); they join at x 0..2."""
    return FloorPlan.from_geometry(shapely.union_all([box(0, 0, 50, 2), box(48, 0, 50, 30), box(0, 3, 20, 5),
                                                      box(0, 0, 2, 5)]), name="dead end")


def test_a_lost_cloud_is_reseeded_where_dead_reckoning_puts_the_walker():
    # the walker goes east along A from (5, 1) and north at its end, but the start is given 3 m off, in
    # the dead end B: the cloud walks east along B, meets its end wall and is lost. Around its best
    # particle (in sight of it) a re-seed stays in B for good; the dead-reckoning hypothesis from the
    # start lies beyond B's end, next to A, and A's corner keeps the one that is as far along as the walker
    fp = _dead_end_beside_the_corridor()
    n1, n2 = 62, 30  # 43.4 m east to x = 48.4, then 21 m north
    steps = _east_steps(fp, (5.0, 4.0), n1 + n2, np.full(n1 + n2, 2.0))
    steps = dataclasses.replace(steps, heading_rad=np.r_[np.full(n1, math.pi / 2), np.zeros(n2)])
    end_true = np.array([5.0 + 0.7 * n1, 1.0 + 0.7 * n2])
    # the re-seed alone: without the off-map hypothesis (which follows dead reckoning too), and a cloud of
    # 1,000 (a larger one, re-seeded about its best particle, can still happen on A's corner by its spread)
    for seed in range(3):
        pos, rep = match_steps(steps, MatchConfig(seed=seed, n_particles=1000, reseed_dr_share=0.5, offmap_switch=0.0))
        stuck, rep_stuck = match_steps(steps, MatchConfig(seed=seed, n_particles=1000, reseed_dr_share=0.0,
                                                          offmap_switch=0.0))
        assert rep.reseeds and rep_stuck.reseeds
        assert np.hypot(pos.x_m[-1] - end_true[0], pos.y_m[-1] - end_true[1]) < 3.0
        # around the best particle alone: back in B or lagging along A, lost again at the corner
        assert np.hypot(stuck.x_m[-1] - end_true[0], stuck.y_m[-1] - end_true[1]) > 5.0


def test_dead_reckoning_anchors_follow_the_steps_turned_by_the_offset():
    from pdr.position.mapmatch import setup_run

    fp = _dead_end_beside_the_corridor()
    steps = _east_steps(fp, (1.0, 1.0), 50, np.full(50, 2.0))
    run = setup_run(steps, MatchConfig(seed=0))
    run.start(steps.start_xy_m, 0, True)
    for k in range(45):
        run.step(k)
    assert run.last_good == 44  # nothing strayed: the last good step is this one
    run.last_good = 30
    run.mean_xy[30] = 10.0, 20.0
    run.mean_off_scale[30] = math.radians(-90.0), 0.5  # an offset of -90°: east becomes north
    (xg, yg, off, sc), (xs, ys, off0, sc0) = run.dr_anchors(44)
    assert (xg, yg) == pytest.approx((10.0, 20.0 + 0.5 * 0.7 * 14), abs=1e-9) and (off, sc) == (math.radians(-90), 0.5)
    assert (xs, ys, off0, sc0) == pytest.approx((1.0 + 0.7 * 45, 1.0, 0.0, 1.0), abs=1e-9)  # the unmatched track


def test_a_cloud_split_between_two_corridors_gives_a_track_in_one_of_them():
    # two parallel corridors behind a wall (y 2..3), both reached from the start; the cloud's mean
    # lies in the wall between them, the output (one particle's ancestry) does not
    fp = FloorPlan.from_geometry(shapely.union_all([box(0, 0, 30, 2), box(0, 3, 30, 5), box(0, 0, 2, 5)]), name="two")
    steps = _east_steps(fp, (1.0, 2.5), 38, np.full(38, 2.0))
    pos, rep = match_steps(steps, MatchConfig(seed=0, start_radius_m=1.5))
    inner = pos.x_m > 3.0
    assert inner.sum() > 20
    assert not np.any((pos.y_m[inner] > 2.0) & (pos.y_m[inner] < 3.0))
    assert rep.crossings == 0
