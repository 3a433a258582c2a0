"""The reader of pdr's own GeoJSON floor-plan schema (metres, lon/lat or a projected CRS): kinds, units, levels."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import shapely

from pdr.errors import FloorPlanError
from pdr.floorplan.crs import crs_frame
from pdr.floorplan.frame import MapFrame
from pdr.floorplan.geojson_parts import (
    PlanParts,
    assemble_plan,
    feature_geometry,
    feature_name,
    feature_props,
    is_number,
    label_text,
    level_fields,
    transform_all,
)
from pdr.floorplan.levels import Level, sort_levels
from pdr.floorplan.model import Column, FloorPlan, Room
from pdr.floorplan.untrusted import (
    MAX_NORTH_DEG,
    MAX_ORDINAL,
    MAX_SIZE_M,
)

__all__ = ["CONNECTOR_KINDS", "UNITS_TO_M", "WALKABLE_KINDS", "read_pdr_schema"]


#: Accepted values of the pdr schema's ``units`` member and their length in metres
#: (``deg``: the coordinates are WGS84 lon/lat, put on a local tangent plane).
UNITS_TO_M: dict[str, float] = {
    "m": 1.0, "metre": 1.0, "metres": 1.0, "meter": 1.0, "meters": 1.0,
    "cm": 0.01, "mm": 0.001, "ft": 0.3048, "deg": math.nan, "degrees": math.nan,
}
#: pdr schema kinds of vertical connectors (walkable, walled like a room; pdr/floorplan/venue.py joins levels
#: through them).
CONNECTOR_KINDS = ("stairs", "elevator", "escalator", "connector")
#: pdr schema kinds of walkable polygons; all but ``space`` have walls on their boundary.
WALKABLE_KINDS = ("room", "corridor", "hall", "space") + CONNECTOR_KINDS
_KINDS = WALKABLE_KINDS + ("wall", "door", "obstacle", "column")


def read_pdr_schema(doc: dict, feats: list[dict], label: str, path: Path, level: str | None) -> FloorPlan:
    """The plan of a pdr-schema document (``units``, ``map_north_deg``, ``origin`` or ``crs``; the chosen ``level``)."""
    meta = dict(doc.get("properties") or {}) if isinstance(doc.get("properties"), dict) else {}
    meta.update({k: v for k, v in doc.items() if k not in ("type", "features", "properties")})
    geoms = [feature_geometry(f, i, label, required=True) for i, f in enumerate(feats)]
    # "crs": coordinates in a projected CRS, +y = grid north (pdr/floorplan/crs.py checks units/north/origin)
    crs = crs_frame(meta, geoms, label, UNITS_TO_M) if meta.get("crs") is not None else None
    units = "m" if crs else meta.get("units")
    if units is None:
        xy = np.concatenate([shapely.get_coordinates(g) for g in geoms if g is not None] or [np.zeros((0, 2))])
        if len(xy) and (np.abs(xy[:, 0]).max() > 180 or np.abs(xy[:, 1]).max() > 90):
            raise FloorPlanError(f"{label}: unknown units: expected a top-level 'units' member (e.g. \"m\"), "
                                 f"found none and coordinates that are not lon/lat degrees")
        units = "deg"
    if not isinstance(units, str) or units.lower() not in UNITS_TO_M:
        raise FloorPlanError(f"{label}: unknown units {units!r}: expected one of {sorted(set(UNITS_TO_M))}")
    scale = UNITS_TO_M[units.lower()]
    north = crs[0].map_north_deg if crs else meta.get("map_north_deg", 0.0)
    if not is_number(north) or abs(north) > MAX_NORTH_DEG:
        raise FloorPlanError(f"{label}: 'map_north_deg': expected a number of degrees, found {north!r} "
                             f"(at most ±{MAX_NORTH_DEG:g})")
    origin = None if crs else meta.get("origin")
    lat0 = lon0 = None
    if origin is not None:
        try:
            lat0, lon0 = float(origin["lat_deg"]), float(origin["lon_deg"])
        except (TypeError, KeyError, ValueError, OverflowError):
            raise FloorPlanError(f"{label}: 'origin': expected {{\"lat_deg\": .., \"lon_deg\": ..}}, found {origin!r}") from None
        if not (-90 <= lat0 <= 90 and -180 <= lon0 <= 180):
            raise FloorPlanError(f"{label}: 'origin': latitude/longitude out of range: {origin!r}")
    # levels: top-level list, else the feature properties' "level" values in order of appearance
    lv_meta = meta.get("levels") or []
    levels: list[Level] = []
    if not isinstance(lv_meta, list):
        raise FloorPlanError(f"{label}: 'levels': expected a list of level ids or {{\"id\", \"name\", \"ordinal\"}} objects, "
                             f"found {lv_meta!r}")
    for j, lv in enumerate(lv_meta):
        if isinstance(lv, dict):
            o = lv.get("ordinal", j)
            if "id" not in lv or not is_number(o) or abs(o) > MAX_ORDINAL:
                raise FloorPlanError(f"{label}: 'levels'[{j}]: expected {{\"id\": .., \"ordinal\": <number within "
                                     f"±{MAX_ORDINAL:g}>}}, found {str(lv)[:80]}")
            levels.append(Level(str(lv["id"]), float(o), label_text(lv.get("name")) or ""))
        else:
            levels.append(Level(str(lv), float(j)))
    seen = {lv.id for lv in levels}
    for f in feats:
        lv = feature_props(f).get("level")
        if lv is not None and str(lv) not in seen:
            seen.add(str(lv))
            levels.append(Level(str(lv), float(len(levels))))
    # a level is walkable when a walkable feature lies on it (a feature without "level" lies on every level)
    walk = [feature_props(f).get("kind") in WALKABLE_KINDS and geoms[i].geom_type in ("Polygon", "MultiPolygon")
            and geoms[i].area > 0 for i, f in enumerate(feats)]
    on_all = any(w and "level" not in feature_props(f) for w, f in zip(walk, feats, strict=True))
    on = {str(feature_props(f)["level"]) for w, f in zip(walk, feats, strict=True) if w and "level" in feature_props(f)}
    levels = sort_levels([replace(lv, walkable=on_all or lv.id in on) for lv in levels])
    chosen, level_meta = level_fields(levels, level, label)
    # coordinates -> map metres
    if crs is not None:
        frame, fn = crs
        lat0, lon0 = frame.lat0_deg, frame.lon0_deg
    elif math.isnan(scale):
        allc = np.concatenate([shapely.get_coordinates(g) for g in geoms if g is not None] + [np.zeros((0, 2))])
        if len(allc) == 0:
            raise FloorPlanError(f"{label}: empty plan: expected walkable polygons, found no coordinates")
        if np.abs(allc[:, 0]).max() > 180 or np.abs(allc[:, 1]).max() > 90:
            raise FloorPlanError(f"{label}: units 'deg': expected lon/lat degrees (|lon| <= 180, |lat| <= 90), found "
                                 f"coordinates up to ({np.abs(allc[:, 0]).max():g}, {np.abs(allc[:, 1]).max():g})")
        lon_c = float((allc[:, 0].min() + allc[:, 0].max()) / 2)
        lat_c = float((allc[:, 1].min() + allc[:, 1].max()) / 2)
        frame: MapFrame | None = MapFrame("aeqd", lat_c, lon_c, float(north))
        lat0, lon0 = lat_c, lon_c
        fn = lambda c: np.column_stack(frame.lonlat_to_xy(c[:, 0], c[:, 1]))  # noqa: E731
    else:
        _refuse_degrees_as_metres(geoms, units, scale, label)
        frame = MapFrame("aeqd", lat0, lon0, float(north)) if lat0 is not None else None
        fn = lambda c: c * scale  # noqa: E731
    keep = [i for i, g in enumerate(geoms) if g is not None and (chosen is None or str(feature_props(feats[i]).get("level", chosen)) == chosen)]
    tr = dict(zip(keep, transform_all([geoms[i] for i in keep], fn), strict=True))
    parts = PlanParts()
    for i in keep:
        f, g, p = feats[i], tr[i], feature_props(feats[i])
        kind, name = p.get("kind"), str(p.get("name") or f.get("id") or f"{p.get('kind')} {i}")
        if kind not in _KINDS:
            raise FloorPlanError(f"{label}: {feature_name(f, i)}: unknown kind {kind!r}: expected one of {list(_KINDS)}")
        gt = g.geom_type
        if kind in WALKABLE_KINDS:
            if gt not in ("Polygon", "MultiPolygon"):
                raise FloorPlanError(f"{label}: {feature_name(f, i)}: a {kind} must be a Polygon, found {gt}")
            parts.areas.append((g, kind, name, kind != "space"))
        elif kind == "door":
            if gt != "LineString":
                raise FloorPlanError(f"{label}: {feature_name(f, i)}: a door must be a LineString along its wall, found {gt}")
            parts.doors.append((g, name))
        elif kind == "wall":
            thick = p.get("thickness_m", 0.0) or 0.0
            if not is_number(thick) or not 0 <= thick <= MAX_SIZE_M:
                raise FloorPlanError(f"{label}: {feature_name(f, i)}: 'thickness_m': expected metres from 0 to "
                                     f"{MAX_SIZE_M:g}, found {thick!r}")
            if gt in ("Polygon", "MultiPolygon"):
                parts.solid.append(g)
            elif thick > 0:
                parts.solid.append(g.buffer(thick / 2.0, cap_style="flat", join_style="mitre"))
            elif gt in ("LineString", "MultiLineString"):
                parts.walls.append(g)
            else:
                raise FloorPlanError(f"{label}: {feature_name(f, i)}: a wall must be a (Multi)LineString or Polygon, found {gt}")
        else:  # obstacle, column
            if gt == "Point":
                r = p.get("radius_m")
                if not is_number(r) or not 0 < r <= MAX_SIZE_M:
                    raise FloorPlanError(f"{label}: {feature_name(f, i)}: a Point {kind} needs 'radius_m' > 0, found {r!r} "
                                         f"(metres, at most {MAX_SIZE_M:g})")
                c, rad = g, float(r)  # radius_m and thickness_m are metres whatever the units
                g = g.buffer(rad, quad_segs=4)
            elif gt in ("Polygon", "MultiPolygon"):
                c, rad = g.centroid, math.sqrt(g.area / math.pi)
            else:
                raise FloorPlanError(f"{label}: {feature_name(f, i)}: a {kind} must be a Point or Polygon, found {gt}")
            parts.solid.append(g)
            parts.solid_rooms.append(Room(name, kind, g, walkable=False))
            if kind == "column":
                parts.columns.append(Column(name, float(c.x), float(c.y), float(rad), bool(p.get("steel", False))))
    return assemble_plan(parts, label, name=str(meta.get("name") or path.stem), source_format="geojson",
                     map_north_deg=float(north), origin_lat_deg=lat0, origin_lon_deg=lon0, frame=frame, **level_meta)


def _refuse_degrees_as_metres(geoms, units: str, scale: float, label: str) -> None:  # noqa: ANN001
    """A plan in lon/lat degrees that says it is in metres (or feet): refused, with the numbers.

    Sure of it: every coordinate within ±180 / ±90 and the whole plan under half a metre across in
    its stated unit (no walkable plan is that small; a building in degrees spans ~0.001).
    """
    allc = np.concatenate([shapely.get_coordinates(g) for g in geoms if g is not None] + [np.zeros((0, 2))])
    if len(allc) < 2:
        return
    lo, hi = allc.min(axis=0), allc.max(axis=0)
    span = float(np.max(hi - lo)) * scale
    if span < 0.5 and np.abs(allc[:, 0]).max() <= 180 and np.abs(allc[:, 1]).max() <= 90:
        raise FloorPlanError(
            f"{label}: units {units!r}: expected a plan in {units}, found coordinates that look like longitude/latitude "
            f"degrees (x {lo[0]:.6f}..{hi[0]:.6f}, y {lo[1]:.6f}..{hi[1]:.6f}: {span:.4f} m across); give "
            f"\"units\": \"deg\" (or the plan's \"crs\")")
