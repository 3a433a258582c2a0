"""Wall-respecting routes through a floor plan (used by the simulator).

A grid graph over the plan's free space (walkable area at least ``clearance_m``
from every wall): nodes are cell centres inside it, 8-neighbour edges that
touch no wall; shortest paths by Dijkstra (scipy.sparse.csgraph), then
shortened by line-of-sight string pulling so the route is a few straight legs.
Every returned leg is checked with the plan's wall index: a route never
crosses a wall.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import shapely

from pdr.errors import FloorPlanError

if TYPE_CHECKING:
    from pdr.floorplan.model import FloorPlan

__all__ = ["route_between", "random_route"]

_MAX_CELLS = 250_000


@dataclass(frozen=True, eq=False)
class _Grid:
    xy: np.ndarray  # (V, 2) node positions, m
    graph: Any  # scipy.sparse.csr_matrix (V, V) edge lengths, m
    component: np.ndarray  # (V,) component label
    main: int  # label of the largest component
    tree: Any  # scipy.spatial.cKDTree over xy
    free: Any  # prepared free-space geometry


def _grid(fp: FloorPlan, clearance_m: float, cell_m: float) -> _Grid:
    key = ("grid", round(clearance_m, 6), round(cell_m, 6))
    if key in fp._cache:
        return fp._cache[key]
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    free = fp.free_space(clearance_m)
    if free.is_empty:
        raise FloorPlanError(f"{fp.source}: no walkable space {clearance_m} m clear of the walls")
    x0, y0, x1, y1 = free.bounds
    cell = max(cell_m, float(np.sqrt((x1 - x0) * (y1 - y0) / _MAX_CELLS)))
    nx = int(np.floor((x1 - x0) / cell)) + 1
    ny = int(np.floor((y1 - y0) / cell)) + 1
    gx = x0 + (np.arange(nx) + 0.5) * cell
    gy = y0 + (np.arange(ny) + 0.5) * cell
    X, Y = np.meshgrid(gx, gy, indexing="ij")
    ok = shapely.contains_xy(free, X, Y)
    node = np.full(ok.shape, -1, dtype=np.int64)
    node[ok] = np.arange(int(ok.sum()))
    xy = np.column_stack([X[ok], Y[ok]])
    src, dst = [], []
    for di, dj in ((1, 0), (0, 1), (1, 1), (1, -1)):
        (ai, bi), (aj, bj) = _shift(di, nx), _shift(dj, ny)
        a, b = node[ai, aj], node[bi, bj]
        m = (a >= 0) & (b >= 0)
        src.append(a[m])
        dst.append(b[m])
    src_a = np.concatenate(src)
    dst_a = np.concatenate(dst)
    if len(src_a):
        # an edge must stay in the free space (so the route keeps its clearance) and touch no wall
        lines = shapely.linestrings(np.stack([xy[src_a], xy[dst_a]], axis=1))
        ok = shapely.covers(free, lines) & ~shapely.intersects(fp.wall_lines, lines)
        src_a, dst_a = src_a[ok], dst_a[ok]
    w = np.hypot(*(xy[dst_a] - xy[src_a]).T)
    v = len(xy)
    graph = coo_matrix((np.r_[w, w], (np.r_[src_a, dst_a], np.r_[dst_a, src_a])), shape=(v, v)).tocsr()
    _, comp = connected_components(graph, directed=False)
    main = int(np.bincount(comp).argmax()) if v else 0
    g = _Grid(xy=xy, graph=graph, component=comp, main=main, tree=cKDTree(xy), free=free)
    fp._cache[key] = g
    return g


def _shift(d: int, n: int) -> tuple[slice, slice]:
    """Index ranges of cells i and their neighbours i + d along one axis of length n."""
    lo, hi = max(0, -d), n - max(0, d)
    return slice(lo, hi), slice(lo + d, hi + d)


def _attach(fp: FloorPlan, g: _Grid, p: np.ndarray, comp: int | None) -> int:
    """Nearest grid node visible from p (no wall between), optionally in component comp."""
    k = min(len(g.xy), 64)
    _, idx = g.tree.query(p, k=k)
    idx = np.atleast_1d(idx)
    if comp is not None:
        idx = idx[g.component[idx] == comp]
    if len(idx):
        legs = np.stack([np.broadcast_to(p, (len(idx), 2)), g.xy[idx]], axis=1)
        hit = shapely.intersects(fp.wall_lines, shapely.linestrings(legs))
        if (~hit).any():
            return int(idx[~hit][0])
    raise FloorPlanError(f"{fp.source}: point ({p[0]:.2f}, {p[1]:.2f}) m is not near the walkable area's routes")


def _pull(fp: FloorPlan, free: Any, pts: np.ndarray) -> np.ndarray:
    """Line-of-sight shortcutting: from each kept vertex jump to the farthest visible one."""
    out = [pts[0]]
    i, n = 0, len(pts)
    while i < n - 1:
        cand = np.arange(i + 1, min(n, i + 400))
        legs = shapely.linestrings(np.stack([np.broadcast_to(pts[i], (len(cand), 2)), pts[cand]], axis=1))
        ok = shapely.covers(free, legs) & ~shapely.intersects(fp.wall_lines, legs)
        ok[0] = True  # consecutive vertices are joined by a checked grid edge (or the end legs)
        i = int(cand[np.nonzero(ok)[0].max()])
        out.append(pts[i])
    return np.asarray(out)


def route_between(fp: FloorPlan, p0: Any, p1: Any, clearance_m: float = 0.3, cell_m: float = 0.5) -> np.ndarray:
    """See :meth:`pdr.floorplan.FloorPlan.route_between`."""
    from scipy.sparse.csgraph import dijkstra

    a = np.asarray(p0, dtype=float).reshape(2)
    b = np.asarray(p1, dtype=float).reshape(2)
    for name, p in (("start", a), ("end", b)):
        if not fp.contains_xy(p[0], p[1]):
            raise FloorPlanError(f"{fp.source}: route {name} ({p[0]:.2f}, {p[1]:.2f}) m is outside the walkable area")
    g = _grid(fp, float(clearance_m), float(cell_m))
    if not fp.wall_hits(np.stack([a, b])).any() and shapely.covers(g.free, shapely.linestrings([a, b])):
        return np.stack([a, b])
    ia = _attach(fp, g, a, None)
    ib = _attach(fp, g, b, int(g.component[ia]))
    _, pred = dijkstra(g.graph, directed=False, indices=ia, return_predecessors=True)
    path = [ib]
    while path[-1] != ia:
        nxt = pred[path[-1]]
        if nxt < 0:
            raise FloorPlanError(f"{fp.source}: no route from ({a[0]:.2f}, {a[1]:.2f}) to ({b[0]:.2f}, {b[1]:.2f}) m")
        path.append(int(nxt))
    pts = np.vstack([a, g.xy[path[::-1]], b])
    return _pull(fp, g.free, pts)


def random_route(
    fp: FloorPlan, rng: np.random.Generator, n_legs: int = 4, clearance_m: float = 0.3, cell_m: float = 0.5
) -> np.ndarray:
    """See :meth:`pdr.floorplan.FloorPlan.random_route`."""
    g = _grid(fp, float(clearance_m), float(cell_m))
    nodes = np.nonzero(g.component == g.main)[0]
    if len(nodes) < 2:
        raise FloorPlanError(f"{fp.source}: too little connected walkable space for a route")
    # uniform over the cells of the main component (equal-area cells: uniform over its area)
    picks = g.xy[nodes[rng.integers(0, len(nodes), n_legs + 1)]]
    legs = [route_between(fp, picks[i], picks[i + 1], clearance_m, cell_m) for i in range(n_legs)]
    return np.vstack([legs[0]] + [leg[1:] for leg in legs[1:]])
