"""Speed of FloorPlan.crossings on 100k segments, against shapely without the STRtree and a Python loop.

Run: ``python bench/bench_floorplan.py [MAP]`` (default: the Microsoft site1/F1 map from
../shared/data when present, else maps/office.geojson). Two workloads of 100,000 segments:
``steps`` — a walk of 0.7 m steps along random wall-free routes plus 0.3 m noise (what a PDR
track looks like), and ``long`` — segments between random walkable points (many walls each).
Peers, in the same run, on the same segments:
- ``shapely-vectorized``: ``~covers(walkable, seg) | intersects(walls, seg)`` over arrays with
  the walkable area and the wall lines prepared (the direct way to write the definition);
- ``python-loop``: one shapely call pair per segment (timed on 5,000, scaled to 100,000).
All three must agree segment by segment.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import shapely

from pdr.floorplan import load_floorplan

ROOT = Path(__file__).resolve().parents[1]
MS = ROOT.parent / "shared" / "data" / "ms-site1-f1" / "site1" / "F1" / "geojson_map.json"
N = 100_000


def _steps(fp, rng) -> np.ndarray:
    pts: list[np.ndarray] = []
    while sum(len(p) for p in pts) < N + 1:
        r = fp.random_route(rng, n_legs=6, cell_m=1.0)
        seg = np.diff(r, axis=0)
        d = np.r_[0.0, np.cumsum(np.hypot(seg[:, 0], seg[:, 1]))]
        s = np.arange(0.0, d[-1], 0.7)
        pts.append(np.column_stack([np.interp(s, d, r[:, 0]), np.interp(s, d, r[:, 1])]))
    xy = np.concatenate(pts)[: N + 1]
    return xy + rng.normal(0.0, 0.3, xy.shape)


def _best(fn, repeat: int = 3) -> tuple[float, np.ndarray]:
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main(argv: list[str]) -> int:
    path = Path(argv[0]) if argv else (MS if MS.is_file() else ROOT / "maps" / "office.geojson")
    fp = load_floorplan(path)
    rng = np.random.default_rng(0)
    walls = shapely.multilinestrings(fp.walls)
    shapely.prepare(walls)
    print(f"map {path.name} ({fp.name}): {len(fp.walls)} wall segments, {fp.walkable_area_m2:.0f} m² walkable")
    work = {"steps": _steps(fp, rng), "long": fp.random_walkable_point(rng, N + 1)}
    for name, xy in work.items():
        t_fp, c_fp = _best(lambda xy=xy: fp.crossings(xy))

        def vec(xy=xy):
            lines = shapely.linestrings(np.stack([xy[:-1], xy[1:]], axis=1))
            return ~shapely.covers(fp.walkable, lines) | shapely.intersects(walls, lines)

        t_vec, c_vec = _best(vec, repeat=1)
        m = 5_000
        lines = shapely.linestrings(np.stack([xy[:-1][:m], xy[1:][:m]], axis=1))
        t0 = time.perf_counter()
        c_loop = np.array([(not fp.walkable.covers(g)) or walls.intersects(g) for g in lines])
        t_loop = (time.perf_counter() - t0) * (N / m)
        agree = bool(np.array_equal(c_fp, c_vec)) and bool(np.array_equal(c_fp[:m], c_loop))
        print(f"{name:5s}: {N} segments, {c_fp.mean() * 100:5.1f} % cross | FloorPlan.crossings {t_fp * 1e3:7.1f} ms "
              f"({N / t_fp / 1e6:.2f} M seg/s) | shapely-vectorized {t_vec * 1e3:7.1f} ms | python-loop "
              f"{t_loop * 1e3:7.0f} ms (est.) | agree {agree}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
