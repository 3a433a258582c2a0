"""Write the floor plans shipped in maps/ (reproducible: ``python scripts/make_maps.py``).

- ``maps/office.geojson``: an office floor (rooms either side of a corridor, doors, desk
  islands) in pdr's metres schema, rotated on the site (``map_north_deg`` = 28) and
  georeferenced in Seoul.
- ``maps/hall.geojson``: an open exhibition hall with a grid of steel columns (Point features
  ``"kind": "column", "steel": true`` the simulator can treat as magnetic dipoles), stands and a
  store room, metres, ``map_north_deg`` = 347.5, georeferenced near Seoul (Goyang).
- ``maps/office_utm52n.geojson``: the same office floor drawn in a projected CRS, WGS 84 / UTM
  zone 52N (``"crs": "EPSG:32652"``, easting/northing metres, walls along the grid), at Yeoksam,
  Seoul, 2° west of the zone's central meridian: grid north is 1.19° west of true north there,
  so the loader's ``map_north_deg`` (the meridian convergence) is −1.19.
- ``maps/museum.imdf/``: a two-level museum as an IMDF folder (manifest, address, venue,
  building, footprint, level, unit, opening) in WGS84 lon/lat, Busan.
"""

from __future__ import annotations

import json
import uuid
from pathlib import Path

import numpy as np

from pdr.floorplan import MapFrame

ROOT = Path(__file__).resolve().parents[1]
MAPS = ROOT / "maps"
NS = uuid.UUID("6f1c3f2e-9a57-4d55-8f0c-7d2b0b4a1e10")


def box(x0: float, y0: float, x1: float, y1: float) -> list[list[list[float]]]:
    """A rectangle as GeoJSON Polygon coordinates (counter-clockwise, closed)."""
    return [[[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]]]


def feature(kind: str, geom_type: str, coords: object, **props: object) -> dict:
    return {"type": "Feature", "properties": {"kind": kind, **props},
            "geometry": {"type": geom_type, "coordinates": coords}}


def room(kind: str, name: str, *b: float) -> dict:
    return feature(kind, "Polygon", box(*b), name=name)


def door(name: str, x0: float, y0: float, x1: float, y1: float) -> dict:
    return feature("door", "LineString", [[x0, y0], [x1, y1]], name=name)


def office() -> dict:
    """42 m x 18 m office floor: corridor at y 7.6-10, six offices north, four rooms south."""
    f = [room("corridor", "Corridor", 0, 7.6, 42, 10.0)]
    for k in range(6):
        x0 = 7.0 * k
        f.append(room("room", f"R20{k + 1}", x0, 10.0, x0 + 7.0, 18.0))
        f.append(door(f"R20{k + 1} door", x0 + 1.0, 10.0, x0 + 2.0, 10.0))
    f += [room("room", "Open office", 0, 0, 18, 7.6),
          door("Open office west door", 3.0, 7.6, 4.2, 7.6),
          door("Open office east door", 13.0, 7.6, 14.2, 7.6),
          room("room", "Meeting A", 18, 0, 26, 7.6), door("Meeting A door", 19.0, 7.6, 20.0, 7.6),
          door("Meeting A - Open office", 18.0, 1.0, 18.0, 2.0),
          room("room", "Kitchen", 26, 0, 32, 7.6), door("Kitchen door", 27.0, 7.6, 28.0, 7.6),
          room("hall", "Lobby", 32, 0, 42, 7.6), door("Lobby opening", 35.5, 7.6, 39.5, 7.6)]
    for k, (x0, x1) in enumerate(((3.0, 8.0), (10.0, 15.0))):
        f.append(feature("obstacle", "Polygon", box(x0, 2.4, x1, 4.0), name=f"Desk island {k + 1}"))
    f.append(feature("wall", "LineString", [[22.0, 7.6], [22.0, 4.6]], name="Meeting A partition"))
    return {"type": "FeatureCollection", "name": "Office floor 2 (Yeoksam, Seoul)", "units": "m",
            "map_north_deg": 28.0, "origin": {"lat_deg": 37.50130, "lon_deg": 127.03960},
            "levels": [{"id": "2F", "name": "2F", "ordinal": 1}],
            "features": [dict(x, properties={**x["properties"], "level": "2F"}) for x in f]}


#: UTM 52N easting/northing of the south-west corner of office_utm52n.geojson, m (Yeoksam, Seoul).
UTM52N_CORNER = (326700.0, 4152300.0)


