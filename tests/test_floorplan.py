"""FloorPlan: crossings against hand-made cases and shapely, frames against pyproj.Geod, shipped maps."""

from __future__ import annotations

import json
import math
import zipfile

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from pyproj import Geod
from shapely.geometry import box as sbox

from pdr.floorplan import FloorPlan, MapFrame, load_floorplan
from tests._floorplan_helpers import MAPS, box, feat, two_rooms, write_plan

GEOD = Geod(ellps="WGS84")


@pytest.fixture(scope="module")
def slab() -> FloorPlan:
    """10 m x 10 m with an interior wall x = 5 from y = 0 to 8 (gap 8..10)."""
    return FloorPlan.from_geometry(sbox(0, 0, 10, 10), walls=np.array([[[5.0, 0.0], [5.0, 8.0]]]))


@pytest.mark.parametrize(
    ("a", "b", "crosses"),
    [
        ((1, 1), (4, 1), False),  # inside, left of the wall
        ((4, 1), (6, 1), True),  # through the interior wall
        ((4, 9), (6, 9), False),  # through the gap above the wall
        ((6, 1), (6, 9), False),  # parallel to the wall
        ((4, 9), (4, 12), True),  # leaves through the outer wall
        ((12, 1), (14, 1), True),  # wholly outside
        ((1, 1), (1, 1), False),  # standing still
        ((4, 7.9), (6, 8.1), True),  # clips the wall's end
    ],
)
def test_crossings_hand_made(slab: FloorPlan, a: tuple, b: tuple, crosses: bool) -> None:
    assert slab.crossings([a, b]).tolist() == [crosses]


def test_crossings_shapes_and_vector(slab: FloorPlan) -> None:
    xy = [[1, 1], [4, 1], [6, 1], [6, 9], [4, 9], [4, 12]]
    assert slab.crossings(xy).tolist() == [False, True, False, False, True]
    assert slab.crossings(np.zeros((1, 2))).shape == (0,)
    with pytest.raises(ValueError, match=r"shape \(N, 2\)"):
        slab.crossings(np.zeros((3, 3)))


def test_crossings_door_between_rooms(tmp_path) -> None:
    fp = load_floorplan(two_rooms(tmp_path / "p.geojson"))
    assert fp.walkable_area_m2 == pytest.approx(40.0)
    assert len(fp.doors) == 1 and fp.doors[0].width_m == pytest.approx(1.0)
    assert fp.crossings([[4, 1.5], [6, 1.5]]).tolist() == [False]  # through the door
    assert fp.crossings([[4, 3.0], [6, 3.0]]).tolist() == [True]  # through the wall
    assert fp.crossings([[4, 0.5], [6, 0.5]]).tolist() == [True]
    # wall length: outer 28 m + shared wall 4 m − door 1 m
    assert fp.wall_length_m == pytest.approx(31.0, abs=0.11)


def test_crossings_match_shapely_reference() -> None:
    """Random segments on the office: crossings == not covered by walkable, or hits a wall line."""
    fp = load_floorplan(MAPS / "office.geojson")
    rng = np.random.default_rng(3)
    a = fp.random_walkable_point(rng, 3000)
    b = a + rng.normal(0.0, 3.0, a.shape)
    xy = np.empty((2 * len(a), 2))
    xy[0::2], xy[1::2] = a, b
    got = fp.crossings(xy)[0::2]
    segs = shapely.linestrings(np.stack([a, b], axis=1))
    ref = ~shapely.covered_by(segs, fp.walkable) | shapely.intersects(segs, shapely.multilinestrings(fp.walls))
    assert got.tolist() == ref.tolist()
    assert 0.1 < got.mean() < 0.9


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.floats(-2, 12), st.floats(-2, 12)), min_size=2, max_size=30))
def test_crossings_is_per_segment_and_symmetric(pts: list) -> None:
    fp = FloorPlan.from_geometry(sbox(0, 0, 10, 10), walls=np.array([[[5.0, 0.0], [5.0, 8.0]]]))
    xy = np.asarray(pts)
    c = fp.crossings(xy)
    assert c.tolist() == fp.crossings(xy[::-1])[::-1].tolist()
    assert c.tolist() == [bool(fp.crossings(xy[i : i + 2])[0]) for i in range(len(xy) - 1)]


def test_contains_and_bounds(slab: FloorPlan) -> None:
    assert slab.contains_xy([1, 11, 10], [1, 1, 5]).tolist() == [True, False, True]  # boundary counts
    assert slab.bounds == (0.0, 0.0, 10.0, 10.0)


