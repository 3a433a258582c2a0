"""The particles of the map-matching filter and one run of it over a walk (:class:`ParticleRun`).

:func:`pdr.position.mapmatch.match_steps` sets a run up, steps it over the walk and turns its
history into the output track; the model (what a step does to a particle) is described there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from pdr.position.match_config import MatchConfig
from pdr.position.matched_track import weighted_sum

__all__ = ["GOOD_STRAY", "Cloud", "ParticleRun", "systematic_resample"]

#: A step is good (a re-seed's dead reckoning may start from the cloud's mean there) when at most
#: this share of the weight crossed a wall or stood outside.
GOOD_STRAY = 0.5


@dataclass
class Cloud:
    """The particles: one array entry each."""

    x: np.ndarray  # position, map metres
    y: np.ndarray
    off: np.ndarray  # heading offset δ, rad
    scale: np.ndarray  # stride scale s
    inside: np.ndarray  # in the walkable area of its level
    ncross: np.ndarray  # steps that crossed a wall or stood outside, along its ancestry
    level: np.ndarray  # index into the venue's levels
    linked: np.ndarray  # stood in a connector to the target level during the current floor change
    free: np.ndarray  # off the plan: follows dead reckoning, the walls do not weigh it (``MatchConfig.offmap_switch``)

    FIELDS = ("x", "y", "off", "scale", "inside", "ncross", "level", "linked", "free")

    def take(self, idx: np.ndarray) -> None:
        """Keep the particles ``idx`` (in that order, with repeats)."""
        for name in self.FIELDS:
            setattr(self, name, getattr(self, name)[idx])

    def keep_where(self, mask: np.ndarray, other: Cloud) -> None:
        """Take ``other``'s particles where ``mask`` is set (in place)."""
        for name in self.FIELDS:
            getattr(self, name)[mask] = getattr(other, name)[mask]


def _mark_linked(venue: Any, cloud: Cloud) -> None:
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


def _apply_change(venue: Any, cloud: Cloud, w: np.ndarray, delta: int, crossing_weight: float) -> np.ndarray:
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




