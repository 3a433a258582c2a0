"""Map matching: a particle filter that keeps the walk inside the floor plan (a :class:`Positioner`).

Each particle is a walker hypothesis: a position (map metres), a heading offset ``δ`` (what the
calibration's residual, the way the phone is held and the map's own north error add to the
heading source, rad) and a stride scale ``s`` (the stride profile's error). Step ``k`` with
heading ``ψ_k`` (rad clockwise from the map's +y) and stride ``L_k`` moves particle ``i`` by

    ψ = ψ_k + δ_i + ε_ψ,   ε_ψ ~ N(0, σ_ψ,k²),  σ_ψ,k = hypot(heading_noise, noise_fraction · min(accuracy_k, cap))
    L = L_k s_i (1 + ε_L),  ε_L ~ N(0, stride_noise²)
    p_i ← p_i + L (sin ψ, cos ψ)

and ``δ``, ``s`` walk at random (``offset_walk_deg``, ``scale_walk`` per step). The cap
(``accuracy_cap_deg``): a heading filter's error is a slowly varying bias, which ``δ`` carries; as
white noise per step a large accuracy (34° while the filter has no north) makes every particle
zig-zag, and the cloud falls behind the walker. A step that
crosses a wall (leaving the walkable area or crossing an interior wall; coming back in is free)
keeps its particle with weight × ``crossing_weight`` (not certain death: plans
miss doors and straight lines between waypoints cut corners; :mod:`pdr.floorplan`'s walls are
the plan's, not the building's), and every step that ends outside the walkable area × ``outside_weight``.
Systematic resampling (written out: filterpy.monte_carlo.systematic_resample loops in Python over
the particles) when the effective sample size falls below ``resample_ess`` · N.

When the cloud is lost (at least ``lost_fraction`` of the weight crossed a wall or stood outside
the walkable area at each of ``lost_steps`` consecutive steps), the particles are re-seeded with the
radius and offset spread widened, and a warning says at which step; a walk never crashes it. Half
of them (``reseed_dr_share``) go where dead reckoning puts the walker, in equal shares: from the
cloud's mean at the last good step (at most half the weight strayed) with its offset and scale
then, and from the start with no offset and scale 1 (the unmatched track); the rest around the best
particle. A lost cloud took a wrong corridor or a dead end some steps before (where its surviving
particles were those whose strides fit the wrong place), or the walk left the plan's walkable
area; the walls of the next steps choose between the hypotheses.

Off the plan (opt-in: ``offmap_switch`` > 0; docs/mapmatching.md has its figures and why it is
not the default): plans miss doors and whole areas. Each particle also has a mode, on the plan or off
it (``Cloud.free``): an off-map particle moves by the same model, but no wall or walkable area
weighs it; each of its steps weighs ``offmap_weight`` instead (against 1 for a step on the plan
that crosses nothing: the plan predicts a walk that keeps to it, the off-map hypothesis predicts
nothing). Before each step every particle switches mode with probability ``offmap_switch`` (back
to the plan only from inside its walkable area): a jump-Markov model, whose mode the weights
decide causally, step by step. While the plan's particles keep their weight the off-map ones
fade; where they keep crossing walls or standing outside, the off-map share grows and takes the
cloud. The lost-cloud test counts the plan's particles only; a re-seed keeps the off-map ones
and their weight.

The output track is the ancestry of the best final particle (a backward pass over the stored
resampling indices), so each of its steps is a step some particle took, not the cloud's mean
walking through walls; the per-step position uncertainty is the weighted spread of the cloud
(the filtering distribution at that step). The final cloud's weighted mean ``δ`` and ``s`` are
reported (:class:`MatchReport`): how far the calibration, the stride profile and the map's north
were off. The final particle is of the mode that holds most of the final weight; along its
ancestry the steps off the plan are neither moved back inside nor counted as crossings of the
plan: they are reported (``offmap_steps``, a warning naming them), and a wall such a step
crosses between two walkable places as a passage.

Floors: with a :class:`pdr.floorplan.Venue` and barometric floor changes (:mod:`pdr.motion.floors`),
a particle changes level only where the venue connects the two levels at its position (stairs,
elevators, escalators); elsewhere its weight is × ``crossing_weight``.

Seeded: the same ``seed`` gives the same track.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from pdr.errors import ConfigError
from pdr.position import Positions, StepInput
from pdr.position.match_config import DEFAULT_PARTICLES, MatchConfig, MatchReport
from pdr.position.matched_track import backward_pass, keep_inside, levels_of, output_crossings
from pdr.position.particles import ParticleRun, systematic_resample

__all__ = ["MatchConfig", "MatchReport", "ParticleFilter", "match_steps", "systematic_resample", "setup_run",
           "heading_noise_rad"]

#: Per-step heading noise while the heading has no north yet (its accuracy 180°), deg
UNKNOWN_HEADING_NOISE_DEG = 90.0

#: Most bytes the stored history (positions and resampling indices) may take.
MAX_HISTORY_BYTES = 2_000_000_000

#: Bytes of history per particle per step: x, y (float32), parent (int32), off the plan (bool).
HISTORY_BYTES = 13

#: A cloud of the default size (:data:`~pdr.position.match_config.DEFAULT_PARTICLES`, given or not) shrinks to fit a
#: long walk's history in :data:`MAX_HISTORY_BYTES`, down to this many particles (with a warning); a cloud of any other
#: size is refused instead.
SMALLEST_DEFAULT_PARTICLES = 1000


class ParticleFilter:
    """The map-matching :class:`~pdr.position.Positioner` (registered as ``"map-match"``).

    Parameters
    ----------
    config : MatchConfig, optional
    """

    name = "map-match"

    def __init__(self, config: MatchConfig | None = None) -> None:
        self.config = config or MatchConfig()

    def with_config(self, **changes: Any) -> ParticleFilter:
        """A filter with some settings changed."""
        return ParticleFilter(replace(self.config, **changes))

    def configure(self, pipeline_config: Any) -> ParticleFilter:
        """The filter with the pipeline's settings (``PipelineConfig.match``)."""
        cfg = getattr(pipeline_config, "match", None)
        return self if cfg is None or cfg == self.config else ParticleFilter(cfg)

    def position(self, steps: StepInput) -> Positions:
        """Match the steps to ``steps.floorplan``; without a plan, dead reckoning with a warning."""
        pos, _ = match_steps(steps, self.config)
        return pos


