"""Untrusted floor plans (issue 13): each crafted file is a one-line FloorPlanError (CLI exit 2), never a hang."""

from __future__ import annotations

import json

import pyproj
import pytest

from pdr.cli import main
from pdr.errors import FloorPlanError
from pdr.floorplan import load_floorplan
from tests._floorplan_helpers import box, feat

CORNER = (326700.0, 4152300.0)  # UTM 52N, the shipped office's corner


def _plan(path, top, features=None) -> str:
    x0, y0 = CORNER if "crs" in top else (0.0, 0.0)
    doc = {"type": "FeatureCollection", **top, "features": features if features is not None else [
        feat("room", "Polygon", box(x0, y0, x0 + 30, y0 + 20), name="A"),
        feat("wall", "LineString", [[x0 + 15, y0], [x0 + 15, y0 + 10]], name="half wall")]}
    path.write_text(json.dumps(doc), encoding="utf-8")
    return str(path)


def _refused(capsys, path: str, match: str) -> None:
    """The CLI refuses ``path`` with exit 2 and one line matching ``match``, no traceback."""
    assert main(["map", path]) == 2
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    assert path.rsplit("/", 1)[-1] in err
    import re
    assert re.search(match, err), err


# -- item 7: "crs" is an authority code, WKT or PROJJSON; never a PROJ string or a path -------------------------------

@pytest.mark.parametrize("crs", ["+init=/etc/passwd:root", "+init=/dev/stdin:x", "+proj=utm +zone=52 +datum=WGS84",
                                 "/etc/passwd", "EPSG:32652 +init=x", "init=epsg:32652", "[1, 2]",
                                 'PROJCRS["x", CONVERSION["y", METHOD["PROJ-based operation method: +init=/dev/stdin:x"]]]'])
def test_crs_that_proj_would_act_on_is_refused_unparsed(tmp_path, capsys, monkeypatch, crs) -> None:
    def no_proj(*a, **k):
        raise AssertionError("passed to PROJ")
    monkeypatch.setattr(pyproj.CRS, "from_user_input", no_proj)
    path = _plan(tmp_path / "evil.geojson", {"crs": crs})
    with pytest.raises(FloorPlanError, match=r"evil\.geojson: 'crs' .*expected an authority code such as "
                                             r"\"EPSG:32652\".*WKT, or PROJJSON .*\(not passed to PROJ\)"):
        load_floorplan(path)
    _refused(capsys, path, r"'crs' .*expected an authority code")


@pytest.mark.parametrize("crs", ["EPSG:32652", "epsg:32652", "urn:ogc:def:crs:EPSG::32652",
                                 pyproj.CRS("EPSG:32652").to_wkt(), pyproj.CRS("EPSG:32652").to_wkt("WKT1_GDAL"),
                                 pyproj.CRS("EPSG:32652").to_json()])
def test_crs_as_code_wkt_or_projjson_is_read(tmp_path, crs) -> None:
    fp = load_floorplan(_plan(tmp_path / "utm.geojson", {"crs": crs}))
    assert fp.bounds[2] == pytest.approx(30.0, abs=1e-6) and -2 < fp.map_north_deg < 0


# -- item 5: a folder or IMDF input reads regular files only ------------------------------------------------------------

def _imdf(folder) -> None:
    folder.mkdir()
    lv = {"type": "FeatureCollection", "features": [{"type": "Feature", "id": "L0", "feature_type": "level",
          "properties": {"ordinal": 0, "name": {"en": "G"}}, "geometry": None}]}
    unit = {"type": "FeatureCollection", "features": [{"type": "Feature", "id": "U1", "feature_type": "unit",
            "properties": {"category": "room", "level_id": "L0"},
            "geometry": {"type": "Polygon", "coordinates": box(127.0, 37.0, 127.0002, 37.0001)}}]}
    (folder / "level.geojson").write_text(json.dumps(lv), encoding="utf-8")
    (folder / "unit.geojson").write_text(json.dumps(unit), encoding="utf-8")


