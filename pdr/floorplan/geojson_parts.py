"""What every floor-plan reader shares: GeoJSON features checked and read, and a plan assembled from its parts."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
from shapely.geometry import shape
from shapely.geometry.base import BaseGeometry
from shapely.validation import explain_validity

from pdr.errors import FloorPlanError
from pdr.floorplan.levels import Level, choose_level, level_keys
from pdr.floorplan.model import Column, Door, FloorPlan, Room
from pdr.floorplan.untrusted import (
    MAX_COORD,
    MAX_EXTENT_M,
)

__all__ = [
    "PlanParts",
    "assemble_plan",
    "feature_geometry",
    "feature_list",
    "feature_name",
    "feature_props",
    "is_number",
    "label_text",
    "level_fields",
    "transform_all",
]


_DOOR_CUT_M = 0.05  # half-width of the band a door opening removes from the walls, m


def feature_list(doc: Any, label: str) -> list[dict]:
    """The features of a GeoJSON FeatureCollection, each checked to be a Feature (FloorPlanError naming it)."""
    if not isinstance(doc, dict) or doc.get("type") != "FeatureCollection" or not isinstance(doc.get("features"), list):
        found = doc.get("type") if isinstance(doc, dict) else type(doc).__name__
        raise FloorPlanError(f"{label}: not valid GeoJSON: expected a FeatureCollection with a 'features' list, found {found!r}")
    feats = doc["features"]
    for i, f in enumerate(feats):
        if not isinstance(f, dict) or f.get("type") != "Feature":
            raise FloorPlanError(f"{label}: feature {i}: expected a GeoJSON Feature object, found {str(f)[:60]!r}")
    return feats


def is_number(v: Any) -> bool:
    """A finite int or float that is not a bool."""
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def feature_props(f: dict) -> dict:
    """A feature's properties (``{}`` when missing or not an object)."""
    p = f.get("properties")
    return p if isinstance(p, dict) else {}


def label_text(v: Any) -> str | None:
    """An IMDF LABELS object ({"en": "Ground"}) or a plain string -> str."""
    if isinstance(v, dict) and v:
        return str(v.get("en", next(iter(v.values()))))
    return None if v is None else str(v)


def feature_name(f: dict, i: int) -> str:
    """``feature <i>`` with its name or id, for messages."""
    p = feature_props(f)
    name = label_text(p.get("name")) or f.get("id")
    return f"feature {i}" + (f" ({name!r})" if name else "")


def feature_geometry(f: dict, i: int, label: str, required: bool = False) -> BaseGeometry | None:
    """The feature's shapely geometry (None for ``geometry: null`` unless ``required``).

    Raises
    ------
    FloorPlanError
        Malformed, non-finite or invalid coordinates, or a null geometry where one is required.
    """
    g = f.get("geometry")
    if g is None:
        if required:
            raise FloorPlanError(f"{label}: {feature_name(f, i)}: expected a geometry, found null")
        return None
    if not isinstance(g, dict):
        raise FloorPlanError(f"{label}: {feature_name(f, i)}: 'geometry': expected a GeoJSON geometry object "
                             f"({{\"type\": .., \"coordinates\": ..}}) or null, found a {type(g).__name__}")
    try:
        with warnings.catch_warnings():  # shapely warns on NaN coordinates; they are refused below
            warnings.simplefilter("ignore", RuntimeWarning)
            geom = shape(g)
            xy = shapely.get_coordinates(geom)
    except Exception as e:  # noqa: BLE001 - shapely raises several types for malformed coordinates
        raise FloorPlanError(f"{label}: {feature_name(f, i)}: invalid geometry: {type(e).__name__}: {e}") from None
    bad = ~np.isfinite(xy)
    if bad.any():
        k = int(np.flatnonzero(bad.any(axis=1))[0])
        raise FloorPlanError(
            f"{label}: {feature_name(f, i)}: expected finite coordinates, found {xy[k].tolist()} (vertex {k})"
        )
    big = np.abs(xy) > MAX_COORD
    if big.any():
        k = int(np.flatnonzero(big.any(axis=1))[0])
        raise FloorPlanError(f"{label}: {feature_name(f, i)}: expected coordinates within ±{MAX_COORD:g} (the plan's "
                             f"units), found {xy[k].tolist()} (vertex {k})")
    if geom.geom_type in ("Polygon", "MultiPolygon") and not geom.is_valid:
        why = explain_validity(geom)
        what = "self-intersecting polygon" if "Self-intersection" in why else "invalid polygon"
        raise FloorPlanError(f"{label}: {feature_name(f, i)}: {what}: {why}")
    return geom


