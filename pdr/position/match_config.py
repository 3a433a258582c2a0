"""The map-matching filter's settings (:class:`MatchConfig`) and what it reports (:class:`MatchReport`).

Both are re-exported by :mod:`pdr.position.mapmatch`, where the filter itself is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from pdr.errors import ConfigError

__all__ = ["DEFAULT_PARTICLES", "MatchConfig", "MatchReport"]


#: The cloud's size by default. On the five MS site1 floors with their plans, held out (the matched P75
#: pooled over the walks and 3 seeds, ``bench/bench_mapmatch.py --floors --lofo``), 1,000 / 2,000 /
#: 3,000 / 5,000 particles give a mean over the floors of 2.34 / 2.31 / 2.29 / 2.26 m; 5,000 is chosen on
#: four of the five leave-one-floor-out folds (3,000 on the fifth), at 504 steps/s on a 2,000-step walk
#: (1,165 with 1,000 in the same run: ``--speed``).
DEFAULT_PARTICLES = 5000


@dataclass(frozen=True)
class MatchConfig:
    """Settings of the map-matching particle filter (defaults tuned on ms-site1-f1, see docs/tracking.md).

    Attributes
    ----------
    n_particles : int
        Particles of the cloud (:data:`DEFAULT_PARTICLES`: more approximate the same posterior better,
        at a cost linear in their number; docs/mapmatching.md gives the held-out curve).
    seed : int
        Seed of the filter's generator: the same seed gives the same track.
    start_radius_m : float
        1-σ of the start position around the given start point, m.
    offset_sigma_deg : float
        1-σ of the initial heading offset δ, deg.
    offset_walk_deg : float
        Random walk of δ per step, deg.
    heading_noise_deg : float
        Per-step heading noise, deg (combined with ``noise_fraction`` × the step's device-heading
        accuracy, ``StepInput.device_sigma_deg``).
    noise_fraction : float
        0.5 / 0.32: half the heading filter's own σ, which ``accuracy_deg`` is 0.32 of
        (``FusionConfig.accuracy_scale``), as the matcher was tuned (then as 0.5 / 0.38 with
        ``accuracy_scale`` 0.38: the same noise).
    accuracy_cap_deg : float
        Largest device-heading accuracy taken as per-step noise, deg (8 × 0.32 / 0.38: the filter's
        own σ of 21°, as the matcher was tuned with a cap of 8° at ``accuracy_scale`` 0.38; a cap of
        12 is chosen on every MS fold by ``bench/bench_mapmatch.py --floors --lofo``, 0.04 m of P75
        within the seeds' spread, but makes an open hall's track lag: ``tests/test_mapmatch.py``): a heading filter's error is
        a slowly varying bias, not white noise per step (a 34° σ as white noise makes the cloud
        diffuse and lag: each step goes on average only cos-weighted forward); above the cap
        the heading counts as known to the cap. 180 (no north yet) is not capped.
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
    reseed_dr_share : float
        Share of a re-seeded cloud placed where dead reckoning puts the walker (from the cloud's
        mean at the last step most of it stayed inside, and from the start), not around the best particle: a
        cloud that is lost took a wrong corridor some steps ago, or the walk left the plan's
        walkable area; the next steps' walls choose between the hypotheses. 0: all around the best
        particle.
    offmap_switch : float
        Per step, the probability that a particle leaves the plan (becomes free: it follows dead
        reckoning, the walls and the walkable area do not weigh it) or, standing in the walkable
        area, comes back to it: the off-map hypothesis for walks where the plan is incomplete
        (undrawn doors, missing areas). 0: no off-map hypothesis (the filter before it).
    offmap_weight : float
        The likelihood of a free particle's step, against 1 for a step on the plan that crosses
        nothing: the plan predicts a walk that keeps to it, the off-map hypothesis predicts nothing,
        so it wins only where the plan's particles keep crossing walls or standing outside.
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

    n_particles: int = DEFAULT_PARTICLES
    seed: int = 0
    start_radius_m: float = 1.0
    offset_sigma_deg: float = 5.0
    offset_walk_deg: float = 0.5
    heading_noise_deg: float = 3.0
    noise_fraction: float = 0.5 / 0.32
    accuracy_cap_deg: float = 8.0 * 0.32 / 0.38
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
    reseed_dr_share: float = 0.5
    offmap_switch: float = 0.0
    offmap_weight: float = 0.4
    max_step_m: float = 2.5
    keep_inside: bool = True
    wall_index: str = "grid"

    def __post_init__(self) -> None:
        def bad(name: str, want: str) -> None:
            raise ConfigError(f"map matching {name}: expected {want}, found {getattr(self, name)!r}")

        if not isinstance(self.n_particles, int) or not 10 <= self.n_particles <= 1_000_000:
            bad("n_particles", "an integer 10..1,000,000")
        for name in ("start_radius_m", "offset_sigma_deg", "offset_walk_deg", "heading_noise_deg", "noise_fraction",
                     "accuracy_cap_deg",
                     "scale_sigma", "scale_walk", "stride_noise", "reseed_radius_m"):
            v = getattr(self, name)
            if v is None and name == "scale_sigma":
                continue
            if not (isinstance(v, int | float) and math.isfinite(v) and 0 <= v <= 1e4):
                bad(name, "a finite number >= 0")
        for name in ("crossing_weight", "outside_weight", "resample_ess", "lost_fraction", "reseed_dr_share",
                     "offmap_switch", "offmap_weight"):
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
        Steps of the output track on the plan that cross a wall or leave the walkable area (the
        steps off it, ``offmap_steps``, are not held to its walls).
    shortened : int
        Steps of the chosen ancestry moved back inside the plan (``keep_inside``).
    crossings_before : int
        Crossings of the chosen ancestry before that.
    offmap_steps : int
        Steps of the output track off the plan (``MatchConfig.offmap_switch``): its ancestry
        followed dead reckoning there, and the plan's walls did not hold it (nor are those steps
        moved back inside).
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
    offmap_steps: int = 0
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
            "offmap_steps": self.offmap_steps,
            "passages_m": [[round(x, 2), round(y, 2)] for x, y in self.passages],
            "reseeds": list(self.reseeds),
            "resamples": self.resamples,
            "n_particles": self.n_particles,
            "seed": self.seed,
        }
