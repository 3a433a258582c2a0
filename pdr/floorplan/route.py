"""Wall-respecting routes through a floor plan (used by the simulator): :class:`RouteGraph`.

A grid graph over the plan's free space (walkable area at least ``clearance_m``
from every wall): nodes are cell centres inside it, 8-neighbour edges that
touch no wall; shortest paths by Dijkstra (scipy.sparse.csgraph), then
shortened by line-of-sight string pulling so the route is a few straight legs.
Every returned leg is checked with the plan's wall lines: a route never
crosses a wall.

A :class:`RouteGraph` is built from a plan's geometry alone (walkable area,
wall lines, free space), not from the plan, so this module does not import
:mod:`pdr.floorplan.model`: the plan imports it, one way, and keeps one graph
per clearance and cell size (:meth:`pdr.floorplan.FloorPlan.route_graph`); the
graph builds its grid on the first route and keeps it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely

from pdr.errors import FloorPlanError

__all__ = ["RouteGraph"]

_MAX_CELLS = 250_000


@dataclass(frozen=True, eq=False)
class _Grid:
    xy: np.ndarray  # (V, 2) node positions, m
    graph: Any  # scipy.sparse.csr_matrix (V, V) edge lengths, m
    component: np.ndarray  # (V,) component label
    main: int  # label of the largest component
    tree: Any  # scipy.spatial.cKDTree over xy
    free: Any  # prepared free-space geometry


def _build_grid(free: Any, wall_lines: Any, clearance_m: float, cell_m: float, source: str) -> _Grid:
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    if free.is_empty:
        raise FloorPlanError(f"{source}: no walkable space {clearance_m} m clear of the walls")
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
        ok = shapely.covers(free, lines) & ~shapely.intersects(wall_lines, lines)
        src_a, dst_a = src_a[ok], dst_a[ok]
    w = np.hypot(*(xy[dst_a] - xy[src_a]).T)
    v = len(xy)
    graph = coo_matrix((np.r_[w, w], (np.r_[src_a, dst_a], np.r_[dst_a, src_a])), shape=(v, v)).tocsr()
    _, comp = connected_components(graph, directed=False)
    main = int(np.bincount(comp).argmax()) if v else 0
    return _Grid(xy=xy, graph=graph, component=comp, main=main, tree=cKDTree(xy), free=free)


def _shift(d: int, n: int) -> tuple[slice, slice]:
    """Index ranges of cells i and their neighbours i + d along one axis of length n."""
    lo, hi = max(0, -d), n - max(0, d)
    return slice(lo, hi), slice(lo + d, hi + d)


def _attach(wall_lines: Any, g: _Grid, p: np.ndarray, comp: int | None, source: str) -> int:
    """Nearest grid node visible from p (no wall between), optionally in component comp."""
    k = min(len(g.xy), 64)
    _, idx = g.tree.query(p, k=k)
    idx = np.atleast_1d(idx)
    if comp is not None:
        idx = idx[g.component[idx] == comp]
    if len(idx):
        legs = np.stack([np.broadcast_to(p, (len(idx), 2)), g.xy[idx]], axis=1)
        hit = shapely.intersects(wall_lines, shapely.linestrings(legs))
        if (~hit).any():
            return int(idx[~hit][0])
    raise FloorPlanError(f"{source}: point ({p[0]:.2f}, {p[1]:.2f}) m is not near the walkable area's routes")


def _pull(wall_lines: Any, free: Any, pts: np.ndarray) -> np.ndarray:
    """Line-of-sight shortcutting: from each kept vertex jump to the farthest visible one."""
    out = [pts[0]]
    i, n = 0, len(pts)
    while i < n - 1:
        cand = np.arange(i + 1, min(n, i + 400))
        legs = shapely.linestrings(np.stack([np.broadcast_to(pts[i], (len(cand), 2)), pts[cand]], axis=1))
        ok = shapely.covers(free, legs) & ~shapely.intersects(wall_lines, legs)
        ok[0] = True  # consecutive vertices are joined by a checked grid edge (or the end legs)
        i = int(cand[np.nonzero(ok)[0].max()])
        out.append(pts[i])
    return np.asarray(out)


class RouteGraph:
    """Grid graph over a plan's free space, for routes that never cross a wall.

    Built from the plan's geometry; the grid (nodes, edges, components) is
    made on the first route and kept. Get one from
    :meth:`pdr.floorplan.FloorPlan.route_graph`, which keeps one per
    ``(clearance_m, cell_m)``.

    Parameters
    ----------
    walkable : shapely geometry
        Where a person may stand, map metres (route ends must lie in it).
    wall_lines : shapely geometry
        All wall segments (prepared MultiLineString), map metres.
    free : shapely geometry
        The walkable area at least ``clearance_m`` from every wall (prepared), map metres.
    clearance_m : float
        Wall clearance of the routes, metres.
    cell_m : float
        Grid cell size, metres (coarsened on large plans to at most 250 000 cells).
    source : str
        The plan's file, named in errors.
    """

    def __init__(
        self, walkable: Any, wall_lines: Any, free: Any, clearance_m: float, cell_m: float, source: str = "floor plan"
    ) -> None:
        self.walkable = walkable
        self.wall_lines = wall_lines
        self.free = free
        self.clearance_m = float(clearance_m)
        self.cell_m = float(cell_m)
        self.source = source
        self._grid: _Grid | None = None

    @property
    def grid(self) -> _Grid:
        """The grid graph, built on first use and kept."""
        if self._grid is None:
            self._grid = _build_grid(self.free, self.wall_lines, self.clearance_m, self.cell_m, self.source)
        return self._grid

    def route(self, p0: Any, p1: Any) -> np.ndarray:
        """A short polyline from ``p0`` to ``p1`` that never crosses a wall.

        See :meth:`pdr.floorplan.FloorPlan.route_between`.

        Parameters
        ----------
        p0, p1 : array_like, shape (2,)
            Walkable start and end, metres.

        Returns
        -------
        ndarray, shape (M, 2)
            Vertices from p0 to p1, metres.

        Raises
        ------
        FloorPlanError
            When either end is not walkable or they are not connected.
        """
        from scipy.sparse.csgraph import dijkstra

        a = np.asarray(p0, dtype=float).reshape(2)
        b = np.asarray(p1, dtype=float).reshape(2)
        for name, p in (("start", a), ("end", b)):
            if not shapely.intersects_xy(self.walkable, p[0], p[1]):
                raise FloorPlanError(
                    f"{self.source}: route {name} ({p[0]:.2f}, {p[1]:.2f}) m is outside the walkable area"
                )
        g = self.grid
        direct = shapely.linestrings([a, b])
        if not shapely.intersects(self.wall_lines, direct) and shapely.covers(g.free, direct):
            return np.stack([a, b])
        ia = _attach(self.wall_lines, g, a, None, self.source)
        ib = _attach(self.wall_lines, g, b, int(g.component[ia]), self.source)
        _, pred = dijkstra(g.graph, directed=False, indices=ia, return_predecessors=True)
        path = [ib]
        while path[-1] != ia:
            nxt = pred[path[-1]]
            if nxt < 0:
                raise FloorPlanError(
                    f"{self.source}: no route from ({a[0]:.2f}, {a[1]:.2f}) to ({b[0]:.2f}, {b[1]:.2f}) m"
                )
            path.append(int(nxt))
        pts = np.vstack([a, g.xy[path[::-1]], b])
        return _pull(self.wall_lines, g.free, pts)

    def random_route(self, rng: np.random.Generator, n_legs: int = 4) -> np.ndarray:
        """A random walk through the largest connected free space that never crosses a wall.

        See :meth:`pdr.floorplan.FloorPlan.random_route`.

        Parameters
        ----------
        rng : numpy.random.Generator
            Draws the ``n_legs + 1`` visited points.
        n_legs : int
            Number of legs, each a :meth:`route`.

        Returns
        -------
        ndarray, shape (M, 2)
            Polyline vertices, metres.

        Raises
        ------
        FloorPlanError
            Too little connected walkable space.
        """
        g = self.grid
        nodes = np.nonzero(g.component == g.main)[0]
        if len(nodes) < 2:
            raise FloorPlanError(f"{self.source}: too little connected walkable space for a route")
        # uniform over the cells of the main component (equal-area cells: uniform over its area)
        picks = g.xy[nodes[rng.integers(0, len(nodes), n_legs + 1)]]
        legs = [self.route(picks[i], picks[i + 1]) for i in range(n_legs)]
        return np.vstack([legs[0]] + [leg[1:] for leg in legs[1:]])
