"""The wall tests of a floor plan: which steps hit a wall or leave the walkable area.

:class:`PlanWalls` holds the methods; :class:`pdr.floorplan.model.FloorPlan` (the data) has them.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from pdr.floorplan.wallgrid import WallGrid

__all__ = ["PlanWalls"]


class PlanWalls:
    """Wall queries of a :class:`~pdr.floorplan.model.FloorPlan` (``walls``, ``walkable``, its cache)."""

    walls: np.ndarray
    _cache: dict  # a FloorPlan field: derived geometry, computed once

    @property
    def wall_lines(self) -> BaseGeometry:
        """All wall segments as one prepared MultiLineString (cached), metres."""
        if "wall_lines" not in self._cache:
            g = shapely.multilinestrings(self.walls) if len(self.walls) else shapely.MultiLineString()
            shapely.prepare(g)
            self._cache["wall_lines"] = g
        return self._cache["wall_lines"]

    def wall_hits(self, xy: Any) -> np.ndarray:
        """Which segments ``xy[i] -> xy[i+1]`` intersect a wall segment (touching counts).

        Parameters
        ----------
        xy : array_like, shape (N, 2)
            Polyline vertices, metres.

        Returns
        -------
        ndarray of bool, shape (N-1,)
        """
        xy = _as_xy(xy)
        return self._hits(xy, np.ones(max(len(xy) - 1, 0), dtype=bool))

    def _hits(self, xy: np.ndarray, todo: np.ndarray) -> np.ndarray:
        hit = np.zeros(len(todo), dtype=bool)
        idx = np.nonzero(todo)[0]
        if len(idx) and len(self.walls):
            lines = shapely.linestrings(np.stack([xy[idx], xy[idx + 1]], axis=1))
            # the prepared MultiLineString keeps its own edge index and stops at the first hit
            hit[idx] = shapely.intersects(self.wall_lines, lines)
        return hit

    def crossings(self, xy: Any) -> np.ndarray:
        """Which steps ``xy[i] -> xy[i+1]`` cross a wall or leave the walkable area.

        Because the walkable boundary is part of ``walls``, a segment that does not touch a wall
        lies wholly inside or wholly outside the walkable area; so a step crosses when either
        end is outside, or it intersects a wall (one vectorized shapely call against the
        prepared wall lines, only for steps with both ends inside and a non-zero length).

        Parameters
        ----------
        xy : array_like, shape (N, 2)
            Track vertices in map metres.

        Returns
        -------
        ndarray of bool, shape (N-1,)
            True where step i -> i+1 crosses.

        Examples
        --------
        >>> from shapely.geometry import box
        >>> from pdr.floorplan import FloorPlan
        >>> fp = FloorPlan.from_geometry(box(0, 0, 10, 10), walls=np.array([[[5., 0.], [5., 8.]]]))
        >>> fp.crossings([[1, 1], [4, 1], [6, 1], [6, 9], [4, 9], [4, 12]]).tolist()
        [False, True, False, False, True]
        """
        xy = _as_xy(xy)
        if len(xy) < 2:
            return np.zeros(0, dtype=bool)
        inside = self.contains_xy(xy[:, 0], xy[:, 1])
        out = ~inside[:-1] | ~inside[1:]
        moved = np.any(xy[1:] != xy[:-1], axis=1)
        return out | self._hits(xy, ~out & moved)

    def wall_grid(self, max_len_m: float = 2.5) -> WallGrid:
        """The walls bucketed in a uniform grid for steps up to ``max_len_m`` (cached per length)."""
        key = ("wall_grid", round(float(max_len_m), 6))
        if key not in self._cache:
            self._cache[key] = WallGrid(self.walls, max_len_m)
        return self._cache[key]

    def segments_cross(self, a_xy: Any, b_xy: Any) -> np.ndarray:
        """Which segments ``a_xy[i] -> b_xy[i]`` cross a wall or leave the walkable area (vectorized).

        The same test as :meth:`crossings` (a wall touched, or an end outside the walkable area)
        for N independent segments, e.g. the steps of N particles; the wall test is exact and
        runs on :meth:`wall_grid`.

        Parameters
        ----------
        a_xy, b_xy : array_like, shape (N, 2)
            Segment starts and ends, map metres.

        Returns
        -------
        ndarray of bool, shape (N,)

        Examples
        --------
        >>> from shapely.geometry import box
        >>> from pdr.floorplan import FloorPlan
        >>> fp = FloorPlan.from_geometry(box(0, 0, 10, 10), walls=np.array([[[5., 0.], [5., 8.]]]))
        >>> fp.segments_cross([[4, 1], [4, 9], [1, 1]], [[6, 1], [6, 9], [1, 12]]).tolist()
        [True, False, True]
        """
        a = _as_xy(a_xy)
        b = _as_xy(b_xy)
        if a.shape != b.shape:
            raise ValueError(f"expected a_xy and b_xy of one shape, found {a.shape} and {b.shape}")
        out = ~self.contains_xy(a[:, 0], a[:, 1]) | ~self.contains_xy(b[:, 0], b[:, 1])
        todo = ~out
        if todo.any():
            out[todo] = self.wall_grid().hits(a[todo], b[todo])
        return out


def _as_xy(xy: Any) -> np.ndarray:
    a = np.asarray(xy, dtype=float)
    if a.ndim != 2 or a.shape[1] != 2:
        raise ValueError(f"expected xy of shape (N, 2), found {a.shape}")
    return a
