"""Free space, random walkable points and routes on a floor plan (for the simulator and map matching).

:class:`PlanRoutes` holds the methods; :class:`pdr.floorplan.model.FloorPlan` (the data) has them.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from pdr.errors import FloorPlanError
from pdr.floorplan.route import RouteGraph

__all__ = ["PlanRoutes", "polygonal"]


class PlanRoutes:
    """Free space and routes of a :class:`~pdr.floorplan.model.FloorPlan` (``walkable``, its walls, its cache)."""

    source: str
    walkable: BaseGeometry
    _cache: dict  # a FloorPlan field: derived geometry, computed once

    def free_space(self, clearance_m: float = 0.3) -> BaseGeometry:
        """The walkable area at least ``clearance_m`` from every wall (cached), metres."""
        key = ("free", round(float(clearance_m), 6))
        if key not in self._cache:
            if clearance_m <= 0:
                free = self.walkable
            else:
                walls = self.wall_lines
                # buffer vertices lie on the circle, chords inside it: grow by 1/cos(π/16) so that
                # every free point is at least clearance_m from every wall
                r = clearance_m / math.cos(math.pi / 16.0)
                free = polygonal(self.walkable.difference(walls.buffer(r, quad_segs=4)))
            shapely.prepare(free)
            self._cache[key] = free
        return self._cache[key]

    def random_walkable_point(
        self, rng: np.random.Generator, n: int | None = None, clearance_m: float = 0.0
    ) -> np.ndarray:
        """Points uniformly distributed over the walkable area (rejection sampling).

        Parameters
        ----------
        rng : numpy.random.Generator
        n : int, optional
            Number of points; None returns one point of shape (2,).
        clearance_m : float
            Minimum distance from every wall, metres.

        Returns
        -------
        ndarray, shape (2,) or (n, 2), metres
        """
        free = self.free_space(clearance_m)
        if free.is_empty:
            raise FloorPlanError(f"{self.source}: no walkable point {clearance_m} m clear of the walls")
        want = 1 if n is None else int(n)
        x0, y0, x1, y1 = free.bounds
        frac = max(free.area / max((x1 - x0) * (y1 - y0), 1e-12), 1e-4)
        out: list[np.ndarray] = []
        got = 0
        while got < want:
            m = int(min(max((want - got) / frac * 1.3 + 16, 64), 2_000_000))
            p = np.column_stack([rng.uniform(x0, x1, m), rng.uniform(y0, y1, m)])
            p = p[shapely.contains_xy(free, p[:, 0], p[:, 1])]
            out.append(p)
            got += len(p)
        pts = np.concatenate(out)[:want]
        return pts[0] if n is None else pts

    # -- routes (for the simulator) -------------------------------------------------------------
    def route_graph(self, clearance_m: float = 0.3, cell_m: float = 0.5) -> RouteGraph:
        """The grid graph over :meth:`free_space` that routes use (one per clearance and cell, cached).

        Parameters
        ----------
        clearance_m, cell_m : float
            Wall clearance of the routes and grid cell size, metres.

        Returns
        -------
        RouteGraph
            Builds its grid on the first route and keeps it.
        """
        key = ("route", round(float(clearance_m), 6), round(float(cell_m), 6))
        if key not in self._cache:
            self._cache[key] = RouteGraph(
                self.walkable, self.wall_lines, self.free_space(clearance_m), float(clearance_m), float(cell_m),
                source=self.source,
            )
        return self._cache[key]

    def route_between(self, p0: Any, p1: Any, clearance_m: float = 0.3, cell_m: float = 0.5) -> np.ndarray:
        """A short polyline from ``p0`` to ``p1`` that never crosses a wall.

        Shortest path on a grid graph over :meth:`free_space` (8-neighbour, cell ``cell_m``,
        coarsened on large plans), then shortened by line-of-sight string pulling.

        Parameters
        ----------
        p0, p1 : array_like, shape (2,)
            Walkable start and end, metres.
        clearance_m, cell_m : float
            Wall clearance of the route and grid cell size, metres.

        Returns
        -------
        ndarray, shape (M, 2)
            Vertices from p0 to p1, metres; ``crossings`` of it is all False. Every leg keeps
            ``clearance_m`` from the walls, except the first and last when p0 or p1 is closer.

        Raises
        ------
        FloorPlanError
            When either end is not walkable or they are not connected.
        """
        return self.route_graph(clearance_m, cell_m).route(p0, p1)

    def random_route(
        self, rng: np.random.Generator, n_legs: int = 4, clearance_m: float = 0.3, cell_m: float = 0.5
    ) -> np.ndarray:
        """A random walk through the walkable area that never crosses a wall.

        Visits ``n_legs + 1`` uniformly drawn points of the largest connected part of
        :meth:`free_space`, joined by :meth:`route_between`.

        Returns
        -------
        ndarray, shape (M, 2)
            Polyline vertices, metres.
        """
        return self.route_graph(clearance_m, cell_m).random_route(rng, n_legs)


def polygonal(g: BaseGeometry) -> BaseGeometry:
    """Keep only the polygon parts of a geometry (make_valid / difference may add lines)."""
    if g.geom_type in ("Polygon", "MultiPolygon"):
        return g
    polys = [p for p in shapely.get_parts(g) if p.geom_type in ("Polygon", "MultiPolygon")]
    return shapely.unary_union(polys) if polys else shapely.Polygon()