class ParticleRun:
    """One run of the map-matching filter over a walk: the cloud, its weights and its history.

    Each step is :meth:`predict` (move every particle), :meth:`weigh` (walls, the walkable area,
    a floor change), :meth:`record` (normalise, store the step, the cloud's spread), then
    :meth:`reseed` when the cloud is lost or :meth:`resample` when the weights have degenerated;
    :meth:`step` does them in that order. The random draws are those of one generator seeded with
    ``config.seed``, in that order: the same seed gives the same run.

    Parameters
    ----------
    config : MatchConfig
    plans : list of FloorPlan
        The venue's levels (or the one plan), indexed by a particle's ``level``.
    walls : list
        One wall index per plan (``hits_xy(x0, y0, x1, y1)``).
    venue : Venue or None
    heading_rad, stride_m, heading_noise_rad : (M,) float
        Per step: heading (clockwise from the map's +y), stride, 1-σ of the heading noise.
    level_change : (M,) int
        Levels changed at the end of each step (barometer).
    changing : (M,) bool
        Steps inside a barometric floor change.
    scale_sigma : float
        1-σ of the initial stride scale.
    """

    def __init__(self, config: MatchConfig, plans: list, walls: list, venue: Any, heading_rad: np.ndarray,
                 stride_m: np.ndarray, heading_noise_rad: np.ndarray, level_change: np.ndarray,
                 changing: np.ndarray, scale_sigma: float) -> None:
        self.cfg = config
        self.plans, self.walls, self.venue = plans, walls, venue
        self.psi, self.stride_m, self.sig_psi = heading_rad, stride_m, heading_noise_rad
        self.change, self.changing = level_change, changing
        self.scale_sigma = scale_sigma
        self.m, self.n = len(heading_rad), config.n_particles
        self.multi = len(plans) > 1
        self.rng = np.random.default_rng(config.seed)
        self.snap_rng = np.random.default_rng([config.seed, 1])  # its own stream: pictures do not change the track
        self.walk_off = math.radians(config.offset_walk_deg)
        m, n = self.m, self.n
        self.hist_x = np.empty((m, n), dtype=np.float32)
        self.hist_y = np.empty((m, n), dtype=np.float32)
        self.hist_level = np.empty((m, n), dtype=np.int8) if self.multi else None
        self.hist_free = np.zeros((m, n), dtype=bool)
        self.free_share = np.zeros(m)  # the off-map hypothesis' weight after each step
        self.parent = np.empty((m, n), dtype=np.int32)
        self.ident = np.arange(n, dtype=np.int32)
        self.sigma = np.empty(m)
        self.mean_xy = np.empty((m, 2))
        self.mean_off_scale = np.empty((m, 2))  # the cloud's weighted mean offset (rad) and stride scale
        raw = np.column_stack([stride_m * np.sin(heading_rad), stride_m * np.cos(heading_rad)])
        self.dr_cum = np.vstack([np.zeros((1, 2)), np.cumsum(raw, axis=0)])  # raw dead reckoning before step k
        self.lost = 0
        self.last_good = -1  # the last good step (-1: none yet, the start)
        self.reseeds: list[int] = []
        self.resamples = 0
        self.w = np.full(n, 1.0 / n)
        self.snap_at = set(np.unique(np.linspace(0, m - 1, 5)[1:].round().astype(int)).tolist()) if m > 4 else set()
        self.clouds: list[tuple[int, np.ndarray]] = []
        self.cloud: Cloud | None = None

    def inside_of(self, level: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Whether each point is in the walkable area of its level."""
        if not self.multi:
            return self.plans[0].contains_xy(x, y)
        out = np.zeros(len(x), dtype=bool)
        for lv in np.unique(level):
            sel = level == lv
            out[sel] = self.plans[lv].contains_xy(x[sel], y[sel])
        return out

    def seed(self, xy: tuple[float, float], level: int, radius: float, off0: float, off_sigma_deg: float,
             scale0: float, scale_sigma: float) -> Cloud:
        """A fresh cloud around ``xy`` on ``level``: offsets ~ N(off0, σ²), scales ~ N(scale0, σ²) clipped."""
        n, rng = self.n, self.rng
        lo, hi = self.cfg.scale_range
        x, y = _seed_positions(self.plans[level], rng, n, xy, radius)
        lv = np.full(n, level, dtype=np.int64)
        return Cloud(
            x=x, y=y,
            off=off0 + np.radians(off_sigma_deg) * rng.standard_normal(n),
            scale=np.clip(scale0 + scale_sigma * rng.standard_normal(n), lo, hi),
            inside=self.inside_of(lv, x, y), ncross=np.zeros(n, dtype=np.int32), level=lv,
            linked=np.zeros(n, dtype=bool), free=np.zeros(n, dtype=bool),
        )

    def start(self, xy: tuple[float, float], level: int, known: bool) -> str | None:
        """Seed the first cloud around the start; unknown: spread over the level's walkable area (a warning)."""
        cfg, n = self.cfg, self.n
        self.cloud = self.seed(xy, level, cfg.start_radius_m, 0.0, cfg.offset_sigma_deg, 1.0, self.scale_sigma)
        warning = None
        if not known:
            # nothing gave the start: anywhere on the start level's walkable area
            spread = self.plans[level].random_walkable_point(self.rng, n)
            self.cloud.x, self.cloud.y = spread[:, 0].copy(), spread[:, 1].copy()
            self.cloud.inside = np.ones(n, dtype=bool)
            area = self.plans[level].walkable_area_m2
            warning = (f"map matching: no start point (no truth, no --start): {n} particles spread over "
                       f"{area:,.0f} m² of walkable area" + ("; more particles (--particles) help on a plan this "
                                                             "large" if area > 20.0 * n else ""))
        self.x_init, self.y_init = self.cloud.x.copy(), self.cloud.y.copy()
        self.start_xy = (float(xy[0]), float(xy[1])) if known else None
        return warning

    def predict(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Step ``k``'s move of every particle (ψ = ψ_k + δ + ε_ψ, L = L_k s (1 + ε_L)): the new positions."""
        cfg, cloud, n = self.cfg, self.cloud, self.n
        lo, hi = cfg.scale_range
        if cfg.offmap_switch > 0:
            self.switch_mode()
        noise = self.rng.standard_normal((4, n), dtype=np.float32)
        cloud.off += self.walk_off * noise[2]
        cloud.scale = np.clip(cloud.scale + cfg.scale_walk * noise[3], lo, hi)
        h = self.psi[k] + cloud.off + self.sig_psi[k] * noise[0]
        step = np.minimum(self.stride_m[k] * cloud.scale * (1.0 + cfg.stride_noise * noise[1]), cfg.max_step_m)
        return cloud.x + step * np.sin(h), cloud.y + step * np.cos(h)

    def switch_mode(self) -> None:
        """The mode's Markov move: each particle leaves the plan, or comes back to it, with ``offmap_switch``.

        Only a particle in the walkable area comes back (one outside it would be on the plan and outside).
        """
        cloud = self.cloud
        flip = self.rng.random(self.n) < self.cfg.offmap_switch
        flip &= ~cloud.free | cloud.inside
        if flip.any():
            cloud.free = cloud.free ^ flip

    def wall_hits(self, nx: np.ndarray, ny: np.ndarray) -> np.ndarray:
        """Which particles' moves to (nx, ny) cross a wall of their level."""
        cloud = self.cloud
        if not self.multi:
            return self.walls[0].hits_xy(cloud.x, cloud.y, nx, ny)
        hit = np.zeros(self.n, dtype=bool)
        for lv in np.unique(cloud.level):
            sel = np.nonzero(cloud.level == lv)[0]
            hit[sel] = self.walls[lv].hits_xy(cloud.x[sel], cloud.y[sel], nx[sel], ny[sel])
        return hit

    def weigh(self, k: int, nx: np.ndarray, ny: np.ndarray) -> float:
        """Move the cloud to (nx, ny) and weigh the move by the plan; the weight that strayed (before it)."""
        cfg, cloud = self.cfg, self.cloud
        floor_step = self.venue is not None and (self.changing[k] or self.change[k] != 0)
        hit = self.wall_hits(nx, ny)
        was_inside = cloud.inside
        if hit.any():
            idx = np.nonzero(hit)[0]
            cloud.inside = was_inside.copy()
            cloud.inside[idx] = self.inside_of(cloud.level[idx], nx[idx], ny[idx])
        cloud.x, cloud.y = nx, ny
        # a crossing that ends outside, or crosses an interior wall, costs; coming back in does not
        bad = hit & (was_inside | ~cloud.inside)
        out = ~cloud.inside
        free = cloud.free
        any_free = bool(free.any())
        if any_free:  # off the plan, the walls do not weigh: the step costs offmap_weight instead
            bad &= ~free
            out &= ~free
        stray = 0.0
        if bad.any() or out.any():
            strayed = bad | out
            stray = float(self.w[strayed].sum())  # of the weight before this step's evidence
            if any_free:  # the share of the plan hypothesis' weight
                on = float(self.w[~free].sum())
                stray = stray / on if on > 0 else 0.0
            self.w = self.w * np.where(bad, cfg.crossing_weight, 1.0) * np.where(out, cfg.outside_weight, 1.0)
            cloud.ncross += strayed
        if any_free:
            self.w = self.w * np.where(free, cfg.offmap_weight, 1.0)
        if floor_step:
            _mark_linked(self.venue, cloud)
            if self.change[k] != 0:
                self.w = _apply_change(self.venue, cloud, self.w, int(self.change[k]), cfg.crossing_weight)
                # the new level's walkable area decides from here on
                cloud.inside = self.inside_of(cloud.level, cloud.x, cloud.y)
        return stray

    def record(self, k: int) -> float:
        """Store step ``k`` (positions, levels, no resampling yet), normalise the weights, the cloud's spread.

        Returns the weights' total before normalising (0: every particle died).
        """
        cloud, n = self.cloud, self.n
        self.hist_x[k], self.hist_y[k] = cloud.x, cloud.y
        if self.hist_level is not None:
            self.hist_level[k] = cloud.level
        total = float(self.w.sum())
        w = self.w / total if total > 0 else np.full(n, 1.0 / n)
        self.w = w
        if self.cfg.offmap_switch > 0:  # else no particle is ever free: the history's zeros stand
            self.hist_free[k] = cloud.free
            self.free_share[k] = weighted_sum(w, cloud.free)
        mx, my = weighted_sum(w, cloud.x), weighted_sum(w, cloud.y)
        self.sigma[k] = math.sqrt(max(weighted_sum(w, (cloud.x - mx) ** 2 + (cloud.y - my) ** 2), 0.0))
        self.mean_xy[k] = mx, my
        self.mean_off_scale[k] = weighted_sum(w, cloud.off), weighted_sum(w, cloud.scale)
        self.parent[k] = self.ident
        if k in self.snap_at:
            pick = self.snap_rng.choice(n, size=min(n, 400), p=w)
            self.clouds.append((k, np.column_stack([cloud.x[pick], cloud.y[pick]])))
        return total

    def reseed(self, k: int) -> None:
        """The cloud is lost: a fresh, wider one around the best particle and the dead-reckoning anchors.

        The history keeps the best particle as the parent of every fresh one. The off-map particles
        (``Cloud.free``) are not lost (the walls do not weigh them): they stay, with their weight;
        the fresh ones share the rest.
        """
        cfg, cloud, w = self.cfg, self.cloud, self.w
        self.reseeds.append(k)
        keep = cloud.free if not cloud.free.all() else np.zeros(self.n, dtype=bool)
        n_keep = int(keep.sum())
        w_on = np.where(keep, 0.0, w) if n_keep else w
        if n_keep and w_on.sum() <= 0:
            w_on = np.where(keep, 0.0, 1.0)
        w_on = w_on / w_on.sum()
        j = int(np.argmax(w_on))
        ang = float(np.angle(np.sum(w_on * np.exp(1j * cloud.off))))
        sc = weighted_sum(w_on, cloud.scale)
        fresh = self.seed((float(cloud.x[j]), float(cloud.y[j])), int(cloud.level[j]), cfg.reseed_radius_m,
                          ang, 2.0 * cfg.offset_sigma_deg, sc, 2.0 * self.scale_sigma)
        new = ~keep
        # the history keeps one lineage through a re-seed: every fresh particle descends from j
        self.parent[k] = np.where(keep, self.ident, j)
        self.hist_x[k, new], self.hist_y[k, new] = cloud.x[j], cloud.y[j]
        self.hist_free[k, new] = False
        if self.hist_level is not None:
            self.hist_level[k, new] = cloud.level[j]
        if cfg.reseed_dr_share > 0:
            self._place_dr(k, fresh)
        fresh.ncross[:] = cloud.ncross[j]
        fresh.linked[:] = cloud.linked[j]
        if n_keep:
            fresh.keep_where(keep, cloud)
            self.w = np.where(keep, w, max(1.0 - float(w[keep].sum()), 0.0) / (self.n - n_keep))
            self.w = self.w / self.w.sum()
        else:
            self.w = np.full(self.n, 1.0 / self.n)
        self.cloud = fresh
        self.lost = 0

    def dr_anchors(self, k: int) -> list[tuple[float, float, float, float]]:
        """Where dead reckoning puts the walker after step ``k``: (x, y, offset rad, stride scale) each.

        From the cloud's weighted mean at the last good step (:data:`GOOD_STRAY`), with its mean
        offset and scale then (not now: a cloud gone astray kept the particles whose strides fit the
        wrong place, short ones at a dead end); and from the start (when it is known) with no offset
        and scale 1: the unmatched track, the matcher's prior.
        """
        starts = []
        if self.last_good >= 0:
            off, sc = self.mean_off_scale[self.last_good]
            starts.append((self.last_good, self.mean_xy[self.last_good], float(off), float(sc)))
        if self.start_xy is not None:
            starts.append((-1, np.asarray(self.start_xy), 0.0, 1.0))
        out = []
        for a, xy, off, sc in starts:
            dx, dy = sc * (self.dr_cum[k + 1] - self.dr_cum[a + 1])
            c, s_ = math.cos(off), math.sin(off)  # the offset turns the walk clockwise (headings from +y)
            out.append((float(xy[0] + c * dx + s_ * dy), float(xy[1] - s_ * dx + c * dy), off, sc))
        return out

    def _place_dr(self, k: int, fresh: Cloud) -> None:
        """Move ``reseed_dr_share`` of a fresh cloud to the dead-reckoning anchors (equal shares).

        Each share's offsets and stride scales are centred on its anchor's.
        """
        anchors = self.dr_anchors(k)
        n_dr = int(round(self.cfg.reseed_dr_share * self.n))
        if not anchors or n_dr == 0:
            return
        lo, hi = self.cfg.scale_range
        plan = self.plans[int(fresh.level[0])]
        for idx, (x, y, off, sc) in zip(np.array_split(np.arange(self.n - n_dr, self.n), len(anchors)), anchors,
                                        strict=True):
            fresh.x[idx], fresh.y[idx] = _seed_positions(plan, self.rng, len(idx), (x, y), self.cfg.reseed_radius_m)
            fresh.off[idx] += off - float(np.mean(fresh.off[idx]))
            fresh.scale[idx] = np.clip(fresh.scale[idx] + sc - float(np.mean(fresh.scale[idx])), lo, hi)
        fresh.inside = self.inside_of(fresh.level, fresh.x, fresh.y)

    def resample(self, k: int) -> None:
        """Systematic resampling at step ``k`` (the history keeps the indices)."""
        idx = systematic_resample(self.w, self.rng)
        self.cloud.take(idx)
        self.w = np.full(self.n, 1.0 / self.n)
        self.parent[k] = idx
        self.resamples += 1

    def step(self, k: int) -> None:
        """Step ``k`` of the walk: predict, weigh, record, then re-seed or resample where due."""
        cfg = self.cfg
        if self.venue is not None and (self.changing[k] or self.change[k] != 0):
            _mark_linked(self.venue, self.cloud)
        nx, ny = self.predict(k)
        stray = self.weigh(k, nx, ny)
        self.lost = self.lost + 1 if stray >= cfg.lost_fraction else 0
        total = self.record(k)
        if stray <= GOOD_STRAY:
            self.last_good = k
        if self.lost >= cfg.lost_steps or total <= 0:
            self.reseed(k)
        elif 1.0 / weighted_sum(self.w, self.w) < cfg.resample_ess * self.n and k < self.m - 1:
            self.resample(k)

    def _ancestry(self, hist: np.ndarray, j_end: int) -> np.ndarray:
        """``hist[k, ·]`` of each step k along the ancestry of final particle ``j_end``."""
        out = np.empty(self.m, dtype=hist.dtype)
        j = j_end
        for k in range(self.m - 1, -1, -1):
            out[k] = hist[k, j]
            if k > 0:
                j = int(self.parent[k - 1, j])
        return out

    def level_path(self, j_end: int) -> np.ndarray:
        """The level index of each step along the ancestry of final particle ``j_end`` (multi-level runs)."""
        return self._ancestry(self.hist_level, j_end).astype(np.int64)

    def mode_path(self, j_end: int) -> np.ndarray:
        """Whether each step was off the plan (``Cloud.free``) along the ancestry of final particle ``j_end``."""
        return self._ancestry(self.hist_free, j_end).astype(bool)

    def estimates(self) -> tuple[float, float, float, float]:
        """The final cloud's weighted heading offset (rad) and its circular spread, stride scale and spread."""
        w, cloud = self.w, self.cloud
        off = float(np.angle(np.sum(w * np.exp(1j * cloud.off))))
        r_len = float(abs(np.sum(w * np.exp(1j * (cloud.off - off)))))
        off_sd = math.sqrt(max(-2.0 * math.log(max(r_len, 1e-300)), 0.0))  # circular standard deviation
        sc = weighted_sum(w, cloud.scale)
        sc_sd = math.sqrt(max(weighted_sum(w, (cloud.scale - sc) ** 2), 0.0))
        return off, off_sd, sc, sc_sd
