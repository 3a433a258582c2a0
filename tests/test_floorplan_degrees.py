"""A plan in longitude/latitude degrees that says metres is refused with the numbers (issue 19, item 4)."""

from __future__ import annotations

import json

import pytest

from pdr.errors import FloorPlanError
from pdr.floorplan import load_floorplan

SQUARE_DEG = [[120.1012, 30.2101], [120.1030, 30.2101], [120.1030, 30.2115], [120.1012, 30.2115], [120.1012, 30.2101]]


def _plan(tmp_path, units, ring):
    p = tmp_path / "plan.geojson"
    p.write_text(json.dumps({"type": "FeatureCollection", "units": units, "features": [
        {"type": "Feature", "properties": {"kind": "hall"}, "geometry": {"type": "Polygon", "coordinates": [ring]}}]}))
    return p


@pytest.mark.parametrize("units", ["m", "ft"])
def test_degrees_said_to_be_metres_are_refused(tmp_path, units):
    with pytest.raises(FloorPlanError, match=r"look like longitude/latitude degrees \(x 120\.101200\.\.120\.103000, "
                                             r"y 30\.210100\.\.30\.211500.*give \"units\": \"deg\""):
        load_floorplan(_plan(tmp_path, units, SQUARE_DEG))


def test_the_same_plan_in_degrees_reads_as_a_building(tmp_path):
    fp = load_floorplan(_plan(tmp_path, "deg", SQUARE_DEG))
    b = fp.bounds
    assert 150 < b[2] - b[0] < 200 and 140 < b[3] - b[1] < 170  # 0.0018° of longitude at 30° N ≈ 173 m


def test_a_small_plan_in_metres_is_not_taken_for_degrees(tmp_path):
    fp = load_floorplan(_plan(tmp_path, "m", [[0, 0], [3, 0], [3, 2], [0, 2], [0, 0]]))
    assert fp.bounds == (0.0, 0.0, 3.0, 2.0)
