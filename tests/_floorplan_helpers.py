"""Helpers for the floor-plan tests: small plans written on the fly."""

from __future__ import annotations

import json
from pathlib import Path

from pdr.resources import maps_dir

MAPS = maps_dir()


def box(x0: float, y0: float, x1: float, y1: float) -> list:
    return [[[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]]]


def feat(kind: str, gtype: str, coords: object, **props: object) -> dict:
    return {"type": "Feature", "properties": {"kind": kind, **props}, "geometry": {"type": gtype, "coordinates": coords}}


def write_plan(path: Path, features: list[dict], **top: object) -> Path:
    doc = {"type": "FeatureCollection", "units": "m", **top, "features": features}
    path.write_text(json.dumps(doc), encoding="utf-8")
    return path


def two_rooms(path: Path, **top: object) -> Path:
    """Rooms A (0..5 x 0..4) and B (5..10 x 0..4) sharing the wall x = 5 with a door at y 1..2."""
    return write_plan(path, [
        feat("room", "Polygon", box(0, 0, 5, 4), name="A"),
        feat("room", "Polygon", box(5, 0, 10, 4), name="B"),
        feat("door", "LineString", [[5, 1], [5, 2]], name="A-B"),
    ], **top)
