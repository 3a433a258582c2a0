"""Bad floor plans: one clear FloorPlanError naming the file, what was expected and what was found;
``pdr map`` turns it into one line on stderr and exit code 2."""

from __future__ import annotations

import json
import shutil

import pytest

from pdr.cli import main
from pdr.errors import FloorPlanError
from pdr.floorplan import load_floorplan
from tests._floorplan_helpers import MAPS, box, feat, write_plan

BOWTIE = [[[0, 0], [10, 10], [10, 0], [0, 10], [0, 0]]]


def test_not_json(tmp_path) -> None:
    p = tmp_path / "broken.geojson"
    p.write_text('{"type": "FeatureCollection",\n "features": [\n  {"type": "Feature",, }\n]}')
    with pytest.raises(FloorPlanError, match=r"broken\.geojson: not valid GeoJSON: JSON syntax error at line 3 column 22"):
        load_floorplan(p)


def test_not_a_feature_collection(tmp_path) -> None:
    p = tmp_path / "pt.geojson"
    p.write_text(json.dumps({"type": "Point", "coordinates": [0, 0]}))
    with pytest.raises(FloorPlanError, match=r"expected a FeatureCollection .* found 'Point'"):
        load_floorplan(p)
    p.write_text(json.dumps({"type": "FeatureCollection", "features": [{"type": "Polygon"}]}))
    with pytest.raises(FloorPlanError, match=r"feature 0: expected a GeoJSON Feature"):
        load_floorplan(p)


def test_self_intersecting_room(tmp_path) -> None:
    p = write_plan(tmp_path / "bow.geojson", [feat("room", "Polygon", box(20, 0, 30, 5), name="ok"),
                                              feat("room", "Polygon", BOWTIE, name="Bow room")])
    with pytest.raises(FloorPlanError, match=r"bow\.geojson: feature 1 \('Bow room'\): self-intersecting polygon: "
                                             r"Self-intersection\[5 5\]"):
        load_floorplan(p)


def test_self_intersecting_microsoft_shop(tmp_path) -> None:
    floor = {"type": "Feature", "properties": {"type": "floor", "name": "F1"},
             "geometry": {"type": "MultiPolygon", "coordinates": [[[[120.0, 30.0], [120.001, 30.0], [120.001, 30.001],
                                                                   [120.0, 30.001], [120.0, 30.0]]]]}}
    shop = {"type": "Feature", "properties": {"name": "Knot shop"},
            "geometry": {"type": "Polygon", "coordinates": [[[120.0002, 30.0002], [120.0004, 30.0004],
                                                             [120.0004, 30.0002], [120.0002, 30.0004],
                                                             [120.0002, 30.0002]]]}}
    p = tmp_path / "geojson_map.json"
    p.write_text(json.dumps({"type": "FeatureCollection", "features": [floor, shop]}))
    with pytest.raises(FloorPlanError, match=r"feature 1 \('Knot shop'\): self-intersecting polygon: "
                                             r"Self-intersection\[120.0003 30.0003\]"):
        load_floorplan(p)
    p.write_text(json.dumps({"type": "FeatureCollection", "features": [floor]}))
    fp = load_floorplan(p)  # without the bad shop it reads, in metres from the SW corner
    assert fp.source_format == "microsoft" and fp.bounds[0] == pytest.approx(0.0, abs=0.2)


def test_self_intersecting_imdf_unit(tmp_path) -> None:
    d = tmp_path / "bad.imdf"
    shutil.copytree(MAPS / "museum.imdf", d)
    doc = json.loads((d / "unit.geojson").read_text())
    ring = doc["features"][1]["geometry"]["coordinates"][0]
    ring[1], ring[2] = ring[2], ring[1]  # swap two corners: a bow tie
    (d / "unit.geojson").write_text(json.dumps(doc))
    with pytest.raises(FloorPlanError, match=r"bad\.imdf/unit\.geojson: feature \d+ \('Gallery 1'\): self-intersecting polygon"):
        load_floorplan(d)


def test_empty_plan(tmp_path) -> None:
    with pytest.raises(FloorPlanError, match=r"empty\.geojson: empty plan: expected walkable polygons, found none"):
        load_floorplan(write_plan(tmp_path / "empty.geojson", []))
    # a room wholly covered by an obstacle leaves no walkable area
    p = write_plan(tmp_path / "covered.geojson", [feat("room", "Polygon", box(0, 0, 2, 2)),
                                                  feat("obstacle", "Polygon", box(-1, -1, 3, 3))])
    with pytest.raises(FloorPlanError, match=r"empty plan: expected a walkable area > 0 m²"):
        load_floorplan(p)


