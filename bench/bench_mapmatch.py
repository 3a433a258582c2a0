"""Map matching (pdr.position.mapmatch): path error on real walks, what the filter learns, floors, speed.

Sections (all by default, or pick with the flags):

``--ms``      ../shared/data/ms-site1-f1, all 30 walks with their floor plan, each with a stride
              profile fitted leave-one-out on the other 29 (bench_path_ms.py's protocol): dead
              reckoning and map matching in the same run, pooled mean / median / P75 / P95, wall
              crossings of the output tracks, the heading offset and stride scale the filter finds;
              then the same without the profile's holding offset, to show what the filter's offset
              says about the plan's north (issue 10).
``--floors``  the five MS site1 floors (B1, F1-F4), each held out: the stride profile (with its
              holding offset) fitted on the other four floors' walks, then every walk of the held-out
              floor dead-reckoned and map-matched on its plan (``--seeds`` seeds): mean / P75 per floor
              (pooled over the walks and the seeds, and each seed's), wall crossings, and the heading
              offset the filter learns per walk against the rotation the truth asks for (issue 22
              item 4; ``--walks``: every walk's). ``--lofo``: the matcher's constants chosen
              leave-one-floor-out among ``LOFO_CANDIDATES`` (the choice per fold, the held-out P75).
              ``--jobs N``: N processes. ``--no-profile``: no profile fitted (pdr's default strides, no
              holding offset: a walker with no truth).
``--sim``     simulated walks on maps/office.geojson: a 10° heading bias (the offset found, against
              the walk without it) and strides 15 % too long (the scale found, against the truth's
              length over the strides' sum).
``--levels``  simulated walks over two levels of maps/museum.imdf (stairs, barometer): the floor of
              each step against the truth, mean error, crossings.
``--speed``   steps/s of the filter alone on the ms-site1-f1 plan at 1,000, 5,000 and 20,000
              particles (median of ``--runs``), the uniform wall grid against an STRtree query in
              the same run, and how steps/s changes with the number of walls (plans of more rooms).

    python bench/bench_mapmatch.py [--ms] [--floors [--lofo] [--walks] [--no-profile] [--jobs 2]] [--sim] [--levels] [--speed]
                                    [--seeds 3] [--runs 3] [--json OUT]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data" / "ms-site1-f1" / "site1" / "F1" / "path_data_files"
FLOOR_DATA = {fl: ROOT.parent / "shared" / "data" / ("ms-site1-f1" if fl == "F1" else "ms-site1-floors") / "site1" / fl
              / "path_data_files" for fl in ("B1", "F1", "F2", "F3", "F4")}


class _Recorder:
    """A positioner that keeps what the pipeline gives it (the steps) and dead-reckons."""

    name = "record"

    def __init__(self) -> None:
        self.steps = []

    def position(self, steps):  # noqa: ANN001, ANN201
        from pdr.position import DeadReckoning

        self.steps.append(steps)
        return DeadReckoning().position(steps)


def _errors(steps, x, y, tt, txy) -> np.ndarray:  # noqa: ANN001
    """Error at the truth points after the first (the track interpolated in time, DESIGN protocol)."""
    t = np.r_[steps.start_t_s, steps.t_s]
    px = np.interp(tt[1:], t, np.r_[steps.start_xy_m[0], x])
    py = np.interp(tt[1:], t, np.r_[steps.start_xy_m[1], y])
    return np.hypot(px - txy[1:, 0], py - txy[1:, 1])


def _stats(e: np.ndarray) -> dict:
    return {"mean_m": float(e.mean()), "median_m": float(np.median(e)), "p75_m": float(np.percentile(e, 75)),
            "p95_m": float(np.percentile(e, 95))}


def _ms_steps(no_offset: bool = False):  # noqa: ANN202
    """(steps per walk, truth per walk, plan): the pipeline's steps with leave-one-out profiles."""
    from pdr.floorplan import find_microsoft_map, load_floorplan
    from pdr.io import read_traces
    from pdr.pipeline.profile import fit_profile_traces
    from pdr.pipeline.run import PipelineConfig, run_pipeline
    from pdr.position import register_positioner
    from pdr.position.track import truth_xy

    files = sorted(DATA.glob("*.txt"))
    traces = read_traces(files, workers=2)
    fp = load_floorplan(find_microsoft_map(files[0]))
    rec = register_positioner(_Recorder())
    cfg = PipelineConfig(positioner="record")
    truth = []
    for i, tr in enumerate(traces):
        others = traces[:i] + traces[i + 1:]
        prof = fit_profile_traces(others, PipelineConfig(), "weinberg", [fp] * len(others))
        if no_offset:
            prof = dataclasses.replace(prof, heading_offset_deg=0.0)
        run_pipeline(tr, cfg, fp, None, prof)
        tt, txy, _, _ = truth_xy(tr, fp)
        truth.append((tt, txy, prof.heading_offset_deg))
    return [dataclasses.replace(s, floorplan=fp) for s in rec.steps], truth, fp