def _shift(coords: object, dx: float, dy: float) -> object:
    """GeoJSON coordinates (nested lists) moved by (dx, dy), rounded to the millimetre."""
    if isinstance(coords[0], (int, float)):  # type: ignore[index]
        return [round(coords[0] + dx, 3), round(coords[1] + dy, 3)]  # type: ignore[index]
    return [_shift(c, dx, dy) for c in coords]  # type: ignore[union-attr]


def office_utm52n() -> dict:
    """The office floor in UTM 52N (EPSG:32652) coordinates; north angle and place come from the CRS."""
    doc = office()
    dx, dy = UTM52N_CORNER
    feats = [dict(f, geometry={**f["geometry"], "coordinates": _shift(f["geometry"]["coordinates"], dx, dy)})
             for f in doc["features"]]
    return {"type": "FeatureCollection", "name": "Office floor 2, UTM 52N grid (Yeoksam, Seoul)",
            "crs": "EPSG:32652", "levels": doc["levels"], "features": feats}


def hall() -> dict:
    """60 m x 36 m exhibition hall, a 7 x 4 grid of steel columns at 8 m spacing, stands, a store."""
    f = [room("hall", "Hall A", 0, 0, 60, 36), room("room", "Store", 60, 24, 68, 36),
         door("Store door", 60.0, 28.0, 60.0, 30.0)]
    for j, y in enumerate((6.0, 14.0, 22.0, 30.0)):
        for i, x in enumerate(range(6, 60, 8)):
            f.append(feature("column", "Point", [float(x), y], name=f"C{j + 1}{i + 1}", radius_m=0.3, steel=True))
    for k, b in enumerate(((16.5, 8.5, 19.5, 11.5), (32.5, 16.5, 35.5, 19.5), (48.5, 24.5, 51.5, 27.5))):
        f.append(feature("obstacle", "Polygon", box(*b), name=f"Stand {k + 1}"))
    f.append(feature("column", "Point", [64.0, 30.0], name="Store pillar", radius_m=0.35, steel=False))
    return {"type": "FeatureCollection", "name": "Exhibition hall A (Goyang)", "units": "m",
            "map_north_deg": 347.5, "origin": {"lat_deg": 37.66880, "lon_deg": 126.74530}, "features": f}


# -- IMDF -------------------------------------------------------------------------------------------
def _id(name: str) -> str:
    return str(uuid.uuid5(NS, name))


def _ll(frame: MapFrame, coords: object) -> object:
    a = np.asarray(coords, dtype=float)
    lon, lat = frame.xy_to_lonlat(a[..., 0], a[..., 1])
    return np.round(np.stack([lon, lat], axis=-1), 8).tolist()


def _imdf_feature(ftype: str, name: str, geom: dict | None, props: dict) -> dict:
    return {"id": _id(f"{ftype}:{name}"), "type": "Feature", "feature_type": ftype, "geometry": geom,
            "properties": props}


def _point(frame: MapFrame, x: float, y: float) -> dict:
    return {"type": "Point", "coordinates": _ll(frame, [x, y])}