def match_steps(steps: StepInput, config: MatchConfig | None = None) -> tuple[Positions, MatchReport]:
    """Run the particle filter over the steps of a walk.

    Parameters
    ----------
    steps : StepInput
        The walk; ``steps.floorplan`` is the plan (a level of a venue), the start is
        ``steps.start_xy_m``.
    config : MatchConfig, optional

    Returns
    -------
    Positions
        The output track (the best final particle's ancestry), ``sigma_m`` the cloud's spread per
        step, ``info["match"]`` the report as a dict.
    MatchReport

    Raises
    ------
    ConfigError
        When the history would not fit in memory (steps × particles too large).
    """
    cfg = config or MatchConfig()
    fp = steps.floorplan
    m, n = len(steps.heading_rad), cfg.n_particles
    if fp is None:
        from pdr.position import DeadReckoning

        pos = DeadReckoning().position(steps)
        msg = "map matching: no floor plan, the track is dead reckoning"
        rep = MatchReport(0.0, 0.0, 1.0, 0.0, 0, (), 0, n, cfg.seed, (msg,))
        return replace(pos, info={"match": rep.to_dict(), "warnings": [msg]}), rep
    warns: list[str] = []
    fits = MAX_HISTORY_BYTES // (max(m, 1) * HISTORY_BYTES)  # the most particles whose history fits
    if n > fits and n == DEFAULT_PARTICLES and fits >= SMALLEST_DEFAULT_PARTICLES:
        # a walk of hours: the default cloud shrinks to fit, rather than the walk being refused
        cfg = replace(cfg, n_particles=fits)
        warns.append(f"map matching: {m:,} steps: {fits:,} particles, not {n:,} (the default size's history would "
                     f"take {m * n * HISTORY_BYTES / 1e9:.1f} GB, more than {MAX_HISTORY_BYTES / 1e9:.0f} GB)")
        n = cfg.n_particles
    if n > fits:
        raise ConfigError(
            f"map matching: expected steps × particles ≤ {MAX_HISTORY_BYTES // HISTORY_BYTES:,}, found {m:,} steps × {n:,} "
            "particles: use fewer particles (--particles)"
        )
    run = setup_run(steps, cfg)
    warning = run.start(steps.start_xy_m, int(steps.start_level), steps.start_known)
    if warning:
        warns.append(warning)
    for k in range(m):
        run.step(k)
    return _output(run, steps, warns)