def bench_ms(seeds: int) -> dict:
    from pdr.position import DeadReckoning
    from pdr.position.mapmatch import MatchConfig, match_steps

    out = {}
    for label, no_off in (("with the fitted holding offset", False), ("holding offset 0", True)):
        steps, truth, fp = _ms_steps(no_off)
        dr = [DeadReckoning().position(s) for s in steps]
        e_dr = np.concatenate([_errors(s, p.x_m, p.y_m, tt, txy) for s, p, (tt, txy, _) in
                               zip(steps, dr, truth, strict=True)])
        runs = []
        for seed in range(seeds):
            t0 = time.perf_counter()
            res = [match_steps(s, MatchConfig(seed=seed)) for s in steps]
            el = time.perf_counter() - t0
            e = np.concatenate([_errors(s, p.x_m, p.y_m, tt, txy) for s, (p, _), (tt, txy, _) in
                                zip(steps, res, truth, strict=True)])
            lengths = np.array([float(np.sum(s.stride_m)) for s in steps])
            offs = np.array([r.heading_offset_deg for _, r in res])
            runs.append({**_stats(e), "crossings": sum(r.crossings for _, r in res),
                         "passages": sum(len(r.passages) for _, r in res),
                         "walks_with_crossings": sum(r.crossings > 0 for _, r in res),
                         "moved_steps": sum(r.shortened for _, r in res),
                         "reseeds": sum(len(r.reseeds) for _, r in res),
                         "offset_deg_length_weighted": float(np.sum(lengths * offs) / lengths.sum()),
                         "offset_deg_median": float(np.median(offs)),
                         "scale_median": float(np.median([r.stride_scale for _, r in res])),
                         "seconds": el})
        med = {k: float(np.median([r[k] for r in runs])) for k in runs[0]}
        prof_off = float(np.mean([t[2] for t in truth]))
        out[label] = {"dead_reckoning": _stats(e_dr), "match_median_over_seeds": med, "per_seed": runs,
                      "profile_offset_deg": prof_off}
        print(f"\nms-site1-f1, 30 walks, LOO profile ({label}; profile offset {prof_off:+.2f} deg), "
              f"{seeds} seeds (median):")
        print(f"{'':<16}{'mean m':>8}{'median':>8}{'P75':>8}{'P95':>8}{'cross':>7}{'walks':>7}{'moved':>7}"
              f"{'offset deg':>12}{'scale':>7}")
        d = out[label]["dead_reckoning"]
        print(f"{'dead reckoning':<16}{d['mean_m']:>8.2f}{d['median_m']:>8.2f}{d['p75_m']:>8.2f}{d['p95_m']:>8.2f}")
        print(f"{'map matching':<16}{med['mean_m']:>8.2f}{med['median_m']:>8.2f}{med['p75_m']:>8.2f}"
              f"{med['p95_m']:>8.2f}{med['crossings']:>7.0f}{med['walks_with_crossings']:>7.0f}"
              f"{med['moved_steps']:>7.0f}{med['offset_deg_length_weighted']:>+12.2f}{med['scale_median']:>7.3f}")
        for r in runs:
            print(f"  seed: mean {r['mean_m']:.2f} P75 {r['p75_m']:.2f} crossings {r['crossings']} "
                  f"(passages {r['passages']}) reseeds {r['reseeds']} {r['seconds']:.1f} s")
    return out


