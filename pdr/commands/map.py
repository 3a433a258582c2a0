"""``pdr map MAP``: what a floor plan holds — a check before use.

Levels, walkable area (m²), wall length (m), doors, rooms, columns, the north angle, the projected
CRS and its meridian convergence for a plan drawn in one (``"crs"``: +y = grid north) and, where
the plan is georeferenced, its place and today's magnetic declination there. An IMDF folder
(or zip) of feature files is one MAP; every level is reported.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from pdr.commands._common import dumps_json, printable, say

HELP = "what a floor plan holds (levels, walkable area, walls, doors, north angle, place)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``pdr map``."""
    parser.add_argument("map", metavar="MAP", help="GeoJSON file (pdr schema or Microsoft geojson_map.json), "
                        "or an IMDF folder / zip")
    parser.add_argument("--level", help="report only this level (id, name or ordinal)")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    parser.add_argument("--plot", metavar="FIG", help="draw the plan (one panel per level) to FIG (.png/.svg/.pdf)")


def _declination(lat: float, lon: float) -> dict[str, Any] | None:
    import datetime as dt

    from pdr.errors import PdrInputError
    from pdr.geomag import earth_field

    today = dt.datetime.now(dt.timezone.utc).date()
    try:
        f = earth_field(lat, lon, today)
    except PdrInputError:
        return None
    return {"declination_deg": round(float(f.declination_deg), 3), "date": today.isoformat(), "model": f.model}


def run(args: argparse.Namespace) -> int:
    """Load the plan (every level), print its summary, optionally draw it."""
    from pdr.floorplan import load_floorplan

    if args.plot:
        from pdr.view.plots import check_figure_path

        check_figure_path(args.plot, "--plot")
        from pdr.commands._common import check_outputs

        check_outputs([("--plot", args.plot)], [args.map])
    first = load_floorplan(args.map, level=args.level)
    for w in first.warnings:  # a level skipped, a default chosen among several
        say(f"warning: {w}")
    names = [first.level] if args.level is not None or len(first.levels) <= 1 else list(first.levels)
    plans = [first if n == first.level else load_floorplan(args.map, level=n) for n in names]
    place = None
    if first.georeferenced:
        place = {"origin_lat_deg": first.origin_lat_deg, "origin_lon_deg": first.origin_lon_deg}
        dec = _declination(float(first.origin_lat_deg), float(first.origin_lon_deg))
        if dec:
            place.update(dec)
    grid = None
    if first.crs is not None:
        from pdr.floorplan.crs import describe_crs

        grid = {**describe_crs(first.crs), "meridian_convergence_deg": first.map_north_deg}
    keys = ("level", "walkable_area_m2", "wall_length_m", "wall_segments", "doors", "rooms", "columns",
            "steel_columns", "bounds_m")
    report = {
        "map": str(args.map), "name": first.name, "format": first.source_format,
        "levels": [{k: fp.summary()[k] for k in keys} for fp in plans],
        "all_levels": list(first.levels), "map_north_deg": first.map_north_deg, "crs": grid, "place": place,
        "level_info": first.summary().get("level_info", []),
    }
    if args.plot:
        from pdr.view.plots import new_axes, plot_floorplan, save_figure

        axes = new_axes((7.0 * len(plans), 5.5), 1, len(plans))
        for ax, fp in zip(axes if len(plans) > 1 else [axes], plans, strict=True):
            plot_floorplan(ax, fp)
        report["plot"] = str(save_figure((axes if len(plans) == 1 else axes[0]).figure, args.plot,
                                         inputs=[args.map]))
    if args.json:
        sys.stdout.write(dumps_json(report, indent=1) + "\n")
        return 0
    out = [f"{args.map}: {first.source_format} floor plan {first.name!r}"]
    out.append(f"  map north: {first.map_north_deg:g} deg (true azimuth of the map's +y axis)")
    if grid:
        out.append(f"  crs: {grid['crs']} ({grid['name']}, {grid['unit']}); +y = grid north, meridian convergence "
                   f"{grid['meridian_convergence_deg']:+.4f} deg at the plan's centre (map heading = true − "
                   "convergence = grid heading)")
    if place:
        ns = "N" if place["origin_lat_deg"] >= 0 else "S"
        ew = "E" if place["origin_lon_deg"] >= 0 else "W"
        line = (f"  place: {abs(place['origin_lat_deg']):.6f} {ns}, {abs(place['origin_lon_deg']):.6f} {ew} "
                "(map origin)")
        if "declination_deg" in place:
            line += f"; declination {place['declination_deg']:+.2f} deg ({place['model']}, {place['date']})"
        out.append(line)
    else:
        out.append("  place: not georeferenced (no origin lat/lon, so no declination from the plan)")
    out.append(f"  levels: {', '.join(first.levels) if first.levels else '(one, unnamed)'}")
    info = report["level_info"]
    if len(info) > 1:
        out.append("  level ids: " + "; ".join(
            f"{lv['id']} (ordinal {'-' if lv['ordinal'] is None else format(lv['ordinal'], 'g')}, name {lv['name']!r}"
            f"{'' if lv['walkable'] else ', nothing walkable: skipped'})"
            for lv in info))
    for s in report["levels"]:
        x0, y0, x1, y1 = s["bounds_m"]
        out.append(
            f"  level {s['level'] or '-'}: walkable {s['walkable_area_m2']:.1f} m², walls {s['wall_length_m']:.1f} m "
            f"({s['wall_segments']} segments), {s['doors']} doors, {s['rooms']} rooms/areas, {s['columns']} columns "
            f"({s['steel_columns']} steel), x {x0:.1f}..{x1:.1f} m, y {y0:.1f}..{y1:.1f} m")
    if args.plot:
        out.append(f"  figure: {report['plot']}")
    print("\n".join(printable(line) for line in out))  # a level or plan name's control characters escaped
    return 0