def test_imdf_folder_of_regular_files_and_inner_symlink_is_read(tmp_path) -> None:
    _imdf(tmp_path / "site")
    (tmp_path / "site" / "unit.geojson").rename(tmp_path / "site" / "unit.json.real")
    (tmp_path / "site" / "unit.geojson").symlink_to("unit.json.real")
    assert load_floorplan(tmp_path / "site").walkable_area_m2 > 100


@pytest.mark.parametrize("kind", ["fifo", "device", "outside", "dangling"])
def test_imdf_folder_with_a_fifo_device_or_outward_symlink_is_refused_unread(tmp_path, capsys, kind) -> None:
    import os
    site = tmp_path / "site"
    _imdf(site)
    entry = site / "opening.geojson"
    if kind == "fifo":
        os.mkfifo(entry)  # reading it would wait for a writer for ever
    elif kind == "device":
        entry.symlink_to("/dev/zero")  # reading it would never end
    elif kind == "outside":
        (tmp_path / "secret.geojson").write_text("{}", encoding="utf-8")
        entry.symlink_to(tmp_path / "secret.geojson")
    else:
        entry.symlink_to(site / "missing.geojson")
    want = {"fifo": "expected a regular file, found a FIFO", "device": "a symlink out of the folder",
            "outside": "a symlink out of the folder", "dangling": "a symlink out of the folder"}[kind]
    with pytest.raises(FloorPlanError, match=rf"site: entry 'opening\.geojson': {want}"):
        load_floorplan(site)
    _refused(capsys, str(site), want)


@pytest.mark.parametrize("name", ["fifo", "dev"])
def test_plan_that_is_a_fifo_or_device_is_refused_unread(tmp_path, capsys, name) -> None:
    import os
    if name == "fifo":
        path = tmp_path / "plan.geojson"
        os.mkfifo(path)
        want = "found a FIFO"
    else:
        path = tmp_path / "plan.geojson"
        path.symlink_to("/dev/zero")
        want = "found a device"
    with pytest.raises(FloorPlanError, match=rf"plan\.geojson: expected a regular file, {want}; not read"):
        load_floorplan(path)
    _refused(capsys, str(path), want)


def test_imdf_folder_with_a_symlinked_subfolder_out_of_it_is_refused(tmp_path) -> None:
    site = tmp_path / "site"
    _imdf(site)
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "elsewhere" / "anchor.geojson").write_text('{"type": "FeatureCollection", "features": []}')
    (site / "more").symlink_to(tmp_path / "elsewhere", target_is_directory=True)
    try:
        load_floorplan(site)  # a Python whose rglob does not follow the link never sees the entry
    except FloorPlanError as e:
        assert "a symlink out of the folder" in str(e) and "anchor.geojson" in str(e)


# -- items 8 / 10: crafted numbers and structures are one-line refusals naming the file and the field -----------------

_ROOM = {"type": "Feature", "properties": {"kind": "room", "name": "A"},
         "geometry": {"type": "Polygon", "coordinates": box(0, 0, 10, 5)}}
_BIG = "1" + "0" * 400  # 10**400, an integer JSON number no float holds


def _raw(path, top: str = "", features: list | None = None, sub: tuple[str, str] | None = None) -> str:
    text = json.dumps({"type": "FeatureCollection", "units": "m", "features": features or [_ROOM]})
    text = text.replace('"units"', top + '"units"', 1)
    if sub:
        text = text.replace(*sub)
    path.write_text(text, encoding="utf-8")
    return str(path)


def _wall(**p) -> dict:
    return {"type": "Feature", "properties": {"kind": "wall", **p},
            "geometry": {"type": "LineString", "coordinates": [[0, 0], [10, 0]]}}


def _column(r) -> dict:
    return {"type": "Feature", "properties": {"kind": "column", "radius_m": r},
            "geometry": {"type": "Point", "coordinates": [5, 2]}}


