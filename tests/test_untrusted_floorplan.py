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