def bench_sim(seeds: int) -> dict:
    from pdr.floorplan import load_floorplan
    from pdr.motion.stride import StrideProfile
    from pdr.pipeline.run import PipelineConfig, run_pipeline
    from pdr.position.mapmatch import MatchConfig
    from pdr.position.track import truth_xy
    from pdr.resources import maps_dir
    from pdr.simulate import SimConfig, simulate_walk

    fp = load_floorplan(maps_dir() / "office.geojson")
    long_prof = dataclasses.replace(StrideProfile.default(), params={"k": StrideProfile.default().params["k"] * 1.15})
    rows = []
    n = max(seeds, 8)
    for seed in range(n):
        tr = simulate_walk(fp, SimConfig(seed=seed, duration_s=120.0))
        cfg = PipelineConfig(positioner="map-match", match=MatchConfig(seed=seed))
        base = run_pipeline(tr, cfg, fp).positioner_report
        bias = run_pipeline(tr, cfg.replace(heading_offset_deg=10.0), fp).positioner_report
        long_res = run_pipeline(tr, cfg, fp, None, long_prof)
        long_ = long_res.positioner_report
        _, txy, _, _ = truth_xy(tr, fp)
        ideal = float(np.sum(np.hypot(*np.diff(txy, axis=0).T))) / float(np.sum(long_res.stride_m))
        rows.append({"seed": seed, "offset_base_deg": base.heading_offset_deg,
                     "offset_bias_deg": bias.heading_offset_deg,
                     "offset_found_deg": bias.heading_offset_deg - base.heading_offset_deg,
                     "scale_base": base.stride_scale, "scale_long": long_.stride_scale,
                     "scale_ideal": ideal})
    off_err = np.array([r["offset_found_deg"] + 10.0 for r in rows])
    abs_err = np.array([r["offset_bias_deg"] + 10.0 for r in rows])
    sc_err = np.array([r["scale_long"] / r["scale_ideal"] - 1.0 for r in rows])
    sc_abs = np.array([r["scale_long"] * 1.15 - 1.0 for r in rows])
    print(f"\nsimulated walks on office.geojson, 2 min each, {n} seeds:")
    print(f"  10 deg heading bias: offset found (against the same walk unbiased) - (-10 deg): "
          f"median |err| {np.median(np.abs(off_err)):.2f} deg, max {np.max(np.abs(off_err)):.2f}; "
          f"absolute (against -10 deg alone): median |err| {np.median(np.abs(abs_err)):.2f}, max "
          f"{np.max(np.abs(abs_err)):.2f}")
    print(f"  strides 15 % long: scale found against the truth (truth length / stride sum): median |err| "
          f"{100 * np.median(np.abs(sc_err)):.1f} %, max {100 * np.max(np.abs(sc_err)):.1f} %; against 1/1.15 alone: "
          f"median {100 * np.median(np.abs(sc_abs)):.1f} %, max {100 * np.max(np.abs(sc_abs)):.1f} %")
    return {"rows": rows}


def bench_levels(seeds: int) -> dict:
    from pdr.floorplan import load_venue
    from pdr.pipeline.run import PipelineConfig, run_pipeline
    from pdr.position.track import truth_xy
    from pdr.resources import maps_dir
    from pdr.simulate import SimConfig
    from pdr.simulate.levels import LevelWalk, simulate_levels_walk

    venue = load_venue(maps_dir() / "museum.imdf")
    n = max(seeds, 10)
    right = []
    errs = {"dead-reckoning": [], "map-match": []}
    cross = 0
    for seed in range(n):
        tr = simulate_levels_walk(venue, LevelWalk(levels=("G", "1", "G")), SimConfig(seed=seed))
        tt, txy, _, _ = truth_xy(tr, venue.levels[0])
        for pos in errs:
            res = run_pipeline(tr, PipelineConfig(positioner=pos), venue.levels[0], venue=venue)
            errs[pos].append(np.hypot(*(res.position_at(tt[1:]) - txy[1:]).T))
            if pos == "map-match":
                true_floor = tr.truth.floor[np.clip(np.searchsorted(tr.truth.t_s, res.t_s), 0, len(tr.truth) - 1)]
                right.append(float(np.mean(true_floor == res.floor)))
                cross += res.positioner_report.crossings
    print(f"\nsimulated two-level walks (museum.imdf, G -> 1 -> G by the stairs, barometer), {n} seeds:")
    print(f"  floor right for {100 * np.mean(right):.2f} % of steps (worst walk {100 * np.min(right):.2f} %); "
          f"wall crossings {cross}")
    for pos, e in errs.items():
        s = _stats(np.concatenate(e))
        print(f"  {pos:<15} mean {s['mean_m']:.2f} m, P75 {s['p75_m']:.2f} m")
    return {"floor_right_pct": 100 * float(np.mean(right)), "floor_right_min_pct": 100 * float(np.min(right)),
            "crossings": cross, **{p: _stats(np.concatenate(e)) for p, e in errs.items()}}


