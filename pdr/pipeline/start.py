"""The pipeline's start stage: where and when the walk starts, and in which frame the track is drawn."""

from __future__ import annotations

from dataclasses import dataclass

from pdr.errors import ConfigError
from pdr.pipeline.config import PipelineConfig

__all__ = ["StartPoint", "resolve_start"]


@dataclass(frozen=True)
class StartPoint:
    """The walk's start.

    Attributes
    ----------
    t_s : float
        The start time: the truth's first point, else the base clock's first sample, s.
    xy_m : (float, float)
        The start point: ``--start``, else the truth's first point, else (0, 0), m.
    frame : str
        ``map`` (a floor plan's), ``local`` (metres about the truth's first lat/lon, or the start) or
        the truth's own frame.
    known : bool
        False with a floor plan and neither truth nor ``--start`` (a positioner may search for it).
    local_origin_latlon : (lat, lon) or None
        The origin of a ``local`` frame taken from truth in degrees.
    """

    t_s: float
    xy_m: tuple[float, float]
    frame: str
    known: bool
    local_origin_latlon: tuple[float, float] | None = None


def resolve_start(trace, cfg: PipelineConfig, floorplan, t0_s: float, info: dict) -> StartPoint:  # noqa: ANN001
    """The start of ``trace`` (``t0_s``: the base clock's first sample); a start outside the plan is warned in ``info``.

    Raises
    ------
    ConfigError
        ``cfg.start_xy_m`` outside the floor plan's walkable area.
    """
    from pdr.position.track import truth_xy

    frame, origin, t0, start, known = "local", None, float(t0_s), (0.0, 0.0), True
    if trace.truth is not None and len(trace.truth) and (trace.truth.has_xy or trace.truth.has_latlon):
        tt, txy, frame, org = truth_xy(trace, floorplan)
        t0 = float(tt[0])
        start = (float(txy[0, 0]), float(txy[0, 1]))
        if org is not None:
            info["local_origin_latlon"] = list(org)
            origin = (float(org[0]), float(org[1]))
    elif floorplan is not None:
        frame, known = "map", False
    if cfg.start_xy_m is not None:
        known, start = True, cfg.start_xy_m
        if floorplan is not None:
            frame = "map"
            if not bool(floorplan.contains_xy(start[0], start[1])):
                b = floorplan.bounds
                raise ConfigError(
                    f"start {start[0]:g},{start[1]:g}: expected a point in the walkable area of "
                    f"{floorplan.source or floorplan.name or 'the floor plan'} (bounds x {b[0]:.1f}..{b[2]:.1f}, "
                    f"y {b[1]:.1f}..{b[3]:.1f} m), found it outside"
                )
    elif floorplan is not None and frame == "map" and known and not bool(floorplan.contains_xy(start[0], start[1])):
        info.setdefault("warnings", []).append(
            f"the start point {start[0]:.2f},{start[1]:.2f} lies outside the walkable area"
        )
    return StartPoint(t_s=t0, xy_m=(float(start[0]), float(start[1])), frame=frame, known=known,
                      local_origin_latlon=origin)
