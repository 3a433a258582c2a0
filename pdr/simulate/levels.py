"""Walks over several levels of a venue: routes joined by stairs, a barometer, the truth floor.

:func:`simulate_levels_walk` walks level A to a stairs connector that joins it to level B
(:meth:`pdr.floorplan.Venue.link_area`), climbs (or descends) it and walks on over level B,
and on through any further levels given (``("G", "1", "G")`` goes up and back down).

Model
-----
- On each level: from the start (a random point, or the foot of the stairs it arrived by)
  through ``waypoints`` random points of the level to the next stairs (shortest wall-free
  routes, :meth:`FloorPlan.route_between`), walked with the ordinary gait.
- In the stairwell: in through its door, along one half of the well, a standing turn at the far
  landing, back along the other half and out through the door on the other level (a
  switchback: the door of the stairs is at the same place on both levels, as in
  ``maps/museum.imdf``); when the two levels' doors are apart, straight from one to the other.
  Steps are shorter (``stair_stride_m``, 0.30 m: one tread) and slower (``stair_step_hz``,
  1.5 Hz); every step whose midpoint lies more than 0.5 m inside the stairwell rises by the
  same share of ``floor_height_m`` (so 4 m over ~30 steps: 0.13 m risers, ~0.2 m/s).
  Within a step ``z = z0 + r (u − sin 2πu / 2π)`` (u the step phase), so the vertical specific
  force gains ``r · 2π sin(2πu) / T²`` (≈ ±2 m/s²): the accelerometer is consistent with the
  trajectory. x, y stay map metres of the venue's one frame.
- Barometer (``PRESSURE``, hPa, ``pressure_rate_hz`` 25 Hz on its own jittered clock):
  ``p = p0 · exp(−z / H)`` (:func:`pdr.motion.floors.pressure_hpa_at`, H = 8434.6 m) with p0 drawn in
  995–1025 hPa, plus a linear drift of up to ``pressure_drift_hpa_per_h`` (1 hPa/h, weather),
  a 0.03 hPa HVAC oscillation of 5–15 min period, white noise ``pressure_noise_hpa``
  (0.03 hPa rms), door spikes (``pressure_spikes_per_min``, 0.1–0.4 hPa for 0.1–0.5 s), and
  0.01 hPa quantisation.
- Truth: ``GroundTruth.floor`` = the ordinal of the level the walker is nearest in height
  (switching half-way up the stairs), ``series["height_m"]`` the height above the start.

Limits: only stairs (elevators and escalators are not walked); the magnetic dipoles are the
start level's; every ordinal step is one ``floor_height_m``.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import shapely

from pdr.errors import ConfigError
from pdr.simulate.config import MAX_SAMPLES, SimConfig, samples_limit_text
from pdr.simulate.motion import STAND, PathPieces, Timeline, body_state, build_timeline, dedupe
from pdr.trace import PRESSURE, SensorStream, Trace

if TYPE_CHECKING:
    from pdr.floorplan import FloorPlan, Venue

__all__ = ["LevelWalk", "LevelTruth", "simulate_levels_walk"]

_IN_M = 0.6  # door -> first point inside the stairwell, m
_OUT_M = 0.6  # door -> the point outside it, m
_RISE_INSET_M = 0.5  # steps with their midpoint this far inside the stairwell rise


@dataclass(frozen=True)
class LevelWalk:
    """Options of a walk over several levels (the rest is the :class:`SimConfig`).

    Attributes
    ----------
    levels : tuple of str
        Levels in walking order, by name, id or ordinal (``("G", "1")``; ``("G", "1", "G")``
        goes up and back); consecutive levels must be joined by stairs.
    floor_height_m : float
        Height of one floor, m.
    waypoints : int
        Random points visited on each level, besides its start and its stairs.
    stair_stride_m, stair_step_hz : float
        Horizontal stride (m) and step frequency (Hz) on the stairs.
    pressure_rate_hz, pressure_noise_hpa, pressure_drift_hpa_per_h, pressure_spikes_per_min : float
        The barometer: rate, white noise (hPa rms), largest weather drift (hPa/h, drawn in ±),
        door/HVAC spikes per minute.
    """

    levels: tuple[str, ...]
    floor_height_m: float = 4.0
    waypoints: int = 2
    stair_stride_m: float = 0.30
    stair_step_hz: float = 1.5
    pressure_rate_hz: float = 25.0
    pressure_noise_hpa: float = 0.03
    pressure_drift_hpa_per_h: float = 1.0
    pressure_spikes_per_min: float = 0.5

    def __post_init__(self) -> None:
        if len(self.levels) < 2:
            raise ConfigError(f"simulate: --levels: expected at least two levels A,B, found {list(self.levels)}")
        for name, lo, hi in (("floor_height_m", 2.0, 10.0), ("waypoints", 0, 20), ("stair_stride_m", 0.15, 0.6),
                             ("stair_step_hz", 0.5, 3.0), ("pressure_rate_hz", 1.0, 100.0),
                             ("pressure_noise_hpa", 0.0, 1.0), ("pressure_drift_hpa_per_h", 0.0, 10.0),
                             ("pressure_spikes_per_min", 0.0, 10.0)):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and lo <= v <= hi):
                opt = "--" + name.replace("_", "-")
                raise ConfigError(f"simulate: {opt}: expected a value from {lo:g} to {hi:g}, found {v!r}")


@dataclass(frozen=True, eq=False)
class LevelTruth:
    """What the sensor model needs of a multi-level walk: level heights, the barometer, metadata."""

    venue: Venue
    walk: LevelWalk
    start: int  # venue index of the start level
    order: tuple[int, ...]
    rng: np.random.Generator

    def floor_of_height(self, z_m: np.ndarray) -> np.ndarray:
        """The ordinal of the level nearest each height above the start level, (N,) float."""
        k = np.clip(self.start + np.round(np.asarray(z_m) / self.walk.floor_height_m).astype(int), 0,
                    len(self.venue.levels) - 1)
        return np.asarray(self.venue.ordinals, dtype=float)[k]

    def pressure_stream(self, tl: Timeline, carry, cfg: SimConfig, mn: float, end: float) -> SensorStream:  # noqa: ANN001
        """The barometer over the walk (module docstring), hPa."""
        from pdr.motion.floors import pressure_hpa_at

        w, r = self.walk, self.rng
        n = int(np.floor(end * w.pressure_rate_hz))
        j = np.clip(r.normal(0.0, 1.0, n) * cfg.jitter_s, -0.4 / w.pressure_rate_hz, 0.4 / w.pressure_rate_hz)
        t = np.round(np.arange(n) / w.pressure_rate_hz + j, 6)
        z = body_state(tl, carry, cfg, mn, t).z
        p0 = r.uniform(995.0, 1025.0)
        drift = r.uniform(-1.0, 1.0) * w.pressure_drift_hpa_per_h * t / 3600.0
        drift += 0.03 * np.sin(2 * np.pi * t / r.uniform(300.0, 900.0) + r.uniform(0, 2 * np.pi))
        p = pressure_hpa_at(z, p0) + drift + r.normal(0.0, w.pressure_noise_hpa, n)
        for _ in range(int(r.poisson(w.pressure_spikes_per_min * end / 60.0))):
            t0, dur = r.uniform(0.0, end), r.uniform(0.1, 0.5)
            p[(t >= t0) & (t < t0 + dur)] += r.choice([-1.0, 1.0]) * r.uniform(0.1, 0.4)
        return SensorStream(PRESSURE, t, np.round(p, 2))

    def metadata(self, meta):  # noqa: ANN001, ANN201
        """The trace metadata with the levels walked added to ``extra``."""
        v = self.venue
        extra = dict(meta.extra)
        extra["levels"] = {
            "names": [v.names[k] for k in self.order], "ordinals": [v.ordinals[k] for k in self.order],
            "level_ids": [v.levels[k].level_id or "" for k in self.order],
            "floor_height_m": self.walk.floor_height_m, "level_walk": json.dumps(dataclasses.asdict(self.walk)),
        }
        return dataclasses.replace(meta, extra=extra)


def _door_on(fp: FloorPlan, poly, where: str):  # noqa: ANN001, ANN202
    """The door of ``fp`` on the boundary of ``poly``: (centre, unit inward normal), or ConfigError."""
    best = None
    for d in fp.doors:
        c = np.asarray(d.centre_xy, dtype=float)
        gap = poly.boundary.distance(shapely.Point(c))
        if gap < 0.15 and (best is None or gap < best[0]):
            best = (gap, c, d)
    if best is None:
        raise ConfigError(f"{where}: the stairs have no door on level {fp.level!r}: expected an opening on their "
                          f"boundary")
    _, c, d = best
    t = np.subtract(d.b_xy, d.a_xy)
    nrm = np.array([-t[1], t[0]]) / np.hypot(*t)
    if not poly.contains(shapely.Point(c + 0.3 * nrm)):
        nrm = -nrm
    return c, nrm


def _stairs_route(fa: FloorPlan, fb: FloorPlan, poly, where: str) -> np.ndarray:  # noqa: ANN001
    """Outside on A -> through the stairwell ``poly`` -> outside on B (module docstring)."""
    ca, na = _door_on(fa, poly, where)
    cb, nb = _door_on(fb, poly, where)
    if np.hypot(*(ca - cb)) > 1.5:
        pts = [ca - _OUT_M * na, ca + _IN_M * na, cb + _IN_M * nb, cb - _OUT_M * nb]
    else:
        d = np.array([nb[1], -nb[0]])
        xy = shapely.get_coordinates(poly)
        depth = float(((xy - ca) @ na).max())
        lat = (xy - ca) @ d
        lo, hi = float(lat.min()), float(lat.max())
        l1, l2 = lo + (hi - lo) / 4.0, lo + 3.0 * (hi - lo) / 4.0
        near, far = 0.9, depth - 0.9
        pts = [ca - _OUT_M * na, ca + _IN_M * na, ca + near * na + l1 * d, ca + far * na + l1 * d,
               ca + far * na + l2 * d, ca + near * na + l2 * d, cb + _IN_M * nb, cb - _OUT_M * nb]
    route = dedupe(np.asarray(pts))
    inner = poly.buffer(-0.3)
    if not all(inner.contains(shapely.Point(p)) for p in route[1:-1]) or fa.crossings(route).any():
        raise ConfigError(f"{where}: the stairwell ({poly.area:.1f} m²) is too small for the simulated "
                          f"switchback: expected a well at least 2 m wide and 3 m deep")
    return route


def _link(venue: Venue, i: int, j: int, where: str):  # noqa: ANN202
    """The stairs polygon of level i that joins level j."""
    area = venue.link_area(i, j)
    for r in venue.connector_rooms[i]:
        if r.kind in ("stairs", "connector") and not area.is_empty and r.polygon.intersection(area).area > 0.25:
            return r.polygon
    raise ConfigError(f"{where}: no stairs join level {venue.names[i]!r} to level {venue.names[j]!r}: expected "
                      f"a stairs connector on both, overlapping (connectors: {list(venue.connector_kinds[i])} on "
                      f"{venue.names[i]!r}, {list(venue.connector_kinds[j])} on {venue.names[j]!r})")


def _concat(pieces: list[tuple[Timeline, np.ndarray]]) -> Timeline:
    """One timeline of several walked one after the other (each piece: its timeline and rise per interval).

    The standing second at the end of each piece becomes a standing turn to the next piece's first
    direction, and the next piece's standing second at its start is dropped.
    """
    rows = {k: [] for k in ("dur", "kind", "length", "yaw0", "yaw1", "rise")}
    path = {k: [] for k in ("length", "x0", "y0", "a0", "k")}
    last_yaw = None
    for n, (tl, rise) in enumerate(pieces):
        sl = slice(1, None) if n else slice(None)
        shift = 0.0
        if last_yaw is not None:
            first = float(tl.yaw0[0])
            shift = 2 * np.pi * np.round((last_yaw - first) / (2 * np.pi))
            turn = abs(first + shift - last_yaw)
            rows["dur"][-1] = 0.4 + 0.8 * turn / np.radians(120.0) + 0.3
            rows["yaw1"][-1] = first + shift
        for key, arr in (("dur", tl.dur), ("kind", tl.kind), ("length", tl.length), ("rise", rise)):
            rows[key].extend(np.asarray(arr)[sl].tolist())
        rows["yaw0"].extend((tl.yaw0 + shift)[sl].tolist())
        rows["yaw1"].extend((tl.yaw1 + shift)[sl].tolist())
        p = tl.path
        path["length"].extend(p.length.tolist())
        path["x0"].extend(p.x0.tolist())
        path["y0"].extend(p.y0.tolist())
        path["a0"].extend((p.a0 + shift).tolist())
        path["k"].extend(p.k.tolist())
        last_yaw = float(rows["yaw1"][-1])
    dur, kind, length = np.array(rows["dur"]), np.array(rows["kind"], dtype=np.int64), np.array(rows["length"])
    pl = np.array(path["length"])
    pp = PathPieces(g0=np.r_[0.0, np.cumsum(pl)[:-1]], length=pl, x0=np.array(path["x0"]), y0=np.array(path["y0"]),
                    a0=np.array(path["a0"]), k=np.array(path["k"]))
    first = pieces[0][0]
    return Timeline(t0=np.r_[0.0, np.cumsum(dur)[:-1]], dur=dur, kind=kind, g0=np.r_[0.0, np.cumsum(length)[:-1]],
                    length=length, yaw0=np.array(rows["yaw0"]), yaw1=np.array(rows["yaw1"]),
                    nstep=np.r_[0, np.cumsum(kind != STAND)[:-1]].astype(float), path=pp, osc=first.osc,
                    calib=first.calib, rise=np.array(rows["rise"]))


def _piece(route: np.ndarray, cfg: SimConfig, fp: FloorPlan, rng: np.random.Generator) -> Timeline:
    """The timeline of one route, its rounded corners cut less where they would touch a wall."""
    from pdr.simulate.walk import clear_of_walls

    state = rng.bit_generator.state

    def build(cuts: np.ndarray) -> Timeline:
        rng.bit_generator.state = state  # the same draws for every cut
        return build_timeline(route, cfg, rng, cuts)

    return clear_of_walls(fp, route, build_timeline(route, cfg, rng), build)


def simulate_levels_walk(
    venue: Venue, walk: LevelWalk, config: SimConfig | None = None, *, map_file: str | None = None
) -> Trace:
    """Simulate a walk over several levels joined by stairs, with a barometer and the truth floor.

    Parameters
    ----------
    venue : Venue
        The levels in one map frame (:func:`pdr.floorplan.load_venue`).
    walk : LevelWalk
        The levels walked, floor height, stairs gait and barometer.
    config : SimConfig, optional
        Everything else (gait, carry, sensors, seed); ``route`` must be None and ``duration_s``
        is not used (the walk's length follows from ``walk.waypoints``).
    map_file : str, optional
        The plan's file for ``metadata.extra["map_file"]`` (default ``venue.source``).

    Returns
    -------
    Trace
        What :func:`~pdr.simulate.simulate_walk` returns, plus the stream ``pressure`` (hPa),
        ``truth.floor`` (the level's ordinal per truth sample), ``truth.series["height_m"]`` and
        ``metadata.extra["levels"]`` (names, ordinals, ids of the levels walked, floor height).
        x, y are map metres of the venue's frame; ``metadata.floor_name`` is the start level.

    Raises
    ------
    ConfigError
        A level the venue does not have, two consecutive levels the same or not joined by
        stairs, a stairwell too small for the switchback, ``config.route`` given, a walk over
        the sample limit.
    """
    from pdr.errors import FloorPlanError
    from pdr.simulate.walk import from_timeline

    cfg = config or SimConfig()
    where = venue.source or "venue"
    if cfg.route is not None:
        raise ConfigError("simulate: --levels takes no --route: the route on each level is drawn at random")
    try:
        order = tuple(venue.index(str(lv)) for lv in walk.levels)
    except FloorPlanError as e:
        raise ConfigError(f"simulate: --levels: {e}") from None
    for a, b in zip(order[:-1], order[1:], strict=True):
        if a == b:
            raise ConfigError(f"simulate: --levels: level {venue.names[a]!r} follows itself: expected a change of level")
    seeds = np.random.SeedSequence(cfg.seed).spawn(9)
    rngs = [np.random.default_rng(s) for s in seeds]
    r_route, r_gait = rngs[0], rngs[1]
    stairs = [_link(venue, a, b, where) for a, b in zip(order[:-1], order[1:], strict=True)]
    climbs = [_stairs_route(venue.levels[a], venue.levels[b], poly, where)
              for (a, b), poly in zip(zip(order[:-1], order[1:], strict=True), stairs, strict=True)]
    later = dataclasses.replace(cfg, calibration_motion_s=0.0, turn_in_place=0.0)
    on_stairs = dataclasses.replace(later, stride_m=walk.stair_stride_m, step_hz=walk.stair_step_hz, stops=0)
    pieces: list[tuple[Timeline, np.ndarray]] = []
    routes = []
    pos = None
    for n, k in enumerate(order):
        fp = venue.levels[k]
        legs = [fp.random_route(r_route, n_legs=max(walk.waypoints, 1), clearance_m=0.5)] if walk.waypoints else []
        if pos is not None:
            legs.insert(0, fp.route_between(pos, legs[0][0], clearance_m=0.3) if legs else np.asarray([pos]))
        if n + 1 < len(order):
            here = legs[-1][-1] if legs else fp.random_route(r_route, n_legs=1, clearance_m=0.5)[0]
            legs.append(fp.route_between(here, climbs[n][0], clearance_m=0.3))
        route = dedupe(np.vstack([legs[0]] + [g[1:] for g in legs[1:]]))
        if len(route) >= 2:
            tl = _piece(route, cfg if n == 0 else later, fp, r_gait)
            pieces.append((tl, np.zeros(len(tl.t0))))
            routes.append(route)
        if n + 1 < len(order):
            climb = climbs[n]
            tl = _piece(climb, on_stairs, fp, r_gait)
            mid = tl.g0 + tl.length / 2.0
            x, y, _, _ = tl.path.at(mid)
            up = (tl.kind != STAND) & shapely.contains_xy(stairs[n].buffer(-_RISE_INSET_M), x, y)
            if not up.any():
                raise ConfigError(f"{where}: no step of the simulated stairs lies inside the stairwell")
            rise = np.where(up, (order[n + 1] - k) * walk.floor_height_m / up.sum(), 0.0)
            pieces.append((tl, rise))
            routes.append(climb)
            pos = climb[-1]
    tl = _concat(pieces)
    rate = max(cfg.rate_hz, cfg.truth_rate_hz or 0.0, walk.pressure_rate_hz)
    if tl.end_s * rate > MAX_SAMPLES:
        raise ConfigError(f"simulate: the walk lasts {tl.end_s:,.0f} s: {tl.end_s * rate:,.0f} samples per stream at "
                          f"{rate:g} Hz, over the limit: expected {samples_limit_text()}; use fewer --waypoints")
    route = np.vstack(routes)
    truth = LevelTruth(venue, walk, order[0], order, rngs[8])
    fp0 = venue.levels[order[0]]
    return from_timeline(fp0, cfg, tl, route, map_file if map_file is not None else venue.source, tuple(rngs[2:8]),
                          truth)
