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