def _grid_plan(rooms_per_side: int):  # noqa: ANN202
    """A square floor of rooms_per_side² rooms 6 m wide, each wall with a 1 m door (more walls as it grows)."""
    import shapely
    from shapely.geometry import box

    from pdr.floorplan import FloorPlan

    size = 6.0 * rooms_per_side
    walls = []
    for i in range(1, rooms_per_side):
        for j in range(rooms_per_side):
            c = 6.0 * i
            y0, y1 = 6.0 * j, 6.0 * j + 6.0
            walls += [[[c, y0], [c, y0 + 2.5]], [[c, y0 + 3.5], [c, y1]]]  # vertical, door at +2.5..3.5
            walls += [[[y0, c], [y0 + 2.5, c]], [[y0 + 3.5, c], [y1, c]]]  # horizontal
    return FloorPlan.from_geometry(shapely.Polygon(box(0, 0, size, size)), walls=np.array(walls, dtype=float))


def _random_walk_steps(fp, n_steps: int, seed: int = 0):  # noqa: ANN001, ANN202
    """Steps of a walk that goes from door to door (a route on the plan), for timing."""
    from pdr.position import StepInput

    rng = np.random.default_rng(seed)
    route = fp.random_route(rng, n_legs=max(4, n_steps // 40))
    seg = np.diff(route, axis=0)
    length = np.hypot(*seg.T)
    s = np.arange(0.0, length.sum(), 0.7)[:n_steps]
    cum = np.r_[0.0, np.cumsum(length)]
    k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1)
    h = np.arctan2(seg[k, 0], seg[k, 1]) + np.radians(rng.normal(0, 3, len(s)))
    m = len(s)
    return StepInput(t_s=0.55 * np.arange(1, m + 1), heading_rad=h, stride_m=np.full(m, 0.7),
                     start_xy_m=(float(route[0, 0]), float(route[0, 1])), start_t_s=0.0,
                     heading_sigma_deg=np.full(m, 5.0), floorplan=fp)


def _steps_per_s(steps, cfg, runs: int) -> float:  # noqa: ANN001
    from pdr.position.mapmatch import match_steps

    match_steps(steps, cfg)  # the plan's caches (wall grid, free space) are built once, not timed
    t = []
    for _ in range(runs):
        t0 = time.perf_counter()
        match_steps(steps, cfg)
        t.append(time.perf_counter() - t0)
    return len(steps.t_s) / float(np.median(t))


def bench_speed(runs: int) -> dict:
    from pdr.floorplan import find_microsoft_map, load_floorplan
    from pdr.position.mapmatch import MatchConfig

    files = sorted(DATA.glob("*.txt"))
    fp = load_floorplan(find_microsoft_map(files[0])) if files else _grid_plan(8)
    steps = _random_walk_steps(fp, 2000)
    out: dict = {"plan": fp.name, "walls": int(len(fp.walls)), "steps": len(steps.t_s)}
    print(f"\nspeed on {fp.name or 'a grid of rooms'} ({len(fp.walls)} walls), a {len(steps.t_s)}-step walk, "
          f"median of {runs}:")
    for n in (1000, 5000, 20000):
        row = {}
        for idx in ("grid", "strtree"):
            row[idx] = _steps_per_s(steps, MatchConfig(n_particles=n, wall_index=idx), runs if n < 20000 else 1)
        out[n] = row
        print(f"  {n:>6} particles: grid {row['grid']:8.0f} steps/s, STRtree {row['strtree']:8.0f} steps/s "
              f"(grid/STRtree {row['grid'] / row['strtree']:.2f}x)")
    n_walls = MatchConfig().n_particles
    print(f"  walls (grid of 6 m rooms with doors), {n_walls:,} particles (the default):")
    out["walls_scaling"] = []
    for k in (2, 4, 8, 16, 32):
        g = _grid_plan(k)
        st = _random_walk_steps(g, 1000, seed=1)
        sps = _steps_per_s(st, MatchConfig(n_particles=n_walls), runs)
        out["walls_scaling"].append({"rooms": k * k, "walls": int(len(g.walls)), "steps_per_s": sps})
        print(f"    {k * k:>5} rooms, {len(g.walls):>5} walls: {sps:8.0f} steps/s")
    return out


NO_PROFILE = [False]  # --no-profile: pdr's defaults, no profile fitted (a walker and phone with no truth)


def _floor_steps(held: str, traces: dict, plans: dict) -> tuple[list, list, float]:
    """(steps per walk of ``held``, truth per walk, profile offset): profile fitted on the other floors.

    With ``--no-profile`` (:data:`NO_PROFILE`) none: pdr's default strides, no holding offset, no gyro bias or scale.
    """
    from pdr.pipeline.profile import fit_profile_traces
    from pdr.pipeline.run import PipelineConfig, run_pipeline
    from pdr.position import register_positioner
    from pdr.position.track import truth_xy

    train = [(tr, plans[fl]) for fl in traces if fl != held for tr in traces[fl]]
    prof = None if NO_PROFILE[0] else fit_profile_traces(
        [t for t, _ in train], PipelineConfig(), "weinberg", [f for _, f in train], fit_heading_offset=True)
    rec = register_positioner(_Recorder())
    fp = plans[held]
    truth = []
    for tr in traces[held]:
        run_pipeline(tr, PipelineConfig(positioner="record"), fp, None, prof)
        tt, txy, _, _ = truth_xy(tr, fp)
        truth.append((tt, txy))
    return [dataclasses.replace(s, floorplan=fp) for s in rec.steps], truth, prof.heading_offset_deg if prof else 0.0


#: The matcher's constants chosen leave-one-floor-out by ``--floors --lofo`` (issue 22 item 1): the
#: candidates, each a set of MatchConfig changes to the defaults (``accuracy_cap_deg`` 8 × 0.32 / 0.38,
#: ``reseed_dr_share`` 0.5, no off-map hypothesis), which are a candidate too. The off-map ones
#: (issue 22 item 4): ``offmap_switch`` and ``offmap_weight``.
LOFO_CANDIDATES = {
    "no cap, no DR re-seed (before)": {"accuracy_cap_deg": 1e4, "reseed_dr_share": 0.0},
    "off-map weight 0.4, switch 0.01": {"offmap_switch": 0.01, "offmap_weight": 0.4},
    "off-map weight 0.3, switch 0.01": {"offmap_switch": 0.01, "offmap_weight": 0.3},
    "off-map weight 0.5, switch 0.01": {"offmap_switch": 0.01, "offmap_weight": 0.5},
    "off-map weight 0.4, switch 0.03": {"offmap_switch": 0.03, "offmap_weight": 0.4},
    "off-map weight 0.5, switch 0.03": {"offmap_switch": 0.03, "offmap_weight": 0.5},
    "no cap": {"accuracy_cap_deg": 1e4},
    "cap 5": {"accuracy_cap_deg": 5.0},
    "cap 8": {"accuracy_cap_deg": 8.0},
    "cap 12": {"accuracy_cap_deg": 12.0},
    "cap 18": {"accuracy_cap_deg": 18.0},
    "no DR re-seed": {"reseed_dr_share": 0.0},
    "DR re-seed share 0.25": {"reseed_dr_share": 0.25},
    # the initial heading offset's σ (default 5°): the first steps' direction is the least known
    "offset σ 10": {"offset_sigma_deg": 10.0},
    "offset σ 15": {"offset_sigma_deg": 15.0},
    # the cloud's size (default 5,000): more particles approximate the same posterior better
    "1,000 particles (before)": {"n_particles": 1000},
    "2,000 particles": {"n_particles": 2000},
    "3,000 particles": {"n_particles": 3000},
}

_WORK: dict = {}  # what the worker processes read (inherited by fork)


def _match_one(job: tuple) -> tuple:
    """One walk matched: (floor, walk, seed, candidate) -> its errors at the truth points and its report."""
    from pdr.position.mapmatch import MatchConfig, match_steps

    fl, i, seed, cand = job
    steps, truth = _WORK["steps"][fl][i], _WORK["truth"][fl][i]
    pos, rep = match_steps(steps, MatchConfig(seed=seed, **_WORK["candidates"][cand]))
    return job, _errors(steps, pos.x_m, pos.y_m, *truth), rep.heading_offset_deg, rep.heading_offset_sigma_deg, \
        rep.crossings, len(rep.reseeds), rep.offmap_steps


def truth_offset_deg(steps, x, y, tt, txy) -> float:  # noqa: ANN001
    """The rotation (deg, clockwise) that best turns a track's moves between the truth points into the truth's.

    Each truth segment of at least 2 m: the angle from the track's displacement over its time span to
    the truth's, averaged on the circle weighted by the segment's length. What a heading offset of
    the whole walk would have had to be (the filter's ``heading_offset_deg`` estimates it).
    """
    t = np.r_[steps.start_t_s, steps.t_s]
    px = np.interp(tt, t, np.r_[steps.start_xy_m[0], x])
    py = np.interp(tt, t, np.r_[steps.start_xy_m[1], y])
    d_tr = np.diff(np.column_stack([px, py]), axis=0)
    d_t = np.diff(txy, axis=0)
    length = np.hypot(*d_t.T)
    ok = (length >= 2.0) & (np.hypot(*d_tr.T) > 0.5)
    if not ok.any():
        return float("nan")
    ang = np.arctan2(d_t[ok, 0], d_t[ok, 1]) - np.arctan2(d_tr[ok, 0], d_tr[ok, 1])
    return float(np.degrees(np.angle(np.sum(length[ok] * np.exp(1j * ang)))))


def _pooled_p75(errs: dict, fl: str, cand: str, seed: int | None = None) -> float:
    """P75 of floor ``fl``'s errors with candidate ``cand``, pooled over its walks (and seeds, or one seed)."""
    e = [v for (f, _i, s, c), v in errs.items() if f == fl and c == cand and (seed is None or s == seed)]
    return float(np.percentile(np.concatenate(e), 75))


def bench_floors(seeds: int, lofo: bool = False, walks: bool = False, jobs: int = 1) -> dict:
    """Leave-one-floor-out on the five MS floors: dead reckoning and map matching per held-out floor.

    With ``lofo``, each candidate of :data:`LOFO_CANDIDATES` is run on every floor and, for each
    held-out floor, the candidate with the lowest mean P75 over the other four floors is the one
    whose held-out figure counts. P75s are pooled over the walks and the seeds.
    """
    from multiprocessing import get_context

    from pdr.floorplan import find_microsoft_map, load_floorplan
    from pdr.io import read_traces
    from pdr.position import DeadReckoning

    traces, plans = {}, {}
    for fl, d in FLOOR_DATA.items():
        files = sorted(d.glob("*.txt"))
        traces[fl] = read_traces(files, workers=2)
        plans[fl] = load_floorplan(find_microsoft_map(files[0]))
    cands = dict(LOFO_CANDIDATES) if lofo else {}
    cands["defaults"] = {}
    prep = {fl: _floor_steps(fl, traces, plans) for fl in traces}
    _WORK.update(steps={fl: p[0] for fl, p in prep.items()}, truth={fl: p[1] for fl, p in prep.items()},
                 candidates=cands)
    todo = [(fl, i, seed, c) for c in cands for fl in prep for i in range(len(prep[fl][0])) for seed in range(seeds)]
    if jobs > 1:
        with get_context("fork").Pool(jobs) as pool:
            done = pool.map(_match_one, todo, chunksize=4)
    else:
        done = [_match_one(j) for j in todo]
    errs = {job: e for job, e, *_ in done}
    rep = {job: r for job, _e, *r in done}
    out: dict = {"candidates": {c: {k: float(v) for k, v in kw.items()} for c, kw in cands.items()}, "floors": {}}
    print(f"\nleave-one-floor-out, profile (holding offset) from the other four floors; map matching with {seeds} "
          "seeds, P75 pooled over the walks and the seeds (each seed's in brackets)\n")
    print(f"{'floor':<6}{'walks':>6}{'DR mean':>9}{'DR P75':>8}{'DR cross':>9}{'match mean':>11}{'match P75':>10}"
          f"{'  (seeds)':<22}{'cross':>6}{'off-map':>8}{'offset learnt ° (median, IQR)':>31}{'truth offset °':>16}{'profile °':>10}")
    for fl, (steps, truth, prof_off) in prep.items():
        n = len(steps)
        dr = [DeadReckoning().position(s) for s in steps]
        e_dr = np.concatenate([_errors(s, p.x_m, p.y_m, tt, txy) for s, p, (tt, txy) in zip(steps, dr, truth, strict=True)])
        cross_dr = int(sum(plans[fl].crossings(np.column_stack([np.r_[s.start_xy_m[0], p.x_m],
                                                                  np.r_[s.start_xy_m[1], p.y_m]])).sum()
                           for s, p in zip(steps, dr, strict=True)))
        e_m = np.concatenate([errs[(fl, i, s, "defaults")] for i in range(n) for s in range(seeds)])
        per_seed = [_pooled_p75(errs, fl, "defaults", s) for s in range(seeds)]
        offs = np.array([np.median([rep[(fl, i, s, "defaults")][0] for s in range(seeds)]) for i in range(n)])
        truth_off = np.array([truth_offset_deg(s, p.x_m, p.y_m, tt, txy) for s, p, (tt, txy) in
                              zip(steps, dr, truth, strict=True)])
        cross = float(np.median([sum(rep[(fl, i, s, "defaults")][2] for i in range(n)) for s in range(seeds)]))
        offmap = float(np.median([sum(rep[(fl, i, s, "defaults")][4] for i in range(n)) for s in range(seeds)]))
        q1, q2, q3 = np.percentile(offs, [25, 50, 75])
        ok = np.isfinite(truth_off)
        out["floors"][fl] = {
            "walks": n, "dr": {**_stats(e_dr), "crossings": cross_dr},
            "match": {**_stats(e_m), "p75_per_seed_m": per_seed, "crossings_median_over_seeds": cross,
                      "offmap_steps_median_over_seeds": offmap},
            "profile_offset_deg": prof_off,
            "per_walk": [{"walk": i, "offset_learnt_deg": float(offs[i]),
                          "offset_sigma_deg": float(np.median([rep[(fl, i, s, "defaults")][1] for s in range(seeds)])),
                          "truth_offset_deg": float(truth_off[i]),
                          "mean_m": [float(errs[(fl, i, s, "defaults")].mean()) for s in range(seeds)],
                          "reseeds": [rep[(fl, i, s, "defaults")][3] for s in range(seeds)]} for i in range(n)],
            "offset_vs_truth": {"median_abs_diff_deg": float(np.median(np.abs(offs[ok] - truth_off[ok]))),
                                "corr": float(np.corrcoef(offs[ok], truth_off[ok])[0, 1])},
        }
        seeds_txt = "(" + " ".join(f"{v:.2f}" for v in per_seed) + ")"
        print(f"{fl:<6}{n:>6}{e_dr.mean():>9.2f}{np.percentile(e_dr, 75):>8.2f}{cross_dr:>9}"
              f"{e_m.mean():>11.2f}{np.percentile(e_m, 75):>10.2f}  {seeds_txt:<20}{cross:>6.0f}{offmap:>8.0f}"
              f"{f'{q2:+.1f} ({q1:+.1f} … {q3:+.1f})':>31}{np.nanmedian(truth_off):>+16.1f}{prof_off:>+10.1f}")
        if walks:
            for w in out["floors"][fl]["per_walk"]:
                print(f"    walk {w['walk']:>2}: offset learnt {w['offset_learnt_deg']:+6.1f} ± "
                      f"{w['offset_sigma_deg']:4.1f}°, truth {w['truth_offset_deg']:+6.1f}°, matched mean "
                      + " ".join(f"{v:.2f}" for v in w["mean_m"]) + f" m, re-seeds {w['reseeds']}")
    print("\n(offset learnt: the filter's heading offset at the walk's end, median over the seeds, per walk; truth "
          "offset: the rotation that turns the dead-reckoned moves into the truth's, per walk; their median over a "
          "floor is the plan's north as the walks see it, holding offset included)")
    for fl, d in out["floors"].items():
        o = d["offset_vs_truth"]
        print(f"  {fl}: learnt against truth offset per walk: median |difference| {o['median_abs_diff_deg']:.1f}°, "
              f"correlation {o['corr']:.2f}")
    p75 = {fl: float(np.percentile(np.concatenate([errs[(fl, i, s, 'defaults')] for i in range(d['walks'])
                                                   for s in range(seeds)]), 75)) for fl, d in out["floors"].items()}
    worst = max(p75, key=p75.get)
    print(f"\nmatched P75 over the floors (defaults): mean {np.mean(list(p75.values())):.2f} m, worst {p75[worst]:.2f} m "
          f"({worst}); target <= 2.5 m on every floor")
    out["off_plan_walks"] = _off_plan_table(errs, rep, cands, prep, seeds)
    if lofo:
        out["lofo"] = _lofo_table(errs, cands, list(prep), seeds)
    return out


def off_plan_walks(prep: dict, min_outside: float = 0.05, min_walls: int = 3) -> list[tuple[str, int, float, int]]:
    """The walks whose truth leaves the plan: (floor, walk, share of truth points outside, walls its lines cross).

    At least ``min_outside`` of the truth points outside the plan's walkable area, or its straight lines
    through at least ``min_walls`` walls.
    """
    out = []
    for fl, (steps, truth, _prof) in prep.items():
        for i, (s, (_tt, txy)) in enumerate(zip(steps, truth, strict=True)):
            fp = s.floorplan
            outside = float(np.mean(~fp.contains_xy(txy[:, 0], txy[:, 1])))
            walls = int(fp.crossings(txy).sum())
            if outside >= min_outside or walls >= min_walls:
                out.append((fl, i, outside, walls))
    return out


def _off_plan_table(errs: dict, rep: dict, cands: dict, prep: dict, seeds: int) -> dict:
    """Each off-plan walk's mean error (over the seeds) by candidate, with dead reckoning's, and its off-map steps."""
    from pdr.position import DeadReckoning

    walks = off_plan_walks(prep)
    print(f"\nwalks whose truth leaves the plan (>= 5 % of its points outside the walkable area, or through >= 3 walls): "
          f"mean error m over {seeds} seeds [off-map steps of the output, median over the seeds]")
    print(f"  {'walk':<22}{'DR':>7}" + "".join(f"{c[:24]:>26}" for c in cands))
    table = {}
    for fl, i, outside, walls in walks:
        s, (tt, txy) = prep[fl][0][i], prep[fl][1][i]
        dr = DeadReckoning().position(s)
        e_dr = float(_errors(s, dr.x_m, dr.y_m, tt, txy).mean())
        row = {c: (float(np.mean([errs[(fl, i, sd, c)].mean() for sd in range(seeds)])),
                   float(np.median([rep[(fl, i, sd, c)][4] for sd in range(seeds)]))) for c in cands}
        table[f"{fl} walk {i}"] = {"outside_share": outside, "walls": walls, "dr_mean_m": e_dr,
                                   "match": {c: {"mean_m": v[0], "offmap_steps": v[1]} for c, v in row.items()}}
        label = f"{fl} {i} ({100 * outside:.0f} %, {walls} w)"
        print(f"  {label:<22}{e_dr:>7.2f}" + "".join(f"{v[0]:>18.2f} [{v[1]:>4.0f}]" for v in row.values()))
    return table


def _lofo_table(errs: dict, cands: dict, floors: list, seeds: int) -> dict:
    """Print each candidate's P75 per floor, then per held-out floor the choice of the other four and its figure."""
    tab = {c: {fl: _pooled_p75(errs, fl, c) for fl in floors} for c in cands}
    print("\nleave-one-floor-out choice of the matcher's constants (P75 m pooled over walks and seeds):")
    print(f"  {'candidate':<34}" + "".join(f"{fl:>7}" for fl in floors) + f"{'mean':>7}{'worst':>7}")
    for c, row in tab.items():
        print(f"  {c:<34}" + "".join(f"{row[fl]:>7.2f}" for fl in floors) + f"{np.mean(list(row.values())):>7.2f}"
              f"{max(row.values()):>7.2f}")
    print("  each seed's P75 (seed 0/1/2...):")
    for c in cands:
        print(f"  {c:<34}" + "  ".join(f"{fl} " + "/".join(f"{_pooled_p75(errs, fl, c, s):.2f}" for s in range(seeds))
                                       for fl in floors))
    held = {}
    for fl in floors:
        best = min(cands, key=lambda c: np.mean([tab[c][f] for f in floors if f != fl]))
        held[fl] = {"chosen": best, "p75_m": tab[best][fl],
                    "p75_per_seed_m": [_pooled_p75(errs, fl, best, s) for s in range(seeds)]}
        print(f"  held out {fl}: chosen on the other four: {best!r:<36} -> {fl} P75 {tab[best][fl]:.2f} m (seeds "
              + " ".join(f"{v:.2f}" for v in held[fl]["p75_per_seed_m"]) + ")")
    vals = [h["p75_m"] for h in held.values()]
    print(f"  held-out P75: mean {np.mean(vals):.2f} m, worst {max(vals):.2f} m; target <= 2.5 m on every floor")
    return {"table": tab, "held_out": held}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for name in ("ms", "floors", "sim", "levels", "speed"):
        ap.add_argument(f"--{name}", action="store_true")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--lofo", action="store_true", help="--floors: choose the matcher's constants leave-one-floor-out")
    ap.add_argument("--walks", action="store_true", help="--floors: the offset learnt per walk")
    ap.add_argument("--jobs", type=int, default=1, help="--floors: processes")
    ap.add_argument("--no-profile", action="store_true",
                    help="--floors: no profile fitted (pdr's default strides, no holding offset, no gyro bias or scale)")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    NO_PROFILE[0] = a.no_profile
    chosen = [n for n in ("ms", "floors", "sim", "levels", "speed") if getattr(a, n)] or ["ms", "sim", "levels", "speed"]
    out = {}
    if "ms" in chosen:
        if not DATA.is_dir():
            print(f"--ms: {DATA} is absent, skipped", file=sys.stderr)
        else:
            out["ms"] = bench_ms(a.seeds)
    if "floors" in chosen:
        if not all(d.is_dir() for d in FLOOR_DATA.values()):
            print("--floors: the five MS floors are not all in ../shared/data, skipped", file=sys.stderr)
        else:
            out["floors"] = bench_floors(a.seeds, a.lofo, a.walks, a.jobs)
    if "sim" in chosen:
        out["sim"] = bench_sim(a.seeds)
    if "levels" in chosen:
        out["levels"] = bench_levels(a.seeds)
    if "speed" in chosen:
        out["speed"] = bench_speed(a.runs)
    if a.json:
        a.json.write_text(json.dumps(out, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