def test_unknown_units(tmp_path) -> None:
    p = write_plan(tmp_path / "u.geojson", [feat("room", "Polygon", box(0, 0, 5, 5))], units="furlong")
    with pytest.raises(FloorPlanError, match=r"u\.geojson: unknown units 'furlong': expected one of"):
        load_floorplan(p)
    q = tmp_path / "nounits.geojson"
    q.write_text(json.dumps({"type": "FeatureCollection", "features": [feat("room", "Polygon", box(0, 0, 500, 300))]}))
    with pytest.raises(FloorPlanError, match=r"unknown units: expected a top-level 'units' member"):
        load_floorplan(q)


@pytest.mark.parametrize(
    ("feature", "match"),
    [
        (feat("kitchen", "Polygon", box(0, 0, 1, 1)), r"unknown kind 'kitchen': expected one of"),
        (feat("room", "LineString", [[0, 0], [1, 1]]), r"a room must be a Polygon, found LineString"),
        (feat("door", "Point", [1, 1]), r"a door must be a LineString along its wall, found Point"),
        (feat("column", "Point", [1, 1]), r"a Point column needs 'radius_m' > 0, found None"),
        (feat("room", "Polygon", [[[0, 0], [1]]]), r"invalid geometry"),
    ],
)
def test_bad_features(tmp_path, feature: dict, match: str) -> None:
    p = write_plan(tmp_path / "f.geojson", [feat("room", "Polygon", box(0, 0, 5, 5)), feature])
    with pytest.raises(FloorPlanError, match=r"f\.geojson: feature 1.*" + match):
        load_floorplan(p)


def test_bad_top_level_members(tmp_path) -> None:
    room = [feat("room", "Polygon", box(0, 0, 5, 5))]
    with pytest.raises(FloorPlanError, match=r"'map_north_deg': expected a number of degrees, found 'north'"):
        load_floorplan(write_plan(tmp_path / "n.geojson", room, map_north_deg="north"))
    with pytest.raises(FloorPlanError, match=r"'origin': expected"):
        load_floorplan(write_plan(tmp_path / "o.geojson", room, origin={"lat": 1}))
    with pytest.raises(FloorPlanError, match=r"no level 'L9'"):
        load_floorplan(write_plan(tmp_path / "l.geojson", room), level="L9")


def test_not_a_plan_and_missing(tmp_path) -> None:
    p = tmp_path / "points.geojson"
    p.write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {}, "geometry": {"type": "Point", "coordinates": [1, 2]}}]}))
    with pytest.raises(FloorPlanError, match=r"not a floor plan pdr reads"):
        load_floorplan(p)
    with pytest.raises(FloorPlanError, match=r"nowhere\.geojson: no such floor-plan file or folder"):
        load_floorplan(tmp_path / "nowhere.geojson")
    d = tmp_path / "half.imdf"
    d.mkdir()
    (d / "level.geojson").write_text('{"type": "FeatureCollection", "features": []}')
    with pytest.raises(FloorPlanError, match=r"not an IMDF archive: expected level\.geojson and unit\.geojson"):
        load_floorplan(d)


@pytest.mark.parametrize("content", ['{"type": "FeatureCollection", "features": [}', json.dumps(
    {"type": "FeatureCollection", "units": "m", "features": [feat("room", "Polygon", BOWTIE, name="Bow")]})])
def test_cli_bad_map_exit_2_one_line(tmp_path, capsys, content: str) -> None:
    p = tmp_path / "bad.geojson"
    p.write_text(content)
    assert main(["map", str(p)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(p) in err and err.startswith("error: ")
    assert ("not valid GeoJSON" in err) or ("self-intersecting polygon" in err)


@pytest.mark.parametrize("bad", ["NaN", "Infinity"])
def test_non_finite_coordinate_is_one_error_line(tmp_path, capsys, bad) -> None:
    p = tmp_path / "nan.geojson"
    ring = [[0, 0], [float(bad), 0], [60, 36], [0, 36], [0, 0]]  # json writes NaN / Infinity literals
    write_plan(p, [feat("hall", "Polygon", [ring], name="Hall A")])
    with pytest.raises(FloorPlanError, match=r"nan\.geojson: feature 0 \('Hall A'\): expected finite coordinates"):
        load_floorplan(p)
    assert main(["map", str(p)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "RuntimeWarning" not in err


def test_null_geometry_is_refused_not_dropped(tmp_path) -> None:
    doc = json.loads((MAPS / "hall.geojson").read_text())
    doc["features"][0]["geometry"] = None
    p = tmp_path / "null.geojson"
    p.write_text(json.dumps(doc))
    with pytest.raises(FloorPlanError, match=r"null\.geojson: feature 0 .*expected a geometry, found null"):
        load_floorplan(p)