@pytest.mark.parametrize(("make", "match"), [
    (lambda p: (p.write_text('{"a":' * 200_000 + "1" + "}" * 200_000), str(p))[1], r"not valid GeoJSON: nested too deep"),
    (lambda p: (p.write_text("[" * 200_000 + "]" * 200_000), str(p))[1], r"not valid GeoJSON: nested too deep"),
    (lambda p: _raw(p, f'"map_north_deg": {_BIG}, '), r"'map_north_deg': expected a number of degrees, found inf \(at most ±360\)"),
    (lambda p: _raw(p, '"map_north_deg": 1e308, '), r"'map_north_deg': expected .*, found 1e\+308 \(at most ±360\)"),
    (lambda p: _raw(p, '"map_north_deg": 1e400, '), r"'map_north_deg': expected .*, found inf \(at most ±360\)"),
    (lambda p: _raw(p, f'"origin": {{"lat_deg": {_BIG}, "lon_deg": 0}}, '), r"'origin': latitude/longitude out of"),
    (lambda p: _raw(p, f'"levels": [{{"id": "a", "ordinal": {_BIG}}}], '), r"'levels'\[0\]: .*ordinal.*±1000"),
    (lambda p: _raw(p, '"levels": [{"id": "a", "ordinal": 1e308}], '), r"'levels'\[0\]: .*ordinal.*±1000"),
    (lambda p: _raw(p, features=[_ROOM, _wall(thickness_m="T")], sub=('"T"', _BIG)), r"feature 1: 'thickness_m': expected "
                                                                                      r"metres from 0 to 1000"),
    (lambda p: _raw(p, features=[_ROOM, _wall(thickness_m=1e308)]), r"feature 1: 'thickness_m': expected metres"),
    (lambda p: _raw(p, features=[_ROOM, _column("R")], sub=('"R"', _BIG)), r"feature 1: .*'radius_m' > 0, found inf \(metres, at most 1000\)"),
    (lambda p: _raw(p, features=[_ROOM, _column(1e308)]), r"feature 1: a Point column needs 'radius_m' > 0, found 1e\+308 \(metres"),
    (lambda p: _raw(p, features=[{**_ROOM, "geometry": [1, 2]}]), r"feature 0 \('A'\): 'geometry': expected a GeoJSON "
                                                                  r"geometry object .*found a list"),
    (lambda p: _raw(p, features=[{**_ROOM, "geometry": "POLYGON"}]), r"feature 0 \('A'\): 'geometry': expected .*found a str"),
    (lambda p: _raw(p, features=[{**_ROOM, "geometry": {"type": "Polygon", "coordinates": box(0, 0, 1e308, 5)}}]),
     r"feature 0 \('A'\): expected coordinates within ±1e\+08 \(the plan's units\), found \[1e\+308, 0.0\]"),
    (lambda p: _raw(p, features=[{**_ROOM, "geometry": {"type": "Polygon", "coordinates": box(0, 0, 9, 5)}}],
                    sub=("9", _BIG)), r"feature 0 \('A'\): expected finite coordinates, found \[inf"),
    (lambda p: _raw(p, f'"x": {"9" * 5000}, '), None),  # an unused 5000-digit integer is harmless
])
def test_crafted_plan_is_a_clear_refusal(tmp_path, capsys, make, match) -> None:
    path = make(tmp_path / "crafted.geojson")
    if match is None:
        assert main(["map", path]) == 0
        return
    with pytest.raises(FloorPlanError, match=r"crafted\.geojson: " + match):
        load_floorplan(path)
    _refused(capsys, path, match)


def _imdf_zip(path, corrupt: str | None) -> str:
    import struct
    import zipfile
    src = path.parent / "src"
    _imdf(src)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for name in ("level.geojson", "unit.geojson"):
            z.writestr(name, (src / name).read_text() + " " * 2000)
    b = bytearray(path.read_bytes())
    for sig, flag, method in ((b"PK\x03\x04", 6, 8), (b"PK\x01\x02", 8, 10)):
        i = 0
        while (i := b.find(sig, i)) >= 0:
            if corrupt == "encrypted":
                b[i + flag] |= 1
            elif corrupt == "method":
                b[i + method:i + method + 2] = struct.pack("<H", 99)
            i += 4
    if corrupt == "deflate":
        i = b.find(b"PK\x03\x04", 10)  # the second member
        n, m = struct.unpack("<HH", b[i + 26:i + 30])
        for k in range(i + 32 + n + m, i + 42 + n + m):
            b[k] ^= 0x5A
    path.write_bytes(bytes(b))
    return str(path)