def heading_noise_rad(steps: StepInput, cfg: MatchConfig) -> np.ndarray:
    """Per step, the 1-σ of the heading noise the particles draw, rad (the device heading's σ scaled, and a floor)."""
    m = len(steps.heading_rad)
    acc = steps.device_sigma_deg if steps.device_sigma_deg is not None else steps.heading_sigma_deg
    acc = np.zeros(m) if acc is None else np.nan_to_num(np.asarray(acc, dtype=np.float64), nan=90.0)
    capped = np.minimum(acc, cfg.accuracy_cap_deg)  # a filter's error is a bias, which δ carries
    known = np.where(acc >= 180.0, UNKNOWN_HEADING_NOISE_DEG, cfg.noise_fraction * capped)  # 180: no north yet
    return np.radians(np.hypot(cfg.heading_noise_deg, known))


def setup_run(steps: StepInput, cfg: MatchConfig) -> ParticleRun:
    """A run over ``steps`` (on their floor plan, or their venue's levels): per-step noise, wall indexes.

    :func:`match_steps` steps it over the walk; ``pdr serve`` steps one as the steps come.
    """
    psi = np.asarray(steps.heading_rad, dtype=np.float64)
    L = np.asarray(steps.stride_m, dtype=np.float64)
    m = len(psi)
    sig_psi = heading_noise_rad(steps, cfg)
    venue = steps.venue
    plans = list(venue.levels) if venue is not None else [steps.floorplan]
    if cfg.wall_index == "grid":
        grids = [p.wall_grid(cfg.max_step_m) for p in plans]
    else:
        from pdr.floorplan.wallgrid import TreeWalls

        grids = [TreeWalls(p.walls) for p in plans]
    change = np.zeros(m, dtype=np.int64) if steps.level_change is None else np.asarray(steps.level_change, np.int64)
    changing = np.zeros(m, dtype=bool) if steps.changing is None else np.asarray(steps.changing, dtype=bool)
    scale_sigma = cfg.scale_sigma if cfg.scale_sigma is not None else (0.04 if steps.stride_fitted else 0.10)
    return ParticleRun(cfg, plans, grids, venue, psi, L, sig_psi, change, changing, scale_sigma)


def _output(run: ParticleRun, steps: StepInput, warns: list[str]) -> tuple[Positions, MatchReport]:
    """The output track (the best final particle's ancestry, kept inside the plan) and the report."""
    cfg, venue, m, n = run.cfg, run.venue, run.m, run.n
    start_level = int(steps.start_level)
    xs, ys, j_end, j_start = backward_pass(run.hist_x, run.hist_y, run.parent, run.w, _choice_key(run))
    start_xy = (float(run.x_init[j_start]), float(run.y_init[j_start])) if not steps.start_known else \
        (float(steps.start_xy_m[0]), float(steps.start_xy_m[1]))
    floor = None
    if run.hist_level is not None and m:
        floor = np.asarray(venue.ordinals, dtype=float)[run.level_path(j_end)]
    elif venue is not None:
        floor = np.full(m, float(venue.ordinals[start_level]))
    reseeds = run.reseeds
    if reseeds:
        warns.append(
            "map matching: the particle cloud was lost (every particle crossing walls) and re-seeded around "
            f"its estimate at step(s) {', '.join(str(s) for s in reseeds[:10])}"
            + (f" and {len(reseeds) - 10} more" if len(reseeds) > 10 else "")
        )
    xy = np.column_stack([np.r_[start_xy[0], xs], np.r_[start_xy[1], ys]])
    lv_of_step = levels_of(venue, floor, start_level, m)
    off_map = run.mode_path(j_end) if m else np.zeros(0, dtype=bool)
    n_before = _crossings_on_plan(run.plans, xy, lv_of_step, off_map)
    shortened = 0
    passages: list[tuple[float, float]] = []
    if cfg.keep_inside and n_before:
        xy, shortened, passages = _keep_inside_on_plan(run.plans, xy, lv_of_step, off_map)
        xs, ys = xy[1:, 0].copy(), xy[1:, 1].copy()
    passages += _walls_crossed_off_plan(run.plans, xy, lv_of_step, off_map)
    if passages:
        warns.append(
            "map matching: the walk went through a wall of the plan (a door it does not draw?) at "
            + ", ".join(f"({x:.1f}, {y:.1f})" for x, y in passages[:5]) + " m")
    n_off = int(off_map.sum())
    if n_off:
        warns.append(_offmap_warning(off_map))
    n_cross = _crossings_on_plan(run.plans, xy, lv_of_step, off_map) if shortened else n_before
    off, off_sd, sc, sc_sd = run.estimates()
    rep = MatchReport(
        heading_offset_deg=math.degrees(off), heading_offset_sigma_deg=math.degrees(off_sd),
        stride_scale=sc, stride_scale_sigma=sc_sd, crossings=n_cross, reseeds=tuple(reseeds),
        resamples=run.resamples, n_particles=n, seed=cfg.seed, warnings=tuple(warns), shortened=shortened,
        crossings_before=n_before, offmap_steps=n_off, passages=tuple(passages), clouds=tuple(run.clouds),
    )
    info: dict[str, Any] = {"match": rep.to_dict()}
    if warns:
        info["warnings"] = list(warns)
    return Positions(x_m=xs, y_m=ys, sigma_m=run.sigma, info=info, floor=floor, report=rep,
                     start_xy_m=None if steps.start_known else start_xy), rep


