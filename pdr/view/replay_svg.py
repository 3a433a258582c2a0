"""The floor plan as inline SVG for the replay page: one group per level (:func:`plan_svg`)."""

from __future__ import annotations

import html
from typing import Any

import numpy as np

__all__ = ["plan_svg"]


def _num(v: float) -> str:
    s = f"{v:.2f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def _ring_d(coords: np.ndarray) -> str:
    pts = [f"{_num(x)} {_num(-y)}" for x, y in coords[:-1, :2]]
    return "M" + "L".join(pts) + "Z" if pts else ""


def _polygon_d(geom: Any) -> str:
    from shapely import get_parts

    out = []
    for poly in get_parts(geom):
        if poly.geom_type != "Polygon" or poly.is_empty:
            continue
        out += [_ring_d(np.asarray(r.coords)) for r in (poly.exterior, *poly.interiors)]
    return "".join(out)


def _segments_d(seg: np.ndarray) -> str:
    return "".join(f"M{_num(a[0])} {_num(-a[1])}L{_num(b[0])} {_num(-b[1])}" for a, b in seg)


def plan_svg(fp: Any, plan_index: int, level_index: int) -> str:
    """SVG of one level: a ``<g class="level">`` with the walkable area, walls, doors, columns, room names.

    The group is hidden (``display="none"``) until the page shows it; coordinates are map metres
    with y negated (SVG's y points down); names are escaped.
    """
    parts = [f'<g class="level" data-plan="{plan_index}" data-level="{level_index}" display="none">',
             f'<path class="walkable" fill-rule="evenodd" d="{_polygon_d(fp.walkable)}"/>']
    if len(fp.walls):
        parts.append(f'<path class="walls" d="{_segments_d(np.asarray(fp.walls))}"/>')
    if fp.doors:
        parts.append(f'<path class="doors" d="{_segments_d(np.array([[d.a_xy, d.b_xy] for d in fp.doors]))}"/>')
    if fp.columns:
        d = "".join(f"M{_num(c.x_m - r)} {_num(-c.y_m - r)}h{_num(2 * r)}v{_num(2 * r)}h{_num(-2 * r)}Z"
                    for c in fp.columns for r in [max(float(c.radius_m), 0.15)])
        parts.append(f'<path class="columns" d="{d}"/>')
    if len(fp.rooms) <= 60:
        for r in fp.rooms:
            if r.kind in ("column", "obstacle") or r.polygon.area <= 4.0:
                continue
            p = r.polygon.representative_point()
            parts.append(f'<text class="room" x="{_num(p.x)}" y="{_num(-p.y)}">{html.escape(r.name)}</text>')
    parts.append("</g>")
    return "".join(parts)
