"""Floor plans drawn in a projected CRS: the pdr schema's ``"crs"`` member and grid north.

A pdr GeoJSON plan with ``"crs": "EPSG:32652"`` (a projected CRS as an authority code, an OGC
URN, WKT or PROJJSON, checked by :func:`pdr.crs_text.check_crs_text` before pyproj sees it; or
the GeoJSON-2008 object ``{"type": "name", "properties": {"name": "urn:ogc:def:crs:EPSG::32652"}}``)
has its coordinates in that CRS, easting first and northing second whatever the CRS's official axis order (GeoJSON's x-then-y), in the CRS's axis
unit (metres, feet, US survey feet). Then:

- map metres = (CRS coordinates − the plan's south-west corner) × the unit's length in metres:
  the corner is the minimum easting and northing over every coordinate of the file (all
  levels, so that levels line up). Distances are grid metres (the CRS's scale factor k is
  within 0.1 % of 1 for UTM and national TM grids: millimetres across a building).
- the map's +y axis is grid north, so ``map_north_deg`` (the true azimuth of +y) is the
  meridian convergence at the centre of the plan's bounding box,
  :func:`pdr.crs_text.meridian_convergence_deg` (pyproj ``Proj.get_factors``): grid north
  lies that many degrees clockwise of true north, and map heading = true heading −
  convergence = grid heading.
- the origin (lat, lon) is the CRS's inverse at the map point (0, 0), so the magnetic model
  (declination) has a place; ``FloorPlan.xy_to_lonlat`` / ``lonlat_to_xy`` go through pyproj.

A geographic CRS (degrees), a geocentric one, axes that are not easting/northing, a CRS pyproj
cannot parse, ``units`` or ``map_north_deg`` (> 0.01°) or ``origin`` (> 1 m) members that
contradict the CRS: :class:`pdr.errors.FloorPlanError` naming the file and what was found.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from pdr.crs_text import check_crs_text
from pdr.crs_text import show_crs as _show
from pdr.errors import ConfigError, FloorPlanError
from pdr.floorplan.frame import MapFrame

__all__ = ["crs_name", "crs_frame", "describe_crs", "NORTH_TOLERANCE_DEG", "ORIGIN_TOLERANCE_M"]

#: How far a plan's own ``map_north_deg`` may differ from its CRS's convergence, degrees.
NORTH_TOLERANCE_DEG = 0.01
#: How far a plan's own ``origin`` may lie from the CRS's (0, 0), metres.
ORIGIN_TOLERANCE_M = 1.0


def crs_name(value: Any, label: str) -> str:
    """The CRS string of a ``"crs"`` member (a string, or a GeoJSON-2008 named-CRS object).

    Raises
    ------
    FloorPlanError
        Neither a non-empty string nor ``{"type": "name", "properties": {"name": str}}``.
    """
    if isinstance(value, dict) and isinstance(value.get("properties"), dict):
        value = value["properties"].get("name")
    if not isinstance(value, str) or not value.strip():
        raise FloorPlanError(f"{label}: 'crs': expected a projected CRS such as \"EPSG:32652\", found {value!r}")
    return check_crs_text(value, f"{label}: 'crs'", FloorPlanError)  # PROJ strings and paths refused unparsed


def _parse(name: str, label: str) -> tuple[Any, float, str]:
    """(pyproj CRS, axis unit in metres, unit name) of a projected CRS with easting/northing axes."""
    import pyproj

    name = crs_name(name, label)  # never hand PROJ a PROJ string or a path

    try:
        crs = pyproj.CRS.from_user_input(name)
    except pyproj.exceptions.CRSError as e:
        raise FloorPlanError(f"{label}: 'crs' {_show(name)}: expected a projected CRS pyproj knows (e.g. \"EPSG:32652\"), "
                             f"found an error: {' '.join(str(e).split())[:300]}") from None
    if crs.is_bound:
        raise FloorPlanError(f"{label}: 'crs' {_show(name)}: expected a projected CRS, found a bound CRS "
                             f"(a transformation to another datum, which may name grid files)")
    axes = crs.axis_info[:2]
    unit = axes[0].unit_name if axes else "no axes"
    if not crs.is_projected:
        raise FloorPlanError(f"{label}: 'crs' {_show(name)}: expected a projected CRS (coordinates in metres or feet), "
                             f"found {crs.type_name} {crs.name!r} in {unit}")
    dirs = sorted(a.direction.lower() for a in axes)
    if dirs != ["east", "north"] or axes[0].unit_name != axes[1].unit_name or not axes[0].unit_conversion_factor:
        found = ", ".join(f"{a.direction} in {a.unit_name}" for a in axes)
        raise FloorPlanError(f"{label}: 'crs' {_show(name)} ({crs.name}): expected easting and northing axes in one "
                             f"length unit, found {found}")
    return crs, float(axes[0].unit_conversion_factor), unit


def describe_crs(name: str) -> dict[str, Any]:
    """Name and axis unit of a projected CRS, for reports: ``{"crs", "name", "unit", "unit_m"}``."""
    crs, unit_m, unit = _parse(name, "crs")
    return {"crs": name, "name": crs.name, "unit": unit, "unit_m": unit_m}


def crs_frame(meta: dict, geoms: Sequence[BaseGeometry | None], label: str,
              units_to_m: dict[str, float]) -> tuple[MapFrame, Callable[[np.ndarray], np.ndarray]]:
    """The map frame of a plan in a projected CRS and the (N, 2) CRS -> map metres function.

    Parameters
    ----------
    meta : dict
        The plan's top-level members (``crs``; optional ``units``, ``map_north_deg``, ``origin``,
        which must agree with the CRS).
    geoms : sequence of shapely geometries (None skipped)
        Every feature of the file, CRS coordinates (its bounding box gives the corner and centre).
    label : str
        The file, for messages.
    units_to_m : dict
        The schema's ``units`` names and their lengths in metres (NaN: degrees).

    Returns
    -------
    frame : MapFrame
        ``kind="crs"``: origin = the CRS's inverse at the south-west corner, ``map_north_deg`` =
        the meridian convergence at the plan's centre, degrees.
    to_map : callable
        (N, 2) CRS coordinates -> (N, 2) map metres.

    Raises
    ------
    FloorPlanError
        See the module docstring.
    """
    from pdr.crs_text import meridian_convergence_deg
    from pdr.frames import angle_diff_deg

    name = crs_name(meta["crs"], label)
    crs, unit_m, unit = _parse(name, label)
    units = meta.get("units")
    if units is not None:
        want = units_to_m.get(units.lower(), np.nan) if isinstance(units, str) else np.nan
        if not np.isfinite(want) or abs(want - unit_m) > 1e-5 * unit_m:
            raise FloorPlanError(f"{label}: 'units' {units!r} contradicts 'crs' {_show(name)}, whose axes are in {unit} "
                                 f"({unit_m:g} m); drop 'units' or make it agree")
    xy = np.concatenate([shapely.get_coordinates(g) for g in geoms if g is not None] + [np.zeros((0, 2))])
    if len(xy) == 0:
        raise FloorPlanError(f"{label}: empty plan: expected walkable polygons, found no coordinates")
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    frame = MapFrame("crs", 0.0, 0.0, crs=name, crs_x0=float(lo[0]), crs_y0=float(lo[1]), unit_m=unit_m)
    (lon0, lon_c), (lat0, lat_c) = frame.xy_to_lonlat([0.0, (hi[0] - lo[0]) * unit_m / 2], [0.0, (hi[1] - lo[1]) * unit_m / 2])
    if not np.all(np.isfinite([lon0, lon_c, lat0, lat_c])):
        raise FloorPlanError(f"{label}: 'crs' {_show(name)} ({crs.name}): the coordinates ({lo[0]:.3f}, {lo[1]:.3f}) .. "
                             f"({hi[0]:.3f}, {hi[1]:.3f}) {unit} have no longitude/latitude in that CRS")
    try:
        conv = float(meridian_convergence_deg(float(lat_c), float(lon_c), name))
    except ConfigError as e:
        raise FloorPlanError(f"{label}: 'crs' {_show(name)}: {e}") from None
    north = meta.get("map_north_deg")
    if north is not None:
        if not isinstance(north, (int, float)) or isinstance(north, bool) or not np.isfinite(north):
            raise FloorPlanError(f"{label}: 'map_north_deg': expected a number of degrees, found {north!r}")
        if abs(float(angle_diff_deg(north, conv))) > NORTH_TOLERANCE_DEG:
            raise FloorPlanError(f"{label}: 'map_north_deg' {north:g} contradicts 'crs' {_show(name)}, whose meridian "
                                 f"convergence at the plan's centre is {conv:.4f} deg (the map's +y axis is grid "
                                 f"north); drop 'map_north_deg' or make it agree within {NORTH_TOLERANCE_DEG} deg")
    frame = MapFrame("crs", float(lat0), float(lon0), conv, crs=name, crs_x0=frame.crs_x0, crs_y0=frame.crs_y0,
                     unit_m=unit_m)
    origin = meta.get("origin")
    if origin is not None:
        try:
            x, y = frame.lonlat_to_xy(float(origin["lon_deg"]), float(origin["lat_deg"]))
        except (TypeError, KeyError, ValueError):
            raise FloorPlanError(f"{label}: 'origin': expected {{\"lat_deg\": .., \"lon_deg\": ..}}, found {origin!r}") from None
        d = float(np.hypot(x, y))
        if not d <= ORIGIN_TOLERANCE_M:
            raise FloorPlanError(f"{label}: 'origin' {origin!r} contradicts 'crs' {_show(name)}: the CRS puts the map's "
                                 f"(0, 0) (the plan's south-west corner) at {lat0:.7f}, {lon0:.7f}, {d:.1f} m away; "
                                 f"drop 'origin' or make it agree")
    shift = np.array([frame.crs_x0, frame.crs_y0])
    return frame, lambda c: (c - shift) * unit_m