def transform_all(geoms: list[BaseGeometry], fn: Any) -> list[BaseGeometry]:
    """Apply fn((N,2) -> (N,2)) to all coordinates of all geometries in one call."""
    if not geoms:
        return []
    return list(shapely.transform(np.asarray(geoms, dtype=object), fn))


@dataclass
class PlanParts:
    """What a reader collects, in map metres, before assembly."""

    areas: list[tuple[BaseGeometry, str, str, bool]] = field(default_factory=list)  # poly, kind, name, walled
    walls: list[BaseGeometry] = field(default_factory=list)  # lines
    solid: list[BaseGeometry] = field(default_factory=list)  # not walkable polygons (obstacles, thick walls)
    solid_rooms: list[Room] = field(default_factory=list)
    doors: list[tuple[BaseGeometry, str]] = field(default_factory=list)
    columns: list[Column] = field(default_factory=list)


def assemble_plan(parts: PlanParts, label: str, open_m: float = 0.0, **meta: Any) -> FloorPlan:
    """Assemble a plan from its parts: walkable area and walls.

    Walkable = union(areas) − union(solid) (then a morphological opening by
    ``open_m`` metres, which drops slivers narrower than 2·open_m); walls =
    walled area boundaries + wall lines, minus the door openings (FloorPlan
    adds the walkable boundary).
    """
    if not parts.areas:
        raise FloorPlanError(f"{label}: empty plan: expected walkable polygons, found none")
    lo = np.min([a[0].bounds[:2] for a in parts.areas], axis=0)
    hi = np.max([a[0].bounds[2:] for a in parts.areas], axis=0)
    if (hi - lo).max() > MAX_EXTENT_M:
        raise FloorPlanError(f"{label}: walkable area {hi[0] - lo[0]:,.0f} m × {hi[1] - lo[1]:,.0f} m: expected a "
                             f"plan at most {MAX_EXTENT_M / 1000:g} km across (are the units right?)")
    walk = shapely.unary_union([a[0] for a in parts.areas])
    if parts.solid:
        walk = walk.difference(shapely.unary_union(parts.solid))
    if open_m > 0:
        walk = walk.buffer(-open_m, join_style="mitre").buffer(open_m, join_style="mitre")
    inner = [a[0].boundary for a in parts.areas if a[3]] + parts.walls
    lines = shapely.unary_union(inner) if inner else shapely.MultiLineString()
    doors = []
    for g, name in parts.doors:
        coords = np.asarray(g.coords)
        doors.append(Door(name, tuple(coords[0]), tuple(coords[-1])))
    if parts.doors and not lines.is_empty:
        cut = shapely.unary_union([g.buffer(_DOOR_CUT_M, cap_style="flat") for g, _ in parts.doors])
        lines = lines.difference(cut)
    rooms = tuple(Room(n, k, p) for p, k, n, _ in parts.areas) + tuple(parts.solid_rooms)
    return FloorPlan.from_geometry(
        walk, walls=lines, source=label, doors=tuple(doors), rooms=rooms, columns=tuple(parts.columns), **meta
    )


def level_fields(levels: list[Level], want: str | None, label: str) -> tuple[str | None, dict[str, Any]]:
    """The chosen level's id and the FloorPlan level fields (pdr/floorplan/levels.py has the rules)."""
    chosen, warns = choose_level(levels, want, label)
    keys = level_keys(levels)
    return (chosen.id if chosen else None), {
        "level": keys.get(chosen.id) if chosen else None,
        "levels": tuple(keys[lv.id] for lv in levels if lv.walkable),
        "level_id": chosen.id if chosen else None,
        "level_info": tuple(levels),
        "warnings": tuple(warns),
    }