def museum() -> dict[str, dict]:
    """Two levels of 30 m x 20 m: walkway, galleries, stairs, elevator, restroom / office, columns."""
    frame = MapFrame("aeqd", 35.10280, 129.04030, 0.0)
    addr = _imdf_feature("address", "addr", None, {
        "address": "12 Haean-daero", "unit": None, "locality": "Busan", "province": "KR-26",
        "country": "KR", "postal_code": "48943", "postal_code_ext": None, "postal_code_vanity": None})
    outline = {"type": "Polygon", "coordinates": _ll(frame, box(0, 0, 30, 20))}
    venue = _imdf_feature("venue", "venue", outline, {
        "category": "museum", "restriction": None, "name": {"en": "Harbour Museum"}, "alt_name": None,
        "hours": "Tu-Su 10:00-18:00", "phone": None, "website": None,
        "display_point": _point(frame, 15, 4), "address_id": addr["id"]})
    bld = _imdf_feature("building", "bld", None, {
        "name": {"en": "Main building"}, "alt_name": None, "category": "unspecified", "restriction": None,
        "display_point": _point(frame, 15, 10), "address_id": addr["id"]})
    foot = _imdf_feature("footprint", "foot", outline, {"category": "ground", "name": None,
                                                        "building_ids": [bld["id"]]})
    levels, units, openings = [], [], []
    plan = {
        "G": (0, [("walkway", "Lobby", (0, 0, 30, 8)), ("room", "Gallery 1", (0, 8, 12, 20)),
                  ("room", "Gallery 2", (12, 8, 24, 20)), ("stairs", "Stairs", (24, 8, 27, 14)),
                  ("elevator", "Elevator", (27, 8, 30, 14)), ("restroom", "Restroom", (24, 14, 30, 20)),
                  ("column", "Column G1", (9.75, 3.75, 10.25, 4.25)),
                  ("column", "Column G2", (19.75, 3.75, 20.25, 4.25))],
              [("Gallery 1 entrance", (4, 8, 6, 8)), ("Gallery 2 entrance", (16, 8, 18, 8)),
               ("Gallery 1-2", (12, 13, 12, 15)), ("Restroom door", (24, 16, 24, 17)),
               ("Stairs G", (24.5, 8, 26.5, 8)), ("Elevator G", (27.8, 8, 29.2, 8))]),
        "1": (1, [("walkway", "Landing", (0, 0, 30, 8)), ("room", "Gallery 3", (0, 8, 24, 20)),
                  ("stairs", "Stairs", (24, 8, 27, 14)), ("elevator", "Elevator", (27, 8, 30, 14)),
                  ("nonpublic", "Office", (24, 14, 30, 20)),
                  ("column", "Column 11", (11.75, 3.75, 12.25, 4.25))],
              [("Gallery 3 west", (3, 8, 5, 8)), ("Gallery 3 east", (17, 8, 19, 8)),
               ("Office door", (24, 17, 24, 18)), ("Stairs 1", (24.5, 8, 26.5, 8)),
               ("Elevator 1", (27.8, 8, 29.2, 8))]),
    }
    for short, (ordinal, us, ops) in plan.items():
        lv = _imdf_feature("level", short, outline, {
            "category": "unspecified", "restriction": None, "outdoor": False, "ordinal": ordinal,
            "name": {"en": "Ground floor" if ordinal == 0 else f"Floor {ordinal}"}, "short_name": {"en": short},
            "display_point": _point(frame, 15, 10), "address_id": None, "building_ids": [bld["id"]]})
        levels.append(lv)
        for cat, name, b in us:
            x0, y0, x1, y1 = b
            units.append(_imdf_feature("unit", f"{short}:{name}", {"type": "Polygon", "coordinates": _ll(frame, box(*b))}, {
                "category": cat, "restriction": "employeesonly" if cat == "nonpublic" else None,
                "accessibility": None, "name": {"en": name}, "alt_name": None,
                "display_point": _point(frame, (x0 + x1) / 2, (y0 + y1) / 2), "level_id": lv["id"]}))
        for name, (x0, y0, x1, y1) in ops:
            openings.append(_imdf_feature("opening", f"{short}:{name}", {
                "type": "LineString", "coordinates": _ll(frame, [[x0, y0], [x1, y1]])}, {
                "category": "pedestrian", "accessibility": None, "access_control": None, "door": None,
                "name": {"en": name}, "alt_name": None,
                "display_point": _point(frame, (x0 + x1) / 2, (y0 + y1) / 2), "level_id": lv["id"]}))

    def fc(feats: list[dict]) -> dict:
        return {"type": "FeatureCollection", "features": feats}

    return {
        "manifest.json": {"version": "1.0.0", "created": "2026-01-01T00:00:00Z", "language": "en",
                          "generated_by": "pdr scripts/make_maps.py"},
        "address.geojson": fc([addr]), "venue.geojson": fc([venue]), "building.geojson": fc([bld]),
        "footprint.geojson": fc([foot]), "level.geojson": fc(levels), "unit.geojson": fc(units),
        "opening.geojson": fc(openings),
    }


def _write(path: Path, doc: dict) -> None:
    path.write_text(json.dumps(doc, indent=1, ensure_ascii=False) + "\n", encoding="utf-8")


def main(out: Path = MAPS) -> list[Path]:
    """Write every plan under ``out`` (default maps/); returns the files written."""
    out.mkdir(parents=True, exist_ok=True)
    written = [out / "office.geojson", out / "hall.geojson", out / "office_utm52n.geojson"]
    _write(written[0], office())
    _write(written[1], hall())
    _write(written[2], office_utm52n())
    d = out / "museum.imdf"
    d.mkdir(exist_ok=True)
    for name, doc in museum().items():
        _write(d / name, doc)
        written.append(d / name)
    return written


if __name__ == "__main__":
    for p in main():
        print(f"{p.relative_to(ROOT)}  {p.stat().st_size / 1024:.1f} KiB")
