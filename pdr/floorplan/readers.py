"""Readers of floor-plan files: Microsoft Indoor Location, IMDF, and pdr's own GeoJSON schema.

Every reader checks its input where it enters: a file that is not JSON names the
line and column of the syntax error; an invalid polygon names the feature and
shapely's ``explain_validity`` (e.g. ``Self-intersection[12.5 3]``, in the
file's own coordinates); an empty plan or an unknown ``units`` value is refused.
All of them raise :class:`pdr.errors.FloorPlanError`.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import shapely

from pdr.errors import FloorPlanError
from pdr.floorplan.frame import MapFrame
from pdr.floorplan.geojson_parts import (
    PlanParts,
    assemble_plan,
    feature_geometry,
    feature_list,
    feature_props,
    transform_all,
)
from pdr.floorplan.imdf import IMDF_NOT_WALKABLE, imdf_features, read_imdf
from pdr.floorplan.levels import Level
from pdr.floorplan.model import FloorPlan, Room
from pdr.floorplan.pdr_schema import CONNECTOR_KINDS, UNITS_TO_M, WALKABLE_KINDS, read_pdr_schema
from pdr.floorplan.untrusted import MAX_FILE_BYTES
from pdr.floorplan.untrusted import parse_json as _json
from pdr.floorplan.untrusted import read_regular as _read_regular

__all__ = ["load_floorplan", "floorplan_from_bytes", "find_microsoft_map", "UNITS_TO_M", "WALKABLE_KINDS", "CONNECTOR_KINDS", "IMDF_NOT_WALKABLE"]


def _is_microsoft(feats: list[dict]) -> bool:
    if any(feature_props(f).get("type") == "floor" for f in feats):
        return True
    kinds = [((f.get("geometry") or {}).get("type")) for f in feats]
    return kinds.count("MultiPolygon") == 1 and not any("kind" in feature_props(f) for f in feats)


def _read_microsoft(feats: list[dict], label: str, path: Path, level: str | None = None) -> FloorPlan:
    floors, shops, shop_names = [], [], []
    for i, f in enumerate(feats):
        g = feature_geometry(f, i, label, required=True)
        if g.geom_type not in ("Polygon", "MultiPolygon"):
            continue
        is_floor = feature_props(f).get("type") == "floor" or (
            g.geom_type == "MultiPolygon" and not any(feature_props(x).get("type") == "floor" for x in feats))
        (floors if is_floor else shops).append((g, feature_props(f)))
        if not is_floor:
            shop_names.append(str(feature_props(f).get("name") or f"shop {i}"))
    if not floors:
        raise FloorPlanError(f"{label}: empty plan: expected the 'floor' MultiPolygon of a Microsoft geojson_map.json, found none")
    floor = shapely.unary_union([g for g, _ in floors])
    lon0, lat0, lon1, lat1 = floor.bounds
    frame = MapFrame("equirect", lat0_deg=lat0, lon0_deg=lon0, lat_c_deg=(lat0 + lat1) / 2.0)
    tr = transform_all([floor] + [g for g, _ in shops], lambda c: np.column_stack(frame.lonlat_to_xy(c[:, 0], c[:, 1])))
    parts = PlanParts(areas=[(tr[0], "floor", "floor", False)], solid=tr[1:],
                   solid_rooms=[Room(n, "shop", g, walkable=False) for n, g in zip(shop_names, tr[1:], strict=True)])
    fname = str(floors[0][1].get("name") or path.parent.name)
    if level is not None and level not in (fname, f"{floors[0][1].get('floor_num', '')}"):
        raise FloorPlanError(f"{label}: no level {level!r}; the plan has levels [{fname!r}]")
    site = path.parent.parent.name if path.parent.parent.name else ""
    # the shops do not tile exactly: an opening by 0.1 m drops the slivers between them (17 m² on site1/F1)
    return assemble_plan(parts, label, open_m=0.1, name=f"{site}/{fname}" if site else fname, source_format="microsoft",
                     map_north_deg=0.0, origin_lat_deg=lat0, origin_lon_deg=lon0, level=fname,
                     levels=(fname,), frame=frame, level_id=fname, level_info=(Level(fname, None, fname),))


def find_microsoft_map(trace_path: str | Path) -> Path | None:
    """The floor's ``geojson_map.json`` beside a Microsoft Indoor Location trace, or None.

    ``.../site1/F1/path_data_files/x.txt`` -> ``.../site1/F1/geojson_map.json`` (a trace lying
    directly in the floor's folder is found too).
    """
    p = Path(trace_path)
    for cand in (p.parent.parent / "geojson_map.json", p.parent / "geojson_map.json"):
        if cand.is_file():
            return cand
    return None


def load_floorplan(path: str | Path, level: str | None = None) -> FloorPlan:
    """Read a floor plan: Microsoft ``geojson_map.json``, IMDF (folder, zip or one file), or pdr GeoJSON.

    Parameters
    ----------
    path : str or Path
        A GeoJSON file, an IMDF folder of feature files (``level.geojson``, ``unit.geojson``,
        ``opening.geojson``, ...) or a zip of them.
    level : str, optional
        Which level to load: its id, else a name, short name or ordinal (``"0"``, ``"-1"``).
        When a name or ordinal names several levels, the one with walkable area is loaded if
        exactly one has it; otherwise it is refused, the candidates listed. Default: the
        walkable level of ordinal 0, else the lowest walkable one. A level with nothing
        walkable is skipped, with a warning in ``FloorPlan.warnings`` (pdr/floorplan/levels.py).

    Returns
    -------
    FloorPlan
        In map metres. Microsoft maps use the equirectangular rule of their waypoints (origin =
        south-west corner of the floor outline, ``map_north_deg`` = 0); IMDF and lon/lat plans a
        local tangent plane at their centre (``map_north_deg`` = 0); pdr metres plans keep their
        coordinates, ``map_north_deg`` and ``origin``; pdr plans in a projected CRS (``"crs"``)
        are metres from their south-west corner with +y = grid north (``map_north_deg`` = the
        meridian convergence; pdr/floorplan/crs.py).

    Raises
    ------
    FloorPlanError
        Not valid GeoJSON (with line and column), invalid or self-intersecting polygons (which
        feature, where), an empty plan (no level with anything walkable), unknown units, an
        unknown or ambiguous level; an IMDF zip over the archive limits of :mod:`pdr.archive`
        (the message names the member, the limit and the environment variable that raises it),
        refused before it is inflated.
    """
    p = Path(path)
    label = str(p)
    if not p.exists():
        raise FloorPlanError(f"{label}: no such floor-plan file or folder")
    if not p.is_dir():
        _read_regular(p, label, limit=0)  # a device or FIFO is refused before anything reads it
    if p.is_dir() or zipfile.is_zipfile(p):
        return read_imdf(imdf_features(p, label), label, p.name.split(".")[0], level)
    return floorplan_from_bytes(_read_regular(p, label), label, p, level)


def floorplan_from_bytes(data: bytes | str, label: str, path: str | Path, level: str | None = None) -> FloorPlan:
    """A GeoJSON floor plan (pdr schema, Microsoft or one-file IMDF) from its bytes, as :func:`load_floorplan` reads it.

    ``label`` names it in messages; ``path`` is the file it was (its name and folders name the plan,
    as they do for a file read); nothing is opened.
    """
    if len(data) > MAX_FILE_BYTES:
        raise FloorPlanError(f"{label}: expected a floor plan of at most {MAX_FILE_BYTES} bytes, found {len(data)}")
    p = Path(path)
    doc = _json(data, label)
    feats = feature_list(doc, label)
    if any("feature_type" in f for f in feats):
        return read_imdf(feats, label, p.stem, level)
    if "units" in doc or isinstance(doc.get("properties"), dict) and "units" in doc["properties"] \
            or any("kind" in feature_props(f) for f in feats):
        return read_pdr_schema(doc, feats, label, p, level)
    if _is_microsoft(feats):
        return _read_microsoft(feats, label, p, level)
    raise FloorPlanError(
        f"{label}: not a floor plan pdr reads: expected features with a 'kind' property (pdr schema), a "
        f"Microsoft geojson_map.json (a 'floor' MultiPolygon) or IMDF features ('feature_type'); found "
        f"{len(feats)} features without them")