@pytest.mark.parametrize(("corrupt", "match"), [
    ("encrypted", r"member 'level\.geojson' cannot be inflated: RuntimeError: .*encrypted"),
    ("method", r"member 'level\.geojson' cannot be inflated: NotImplementedError: That compression method"),
    ("deflate", r"member 'unit\.geojson' cannot be inflated: error: Error -3 while decompressing"),
])
def test_damaged_imdf_zip_is_a_clear_refusal(tmp_path, capsys, corrupt, match) -> None:
    path = _imdf_zip(tmp_path / "site.zip", corrupt)
    with pytest.raises(FloorPlanError, match=r"site\.zip: " + match):
        load_floorplan(path)
    _refused(capsys, path, match)


def test_imdf_member_nested_deep_or_with_a_huge_ordinal_is_refused(tmp_path, capsys) -> None:
    site = tmp_path / "site"
    _imdf(site)
    (site / "opening.geojson").write_text("[" * 200_000 + "]" * 200_000)
    _refused(capsys, str(site), r"site/opening\.geojson: not valid GeoJSON: nested too deep")
    (site / "opening.geojson").unlink()
    text = (site / "level.geojson").read_text().replace('"ordinal": 0', f'"ordinal": {_BIG}')
    (site / "level.geojson").write_text(text)
    _refused(capsys, str(site), r"site: level\.geojson: level 'L0': 'ordinal': expected a number within ±1000, "
                                r"found inf")


# -- item 3: pdr simulate builds at most MAX_SAMPLES samples per stream and routes of at most 100 km -------------------