def _choice_key(run: ParticleRun) -> np.ndarray:
    """What :func:`backward_pass` minimises first: the final mode that holds most weight, then the crossings.

    A final particle of the other mode (on the plan or off it) counts as crossing more than any of the winner's.
    """
    ncross = run.cloud.ncross.astype(np.int64)
    free = run.cloud.free
    if not free.any():
        return ncross
    off_wins = float(run.w[free].sum()) > 0.5
    return ncross + np.where(free != off_wins, int(ncross.max()) + 1, 0)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """The runs of set steps of ``mask``: (first step, one past the last)."""
    d = np.diff(np.r_[0, mask.astype(np.int8), 0])
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist(), strict=True))


def _on_plan_runs(off_map: np.ndarray) -> list[tuple[int, int]]:
    """The runs of steps on the plan: (first step, one past the last), the steps ``a..b-1`` (track points ``a..b``)."""
    return _runs(~off_map)


def _crossings_on_plan(plans: list, xy: np.ndarray, lv: np.ndarray, off_map: np.ndarray) -> int:
    """:func:`output_crossings` over the steps on the plan (a step off it is not held to the plan's walls)."""
    if not off_map.any():
        return output_crossings(plans, xy, lv)
    return sum(output_crossings(plans, xy[a:b + 1], lv[a:b + 1]) for a, b in _on_plan_runs(off_map))


def _keep_inside_on_plan(plans: list, xy: np.ndarray, lv: np.ndarray, off_map: np.ndarray,
                         ) -> tuple[np.ndarray, int, list[tuple[float, float]]]:
    """:func:`keep_inside` on each run of steps on the plan; the steps off it stay as the particles took them."""
    if not off_map.any():
        return keep_inside(plans, xy, lv)
    out = xy.copy()
    moved = 0
    passages: list[tuple[float, float]] = []
    for a, b in _on_plan_runs(off_map):
        part, n, pas = keep_inside(plans, out[a:b + 1], lv[a:b + 1])
        out[a:b + 1] = part
        moved += n
        passages += pas
    return out, moved, passages


def _walls_crossed_off_plan(plans: list, xy: np.ndarray, lv: np.ndarray, off_map: np.ndarray,
                            ) -> list[tuple[float, float]]:
    """Where the steps off the plan go through a wall from its walkable area into its walkable area: passages."""
    import shapely

    out: list[tuple[float, float]] = []
    for i in np.flatnonzero(off_map):
        if lv[i] != lv[i + 1]:
            continue
        fp, a, b = plans[lv[i]], xy[i], xy[i + 1]
        if not (fp.segments_cross(a[None], b[None])[0] and fp.contains_xy(a[0], a[1]) and fp.contains_xy(b[0], b[1])):
            continue
        on_wall = shapely.get_coordinates(shapely.intersection(fp.wall_lines, shapely.linestrings([a, b])))
        at = on_wall[np.argmin(np.hypot(*(on_wall - a).T))] if len(on_wall) else 0.5 * (a + b)
        out.append((float(at[0]), float(at[1])))
    return out


def _offmap_warning(off_map: np.ndarray) -> str:
    """The warning that names the stretches of the track off the plan."""
    runs = [(a, b - 1) for a, b in _runs(off_map)]
    where = ", ".join(f"{a}-{b}" if b > a else f"{a}" for a, b in runs[:5]) + (
        f" and {len(runs) - 5} more" if len(runs) > 5 else "")
    return (f"map matching: {int(off_map.sum())} of {len(off_map)} steps left the plan's walkable area and follow "
            f"dead reckoning there (steps {where}): the plan may miss a door or an area the walk went through")
