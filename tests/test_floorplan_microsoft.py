"""The Microsoft Indoor Location site1/F1 map (../shared/data; skipped when absent)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from pdr.floorplan import find_microsoft_map, load_floorplan


@pytest.fixture(scope="module")
def f1(shared_data):
    return shared_data / "ms-site1-f1" / "site1" / "F1"


@pytest.fixture(scope="module")
def plan(f1):
    return load_floorplan(f1 / "geojson_map.json")


def _waypoints(path) -> np.ndarray:
    rows = [ln.split("\t") for ln in path.read_text().splitlines() if "\tTYPE_WAYPOINT\t" in ln]
    return np.array([[float(r[2]), float(r[3])] for r in rows])


def test_all_waypoints_walkable(f1, plan) -> None:
    traces = sorted((f1 / "path_data_files").glob("*.txt"))
    assert len(traces) == 30
    wp = [_waypoints(t) for t in traces]
    xy = np.concatenate(wp)
    assert len(xy) == 229
    assert plan.contains_xy(xy[:, 0], xy[:, 1]).all()
    # the surveyors' straight legs between waypoints: most stay in the corridors
    legs = np.concatenate([plan.crossings(w) for w in wp])
    assert len(legs) == 199 and legs.sum() <= 6


def test_frame_matches_floor_info(f1, plan) -> None:
    """The equirectangular rule of SOURCE.txt: the floor bbox is floor_info's width x height.

    (Within 1 mm: floor_info is 1.3e-6 smaller in both axes, a slightly different radius.)
    """
    info = json.loads((f1 / "floor_info.json").read_text())["map_info"]
    doc = json.loads((f1 / "geojson_map.json").read_text())
    floor = next(f for f in doc["features"] if f["properties"].get("type") == "floor")
    c = np.concatenate([np.asarray(r) for poly in floor["geometry"]["coordinates"] for r in poly])
    x, y = plan.lonlat_to_xy(c[:, 0].max(), c[:, 1].max())
    assert float(x) == pytest.approx(info["width"], abs=1e-3)
    assert float(y) == pytest.approx(info["height"], abs=1e-3)
    assert plan.map_north_deg == 0.0 and plan.level == "F1" and plan.name == "site1/F1"
    assert plan.origin_lat_deg == pytest.approx(c[:, 1].min()) and plan.origin_lon_deg == pytest.approx(c[:, 0].min())
    assert 7000 < plan.walkable_area_m2 < 8500
    assert math.isclose(plan.bounds[2], info["width"], abs_tol=3.0)


def test_find_microsoft_map(f1, tmp_path) -> None:
    trace = sorted((f1 / "path_data_files").glob("*.txt"))[0]
    assert find_microsoft_map(trace) == f1 / "geojson_map.json"
    assert find_microsoft_map(tmp_path / "x" / "y.txt") is None


def test_other_floors_load(shared_data) -> None:
    for fl in ("B1", "F2", "F3", "F4"):
        fp = load_floorplan(shared_data / "ms-site1-f1" / "site1" / fl / "geojson_map.json")
        assert fp.level == fl and fp.walkable_area_m2 > 1000


def test_random_route_on_the_mall(plan) -> None:
    r = plan.random_route(np.random.default_rng(5), n_legs=3, cell_m=1.0)
    assert not plan.crossings(r).any()


def test_pdr_map_on_the_mall(f1, capsys) -> None:
    from pdr.cli import main

    assert main(["map", str(f1 / "geojson_map.json"), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["format"] == "microsoft" and rep["all_levels"] == ["F1"] and rep["levels"][0]["doors"] == 0
    assert rep["place"]["origin_lat_deg"] == pytest.approx(30.292467)
    assert main(["map", str(f1 / "geojson_map.json"), "--level", "F9"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no level 'F9'" in err