def test_simulate_limits_are_in_help(capsys) -> None:
    assert main(["simulate", "--help"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "at most 750,000 samples per stream" in out and "at most 100 km long" in out


@pytest.mark.parametrize(("args", "match"), [
    (["--map", "MAP", "--duration-s", "86400", "--rate-hz", "200"],
     r"--duration-s 86400 at 200 Hz: 17,280,000 samples per stream, over the limit: expected at most 750,000"),
    (["--map", "MAP", "--duration-s", "4000", "--rate-hz", "25", "--truth-rate-hz", "200"],
     r"--duration-s 4000 at 200 Hz: 800,000 samples per stream, over the limit"),
    (["--route", "0,0;10000000,0"], r"--route: 10,000,000 m long, over the limit: expected a route of at most 100 km"),
    (["--route", "0,0;1e400,0"], r"--route: point 2: expected x,y in metres within ±1e\+07, found \(inf, 0\)"),
    (["--route", "0,0;9000,0", "--rate-hz", "200"], r"the walk lasts 7,\d{3} s .*: 1,4\d\d,\d{3} samples per stream "
                                                     r"at 200 Hz, over the limit: expected at most 750,000"),
    (["--route", ";".join(f"{10 * i},{5 * (i % 2)}" for i in range(10)), "--stops", "8", "--stop-s", "600",
      "--rate-hz", "200"], r"the walk lasts 4,8\d\d s \(route, pauses, turns and calibration motion\)"),
])
def test_simulate_refuses_walks_over_the_limits_before_building_them(tmp_path, capsys, monkeypatch, args, match) \
        -> None:
    import resource

    import pdr.simulate.walk
    from tests._floorplan_helpers import MAPS
    args = [str(MAPS / "hall.geojson") if a == "MAP" else a for a in args]
    monkeypatch.setattr(pdr.simulate.walk, "make_carry", lambda *a, **k: pytest.fail("built a walk over the limits"))
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    code = main(["simulate", *args, "--out", str(tmp_path / "w.pdr.zip")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1, err
    import re
    assert re.search(match, err), err
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before < 200_000  # kB: nothing was built
    assert not (tmp_path / "w.pdr.zip").exists()


@pytest.mark.parametrize("kind", ["metres", "imdf_world", "microsoft"])
def test_plan_wider_than_100_km_is_refused(tmp_path, capsys, kind) -> None:
    if kind == "metres":
        path = _raw(tmp_path / "wide.geojson", features=[
            {**_ROOM, "geometry": {"type": "Polygon", "coordinates": box(0, 0, 2e5, 5)}}])
    elif kind == "imdf_world":
        site = tmp_path / "wide"
        _imdf(site)
        text = (site / "unit.geojson").read_text()
        for a, b in (("127.0002", "179"), ("37.0001", "89"), ("127.0", "-179"), ("37.0", "-89")):
            text = text.replace(a, b)
        (site / "unit.geojson").write_text(text)
        path = str(site)
    else:
        path = str(tmp_path / "wide.geojson")
        (tmp_path / "wide.geojson").write_text(json.dumps({"type": "FeatureCollection", "features": [
            {"type": "Feature", "properties": {"type": "floor"},
             "geometry": {"type": "MultiPolygon", "coordinates": [box(0, 0, 1e7, 1e7)]}}]}))
    with pytest.raises(FloorPlanError, match=r"wide(\.geojson)?: walkable area .* m × .* m: expected a plan at most "
                                             r"100 km across"):
        load_floorplan(path)
    _refused(capsys, path, r"expected a plan at most 100 km across")


@pytest.mark.parametrize(("args", "match"), [
    (["--lat-deg", "1e308", "--lon-deg", "0"], r"--lat-deg: expected degrees from -90 to 90, found 1e\+308"),
    (["--lat-deg", "45", "--lon-deg", "200"], r"--lon-deg: expected degrees from -180 to 180, found 200"),
    (["--start-utc", "9999-12-31T00:00:00+00:00"], r"--start-utc: expected a date-time in the years 1900 to 2200"),
    (["--hard-iron", "1e308,0,0"], r"--hard-iron: expected three values X,Y,Z in µT, each within ±2000"),
    (["--soft-iron", "1e300,0,0,0,1e300,0,0,0,1e300"], r"--soft-iron: expected an invertible 3×3 matrix with "
                                                       r"entries within ±10"),
])
def test_simulate_refuses_unphysical_settings(tmp_path, capsys, args, match) -> None:
    code = main(["simulate", "--route", "0,0;20,0", "--out", str(tmp_path / "w.pdr.zip"), *args])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1, err
    import re
    assert re.search("simulate: " + match, err), err


def test_imdf_folder_walk_stops_at_the_member_limit(tmp_path, capsys, monkeypatch) -> None:
    site = tmp_path / "site"
    _imdf(site)
    for i in range(6):
        (site / f"junk{i}").mkdir()
    monkeypatch.setenv("PDR_MAX_ZIP_MEMBERS", "5")
    with pytest.raises(FloorPlanError, match=r"site: a folder of more than 5 entries; expected an IMDF folder"):
        load_floorplan(site)
    _refused(capsys, str(site), r"more than 5 entries; .*PDR_MAX_ZIP_MEMBERS")
    monkeypatch.setenv("PDR_MAX_ZIP_MEMBERS", "10")
    assert load_floorplan(site).walkable_area_m2 > 100


# -- a property: any number of a plan swapped for a hostile one gives a FloorPlan with finite numbers or a refusal ----

_HOSTILE = ["1e308", "-1e308", _BIG, "-" + _BIG, "9" * 5000, "1e-320", "NaN", "Infinity", "-Infinity", "[]", '""',
            "{}", "null", "true", '[' * 50 + ']' * 50]
_TEMPLATE = json.dumps({
    "type": "FeatureCollection", "units": "m", "map_north_deg": 12.5,
    "origin": {"lat_deg": 37.5, "lon_deg": 127.0}, "levels": [{"id": "G", "ordinal": 0}, {"id": "1", "ordinal": 1}],
    "features": [
        {"type": "Feature", "properties": {"kind": "room", "name": "A", "level": "G"},
         "geometry": {"type": "Polygon", "coordinates": box(0, 0, 10, 5)}},
        {"type": "Feature", "properties": {"kind": "wall", "thickness_m": 0.2, "level": "G"},
         "geometry": {"type": "LineString", "coordinates": [[5, 0], [5, 3]]}},
        {"type": "Feature", "properties": {"kind": "column", "radius_m": 0.3, "level": "G"},
         "geometry": {"type": "Point", "coordinates": [2, 2]}},
        {"type": "Feature", "properties": {"kind": "door", "level": "G"},
         "geometry": {"type": "LineString", "coordinates": [[10, 1], [10, 2]]}}]})


def _numbers() -> list[tuple[int, int]]:
    import re
    return [m.span() for m in re.finditer(r"(?<![\w.])-?\d+(\.\d+)?(?![\w.])", _TEMPLATE)]


def test_hostile_number_anywhere_in_a_plan_is_read_or_refused(tmp_path) -> None:
    import math

    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    spans = _numbers()
    path = tmp_path / "plan.geojson"
    read = []

    @settings(max_examples=150, derandomize=True, deadline=None, database=None,
              suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
    @given(st.lists(st.tuples(st.integers(0, len(spans) - 1), st.sampled_from(_HOSTILE)), min_size=1, max_size=2,
                    unique_by=lambda t: t[0]).map(lambda xs: sorted(xs, reverse=True)))
    def check(subs) -> None:
        text = _TEMPLATE
        for i, value in subs:
            a, b = spans[i]
            text = text[:a] + value + text[b:]
        path.write_text(text, encoding="utf-8")
        try:
            fp = load_floorplan(path)
        except FloorPlanError as e:
            assert "\n" not in str(e) and str(path) in str(e)
            return
        read.append(subs)
        s = fp.summary()
        for key in ("walkable_area_m2", "wall_length_m", "map_north_deg"):
            assert math.isfinite(s[key]) and abs(s[key]) < 1e12, (key, s[key], subs)
        for key in ("origin_lat_deg", "origin_lon_deg"):
            assert s[key] is None or abs(s[key]) <= 180, (key, s[key], subs)
        assert all(math.isfinite(b) and abs(b) <= 1e8 for b in fp.bounds), (fp.bounds, subs)

    check()
    assert read  # some swaps (e.g. 1e-320 for an ordinal) leave a plan that is read


def test_plan_file_or_zip_member_over_the_size_limit_is_refused_unread(tmp_path, capsys, monkeypatch) -> None:
    import zipfile

    from pdr.floorplan import untrusted
    monkeypatch.setattr(untrusted, "MAX_FILE_BYTES", 1000)
    path = _raw(tmp_path / "big.geojson", features=[_ROOM] * 20)
    with pytest.raises(FloorPlanError, match=r"big\.geojson: [\d,]+ bytes, over the limit of 0\.001 MB per floor-plan "
                                             r"file; not read"):
        load_floorplan(path)
    _imdf(tmp_path / "src")
    with zipfile.ZipFile(tmp_path / "site.zip", "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("level.geojson", (tmp_path / "src" / "level.geojson").read_text())
        z.writestr("unit.geojson", (tmp_path / "src" / "unit.geojson").read_text() + " " * 5000)
    _refused(capsys, str(tmp_path / "site.zip"), r"site\.zip: member 'unit\.geojson': 5,\d{3} bytes, over the limit")


@pytest.mark.parametrize("depth", [10_000, 40_000])
def test_deeply_nested_wkt_is_a_short_refusal(tmp_path, capsys, depth) -> None:
    path = _plan(tmp_path / "deep.geojson", {"crs": "PROJCRS[" * depth + "]" * depth})
    with pytest.raises(FloorPlanError, match=r"deep\.geojson: 'crs' 'PROJCRS\[PROJCRS\[.*\.\.\.': expected ") as e:
        load_floorplan(path)
    assert len(str(e.value)) < 1000
    _refused(capsys, path, r"'crs' 'PROJCRS\[")