def test_random_walkable_point(tmp_path) -> None:
    fp = load_floorplan(MAPS / "hall.geojson")
    rng = np.random.default_rng(0)
    p = fp.random_walkable_point(rng, 2000, clearance_m=0.5)
    assert p.shape == (2000, 2) and fp.contains_xy(p[:, 0], p[:, 1]).all()
    d = shapely.distance(shapely.points(p), shapely.multilinestrings(fp.walls))
    assert d.min() >= 0.5 - 1e-9
    assert fp.random_walkable_point(rng).shape == (2,)


# -- frames -----------------------------------------------------------------------------------------
@pytest.mark.parametrize("north", [0.0, 28.0, 347.5, -90.0])
def test_map_north_against_geodesic(north: float) -> None:
    """A point 10 m along true azimuth `north` is 10 m up the map's +y axis."""
    fr = MapFrame("aeqd", 37.5, 127.0, north)
    for az, expect in ((north, (0.0, 10.0)), (north + 90.0, (10.0, 0.0)), (0.0, (-10 * math.sin(math.radians(north)),
                                                                               10 * math.cos(math.radians(north))))):
        lon, lat, _ = GEOD.fwd(127.0, 37.5, az, 10.0)
        x, y = fr.lonlat_to_xy(lon, lat)
        assert (float(x), float(y)) == pytest.approx(expect, abs=1e-6)
        lon2, lat2 = fr.xy_to_lonlat(x, y)
        assert (float(lon2), float(lat2)) == pytest.approx((lon, lat), abs=1e-10)


def test_equirect_rule() -> None:
    fr = MapFrame("equirect", 30.0, 120.0, 0.0, lat_c_deg=30.001)
    x, y = fr.lonlat_to_xy(120.001, 30.002)
    k = math.pi / 180 * 6378137.0
    assert float(x) == pytest.approx(0.001 * k * math.cos(math.radians(30.001)))
    assert float(y) == pytest.approx(0.002 * k)
    assert tuple(map(float, fr.xy_to_lonlat(x, y))) == pytest.approx((120.001, 30.002), abs=1e-12)


# -- shipped maps -----------------------------------------------------------------------------------
def test_office_map() -> None:
    fp = load_floorplan(MAPS / "office.geojson")
    assert fp.source_format == "geojson" and fp.map_north_deg == 28.0
    assert fp.georeferenced and fp.origin_lat_deg == pytest.approx(37.5013)
    assert fp.walkable_area_m2 == pytest.approx(42 * 18 - 2 * 5 * 1.6)
    assert len(fp.doors) == 12 and fp.levels == ("2F",) and fp.level == "2F"
    # the map's +y axis has true azimuth 28°
    lon0, lat0 = fp.xy_to_lonlat(0.0, 0.0)
    lon1, lat1 = fp.xy_to_lonlat(0.0, 10.0)
    az, _, dist = GEOD.inv(float(lon0), float(lat0), float(lon1), float(lat1))
    assert az == pytest.approx(28.0, abs=1e-6) and dist == pytest.approx(10.0, abs=1e-6)
    # R201 door (x 1..2 on y = 10) is passable; beside it is a wall
    assert fp.crossings([[1.5, 9.0], [1.5, 11.0]]).tolist() == [False]
    assert fp.crossings([[3.5, 9.0], [3.5, 11.0]]).tolist() == [True]
    # the desk islands are obstacles, the Meeting A partition a wall
    assert not fp.contains_xy(5.0, 3.0)
    assert fp.crossings([[21.0, 6.0], [23.0, 6.0]]).tolist() == [True]
    assert fp.crossings([[21.0, 4.0], [23.0, 4.0]]).tolist() == [False]


def test_hall_map_columns() -> None:
    fp = load_floorplan(MAPS / "hall.geojson")
    steel = [c for c in fp.columns if c.steel]
    assert len(steel) == 28 and len(fp.columns) == 29
    assert {(c.x_m, c.y_m) for c in steel} == {(float(x), y) for x in range(6, 60, 8) for y in (6.0, 14.0, 22.0, 30.0)}
    assert all(c.radius_m == pytest.approx(0.3, rel=0.05) for c in steel)
    assert not fp.contains_xy(6.0, 6.0) and fp.contains_xy(6.5, 6.0)
    assert fp.crossings([[5.0, 6.0], [7.0, 6.0]]).tolist() == [True]  # through a column
    assert fp.map_north_deg == 347.5 and fp.georeferenced


