"""The output track of the map-matching filter (:mod:`pdr.position.mapmatch`): one ancestry, kept inside the plan.

- :func:`backward_pass`: of the final particles with the fewest crossings, the ancestry nearest the
  mean of all ancestries (the smoothed estimate), traced back through the resampling indices.
- :func:`keep_inside`: the steps every particle took through a wall moved back inside, or kept
  and reported as passages where the walk went on into a walkable place beyond.
- :func:`levels_of`, :func:`output_crossings`: each step's level, and the crossings counted on it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["backward_pass", "keep_inside", "levels_of", "output_crossings", "weighted_sum"]


def weighted_sum(a: np.ndarray, b: np.ndarray) -> float:
    """``a · b`` without BLAS: a threaded BLAS dot on a busy 2-core machine took 3 ms for 20,000 particles."""
    return float(np.multiply(a, b).sum())


def levels_of(venue: Any, floor: np.ndarray | None, start_level: int, m: int) -> np.ndarray:
    """Level index of the start and of each step, (m + 1,) int."""
    if venue is None or floor is None:
        return np.zeros(m + 1, dtype=np.int64)
    lv = np.searchsorted(np.asarray(venue.ordinals, dtype=float), floor)
    return np.r_[start_level, lv].astype(np.int64)


def output_crossings(plans: list, xy: np.ndarray, lv: np.ndarray) -> int:
    """Steps of the output track that cross a wall or leave the walkable area of their level.

    A step that changes level (on stairs or in a lift) is not a wall crossing.
    """
    if len(xy) < 2:
        return 0
    if len(plans) == 1:
        return int(plans[0].crossings(xy).sum())
    total = 0
    for i in np.unique(lv):
        sel = np.nonzero((lv[1:] == i) & (lv[:-1] == i))[0]
        if len(sel):
            total += int(plans[i].segments_cross(xy[sel], xy[sel + 1]).sum())
    return total


def keep_inside(plans: list, xy: np.ndarray, lv: np.ndarray, margin_m: float = 0.05,
                 max_shift_m: float = 2.0) -> tuple[np.ndarray, int, list[tuple[float, float]]]:
    """Move the end of each crossing step ``xy[i] -> xy[i+1]`` back inside, sequentially.

    The end goes to the nearest point ``margin_m`` clear of the walls in the walkable part the step
    starts in (a track that the particles took through a wall slides along it instead); where the
    step to there still crosses (an interior wall, a concave corner), the step is shortened to
    the last point before the wall (bisection on its fraction). Where that would leave the track
    more than ``max_shift_m`` from the particles' path and the particles are in a walkable place
    beyond the wall, the walk went through it (a door the plan does not draw): the crossing
    stays, the track follows the particles again, and the place is returned. A track never
    leaves the walkable area. A step that starts outside the walkable area is left as it is.

    Returns
    -------
    xy : (N, 2) float
    moved : int
        Steps whose end was moved.
    passages : list of (x, y)
        Where the crossings that stay meet the wall (doors the plan may miss).
    """
    import shapely

    out = xy.copy()
    n = 0
    passages: list[tuple[float, float]] = []
    for i in range(len(out) - 1):
        if lv[i] != lv[i + 1]:
            continue
        fp = plans[lv[i]]
        a, b = out[i], xy[i + 1]
        if not fp.segments_cross(a[None], b[None])[0]:
            out[i + 1] = b
            continue
        if not fp.contains_xy(a[0], a[1]):
            continue
        free = fp.free_space(margin_m)
        parts = [g for g in shapely.get_parts(free) if g.intersects(shapely.Point(a).buffer(margin_m * 2))]
        c = None
        if parts:
            near = shapely.get_point(shapely.shortest_line(shapely.unary_union(parts), shapely.Point(b)), 0)
            c = np.array([shapely.get_x(near), shapely.get_y(near)])
            if fp.segments_cross(a[None], c[None])[0]:
                c = None
        if c is None:
            lo, hi = 0.0, 1.0
            for _ in range(20):
                mid = 0.5 * (lo + hi)
                if fp.segments_cross(a[None], (a + mid * (b - a))[None])[0]:
                    hi = mid
                else:
                    lo = mid
            length = float(np.hypot(*(b - a)))
            c = a + (max(lo - margin_m / length, 0.0) if length > 0 else 0.0) * (b - a)
        if float(np.hypot(*(c - b))) > max_shift_m and fp.contains_xy(b[0], b[1]):
            out[i + 1] = b  # the particles went through: so does the track
            on_wall = shapely.get_coordinates(shapely.intersection(fp.wall_lines, shapely.linestrings([a, b])))
            at = on_wall[np.argmin(np.hypot(*(on_wall - a).T))] if len(on_wall) else 0.5 * (a + b)
            passages.append((float(at[0]), float(at[1])))
            continue
        out[i + 1] = c
        n += 1
    return out, n, passages


def backward_pass(hist_x: np.ndarray, hist_y: np.ndarray, parent: np.ndarray, w: np.ndarray,
                   ncross: np.ndarray) -> tuple[np.ndarray, np.ndarray, int, int]:
    """The output track: the ancestry of a final particle, chosen as below.

    Of the final particles with the fewest crossings, the one whose ancestry comes closest (sum of
    squared distances over the steps) to the weighted mean of all ancestries.

    The mean of the ancestries is the smoothed estimate of each step; it may cut through a wall
    between two groups of paths, an ancestry does not (unless its particle crossed).
    """
    m, n = hist_x.shape
    if m == 0:
        return np.zeros(0), np.zeros(0), 0, 0
    jj = np.arange(n)
    mean = np.empty((m, 2))
    for k in range(m - 1, -1, -1):
        mean[k] = weighted_sum(w, hist_x[k, jj]), weighted_sum(w, hist_y[k, jj])
        if k > 0:
            jj = parent[k - 1, jj]
    jj = np.arange(n)
    d2 = np.zeros(n)
    for k in range(m - 1, -1, -1):
        d2 += (hist_x[k, jj] - mean[k, 0]) ** 2 + (hist_y[k, jj] - mean[k, 1]) ** 2
        if k > 0:
            jj = parent[k - 1, jj]
    fewest = ncross == ncross.min()
    j = int(np.argmin(np.where(fewest & (w > 0), d2, np.inf)))
    j_end = j
    xs = np.empty(m)
    ys = np.empty(m)
    for k in range(m - 1, -1, -1):
        xs[k], ys[k] = hist_x[k, j], hist_y[k, j]
        if k > 0:
            j = int(parent[k - 1, j])
    return xs, ys, j_end, j
