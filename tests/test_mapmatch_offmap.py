"""Map matching off the plan: the off-map hypothesis (``MatchConfig.offmap_switch``, ``offmap_weight``)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import shapely
from shapely.geometry import box

from pdr.errors import ConfigError
from pdr.floorplan import FloorPlan
from pdr.position import StepInput
from pdr.position.mapmatch import MatchConfig, match_steps, setup_run

#: The off-map hypothesis on (the default is off: docs/mapmatching.md says why).
ON = {"offmap_switch": 0.01, "offmap_weight": 0.4}

#: East 28 m along a corridor (y 0..2), then north 35 m along x 28..30.
LEGS_DEG = ((90.0, 40), (0.0, 50))


def _walk(fp: FloorPlan, seed: int, stride_m: float = 0.7) -> tuple[StepInput, np.ndarray]:
    """The walk of :data:`LEGS_DEG` from (1, 1), headings with 3° of noise: its steps and the true positions."""
    true_deg = np.concatenate([np.full(n, d) for d, n in LEGS_DEG])
    m = len(true_deg)
    true_rad = np.radians(true_deg)
    true = np.array([1.0, 1.0]) + np.cumsum(stride_m * np.column_stack([np.sin(true_rad), np.cos(true_rad)]), axis=0)
    h = true_rad + np.radians(np.random.default_rng(seed).normal(0.0, 3.0, m))
    steps = StepInput(t_s=0.55 * np.arange(1, m + 1), heading_rad=h, stride_m=np.full(m, stride_m),
                      start_xy_m=(1.0, 1.0), start_t_s=0.0, heading_sigma_deg=np.full(m, 5.0),
                      device_sigma_deg=np.full(m, 5.0 * 0.38), floorplan=fp)
    return steps, true


def _drawn_l() -> FloorPlan:
    """The L the walker walks, fully drawn."""
    return FloorPlan.from_geometry(shapely.union(box(0, 0, 30, 2), box(28, 0, 30, 40)), name="L")


def _l_missing_a_part() -> FloorPlan:
    """The same L, but the drawing misses the first 14 m of its north leg (y 2..16): two pieces."""
    return FloorPlan.from_geometry(shapely.union(box(0, 0, 30, 2), box(28, 16, 30, 40)), name="L, part missing")


def _errors_m(pos, true: np.ndarray) -> np.ndarray:  # noqa: ANN001
    return np.hypot(pos.x_m - true[:, 0], pos.y_m - true[:, 1])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_walk_through_a_part_the_plan_misses_is_followed(seed):
    # the walker goes north through the undrawn part: on the plan alone the cloud is held at the
    # corner (every particle going north crosses the boundary) and the track waits there, 8 m behind
    steps, true = _walk(_l_missing_a_part(), seed)
    pos, rep = match_steps(steps, MatchConfig(seed=seed, **ON))
    held, rep_held = match_steps(steps, MatchConfig(seed=seed))
    assert _errors_m(pos, true).max() < 2.0
    assert _errors_m(held, true).max() > 5.0  # the filter without the off-map hypothesis
    assert 10 <= rep.offmap_steps <= 40 and rep_held.offmap_steps == 0  # about the 20 steps off the drawing
    assert any("left the plan's walkable area" in w for w in rep.warnings)
    assert rep.to_dict()["offmap_steps"] == rep.offmap_steps
    # the steps off the plan are not counted as crossings of it, nor moved back inside
    assert rep.crossings <= 1 and rep.shortened <= 2


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_walk_on_the_drawn_plan_stays_on_it(seed):
    steps, true = _walk(_drawn_l(), seed)
    pos, rep = match_steps(steps, MatchConfig(seed=seed, **ON))
    before, _ = match_steps(steps, MatchConfig(seed=seed))
    assert rep.offmap_steps == 0 and rep.crossings == 0
    assert not any("left the plan" in w for w in rep.warnings)
    assert _errors_m(pos, true).max() < 1.5
    assert _errors_m(pos, true).mean() < _errors_m(before, true).mean() + 0.3


def test_without_the_hypothesis_no_particle_leaves_the_plan():
    steps, _ = _walk(_l_missing_a_part(), 0)
    run = setup_run(steps, MatchConfig(seed=0))
    run.start(steps.start_xy_m, 0, True)
    for k in range(len(steps.t_s)):
        run.step(k)
    assert not run.hist_free.any() and not run.free_share.any()


def test_the_off_map_share_grows_only_where_the_plan_fails():
    steps, _ = _walk(_l_missing_a_part(), 0)
    run = setup_run(steps, MatchConfig(seed=0, **ON))
    run.start(steps.start_xy_m, 0, True)
    for k in range(len(steps.t_s)):
        run.step(k)
    east, north_missing = run.free_share[:38], run.free_share[45:60]  # north_missing: y ~ 4..14, undrawn
    assert east.max() < 0.5 < north_missing.min()


def test_a_reseed_keeps_the_off_map_particles_and_their_weight():
    steps, _ = _walk(_l_missing_a_part(), 0)
    run = setup_run(steps, MatchConfig(seed=0, n_particles=200, **ON))
    run.start(steps.start_xy_m, 0, True)
    for k in range(5):
        run.step(k)
    cloud = run.cloud
    free = np.zeros(run.n, dtype=bool)
    free[:50] = True
    cloud.free = free
    cloud.x[:50] += 7.0  # somewhere else, off the plan
    run.w = np.r_[np.full(50, 0.4 / 50), np.full(150, 0.6 / 150)]
    run.w[60] += 0.01  # the best particle on the plan
    run.w /= run.w.sum()
    x_free, w_free = cloud.x[:50].copy(), float(run.w[:50].sum())
    run.reseed(5)
    assert run.cloud.free[:50].all() and not run.cloud.free[50:].any()
    np.testing.assert_array_equal(run.cloud.x[:50], x_free)
    assert float(run.w[:50].sum()) == pytest.approx(w_free) and run.w.sum() == pytest.approx(1.0)
    assert (run.parent[5, :50] == np.arange(50)).all() and (run.parent[5, 50:] == 60).all()


@pytest.mark.parametrize("field,value", [("offmap_switch", 1.5), ("offmap_weight", -0.1), ("offmap_weight", math.nan)])
def test_bad_off_map_settings_are_refused(field, value):
    with pytest.raises(ConfigError, match=field):
        MatchConfig(**{field: value})


def test_the_same_seed_gives_the_same_track_off_the_plan():
    steps, _ = _walk(_l_missing_a_part(), 1)
    a, _ = match_steps(steps, MatchConfig(seed=4, n_particles=300, **ON))
    b, _ = match_steps(dataclasses.replace(steps), MatchConfig(seed=4, n_particles=300, **ON))
    np.testing.assert_array_equal(a.x_m, b.x_m)