def test_imdf_map_levels_and_zip(tmp_path) -> None:
    g = load_floorplan(MAPS / "museum.imdf")
    assert g.source_format == "imdf" and g.levels == ("G", "1") and g.level == "G"
    assert g.map_north_deg == 0.0 and g.name == "Harbour Museum"
    assert len(g.doors) == 6 and len(g.columns) == 2
    f1 = load_floorplan(MAPS / "museum.imdf", level="Floor 1")
    assert f1.level == "1" and len(f1.doors) == 5
    assert load_floorplan(MAPS / "museum.imdf", level="1").level == "1"
    # the venue is 30 m x 20 m, centred on the tangent plane
    assert g.bounds == pytest.approx((-15.0, -10.0, 15.0, 10.0), abs=0.02)
    # Gallery 1 entrance: map x −11..−9 on y = −2 (venue x 4..6, y 8)
    assert g.crossings([[-10.0, -3.0], [-10.0, -1.0]]).tolist() == [False]
    assert g.crossings([[-7.0, -3.0], [-7.0, -1.0]]).tolist() == [True]
    # a zip of the folder and a single-file IMDF collection read the same
    z = tmp_path / "museum.imdf.zip"
    with zipfile.ZipFile(z, "w") as zf:
        for p in sorted((MAPS / "museum.imdf").iterdir()):
            zf.write(p, f"museum/{p.name}")
    gz = load_floorplan(z)
    assert gz.summary()["walkable_area_m2"] == g.summary()["walkable_area_m2"] and gz.levels == g.levels
    feats = []
    for name in ("venue", "level", "unit", "opening"):
        doc = json.loads((MAPS / "museum.imdf" / f"{name}.geojson").read_text())
        feats += doc["features"]
    one = tmp_path / "museum.geojson"
    one.write_text(json.dumps({"type": "FeatureCollection", "features": feats}))
    assert load_floorplan(one).walls.shape == g.walls.shape


def test_lonlat_plan_goes_to_tangent_plane(tmp_path) -> None:
    """A pdr-schema plan in lon/lat (no units): metres on a tangent plane at its centre."""
    lon0, lat0 = 126.9780, 37.5665
    lon1, lat1, _ = GEOD.fwd(lon0, lat0, 90.0, 20.0)
    lon2, lat2, _ = GEOD.fwd(lon0, lat0, 0.0, 10.0)
    ring = [[lon0, lat0], [lon1, lat0], [lon1, lat2], [lon0, lat2], [lon0, lat0]]
    p = tmp_path / "ll.geojson"
    p.write_text(json.dumps({"type": "FeatureCollection", "features": [feat("room", "Polygon", [ring])]}))
    fp = load_floorplan(p)
    assert fp.walkable_area_m2 == pytest.approx(200.0, rel=1e-3)
    x0, y0, x1, y1 = fp.bounds
    assert (x1 - x0, y1 - y0) == pytest.approx((20.0, 10.0), rel=1e-3)
    assert fp.map_north_deg == 0.0 and fp.origin_lat_deg == pytest.approx((lat0 + lat2) / 2)


def test_units_and_levels(tmp_path) -> None:
    cm = write_plan(tmp_path / "cm.geojson", [feat("room", "Polygon", box(0, 0, 500, 400))], units="cm")
    assert load_floorplan(cm).walkable_area_m2 == pytest.approx(20.0)
    two = write_plan(tmp_path / "two.geojson", [
        feat("room", "Polygon", box(0, 0, 5, 4), level="B1"),
        feat("room", "Polygon", box(0, 0, 8, 4), level="L1"),
    ], levels=[{"id": "B1", "ordinal": -1}, {"id": "L1", "ordinal": 0}])
    assert load_floorplan(two).level == "L1" and load_floorplan(two).walkable_area_m2 == pytest.approx(32.0)
    assert load_floorplan(two, level="-1").walkable_area_m2 == pytest.approx(20.0)
    assert load_floorplan(two).levels == ("B1", "L1")


def test_space_has_no_walls(tmp_path) -> None:
    p = write_plan(tmp_path / "s.geojson", [feat("space", "Polygon", box(0, 0, 5, 4)),
                                            feat("space", "Polygon", box(5, 0, 10, 4))])
    fp = load_floorplan(p)
    assert fp.crossings([[4, 2], [6, 2]]).tolist() == [False]
    assert fp.wall_length_m == pytest.approx(28.0)


def test_shipped_maps_are_reproducible(tmp_path) -> None:
    """scripts/make_maps.py writes exactly the files in maps/, each under 100 KB."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_maps", MAPS.parent / "scripts" / "make_maps.py")
    if spec is None or not (MAPS.parent / "scripts" / "make_maps.py").is_file():
        pytest.skip("scripts/make_maps.py is not beside maps/ (installed package)")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    files = mod.main(tmp_path)
    assert len(files) == 11
    for f in files:
        shipped = MAPS / f.relative_to(tmp_path)
        assert shipped.read_bytes() == f.read_bytes(), shipped
        assert shipped.stat().st_size < 100_000
