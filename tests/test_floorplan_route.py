"""Routes for the simulator: never cross a wall, keep their clearance, go through doors."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from pdr.errors import FloorPlanError
from pdr.floorplan import load_floorplan
from tests._floorplan_helpers import MAPS, box, feat, two_rooms, write_plan


def test_route_through_the_door(tmp_path) -> None:
    fp = load_floorplan(two_rooms(tmp_path / "p.geojson"))
    r = fp.route_between([1.0, 3.5], [9.0, 3.5], clearance_m=0.3)
    assert r[0].tolist() == [1.0, 3.5] and r[-1].tolist() == [9.0, 3.5]
    assert not fp.crossings(r).any()
    line = shapely.LineString(r)
    assert line.intersects(shapely.LineString([(5, 1), (5, 2)]))  # passes the door
    # no longer than the detour via the door centre, more than the straight line
    detour = np.hypot(4, 2) + np.hypot(4, 2)
    assert 8.0 < line.length <= detour + 0.05


def test_route_straight_when_visible(tmp_path) -> None:
    fp = load_floorplan(two_rooms(tmp_path / "p.geojson"))
    assert fp.route_between([1, 1], [4, 3]).tolist() == [[1, 1], [4, 3]]


@pytest.mark.parametrize("name", ["office.geojson", "hall.geojson", "museum.imdf"])
def test_random_routes_never_cross(name: str) -> None:
    fp = load_floorplan(MAPS / name)
    rng = np.random.default_rng(11)
    for _ in range(3):
        r = fp.random_route(rng, n_legs=4, clearance_m=0.3)
        assert r.shape[1] == 2 and len(r) >= 5
        assert not fp.crossings(r).any()
        d = shapely.distance(shapely.LineString(r), shapely.multilinestrings(fp.walls))
        assert d >= 0.3 - 1e-6


def test_office_route_room_to_room() -> None:
    fp = load_floorplan(MAPS / "office.geojson")
    r = fp.route_between([3.5, 15.0], [29.0, 3.0])  # R201 -> Kitchen
    assert not fp.crossings(r).any()
    doors = [d for d in fp.doors if d.name in ("R201 door", "Kitchen door")]
    line = shapely.LineString(r)
    for d in doors:
        assert line.distance(shapely.Point(d.centre_xy)) < d.width_m / 2


def test_unreachable_and_outside(tmp_path) -> None:
    p = write_plan(tmp_path / "islands.geojson", [feat("room", "Polygon", box(0, 0, 4, 4)),
                                                  feat("room", "Polygon", box(10, 0, 14, 4))])
    fp = load_floorplan(p)
    with pytest.raises(FloorPlanError, match=r"not near the walkable area's routes|no route"):
        fp.route_between([1, 1], [12, 2])
    with pytest.raises(FloorPlanError, match=r"route start \(7.00, 2.00\) m is outside the walkable area"):
        fp.route_between([7, 2], [12, 2])
