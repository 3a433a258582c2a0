"""Dead reckoning: the positions a walk's steps lead to, and the truth in the same frame.

The walking direction of each step (carry mode: hand, pocket) is
:mod:`pdr.motion.carry`'s; the heading of a step is the fused heading at the middle
of the step.

Positions
---------
``p_i = p_0 + Σ_{j ≤ i} L_j (sin ψ_j, cos ψ_j)`` with ψ the map heading
(clockwise from the map's +y axis) and L the stride, in map metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pdr.errors import TraceError

__all__ = [
    "MAX_STEP_DURATION_S",
    "TrackResult",
    "dead_reckon",
    "truth_xy",
    "local_xy_from_latlon",
]

MAX_STEP_DURATION_S = 1.0  # a step takes at most this long; longer gaps are pauses


@dataclass(frozen=True)
class TrackResult:
    """A dead-reckoned track.

    Attributes
    ----------
    t_s : (M,) float
        Step times, s, on the clock of the trace's ground truth (the trace's
        own clock when it has no truth).
    x_m, y_m : (M,) float
        Position after each step, map metres (or local metres east/north).
    heading_deg : (M,) float
        Walking direction of each step, degrees in [0, 360), clockwise from the
        north named by ``heading_reference``.
    stride_m : (M,) float
        Length of each step, m.
    heading_reference : str
        ``grid`` (the map's +y), ``true``, ``magnetic``, ``relative``
        (gyroscope only, no north), ``given`` (gyroscope from a given initial
        heading) or ``none`` (accelerometer only: no direction).
    start_t_s : float
        Time of the start point, s.
    start_xy_m : (float, float)
        The start point, map metres.
    carry : str
        ``hand`` or ``pocket``.
    frame : str
        ``map`` (floor plan / truth metres) or ``local`` (east/north metres
        about the first lat/lon truth point, or about the start).
    info : dict
        What the pipeline used: declination, map north, accepted compass
        fraction, profile...
    heading_t_s : (M,) float or None
        When each step's heading was taken (mid-step), s, same clock as ``t_s``;
        heading truth is read at these times.
    refiner : HardIronRefiner or None
        The magnetometer's online hard-iron refinement after the walk (what a device profile keeps).
    position_sigma_m : (M,) float or None
        1-σ uncertainty of each position, m (the positioner's).
    map_north_deg : float or None
        The map north subtracted from the true heading (``grid`` headings), deg.
    local_origin_latlon : (lat, lon) or None
        The origin of a ``local`` frame (lat/lon truth without a georeferenced plan).
    floor : (M,) float or None
        The level of each step as its ordinal (map matching on a multi-level plan).
    positioner_report : object or None
        What the positioner learnt (map matching: :class:`pdr.position.mapmatch.MatchReport`).
    heading_sigma_deg : (M,) float or None
        1-σ accuracy of each step's heading (the heading source's), deg.
    disturbed : (M,) bool or None
        Whether the compass was refused as disturbed at each step (fused heading).
    """

    t_s: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    heading_deg: np.ndarray
    stride_m: np.ndarray
    heading_reference: str
    start_t_s: float
    start_xy_m: tuple[float, float]
    carry: str = "hand"
    frame: str = "map"
    info: dict = field(default_factory=dict)
    heading_t_s: np.ndarray | None = None
    refiner: Any = None
    position_sigma_m: np.ndarray | None = None
    map_north_deg: float | None = None
    local_origin_latlon: tuple[float, float] | None = None
    floor: np.ndarray | None = None
    positioner_report: Any = None
    heading_sigma_deg: np.ndarray | None = None
    disturbed: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.t_s.shape[0])

    def polyline(self) -> tuple[np.ndarray, np.ndarray]:
        """Times (K,) and positions (K, 2) with the start point first (what evaluation interpolates)."""
        t = np.r_[self.start_t_s, self.t_s]
        xy = np.column_stack([np.r_[self.start_xy_m[0], self.x_m], np.r_[self.start_xy_m[1], self.y_m]])
        return t, xy

    def timed_polyline(self, max_step_s: float = MAX_STEP_DURATION_S) -> tuple[np.ndarray, np.ndarray]:
        """Times and positions of the walker, with each step's start as well as its end.

        A step that ends at ``t_i`` began at ``t_i − min(t_i − t_{i−1}, max_step_s)``
        at the previous position: the walker stands still before a walk, at a
        stop and during a turn in place, instead of gliding from the last
        step to the next one over the pause.
        """
        t, xy = self.polyline()
        if t.size < 2:
            return t, xy
        begin = t[1:] - np.minimum(np.diff(t), max_step_s)
        pause = begin > t[:-1]
        tt = np.concatenate([t, begin[pause]])
        pp = np.concatenate([xy, xy[:-1][pause]])
        order = np.argsort(tt, kind="stable")
        return tt[order], pp[order]

    def position_at(self, t_s: np.ndarray) -> np.ndarray:
        """Positions (K, 2) at times ``t_s``.

        Linear within each step (:meth:`timed_polyline`), held before the
        start, during pauses and after the end.
        """
        t, xy = self.timed_polyline()
        q = np.asarray(t_s, dtype=np.float64)
        return np.column_stack([np.interp(q, t, xy[:, 0]), np.interp(q, t, xy[:, 1])])

    def to_dict(self) -> dict:
        """The JSON contract of ``pdr track --output json`` (DESIGN.md); ``"floor"`` per step where the track has floors (a barometer or a multi-level plan)."""
        def floats(v: np.ndarray) -> list[float]:  # Python floats, all at once
            return np.asarray(v, dtype=np.float64).tolist()

        steps = [
            {"t_s": t, "x_m": x, "y_m": y, "heading_deg": h, "stride_m": s}
            for t, x, y, h, s in zip(
                floats(self.t_s), floats(self.x_m), floats(self.y_m), floats(self.heading_deg), floats(self.stride_m),
                strict=True,
            )
        ]
        if self.floor is not None:
            for st, f in zip(steps, floats(self.floor), strict=True):
                st["floor"] = f
        if self.position_sigma_m is not None:
            for st, sd in zip(steps, floats(self.position_sigma_m), strict=True):
                st["sigma_m"] = round(sd, 3)
        return {
            "heading_reference": self.heading_reference,
            "frame": self.frame,
            "carry": self.carry,
            "start": {"t_s": float(self.start_t_s), "x_m": self.start_xy_m[0], "y_m": self.start_xy_m[1]},
            "n_steps": len(self),
            "distance_m": float(np.sum(self.stride_m)),
            "steps": steps,
            "info": self.info,
        }


def dead_reckon(
    heading_rad: np.ndarray, stride_m: np.ndarray, start_xy_m: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """Positions after each step: ``p_i = p_0 + Σ_{j≤i} L_j (sin ψ_j, cos ψ_j)``.

    Parameters
    ----------
    heading_rad : (M,) clockwise from the frame's +y axis, radians.
    stride_m : (M,) m.
    start_xy_m : (x, y), m.

    Returns
    -------
    x_m, y_m : (M,) arrays.

    Examples
    --------
    >>> x, y = dead_reckon(np.radians([90.0, 0.0]), np.r_[1.0, 2.0], (0.0, 0.0))
    >>> np.round(x, 6).tolist(), np.round(y, 6).tolist()
    ([1.0, 1.0], [0.0, 2.0])
    """
    h = np.asarray(heading_rad, dtype=np.float64)
    s = np.asarray(stride_m, dtype=np.float64)
    return start_xy_m[0] + np.cumsum(s * np.sin(h)), start_xy_m[1] + np.cumsum(s * np.cos(h))


def local_xy_from_latlon(
    lat_deg: np.ndarray, lon_deg: np.ndarray, lat0_deg: float, lon0_deg: float
) -> tuple[np.ndarray, np.ndarray]:
    """East/north metres about (lat0, lon0) on a local tangent plane: :meth:`pdr.floorplan.MapFrame.local`."""
    from pdr.floorplan.frame import MapFrame

    return MapFrame.local(lat0_deg, lon0_deg).lonlat_to_xy(lon_deg, lat_deg)


def truth_xy(trace, floorplan=None) -> tuple[np.ndarray, np.ndarray, str, tuple[float, float] | None]:
    """The trace's positional truth in the frame the track uses.

    Map metres when the truth has them; lat/lon truth goes into the floor
    plan's metres when the plan is georeferenced, else into local metres about
    the first truth point.

    Returns
    -------
    t_s : (K,) float
    xy_m : (K, 2) float
    frame : ``map`` or ``local``
    origin_latlon : (lat, lon) of the local frame, or None

    Raises
    ------
    TraceError
        The trace has no positional truth.
    """
    tr = trace.truth
    where = trace.metadata.path or "trace"
    if tr is None or len(tr) == 0 or not (tr.has_xy or tr.has_latlon):
        raise TraceError(f"{where}: expected ground-truth positions, found none")
    if tr.has_xy:
        return tr.t_s, np.column_stack([tr.x_m, tr.y_m]), "map", None
    if floorplan is not None and getattr(floorplan, "georeferenced", False):
        x, y = floorplan.lonlat_to_xy(tr.lon_deg, tr.lat_deg)
        return tr.t_s, np.column_stack([x, y]), "map", None
    lat0, lon0 = float(tr.lat_deg[0]), float(tr.lon_deg[0])
    x, y = local_xy_from_latlon(tr.lat_deg, tr.lon_deg, lat0, lon0)
    return tr.t_s, np.column_stack([x, y]), "local", (lat0, lon0)
