"""Map matching: a particle filter that keeps the walk inside the floor plan (a :class:`Positioner`).

Each particle is a walker hypothesis: a position (map metres), a heading offset ``δ`` (what the
calibration's residual, the way the phone is held and the map's own north error add to the
heading source, rad) and a stride scale ``s`` (the stride profile's error). Step ``k`` with
heading ``ψ_k`` (rad clockwise from the map's +y) and stride ``L_k`` moves particle ``i`` by

    ψ = ψ_k + δ_i + ε_ψ,   ε_ψ ~ N(0, σ_ψ,k²),  σ_ψ,k = hypot(heading_noise, noise_fraction · accuracy_k)
    L = L_k s_i (1 + ε_L),  ε_L ~ N(0, stride_noise²)
    p_i ← p_i + L (sin ψ, cos ψ)

and ``δ``, ``s`` walk at random (``offset_walk_deg``, ``scale_walk`` per step). A step that
crosses a wall (leaving the walkable area or crossing an interior wall; coming back in is free)
keeps its particle with weight × ``crossing_weight`` (not certain death: plans
miss doors and straight lines between waypoints cut corners; :mod:`pdr.floorplan`'s walls are
the plan's, not the building's), and every step that ends outside the walkable area × ``outside_weight``.
Systematic resampling (written out: filterpy.monte_carlo.systematic_resample loops in Python over
the particles) when the effective sample size falls below ``resample_ess`` · N.

When the cloud is lost (at least ``lost_fraction`` of the weight crossed a wall or stood outside
the walkable area at each of ``lost_steps`` consecutive steps), the particles are re-seeded around the estimate with the
radius and offset spread widened, and a warning says at which step; a walk never crashes it.

The output track is the ancestry of the best final particle (a backward pass over the stored
resampling indices), so each of its steps is a step some particle took, not the cloud's mean
walking through walls; the per-step position uncertainty is the weighted spread of the cloud
(the filtering distribution at that step). The final cloud's weighted mean ``δ`` and ``s`` are
reported (:class:`MatchReport`): how far the calibration, the stride profile and the map's north
were off.

Floors: with a :class:`pdr.floorplan.Venue` and barometric floor changes (:mod:`pdr.motion.floors`),
a particle changes level only where the venue connects the two levels at its position (stairs,
elevators, escalators); elsewhere its weight is × ``crossing_weight``.

Seeded: the same ``seed`` gives the same track.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from pdr.errors import ConfigError
from pdr.position import Positions, StepInput
from pdr.position.matched_track import backward_pass, keep_inside, levels_of, output_crossings, weighted_sum

__all__ = ["MatchConfig", "MatchReport", "ParticleFilter", "match_steps"]

#: Most bytes the stored history (positions and resampling indices) may take.
MAX_HISTORY_BYTES = 2_000_000_000


@dataclass(frozen=True)
class MatchConfig:
    """Settings of the map-matching particle filter (defaults tuned on ms-site1-f1, see docs/tracking.md).

    Attributes
    ----------
    n_particles : int
    seed : int
        Seed of the filter's generator: the same seed gives the same track.
    start_radius_m : float
        1-σ of the start position around the given start point, m.
    offset_sigma_deg : float
        1-σ of the initial heading offset δ, deg.
    offset_walk_deg : float
        Random walk of δ per step, deg.
    heading_noise_deg : float
        Per-step heading noise, deg (combined with ``noise_fraction`` × the step's heading accuracy).
    noise_fraction : float
    scale_sigma : float or None
        1-σ of the initial stride scale around 1; None: 0.04 for strides from a fitted profile
        (``StepInput.stride_fitted``: pdr profile, a few % off), 0.10 for the default model.
    scale_walk : float
        Random walk of the stride scale per step.
    scale_range : (float, float)
        Bounds of the stride scale.
    stride_noise : float
        Relative per-step stride noise.
    crossing_weight : float
        Weight factor of a step that crosses a wall (0 = certain death).
    outside_weight : float
        Weight factor of each step that ends outside the walkable area.
    resample_ess : float
        Resample when the effective sample size < this × N.
    lost_fraction : float
        Fraction of the weight crossing a wall that counts as a lost step.
    lost_steps : int
        Consecutive lost steps before re-seeding.
    reseed_radius_m : float
        1-σ of the re-seeded positions around the estimate, m.
    max_step_m : float
        Longest move a particle makes in one step, m (longer strides are clipped).
    wall_index : {"grid", "strtree"}
        How steps are tested against the walls: a uniform grid of wall segments
        (:class:`pdr.floorplan.wallgrid.WallGrid`, the default) or a shapely STRtree query per step
        (the same answers, slower: ``bench/bench_mapmatch.py --speed`` measures both).
    keep_inside : bool
        Move the output track's steps that still cross a wall (where every particle did: a room
        smaller than the walk in it, a corner) back inside, unless that takes the track more than
        2 m from the particles' path: there the walk went through a wall of the plan (a door it
        does not draw), and the crossing stays, reported in ``MatchReport.passages``.
    """

    n_particles: int = 1000
    seed: int = 0
    start_radius_m: float = 1.0
    offset_sigma_deg: float = 5.0
    offset_walk_deg: float = 0.5
    heading_noise_deg: float = 3.0
    noise_fraction: float = 0.5
    scale_sigma: float | None = None
    scale_walk: float = 0.002
    scale_range: tuple[float, float] = (0.6, 1.6)
    stride_noise: float = 0.05
    crossing_weight: float = 0.02
    outside_weight: float = 0.2
    resample_ess: float = 0.5
    lost_fraction: float = 0.98
    lost_steps: int = 3
    reseed_radius_m: float = 3.0
    max_step_m: float = 2.5
    keep_inside: bool = True
    wall_index: str = "grid"

    def __post_init__(self) -> None:
        def bad(name: str, want: str) -> None:
            raise ConfigError(f"map matching {name}: expected {want}, found {getattr(self, name)!r}")

        if not isinstance(self.n_particles, int) or not 10 <= self.n_particles <= 1_000_000:
            bad("n_particles", "an integer 10..1,000,000")
        for name in ("start_radius_m", "offset_sigma_deg", "offset_walk_deg", "heading_noise_deg", "noise_fraction",
                     "scale_sigma", "scale_walk", "stride_noise", "reseed_radius_m"):
            v = getattr(self, name)
            if v is None and name == "scale_sigma":
                continue
            if not (isinstance(v, int | float) and math.isfinite(v) and 0 <= v <= 1e4):
                bad(name, "a finite number >= 0")
        for name in ("crossing_weight", "outside_weight", "resample_ess", "lost_fraction"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and 0 <= v <= 1):
                bad(name, "a number in [0, 1]")
        lo, hi = self.scale_range
        if not 0 < lo <= 1 <= hi <= 10:
            bad("scale_range", "0 < low <= 1 <= high <= 10")
        if not 0.1 <= self.max_step_m <= 10:
            bad("max_step_m", "0.1..10 m")
        if not isinstance(self.lost_steps, int) or self.lost_steps < 1:
            bad("lost_steps", "an integer >= 1")
        if self.wall_index not in ("grid", "strtree"):
            bad("wall_index", "'grid' or 'strtree'")


@dataclass(frozen=True)
class MatchReport:
    """What the filter learnt about the walk.

    Attributes
    ----------
    heading_offset_deg, heading_offset_sigma_deg : float
        Final weighted mean and spread of the heading offset δ, deg (clockwise; add it to the
        heading source's heading to get the matched walking direction).
    stride_scale, stride_scale_sigma : float
        Final weighted mean and spread of the stride scale.
    crossings : int
        Steps of the output track that cross a wall or leave the walkable area.
    shortened : int
        Steps of the chosen ancestry moved back inside the plan (``keep_inside``).
    crossings_before : int
        Crossings of the chosen ancestry before that.
    passages : tuple of (x, y)
        Where the track still goes through a wall (the particles did, and the track could not
        follow them otherwise): doors the plan may not draw, map metres.
    clouds : tuple of (int, (K, 2) float)
        The particle cloud (up to 400 particles, drawn by weight) after a few steps, for pictures
        (:func:`pdr.view.plots.plot_match`): (step index, positions in map metres).
    reseeds : tuple of int
        Steps at which the lost cloud was re-seeded.
    resamples : int
    n_particles : int
    seed : int
    warnings : tuple of str
    """

    heading_offset_deg: float
    heading_offset_sigma_deg: float
    stride_scale: float
    stride_scale_sigma: float
    crossings: int
    reseeds: tuple[int, ...]
    resamples: int
    n_particles: int
    seed: int
    warnings: tuple[str, ...] = ()
    shortened: int = 0
    crossings_before: int = 0
    passages: tuple[tuple[float, float], ...] = ()
    clouds: tuple[tuple[int, np.ndarray], ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready values."""
        return {
            "heading_offset_deg": round(self.heading_offset_deg, 3),
            "heading_offset_sigma_deg": round(self.heading_offset_sigma_deg, 3),
            "stride_scale": round(self.stride_scale, 4),
            "stride_scale_sigma": round(self.stride_scale_sigma, 4),
            "crossings": self.crossings,
            "crossings_before_shortening": self.crossings_before,
            "shortened_steps": self.shortened,
            "passages_m": [[round(x, 2), round(y, 2)] for x, y in self.passages],
            "reseeds": list(self.reseeds),
            "resamples": self.resamples,
            "n_particles": self.n_particles,
            "seed": self.seed,
        }


@dataclass
class _Cloud:
    x: np.ndarray  # position, map metres
    y: np.ndarray
    off: np.ndarray  # heading offset δ, rad
    scale: np.ndarray  # stride scale s
    inside: np.ndarray  # in the walkable area of its level
    ncross: np.ndarray  # steps that crossed a wall or stood outside, along its ancestry
    level: np.ndarray  # index into the venue's levels
    linked: np.ndarray  # stood in a connector to the target level during the current floor change

    def take(self, idx: np.ndarray) -> None:
        for name in ("x", "y", "off", "scale", "inside", "ncross", "level", "linked"):
            setattr(self, name, getattr(self, name)[idx])


def _mark_linked(venue: Any, cloud: _Cloud) -> None:
    """Inside a barometric floor change: note the particles standing in a connector to a neighbouring level.

    The target level is known only at the change's end, so a connector to either neighbour counts
    (an elevator's to any level: :meth:`pdr.floorplan.Venue.connected`).
    """
    n_lv = len(venue.levels)
    for lv in np.unique(cloud.level):
        sel = np.nonzero(cloud.level == lv)[0]
        for tgt in range(n_lv):
            if tgt != lv:
                cloud.linked[sel] |= venue.connected(int(lv), tgt, cloud.x[sel], cloud.y[sel])


def _apply_change(venue: Any, cloud: _Cloud, w: np.ndarray, delta: int, crossing_weight: float) -> np.ndarray:
    """The last step of a floor change: every particle moves ``delta`` levels (clipped to the venue).

    Those that never stood in a connector during the change, or cannot move (already at the top
    or bottom level), keep it with weight × ``crossing_weight``.
    """
    target = np.clip(cloud.level + delta, 0, len(venue.levels) - 1)
    ok = cloud.linked & (target != cloud.level)
    w = w * np.where(ok, 1.0, crossing_weight)
    cloud.level = target
    cloud.linked = np.zeros(len(w), dtype=bool)
    return w


def systematic_resample(w: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Indices of a systematic resample of normalised weights ``w`` (one uniform draw).

    Examples
    --------
    >>> systematic_resample(np.array([0.0, 1.0, 0.0]), np.random.default_rng(0)).tolist()
    [1, 1, 1]
    """
    n = len(w)
    c = np.cumsum(w)
    c[-1] = 1.0
    return np.searchsorted(c, (rng.random() + np.arange(n)) / n, side="right").clip(0, n - 1)


def _seed_positions(fp: Any, rng: np.random.Generator, n: int, xy: tuple[float, float], radius_m: float,
                    ) -> tuple[np.ndarray, np.ndarray]:
    """``n`` points ~ N(xy, radius²) inside the walkable area (redrawn up to 8 times; then at xy).

    Where ``xy`` itself is walkable, the points are also in sight of it (no wall between): the
    cloud spreads, it does not jump through a wall.
    """
    x = np.full(n, float(xy[0]))
    y = np.full(n, float(xy[1]))
    if radius_m <= 0:
        return x, y
    sight = fp is not None and bool(fp.contains_xy(xy[0], xy[1]))
    todo = np.arange(n)
    for _ in range(8):
        x[todo] = xy[0] + rng.normal(0.0, radius_m, len(todo))
        y[todo] = xy[1] + rng.normal(0.0, radius_m, len(todo))
        if fp is None:
            return x, y
        if sight:
            ends = np.column_stack([x[todo], y[todo]])
            ok = ~fp.segments_cross(np.broadcast_to(np.asarray(xy, dtype=float), ends.shape), ends)
        else:
            ok = fp.contains_xy(x[todo], y[todo])
        todo = todo[~ok]
        if len(todo) == 0:
            return x, y
    x[todo], y[todo] = xy[0], xy[1]
    return x, y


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
    psi = np.asarray(steps.heading_rad, dtype=np.float64)
    L = np.asarray(steps.stride_m, dtype=np.float64)
    m, n = len(psi), cfg.n_particles
    if fp is None:
        from pdr.position import DeadReckoning

        pos = DeadReckoning().position(steps)
        msg = "map matching: no floor plan, the track is dead reckoning"
        rep = MatchReport(0.0, 0.0, 1.0, 0.0, 0, (), 0, n, cfg.seed, (msg,))
        return replace(pos, info={"match": rep.to_dict(), "warnings": [msg]}), rep
    if m * n * 12 > MAX_HISTORY_BYTES:
        raise ConfigError(
            f"map matching: expected steps × particles ≤ {MAX_HISTORY_BYTES // 12:,}, found {m:,} steps × {n:,} "
            "particles: use fewer particles (--particles)"
        )
    acc = steps.heading_sigma_deg
    acc = np.zeros(m) if acc is None else np.nan_to_num(np.asarray(acc, dtype=np.float64), nan=90.0)
    sig_psi = np.radians(np.hypot(cfg.heading_noise_deg, cfg.noise_fraction * np.minimum(acc, 180.0)))
    rng = np.random.default_rng(cfg.seed)
    venue = steps.venue
    plans = list(venue.levels) if venue is not None else [fp]
    if cfg.wall_index == "grid":
        grids = [p.wall_grid(cfg.max_step_m) for p in plans]
    else:
        from pdr.floorplan.wallgrid import TreeWalls

        grids = [TreeWalls(p.walls) for p in plans]
    change = np.zeros(m, dtype=np.int64) if steps.level_change is None else np.asarray(steps.level_change, np.int64)
    changing = np.zeros(m, dtype=bool) if steps.changing is None else np.asarray(steps.changing, dtype=bool)
    start_level = int(steps.start_level)
    multi = len(plans) > 1
    lo, hi = cfg.scale_range
    scale_sigma = cfg.scale_sigma if cfg.scale_sigma is not None else (0.04 if steps.stride_fitted else 0.10)

    warns: list[str] = []

    def inside_of(level: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        if not multi:
            return plans[0].contains_xy(x, y)
        out = np.zeros(len(x), dtype=bool)
        for lv in np.unique(level):
            sel = level == lv
            out[sel] = plans[lv].contains_xy(x[sel], y[sel])
        return out

    def seed_cloud(xy: tuple[float, float], level: int, radius: float, off0: float, off_sigma_deg: float,
                   scale0: float, scale_sigma: float) -> _Cloud:
        x, y = _seed_positions(plans[level], rng, n, xy, radius)
        lv = np.full(n, level, dtype=np.int64)
        return _Cloud(
            x=x, y=y,
            off=off0 + np.radians(off_sigma_deg) * rng.standard_normal(n),
            scale=np.clip(scale0 + scale_sigma * rng.standard_normal(n), lo, hi),
            inside=inside_of(lv, x, y), ncross=np.zeros(n, dtype=np.int32), level=lv,
            linked=np.zeros(n, dtype=bool),
        )

    cloud = seed_cloud(steps.start_xy_m, start_level, cfg.start_radius_m, 0.0, cfg.offset_sigma_deg, 1.0,
                       scale_sigma)
    if not steps.start_known:
        # nothing gave the start: anywhere on the start level's walkable area
        spread = plans[start_level].random_walkable_point(rng, n)
        cloud.x, cloud.y = spread[:, 0].copy(), spread[:, 1].copy()
        cloud.inside = np.ones(n, dtype=bool)
        area = plans[start_level].walkable_area_m2
        warns.append(f"map matching: no start point (no truth, no --start): {n} particles spread over "
                     f"{area:,.0f} m² of walkable area" + ("; more particles (--particles) help on a plan this "
                                                           "large" if area > 20.0 * n else ""))
    x_init, y_init = cloud.x.copy(), cloud.y.copy()
    hist_x = np.empty((m, n), dtype=np.float32)
    hist_y = np.empty((m, n), dtype=np.float32)
    hist_level = np.empty((m, n), dtype=np.int8) if multi else None
    parent = np.empty((m, n), dtype=np.int32)
    ident = np.arange(n, dtype=np.int32)
    sigma = np.empty(m)
    walk_off = math.radians(cfg.offset_walk_deg)
    lost = 0
    reseeds: list[int] = []
    resamples = 0
    w = np.full(n, 1.0 / n)
    snap_at = set(np.unique(np.linspace(0, m - 1, 5)[1:].round().astype(int)).tolist()) if m > 4 else set()
    clouds: list[tuple[int, np.ndarray]] = []
    snap_rng = np.random.default_rng([cfg.seed, 1])  # its own stream: pictures do not change the track
    for k in range(m):
        floor_step = venue is not None and (changing[k] or change[k] != 0)
        if floor_step:
            _mark_linked(venue, cloud)
        # move: ψ = ψ_k + δ + ε_ψ, L = L_k s (1 + ε_L)
        noise = rng.standard_normal((4, n), dtype=np.float32)
        cloud.off += walk_off * noise[2]
        cloud.scale = np.clip(cloud.scale + cfg.scale_walk * noise[3], lo, hi)
        h = psi[k] + cloud.off + sig_psi[k] * noise[0]
        step = np.minimum(L[k] * cloud.scale * (1.0 + cfg.stride_noise * noise[1]), cfg.max_step_m)
        nx = cloud.x + step * np.sin(h)
        ny = cloud.y + step * np.cos(h)
        if multi:
            hit = np.zeros(n, dtype=bool)
            for lv in np.unique(cloud.level):
                sel = np.nonzero(cloud.level == lv)[0]
                hit[sel] = grids[lv].hits_xy(cloud.x[sel], cloud.y[sel], nx[sel], ny[sel])
        else:
            hit = grids[0].hits_xy(cloud.x, cloud.y, nx, ny)
        was_inside = cloud.inside
        if hit.any():
            idx = np.nonzero(hit)[0]
            cloud.inside = was_inside.copy()
            cloud.inside[idx] = inside_of(cloud.level[idx], nx[idx], ny[idx])
        cloud.x, cloud.y = nx, ny
        # a crossing that ends outside, or crosses an interior wall, costs; coming back in does not
        bad = hit & (was_inside | ~cloud.inside)
        out = ~cloud.inside
        stray = 0.0
        if bad.any() or out.any():
            strayed = bad | out
            stray = float(w[strayed].sum())  # of the weight before this step's evidence
            w = w * np.where(bad, cfg.crossing_weight, 1.0) * np.where(out, cfg.outside_weight, 1.0)
            cloud.ncross += strayed
        if floor_step:
            _mark_linked(venue, cloud)
            if change[k] != 0:
                w = _apply_change(venue, cloud, w, int(change[k]), cfg.crossing_weight)
                # the new level's walkable area decides from here on
                cloud.inside = inside_of(cloud.level, cloud.x, cloud.y)
        lost = lost + 1 if stray >= cfg.lost_fraction else 0
        hist_x[k], hist_y[k] = cloud.x, cloud.y
        if hist_level is not None:
            hist_level[k] = cloud.level
        total = float(w.sum())
        w = w / total if total > 0 else np.full(n, 1.0 / n)
        mx, my = weighted_sum(w, cloud.x), weighted_sum(w, cloud.y)
        sigma[k] = math.sqrt(max(weighted_sum(w, (cloud.x - mx) ** 2 + (cloud.y - my) ** 2), 0.0))
        parent[k] = ident
        if k in snap_at:
            pick = snap_rng.choice(n, size=min(n, 400), p=w)
            clouds.append((k, np.column_stack([cloud.x[pick], cloud.y[pick]])))
        if lost >= cfg.lost_steps or total <= 0:
            reseeds.append(k)
            j = int(np.argmax(w))
            ang = float(np.angle(np.sum(w * np.exp(1j * cloud.off))))
            fresh = seed_cloud((float(cloud.x[j]), float(cloud.y[j])), int(cloud.level[j]), cfg.reseed_radius_m,
                               ang, 2.0 * cfg.offset_sigma_deg, weighted_sum(w, cloud.scale), 2.0 * scale_sigma)
            # the history keeps one lineage through a re-seed: every fresh particle descends from j
            parent[k] = j
            hist_x[k], hist_y[k] = cloud.x[j], cloud.y[j]
            if hist_level is not None:
                hist_level[k] = cloud.level[j]
            fresh.ncross[:] = cloud.ncross[j]
            fresh.linked[:] = cloud.linked[j]
            cloud = fresh
            w = np.full(n, 1.0 / n)
            lost = 0
            continue
        if 1.0 / weighted_sum(w, w) < cfg.resample_ess * n and k < m - 1:
            idx = systematic_resample(w, rng)
            cloud.take(idx)
            w = np.full(n, 1.0 / n)
            parent[k] = idx
            resamples += 1
    xs, ys, j_end, j_start = backward_pass(hist_x, hist_y, parent, w, cloud.ncross)
    start_xy = (float(x_init[j_start]), float(y_init[j_start])) if not steps.start_known else \
        (float(steps.start_xy_m[0]), float(steps.start_xy_m[1]))
    floor = None
    if hist_level is not None and m:
        lv_path = np.empty(m, dtype=np.int64)
        j = j_end
        for k in range(m - 1, -1, -1):
            lv_path[k] = hist_level[k, j]
            if k > 0:
                j = int(parent[k - 1, j])
        floor = np.asarray(venue.ordinals, dtype=float)[lv_path]
    elif venue is not None:
        floor = np.full(m, float(venue.ordinals[start_level]))
    if reseeds:
        warns.append(
            "map matching: the particle cloud was lost (every particle crossing walls) and re-seeded around "
            f"its estimate at step(s) {', '.join(str(s) for s in reseeds[:10])}"
            + (f" and {len(reseeds) - 10} more" if len(reseeds) > 10 else "")
        )
    xy = np.column_stack([np.r_[start_xy[0], xs], np.r_[start_xy[1], ys]])
    lv_of_step = levels_of(venue, floor, start_level, m)
    n_before = output_crossings(plans, xy, lv_of_step)
    shortened = 0
    passages: list[tuple[float, float]] = []
    if cfg.keep_inside and n_before:
        xy, shortened, passages = keep_inside(plans, xy, lv_of_step)
        xs, ys = xy[1:, 0].copy(), xy[1:, 1].copy()
    if passages:
        warns.append(
            "map matching: the walk went through a wall of the plan (a door it does not draw?) at "
            + ", ".join(f"({x:.1f}, {y:.1f})" for x, y in passages[:5]) + " m")
    n_cross = output_crossings(plans, xy, lv_of_step) if shortened else n_before
    off = float(np.angle(np.sum(w * np.exp(1j * cloud.off))))
    r_len = float(abs(np.sum(w * np.exp(1j * (cloud.off - off)))))
    off_sd = math.sqrt(max(-2.0 * math.log(max(r_len, 1e-300)), 0.0))  # circular standard deviation
    sc = weighted_sum(w, cloud.scale)
    sc_sd = math.sqrt(max(weighted_sum(w, (cloud.scale - sc) ** 2), 0.0))
    rep = MatchReport(
        heading_offset_deg=math.degrees(off), heading_offset_sigma_deg=math.degrees(off_sd),
        stride_scale=sc, stride_scale_sigma=sc_sd, crossings=n_cross, reseeds=tuple(reseeds),
        resamples=resamples, n_particles=n, seed=cfg.seed, warnings=tuple(warns), shortened=shortened,
        crossings_before=n_before, passages=tuple(passages), clouds=tuple(clouds),
    )
    info: dict[str, Any] = {"match": rep.to_dict()}
    if warns:
        info["warnings"] = list(warns)
    return Positions(x_m=xs, y_m=ys, sigma_m=sigma, info=info, floor=floor, report=rep,
                     start_xy_m=None if steps.start_known else start_xy), rep

