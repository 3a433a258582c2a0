"""The walker's route and path: a wall-respecting route through the plan, its corners rounded into arcs.

Part of the walker of :mod:`pdr.simulate.motion` (route -> path -> timeline -> motion), which re-exports
these names.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from pdr.floorplan import FloorPlan

__all__ = ["PathPieces", "dedupe", "leg_pieces", "random_route"]


def random_route(fp: FloorPlan, length_m: float, rng: np.random.Generator, clearance_m: float) -> np.ndarray:
    """A wall-respecting polyline of at least ``length_m`` through random points of the plan, cut to length.

    Chunks of :meth:`FloorPlan.random_route` (random points of the largest connected free space,
    joined by shortest wall-free paths), each chunk joined to the next by
    :meth:`FloorPlan.route_between` (both ends are points of that free space).
    """
    parts = [fp.random_route(rng, n_legs=4, clearance_m=clearance_m)]
    total = float(np.hypot(*np.diff(parts[0], axis=0).T).sum())
    per_leg = max(total / 4.0, 1.0)
    for _ in range(10_000):
        if total >= length_m:
            break
        n = int(min(50, max(1, np.ceil((length_m - total) / per_leg))))
        nxt = fp.random_route(rng, n_legs=n, clearance_m=clearance_m)
        link = fp.route_between(parts[-1][-1], nxt[0], clearance_m)
        for q in (link[1:], nxt[1:]):
            parts.append(q)
            if len(q) > 0:
                prev = np.vstack([parts[-2][-1:], q]) if len(parts[-2]) else q
                total += float(np.hypot(*np.diff(prev, axis=0).T).sum())
    pts = np.vstack([p for p in parts if len(p)])
    xy = dedupe(np.asarray(pts))
    seg = np.hypot(*np.diff(xy, axis=0).T)
    cum = np.r_[0.0, np.cumsum(seg)]
    n = int(np.searchsorted(cum, length_m))
    if n < len(xy):
        f = (length_m - cum[n - 1]) / seg[n - 1]
        xy = np.vstack([xy[:n], xy[n - 1] + f * (xy[n] - xy[n - 1])])
    return dedupe(xy)


def dedupe(xy: np.ndarray, tol_m: float = 1e-6) -> np.ndarray:
    """The polyline ``xy`` (N, 2) without vertices closer than ``tol_m`` metres to the one before."""
    keep = np.r_[True, np.hypot(*np.diff(xy, axis=0).T) > tol_m]
    return xy[keep]


@dataclass(frozen=True)
class PathPieces:
    """Pieces of constant curvature: start distance g0 (m), length, start point, start azimuth, curvature."""

    g0: np.ndarray
    length: np.ndarray
    x0: np.ndarray
    y0: np.ndarray
    a0: np.ndarray  # map azimuth at piece start, rad, clockwise from map +y, unwrapped
    k: np.ndarray  # d(azimuth)/ds, rad/m (positive = turning right)

    def at(self, g: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Position (x, y), azimuth and curvature at path distances g."""
        i = np.clip(np.searchsorted(self.g0, g, side="right") - 1, 0, len(self.g0) - 1)
        s = np.clip(g - self.g0[i], 0.0, self.length[i])
        a0, k = self.a0[i], self.k[i]
        a = a0 + k * s
        curved = k != 0.0
        ks = np.where(curved, k, 1.0)
        dx = np.where(curved, (np.cos(a0) - np.cos(a)) / ks, s * np.sin(a0))
        dy = np.where(curved, (np.sin(a) - np.sin(a0)) / ks, s * np.cos(a0))
        return self.x0[i] + dx, self.y0[i] + dy, a, k


_N_SUB = 24  # constant-curvature pieces per corner (a raised-cosine curvature profile)


