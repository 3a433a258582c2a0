"""The reader of IMDF floor plans (a folder, a zip or one file of features): units, openings, levels."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import shapely

from pdr.archive import ZIP_ERRORS, SafeZip, ZipLimits
from pdr.errors import FloorPlanError, PdrInputError
from pdr.floorplan.frame import MapFrame
from pdr.floorplan.geojson_parts import (
    PlanParts,
    assemble_plan,
    feature_geometry,
    feature_list,
    feature_props,
    is_number,
    label_text,
    level_fields,
    transform_all,
)
from pdr.floorplan.levels import Level, sort_levels
from pdr.floorplan.model import Column, FloorPlan, Room
from pdr.floorplan.untrusted import (
    MAX_ORDINAL,
    check_file_size,
    folder_files,
)
from pdr.floorplan.untrusted import parse_json as _json
from pdr.floorplan.untrusted import read_regular as _read_regular

__all__ = ["IMDF_NOT_WALKABLE", "imdf_features", "read_imdf"]


#: IMDF unit categories that are not floor a person can stand on.
IMDF_NOT_WALKABLE = frozenset(
    {"column", "structure", "shaft", "opentobelow", "vegetation", "brick", "concrete", "drywall",
     "glass", "wood", "nonpublic.structure"})
#: IMDF unit categories whose shared boundaries are open floor (no wall without an opening).
_IMDF_OPEN = frozenset({"walkway", "walkway.island", "lobby", "unenclosedarea", "footbridge", "ramp",
                        "platform", "fieldofplay"})


def imdf_features(path: Path, label: str) -> list[dict]:
    """All features of an IMDF folder or zip (feature_type from the member or its file name).

    A zip is read under the archive limits of :mod:`pdr.archive` (its ``.geojson`` members
    checked before any is inflated), one member at a time.
    """
    feats: list[dict] = []

    def add(name: str, data: bytes | bytearray) -> None:
        for f in feature_list(_json(data, f"{label}/{name}"), f"{label}/{name}"):
            f.setdefault("feature_type", name[: -len(".geojson")])
            f["_file"] = name
            feats.append(f)

    def need(names: set[str]) -> None:
        if not names:
            raise FloorPlanError(f"{label}: expected a floor plan (a GeoJSON file, an IMDF folder or zip, a Microsoft "
                                 "geojson_map.json), found a folder with no .geojson file")
        if not {"unit.geojson", "level.geojson"} <= names:
            raise FloorPlanError(f"{label}: not an IMDF archive: expected level.geojson and unit.geojson, found {sorted(names)}")

    if path.is_dir():
        files = folder_files(path, label)
        need({q.name for q in files})
        budget = [ZipLimits.from_env().max_inflated_bytes]
        for q in files:
            add(q.name, _read_regular(q, label, path, budget))
        return feats
    try:
        z = SafeZip(path, FloorPlanError)
    except PdrInputError:  # over a limit, a bad PDR_MAX_* variable (ValueErrors, like some zipfile errors)
        raise
    except ZIP_ERRORS:
        raise FloorPlanError(f"{label}: expected an IMDF zip archive of .geojson feature files, found no zip") from None
    with z:
        members = [n for n in sorted(z.names()) if n.endswith(".geojson")]
        need({Path(n).name for n in members})
        z.check(members)
        for n in members:
            check_file_size(z.getinfo(n).file_size, f"{label}: member {n!r}")
            add(Path(n).name, z.read(n))
    return feats


def read_imdf(feats: list[dict], label: str, name: str, level: str | None) -> FloorPlan:
    """The plan of one level of IMDF features (units, openings, fixtures; the chosen ``level``)."""
    by: dict[str, list[tuple[int, dict]]] = {}
    for i, f in enumerate(feats):
        by.setdefault(str(f.get("feature_type")), []).append((i, f))

    def where(f: dict) -> str:
        return f"{label}/{f.get('_file', '')}".rstrip("/")

    # every unit's geometry once: for the venue's extent and which levels have walkable units
    unit_geom = {i: feature_geometry(f, i, where(f)) for i, f in by.get("unit", [])}
    walk_on = {str(feature_props(f).get("level_id")) for i, f in by.get("unit", [])
               if (g := unit_geom[i]) is not None and g.geom_type in ("Polygon", "MultiPolygon") and g.area > 0
               and str(feature_props(f).get("category") or "unspecified") not in IMDF_NOT_WALKABLE}
    levels = []
    for _i, f in by.get("level", []):
        p = feature_props(f)
        o = p.get("ordinal")
        if o is not None and (not is_number(o) or abs(o) > MAX_ORDINAL):
            raise FloorPlanError(f"{label}: {f.get('_file', 'level.geojson')}: level {str(f.get('id'))[:40]!r}: "
                                 f"'ordinal': expected a number within ±{MAX_ORDINAL:g}, found {str(o)[:40]}")
        levels.append(Level(str(f.get("id")), float(o) if is_number(o) else None, label_text(p.get("name")) or "",
                            label_text(p.get("short_name")) or "", walkable=str(f.get("id")) in walk_on))
    levels = sort_levels(levels)
    chosen, level_meta = level_fields(levels, level, label)
    wanted = ("unit", "opening", "fixture", "kiosk")
    items = [(t, i, f) for t in wanted for i, f in by.get(t, [])
             if chosen is None or str(feature_props(f).get("level_id")) == chosen]
    geoms = [unit_geom[i] if t == "unit" and unit_geom[i] is not None else feature_geometry(f, i, where(f), required=True)
             for t, i, f in items]
    allg = [g for g in geoms if g is not None]
    if not allg:
        raise FloorPlanError(f"{label}: empty plan: expected unit features on level {chosen!r}, found none")
    x0, y0, x1, y1 = shapely.GeometryCollection(allg).bounds
    # the tangent plane is centred on the whole venue (every level) so that levels line up
    venue = [g for g in unit_geom.values() if g is not None]
    venue += [g for i, f in by.get("level", []) if (g := feature_geometry(f, i, where(f))) is not None]
    vx0, vy0, vx1, vy1 = shapely.GeometryCollection(venue).bounds if venue else (x0, y0, x1, y1)
    if max(abs(vx0), abs(vx1)) > 180 or max(abs(vy0), abs(vy1)) > 90:
        raise FloorPlanError(f"{label}: IMDF coordinates must be WGS84 lon/lat degrees, found a bounding box "
                             f"({vx0:g}, {vy0:g}, {vx1:g}, {vy1:g})")
    frame = MapFrame("aeqd", (vy0 + vy1) / 2.0, (vx0 + vx1) / 2.0, 0.0)
    tr = transform_all(allg, lambda c: np.column_stack(frame.lonlat_to_xy(c[:, 0], c[:, 1])))
    it = iter(tr)
    parts = PlanParts()
    for (t, i, f), g0 in zip(items, geoms, strict=True):
        if g0 is None:
            continue
        g, p = next(it), feature_props(f)
        nm = label_text(p.get("name")) or str(f.get("id") or f"{t} {i}")
        cat = str(p.get("category") or "unspecified")
        if t == "opening":
            if g.geom_type == "LineString":
                parts.doors.append((g, nm))
        elif t == "unit" and g.geom_type in ("Polygon", "MultiPolygon"):
            if cat in IMDF_NOT_WALKABLE:
                parts.solid.append(g)
                parts.solid_rooms.append(Room(nm, cat, g, walkable=False))
                if cat == "column":
                    c = g.centroid
                    parts.columns.append(Column(nm, float(c.x), float(c.y), float(math.sqrt(g.area / math.pi)),
                                                bool(p.get("steel", False))))
            else:
                parts.areas.append((g, cat, nm, cat not in _IMDF_OPEN))
        elif t in ("fixture", "kiosk") and g.geom_type in ("Polygon", "MultiPolygon"):
            parts.solid.append(g)
            parts.solid_rooms.append(Room(nm, f"{t}:{cat}", g, walkable=False))
    venue_name = next((label_text(feature_props(f).get("name")) for _, f in by.get("venue", [])), None) or name
    return assemble_plan(parts, label, name=venue_name, source_format="imdf", map_north_deg=0.0,
                     origin_lat_deg=frame.lat0_deg, origin_lon_deg=frame.lon0_deg, frame=frame, **level_meta)
