"""The floor-plan data model: :class:`FloorPlan` and its parts.

Map frame (DESIGN.md): metres, x to the right of the drawing, y up, with the
map's north angle ``map_north_deg`` = the *true* azimuth of the map's +y axis
(clockwise from true north), so that ``map heading = true heading −
map_north_deg``.

The geometry model, the same for every input format:

- ``walkable``: the (multi)polygon where a person may stand, in map metres.
- ``walls``: (K, 2, 2) line segments a person may not cross. They always
  include the boundary of ``walkable`` (outer walls, holes such as shops,
  columns and obstacles) plus interior walls between rooms, with the door
  openings cut out.
- A step ``a -> b`` *crosses* when the segment intersects a wall or leaves
  the walkable area (DESIGN.md's "wall crossing").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
from shapely import STRtree
from shapely.geometry.base import BaseGeometry

from pdr.errors import FloorPlanError
from pdr.floorplan.frame import MapFrame
from pdr.floorplan.levels import Level
from pdr.floorplan.plan_routes import PlanRoutes, polygonal
from pdr.floorplan.plan_walls import PlanWalls

__all__ = ["Column", "Door", "FloorPlan", "Room", "segments_of"]

@dataclass(frozen=True)
class Door:
    """An opening in a wall: the segment ``a_xy -> b_xy`` (map metres) a person may pass."""

    name: str
    a_xy: tuple[float, float]
    b_xy: tuple[float, float]

    @property
    def centre_xy(self) -> tuple[float, float]:
        """Mid-point of the opening, map metres."""
        return ((self.a_xy[0] + self.b_xy[0]) / 2.0, (self.a_xy[1] + self.b_xy[1]) / 2.0)

    @property
    def width_m(self) -> float:
        """Width of the opening, m."""
        return math.hypot(self.b_xy[0] - self.a_xy[0], self.b_xy[1] - self.a_xy[1])


@dataclass(frozen=True)
class Column:
    """A column (an obstacle; a steel one is a magnetic disturbance the simulator may model).

    ``x_m, y_m`` centre in map metres, ``radius_m`` its footprint radius (or the radius of a
    circle of the same area), ``steel`` whether it is ferromagnetic.
    """

    name: str
    x_m: float
    y_m: float
    radius_m: float
    steel: bool = False


@dataclass(frozen=True, eq=False)
class Room:
    """A named area of the plan, polygon in map metres.

    ``kind`` is the source's category (``room``, ``corridor``, ``hall``, an IMDF unit category,
    ``shop`` for the Microsoft maps); ``walkable`` says whether it is part of the walkable area
    (Microsoft shops and IMDF structure units are not).
    """

    name: str
    kind: str
    polygon: BaseGeometry
    walkable: bool = True


def segments_of(lines: BaseGeometry) -> np.ndarray:
    """All straight segments of a (multi)linestring or polygon boundary as a (K, 2, 2) array, metres.

    Zero-length segments are dropped.
    """
    if lines.is_empty:
        return np.zeros((0, 2, 2))
    if lines.geom_type in ("Polygon", "MultiPolygon"):
        lines = lines.boundary
    parts = shapely.get_parts(shapely.line_merge(lines) if lines.geom_type == "MultiLineString" else lines)
    parts = np.asarray([p for p in parts if p.geom_type in ("LineString", "LinearRing")], dtype=object)
    if parts.size == 0:
        return np.zeros((0, 2, 2))
    coords, index = shapely.get_coordinates(parts, return_index=True)
    same = index[1:] == index[:-1]
    seg = np.stack([coords[:-1][same], coords[1:][same]], axis=1)
    keep = np.hypot(*(seg[:, 1] - seg[:, 0]).T) > 1e-9
    return seg[keep]


@dataclass(frozen=True, eq=False)
class FloorPlan(PlanWalls, PlanRoutes):
    """One level of a floor plan in map metres (see the module docstring for the model).

    Its wall tests are :class:`~pdr.floorplan.plan_walls.PlanWalls`' (``wall_hits``, ``crossings``,
    ``segments_cross``, ...), its free space and routes :class:`~pdr.floorplan.plan_routes.PlanRoutes`'.

    Attributes
    ----------
    name : str
        Plan name (venue / file name).
    source : str
        The file or folder it was read from.
    source_format : str
        ``"microsoft"``, ``"imdf"`` or ``"geojson"`` (the metres / lon-lat schema of pdr).
    walkable : shapely Polygon or MultiPolygon
        Where a person may stand, map metres.
    walls : ndarray, shape (K, 2, 2)
        Wall segments ``[[x0, y0], [x1, y1]]``, metres (read-only).
    wall_tree : shapely.STRtree
        Spatial index over the K wall segments (same order as ``walls``).
    doors : tuple of Door
        Openings cut into the walls.
    rooms : tuple of Room
        The named walkable areas.
    columns : tuple of Column
        Columns (obstacles); ``steel`` ones are magnetic disturbances.
    map_north_deg : float
        True azimuth of the map's +y axis, degrees clockwise from true north.
    origin_lat_deg, origin_lon_deg : float or None
        Latitude/longitude of the map point (0, 0) where the plan is georeferenced (the place,
        for declination), else None.
    level : str or None
        The level this plan is, by the name ``levels`` lists it under (None: the source has no
        levels).
    levels : tuple of str
        Every level with something walkable, lowest first, each by the shortest name that
        ``load_floorplan(..., level=name)`` resolves to it: its short name, name or ordinal
        where that is unambiguous, else its id (pdr/floorplan/levels.py).
    frame : MapFrame or None
        The map-metres <-> lon/lat transform where georeferenced.
    level_id : str or None
        The source's id of this level.
    level_info : tuple of Level
        Every level of the source, lowest first, with its id, ordinal, name and short name,
        those with nothing walkable too (``walkable=False``; they are not in ``levels``).
    warnings : tuple of str
        What the reader skipped or chose (a level with nothing walkable, several walkable levels
        of ordinal 0), one sentence each naming the file; a command prints them on stderr.
    """

    name: str
    source: str
    source_format: str
    walkable: BaseGeometry
    walls: np.ndarray
    wall_tree: STRtree
    doors: tuple[Door, ...] = ()
    rooms: tuple[Room, ...] = ()
    columns: tuple[Column, ...] = ()
    map_north_deg: float = 0.0
    origin_lat_deg: float | None = None
    origin_lon_deg: float | None = None
    level: str | None = None
    levels: tuple[str, ...] = ()
    frame: MapFrame | None = None
    level_id: str | None = None
    level_info: tuple[Level, ...] = ()
    warnings: tuple[str, ...] = ()
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    # -- construction ---------------------------------------------------------------------------
    @classmethod
    def from_geometry(
        cls,
        walkable: BaseGeometry,
        walls: np.ndarray | BaseGeometry | None = None,
        **kwargs: Any,
    ) -> FloorPlan:
        """Build a plan from a walkable area and extra wall lines (the walkable boundary is added).

        Parameters
        ----------
        walkable : shapely geometry
            Walkable (multi)polygon, metres. Must have a positive area.
        walls : (K, 2, 2) array or shapely lines, optional
            Interior walls (door openings already cut out), metres.
        **kwargs
            The other :class:`FloorPlan` fields (``name``, ``source`` default to "").

        Raises
        ------
        FloorPlanError
            When the walkable area is empty.
        """
        source = kwargs.pop("source", "")
        kwargs.setdefault("name", "")
        kwargs.setdefault("source_format", "geojson")
        walkable = shapely.make_valid(walkable) if not walkable.is_valid else walkable
        walkable = polygonal(walkable)
        if walkable.is_empty or walkable.area <= 0.0:
            raise FloorPlanError(f"{source or 'floor plan'}: empty plan: expected a walkable area > 0 m², found none")
        seg = [segments_of(walkable.boundary)]
        if walls is not None:
            seg.append(walls if isinstance(walls, np.ndarray) else segments_of(walls))
        segs = np.concatenate([s.reshape(-1, 2, 2) for s in seg], axis=0)
        segs = _dedupe_segments(segs)
        segs.setflags(write=False)
        tree = STRtree(shapely.linestrings(segs))
        shapely.prepare(walkable)
        return cls(walkable=walkable, walls=segs, wall_tree=tree, source=str(source), **kwargs)

    # -- geometry queries -----------------------------------------------------------------------
    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(x_min, y_min, x_max, y_max) of the walkable area, metres."""
        return tuple(float(v) for v in self.walkable.bounds)  # type: ignore[return-value]

    @property
    def walkable_area_m2(self) -> float:
        """Walkable area, m²."""
        return float(self.walkable.area)

    @property
    def wall_length_m(self) -> float:
        """Total length of the wall segments, m."""
        d = self.walls[:, 1] - self.walls[:, 0]
        return float(np.hypot(d[:, 0], d[:, 1]).sum())

    @property
    def georeferenced(self) -> bool:
        """Whether the plan knows its place (lat/lon of the map origin)."""
        return self.origin_lat_deg is not None and self.origin_lon_deg is not None

    @property
    def crs(self) -> str | None:
        """The projected CRS the plan is drawn in (``"EPSG:32652"``; +y = grid north), else None."""
        return self.frame.crs if self.frame is not None and self.frame.kind == "crs" else None

    def contains_xy(self, x_m: Any, y_m: Any) -> np.ndarray:
        """Whether points (map metres) lie in the walkable area (its boundary counts as inside).

        Parameters
        ----------
        x_m, y_m : array_like
            Coordinates, metres, broadcast together.

        Returns
        -------
        ndarray of bool
        """
        return np.asarray(shapely.intersects_xy(self.walkable, np.asarray(x_m, float), np.asarray(y_m, float)))

    # -- geo --------------------------------------------------------------------------------------
    def xy_to_lonlat(self, x_m: Any, y_m: Any) -> tuple[np.ndarray, np.ndarray]:
        """Map metres -> (lon, lat) degrees; FloorPlanError when the plan is not georeferenced."""
        if self.frame is None:
            raise FloorPlanError(f"{self.source}: the plan is not georeferenced (no origin lat/lon)")
        return self.frame.xy_to_lonlat(x_m, y_m)

    def lonlat_to_xy(self, lon_deg: Any, lat_deg: Any) -> tuple[np.ndarray, np.ndarray]:
        """(lon, lat) degrees -> map metres; FloorPlanError when the plan is not georeferenced."""
        if self.frame is None:
            raise FloorPlanError(f"{self.source}: the plan is not georeferenced (no origin lat/lon)")
        return self.frame.lonlat_to_xy(lon_deg, lat_deg)

    def summary(self) -> dict[str, Any]:
        """What the plan holds, as plain JSON-ready values (used by ``pdr map``)."""
        x0, y0, x1, y1 = self.bounds
        return {
            "name": self.name,
            "source": self.source,
            "format": self.source_format,
            "level": self.level,
            "level_id": self.level_id,
            "levels": list(self.levels),
            "level_info": [{"id": lv.id, "ordinal": lv.ordinal, "name": lv.name, "short_name": lv.short_name,
                            "walkable": lv.walkable} for lv in self.level_info],
            "warnings": list(self.warnings),
            "walkable_area_m2": round(self.walkable_area_m2, 2),
            "wall_length_m": round(self.wall_length_m, 2),
            "wall_segments": int(len(self.walls)),
            "doors": len(self.doors),
            "rooms": len(self.rooms),
            "columns": len(self.columns),
            "steel_columns": sum(1 for c in self.columns if c.steel),
            "bounds_m": [round(v, 3) for v in (x0, y0, x1, y1)],
            "map_north_deg": self.map_north_deg,
            "crs": self.crs,
            "origin_lat_deg": self.origin_lat_deg,
            "origin_lon_deg": self.origin_lon_deg,
        }


def _dedupe_segments(seg: np.ndarray) -> np.ndarray:
    """Drop exact duplicate segments (either direction)."""
    if len(seg) == 0:
        return np.zeros((0, 2, 2))
    a, b = seg[:, 0], seg[:, 1]
    swap = (a[:, 0] > b[:, 0]) | ((a[:, 0] == b[:, 0]) & (a[:, 1] > b[:, 1]))
    canon = np.where(swap[:, None, None], seg[:, ::-1], seg)
    _, idx = np.unique(np.round(canon.reshape(-1, 4), 9), axis=0, return_index=True)
    return np.ascontiguousarray(seg[np.sort(idx)], dtype=float)