def _unit_corner(dlt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float, float]:
    """A corner of total arc length 1 turning by dlt (rad), starting at (0, 0) with azimuth 0.

    Curvature rises and falls as sin² over ``_N_SUB`` pieces, so that the yaw rate ramps up and
    down instead of jumping. Returns piece start x, y, azimuth, curvature (per unit length),
    the tangent length (vertex to either end) and the cut (vertex to the corner's midpoint).
    """
    n = _N_SUB
    prof = np.sin(np.pi * (np.arange(n) + 0.5) / n) ** 2
    k = dlt * prof / (prof.sum() / n)
    ln = 1.0 / n
    a0 = np.r_[0.0, np.cumsum(k * ln)]
    x = np.r_[0.0, np.cumsum((np.cos(a0[:-1]) - np.cos(a0[1:])) / k)]
    y = np.r_[0.0, np.cumsum((np.sin(a0[1:]) - np.sin(a0[:-1])) / k)]
    w = x[-1] / np.sin(dlt)  # the end lies on the line through the vertex (0, w) with azimuth dlt
    cut = float(np.hypot(x[n // 2], y[n // 2] - w))
    return x[:-1], y[:-1], a0[:-1], k, float(w), cut


def turn_rad(a_rad: np.ndarray | float) -> np.ndarray:
    """The turn from one azimuth to another, in (−π, π] rad; a U-turn (within 1e-9 rad of ±π) is +π.

    A route that doubles back gives ±π to within a unit in the last place, and which of the two
    depends on the machine's ``arctan2``: the walker then turns clockwise on every machine.
    """
    a = np.asarray(a_rad, dtype=float)
    w = np.where(np.abs(a) <= np.pi, a, np.pi - np.mod(np.pi - a, 2.0 * np.pi))  # a turn within ±π is kept as it is
    return np.where(np.abs(w) > np.pi - 1e-9, np.pi, w)


def leg_pieces(
    xy: np.ndarray, yaw_in: float, radius_m: float | np.ndarray, max_cut_m: float | np.ndarray = 0.4
) -> tuple[list[tuple], float, float]:
    """Pieces (length, x0, y0, a0, k) of one leg with rounded corners; returns pieces, first, last azimuth.

    ``radius_m`` and ``max_cut_m`` are scalars or one value per vertex of ``xy``.
    Each corner starts ``radius_m·tan(|Δ|/2)`` before its vertex (as a circle of that radius
    would), at most half of either segment, and cuts the vertex by at most ``max_cut_m``.
    """
    d = np.diff(xy, axis=0)
    seg = np.hypot(d[:, 0], d[:, 1])
    az = np.arctan2(d[:, 0], d[:, 1])
    az = yaw_in + turn_rad(az[0] - yaw_in) + np.r_[0.0, np.cumsum(turn_rad(np.diff(az)))]
    turn = np.diff(az)
    radius = np.broadcast_to(np.asarray(radius_m, dtype=float), (len(xy),))
    max_cut = np.broadcast_to(np.asarray(max_cut_m, dtype=float), (len(xy),))
    w = np.zeros(len(xy))  # tangent length at each vertex
    corner: dict[int, tuple] = {}
    for j, dlt in enumerate(turn, start=1):
        if abs(dlt) < 1e-6 or radius[j] <= 0 or max_cut[j] <= 0:
            continue
        cx, cy, ca, ck, wu, cut = _unit_corner(float(dlt))
        scale = min(radius[j] * np.tan(abs(dlt) / 2.0), 0.5 * seg[j - 1], 0.5 * seg[j]) / wu
        scale = min(scale, max_cut[j] / cut)
        w[j] = wu * scale
        corner[j] = (cx * scale, cy * scale, ca, ck / scale, scale / _N_SUB)
    pieces = []
    for j in range(len(seg)):
        u = d[j] / seg[j]
        p0 = xy[j] + w[j] * u
        pieces.append((seg[j] - w[j] - w[j + 1], p0[0], p0[1], az[j], 0.0))
        if j + 1 in corner:
            cx, cy, ca, ck, ln = corner[j + 1]
            p1 = xy[j + 1] - w[j + 1] * u
            c, s = np.cos(az[j]), np.sin(az[j])  # rotate the unit corner to azimuth az[j] (clockwise)
            for xi, yi, ai, ki in zip(cx, cy, ca, ck, strict=True):
                pieces.append((ln, p1[0] + xi * c + yi * s, p1[1] - xi * s + yi * c, az[j] + ai, ki))
    return pieces, float(az[0]), float(az[-1])
