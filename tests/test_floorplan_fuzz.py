"""Any input file gives a FloorPlan or a FloorPlanError, never another exception (CLI exit 1 = a bug)."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pdr.errors import FloorPlanError
from pdr.floorplan import FloorPlan, load_floorplan

num = st.one_of(st.floats(-50, 50, allow_nan=False), st.integers(-5, 60), st.integers(-400, 400))
pt = st.lists(num, min_size=2, max_size=3)
ring = st.lists(pt, min_size=0, max_size=6).map(lambda r: r + r[:1])
geometry = st.one_of(
    st.none(),
    st.builds(lambda c: {"type": "Point", "coordinates": c}, pt),
    st.builds(lambda c: {"type": "LineString", "coordinates": c}, st.lists(pt, max_size=4)),
    st.builds(lambda c: {"type": "Polygon", "coordinates": c}, st.lists(ring, min_size=1, max_size=2)),
    st.builds(lambda c: {"type": "MultiPolygon", "coordinates": c}, st.lists(st.lists(ring, min_size=1, max_size=1), max_size=2)),
    st.builds(lambda t: {"type": t, "coordinates": "x"}, st.sampled_from(["Polygon", "Circle", ""])),
)
junk = st.one_of(st.none(), st.booleans(), num, st.text(max_size=5), st.lists(st.integers(), max_size=2), st.dictionaries(st.text(max_size=3), st.integers(), max_size=2))
props = st.fixed_dictionaries(
    {},
    optional={
        "kind": st.integers(0, 5).flatmap(lambda k: junk if k == 0 else st.sampled_from(
            ["room", "corridor", "hall", "space", "wall", "door", "obstacle", "column"])),
        "radius_m": st.one_of(num, junk), "thickness_m": st.one_of(st.floats(0, 2), junk), "steel": junk,
        "level": st.one_of(st.sampled_from(["A", "B"]), junk), "name": junk, "type": st.sampled_from(["floor", "shop"]),
    },
)
good_ring = st.tuples(num, num, st.floats(0.5, 20), st.floats(0.5, 20)).map(
    lambda b: [[b[0], b[1]], [b[0] + b[2], b[1]], [b[0] + b[2], b[1] + b[3]], [b[0], b[1] + b[3]], [b[0], b[1]]])
box_geom = st.builds(lambda c: {"type": "Polygon", "coordinates": [c]}, good_ring)
geometry = st.integers(0, 2).flatmap(lambda k: geometry if k == 0 else box_geom)
_feat = st.builds(lambda g, p: {"type": "Feature", "geometry": g, "properties": p}, geometry, props)
feature = st.integers(0, 9).flatmap(lambda k: junk if k == 0 else _feat)  # one in ten is not a Feature
top = st.fixed_dictionaries(
    {"type": st.sampled_from(["FeatureCollection"] * 9 + ["Feature"]), "features": st.lists(feature, max_size=6)},
    optional={"units": st.integers(0, 4).flatmap(lambda k: junk if k == 0 else st.sampled_from(["m", "cm", "deg", "parsec"])), "map_north_deg": st.integers(0, 5).flatmap(lambda k: junk if k == 0 else num),
              "origin": st.integers(0, 5).flatmap(lambda k: junk if k == 0 else st.fixed_dictionaries({"lat_deg": num, "lon_deg": num})),
              "levels": st.one_of(st.lists(st.one_of(st.fixed_dictionaries({"id": st.sampled_from(["A", "B"])},
                                                                            optional={"ordinal": junk, "name": junk}), junk), max_size=2), junk)},
)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(top, st.one_of(st.none(), st.sampled_from(["A", "B", "0"])))
def test_any_document_is_a_plan_or_a_floorplan_error(doc: dict, level: str | None) -> None:
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "fuzz.geojson"
        p.write_text(json.dumps(doc))
        try:
            fp = load_floorplan(p, level=level)
        except FloorPlanError as e:
            assert str(p) in str(e)
            return
        assert isinstance(fp, FloorPlan) and fp.walkable_area_m2 > 0
        fp.crossings([[0.0, 0.0], [1.0, 1.0]])


@settings(max_examples=100, deadline=None)
@given(st.binary(max_size=60))
def test_any_bytes(data: bytes) -> None:
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "bytes.geojson"
        p.write_bytes(data)
        try:
            load_floorplan(p)
        except FloorPlanError as e:
            assert "bytes.geojson" in str(e)


room = {"type": "Feature", "properties": {"kind": "room", "level": "A"},
        "geometry": {"type": "Polygon", "coordinates": [[[0, 0], [4, 0], [4, 3], [0, 3], [0, 0]]]}}
members = st.fixed_dictionaries({}, optional={
    "units": st.one_of(st.sampled_from(["m", "cm", "ft", "deg"]), junk), "map_north_deg": junk, "origin": junk,
    "levels": st.one_of(junk, st.lists(st.one_of(junk, st.dictionaries(st.sampled_from(["id", "name", "ordinal"]), junk)), max_size=3)),
    "name": junk, "properties": st.one_of(junk, st.fixed_dictionaries({}, optional={"units": junk, "map_north_deg": junk}))})
room_props = st.dictionaries(st.sampled_from(["radius_m", "thickness_m", "steel", "level", "name"]), junk, max_size=3)


@settings(max_examples=300, deadline=None)
@given(members, room_props, st.sampled_from(["wall", "column", "obstacle", "door", "room"]),
       st.sampled_from([{"type": "Point", "coordinates": [1, 1]}, {"type": "LineString", "coordinates": [[1, 1], [2, 2]]},
                        {"type": "Polygon", "coordinates": [[[1, 1], [2, 1], [2, 2], [1, 1]]]}]))
def test_valid_room_with_junk_members(top_members: dict, props: dict, kind: str, geom: dict) -> None:
    other = {"type": "Feature", "properties": {**props, "kind": kind}, "geometry": geom}
    doc = {"type": "FeatureCollection", **top_members, "features": [room, other]}
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "members.geojson"
        p.write_text(json.dumps(doc))
        try:
            fp = load_floorplan(p)
        except FloorPlanError as e:
            assert "members.geojson" in str(e)
            return
        assert fp.walkable_area_m2 > 0
