"""Floor plans in a projected CRS ("crs"): grid north, the place, pyproj transforms, errors, the chain."""

from __future__ import annotations

import json

import numpy as np
import pytest
from pyproj import Geod, Transformer

from pdr.calibration import MagCalibration
from pdr.cli import main
from pdr.errors import FloorPlanError
from pdr.floorplan import load_floorplan
from pdr.frames import angle_diff_deg
from pdr.heading.reference import meridian_convergence_deg
from pdr.pipeline.run import PipelineConfig, run_pipeline
from pdr.simulate import SimConfig, simulate_walk
from tests._floorplan_helpers import MAPS, box, feat

GEOD = Geod(ellps="WGS84")
UTM = MAPS / "office_utm52n.geojson"
CORNER = (326700.0, 4152300.0)  # scripts/make_maps.py UTM52N_CORNER


def _plan(path, crs, x0=0.0, y0=0.0, w=30.0, h=20.0, **top) -> str:
    doc = {"type": "FeatureCollection", "crs": crs, **top, "features": [
        feat("room", "Polygon", box(x0, y0, x0 + w, y0 + h), name="A"),
        feat("wall", "LineString", [[x0 + w / 2, y0], [x0 + w / 2, y0 + h / 2]], name="half wall")]}
    path.write_text(json.dumps(doc), encoding="utf-8")
    return str(path)


def test_shipped_utm_plan_is_the_office_on_the_grid() -> None:
    fp, office = load_floorplan(UTM), load_floorplan(MAPS / "office.geojson")
    assert fp.crs == "EPSG:32652" and fp.summary()["crs"] == "EPSG:32652" and office.crs is None
    # local metres = UTM coordinates − the south-west corner: the office's own coordinates
    assert fp.bounds == pytest.approx((0.0, 0.0, 42.0, 18.0), abs=1e-6)
    assert fp.walkable.symmetric_difference(office.walkable).area < 1e-6
    assert len(fp.walls) == len(office.walls) and len(fp.doors) == len(office.doors)
    # origin = the CRS's inverse at the corner; map north = convergence at the centre, clearly non-zero
    lon0, lat0 = Transformer.from_crs("EPSG:32652", "EPSG:4326", always_xy=True).transform(*CORNER)
    assert (fp.origin_lat_deg, fp.origin_lon_deg) == pytest.approx((lat0, lon0), abs=1e-9)
    lonc, latc = fp.xy_to_lonlat(21.0, 9.0)
    conv = float(meridian_convergence_deg(latc, lonc, "EPSG:32652"))
    assert fp.map_north_deg == pytest.approx(conv, abs=1e-9)
    assert -1.3 < fp.map_north_deg < -1.1  # 2° west of zone 52's central meridian (129°E), 37.5°N


def test_grid_north_on_the_plan_has_true_azimuth_of_the_convergence() -> None:
    """The sign: a step due grid north (map +y) has true azimuth = map_north_deg = convergence."""
    fp = load_floorplan(UTM)
    lon, lat = fp.xy_to_lonlat([21.0, 21.0], [9.0, 10.0])
    az, _, dist = GEOD.inv(lon[0], lat[0], lon[1], lat[1])
    assert az == pytest.approx(fp.map_north_deg, abs=1e-4)
    assert dist == pytest.approx(1.0, abs=1e-3)  # grid metres = ground metres to k ≈ 0.99997
    # and the finite-difference construction of tests/test_reference.py: a geodesic step of true azimuth
    # = convergence, projected, points along the grid's +y axis
    lon2, lat2, _ = GEOD.fwd(lon[0], lat[0], fp.map_north_deg, 1.0)
    x, y = fp.lonlat_to_xy([lon[0], lon2], [lat[0], lat2])
    assert np.degrees(np.arctan2(x[1] - x[0], y[1] - y[0])) == pytest.approx(0.0, abs=1e-3)
    # a simulated walk due grid north (corridor -> R201 through its door) walks true azimuth = convergence
    tr = simulate_walk(fp, SimConfig(seed=3, route=((1.5, 8.8), (1.5, 16.0)), duration_s=20.0))
    mid = np.abs(tr.truth.y_m - 12.0) < 1.0
    walk = tr.truth.series["walk_heading_true_deg"][mid]
    assert np.abs(angle_diff_deg(walk, fp.map_north_deg)).max() < 0.5


def test_lonlat_xy_go_through_pyproj() -> None:
    fp = load_floorplan(UTM)
    rng = np.random.default_rng(0)
    x, y = rng.uniform(0, 42, 50), rng.uniform(0, 18, 50)
    lon, lat = fp.xy_to_lonlat(x, y)
    e, n = Transformer.from_crs("EPSG:4326", "EPSG:32652", always_xy=True).transform(lon, lat)
    np.testing.assert_allclose(e - CORNER[0], x, atol=1e-6)
    np.testing.assert_allclose(n - CORNER[1], y, atol=1e-6)
    x2, y2 = fp.lonlat_to_xy(lon, lat)
    np.testing.assert_allclose(np.c_[x2, y2], np.c_[x, y], atol=1e-6)


def test_feet_crs_and_geojson_2008_named_crs(tmp_path) -> None:
    # NAD83 / New York Long Island (ftUS): coordinates in US survey feet, map in metres
    ft = 0.30480060960121924
    p = _plan(tmp_path / "ny.geojson", "EPSG:2263", 987000.0, 212000.0, units="ft")
    fp = load_floorplan(p)
    assert fp.walkable_area_m2 == pytest.approx(30 * 20 * ft * ft, rel=1e-9)
    assert fp.bounds == pytest.approx((0.0, 0.0, 30 * ft, 20 * ft), abs=1e-6)
    lonc, latc = fp.xy_to_lonlat(15 * ft, 10 * ft)
    assert fp.map_north_deg == pytest.approx(float(meridian_convergence_deg(latc, lonc, "EPSG:2263")), abs=1e-9)
    assert 40.5 < fp.origin_lat_deg < 41 and -74.1 < fp.origin_lon_deg < -73.8
    # the GeoJSON-2008 "crs" object; Korea Central Belt 2010, northing-first officially, easting first here
    named = {"type": "name", "properties": {"name": "urn:ogc:def:crs:EPSG::5186"}}
    fp = load_floorplan(_plan(tmp_path / "kr.geojson", named, 202000.0, 551000.0, map_north_deg=0.0212))
    lon, lat = Transformer.from_crs("EPSG:5186", "EPSG:4326", always_xy=True).transform(202000.0, 551000.0)
    assert (fp.origin_lon_deg, fp.origin_lat_deg) == pytest.approx((lon, lat), abs=1e-9)
    assert fp.map_north_deg == pytest.approx(0.0212, abs=0.01) and fp.map_north_deg > 0  # east of 127°E


@pytest.mark.parametrize(("crs", "top", "match"), [
    ("EPSG:4326", {}, r"'crs' 'EPSG:4326': expected a projected CRS .*found Geographic 2D CRS 'WGS 84' in degree"),
    ("EPSG:4978", {}, r"expected a projected CRS .*found Geocentric CRS"),
    ("EPSG:999999", {}, r"'crs' 'EPSG:999999': expected a projected CRS pyproj knows .*found an error"),
    ("EPSG:2065", {}, r"expected easting and northing axes in one length unit, found south in metre, west in metre"),
    (42, {}, r"'crs': expected a projected CRS such as \"EPSG:32652\", found 42"),
    ("EPSG:32652", {"map_north_deg": 0.0}, r"'map_north_deg' 0 contradicts 'crs' 'EPSG:32652', whose meridian "
                                           r"convergence at the plan's centre is -1\.1\d+ deg"),
    ("EPSG:32652", {"units": "ft"}, r"'units' 'ft' contradicts 'crs' 'EPSG:32652', whose axes are in metre"),
    ("EPSG:32652", {"units": "deg"}, r"'units' 'deg' contradicts"),
    ("EPSG:32652", {"origin": {"lat_deg": 37.5, "lon_deg": 127.0}}, r"'origin' .* contradicts 'crs' 'EPSG:32652'"),
])
def test_bad_crs_is_one_error_naming_the_file(tmp_path, crs, top, match) -> None:
    p = _plan(tmp_path / "bad.geojson", crs, *CORNER, **top)
    with pytest.raises(FloorPlanError, match=match) as ei:
        load_floorplan(p)
    assert str(ei.value).startswith(p + ": ")


def test_agreeing_members_are_accepted(tmp_path) -> None:
    fp0 = load_floorplan(_plan(tmp_path / "a.geojson", "EPSG:32652", *CORNER))
    fp = load_floorplan(_plan(tmp_path / "b.geojson", "EPSG:32652", *CORNER, units="m",
                              map_north_deg=fp0.map_north_deg + 360.005,
                              origin={"lat_deg": fp0.origin_lat_deg, "lon_deg": fp0.origin_lon_deg + 1e-6}))
    assert fp.map_north_deg == fp0.map_north_deg and fp.origin_lat_deg == fp0.origin_lat_deg
    with pytest.raises(FloorPlanError, match="contradicts"):
        load_floorplan(_plan(tmp_path / "c.geojson", "EPSG:32652", *CORNER, map_north_deg=fp0.map_north_deg + 0.02))


def test_pdr_map_prints_crs_and_convergence(tmp_path, capsys) -> None:
    assert main(["map", str(UTM)]) == 0
    out = capsys.readouterr().out
    assert "crs: EPSG:32652 (WGS 84 / UTM zone 52N, metre); +y = grid north, meridian convergence -1.19" in out
    assert main(["map", str(UTM), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["crs"]["crs"] == "EPSG:32652" and rep["crs"]["unit_m"] == 1.0
    assert rep["crs"]["meridian_convergence_deg"] == rep["map_north_deg"] == pytest.approx(-1.1937, abs=1e-3)
    assert main(["map", str(MAPS / "office.geojson"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["crs"] is None
    bad = _plan(tmp_path / "geo.geojson", "EPSG:4326", 127.0, 37.5, 0.001, 0.001)
    assert main(["map", bad]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and bad in err[0] and "expected a projected CRS" in err[0]


def _median_error(fp, seed: int) -> tuple[float, float, dict]:
    """Median of (track heading − truth's map heading) and of (track − truth with the convergence's sign flipped)."""
    tr = simulate_walk(fp, SimConfig(seed=seed, duration_s=60.0, hard_iron_ut=(0.0, 0.0, 0.0),
                                     soft_iron=((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
                                     os_calibration=False))
    cal = MagCalibration(method="identity", hard_iron_ut=np.zeros(3), soft_iron=np.eye(3))
    res = run_pipeline(tr, PipelineConfig(), fp, calibration=cal)
    assert res.heading_reference == "grid"
    w = np.degrees(np.interp(res.t_s, tr.truth.t_s, np.unwrap(np.radians(tr.truth.series["walk_heading_true_deg"]))))
    right = float(np.median(angle_diff_deg(res.heading_deg, w - fp.map_north_deg)))
    flipped = float(np.median(angle_diff_deg(res.heading_deg, w + fp.map_north_deg)))
    return right, flipped, res.info


def test_declination_and_convergence_chain_through_the_pipeline() -> None:
    """Same walk (seed) on the office and on its UTM copy: the grid heading is as good as the map one."""
    utm, office = load_floorplan(UTM), load_floorplan(MAPS / "office.geojson")
    for seed in (1, 2, 3, 4):
        e_office, _, _ = _median_error(office, seed)
        e_utm, e_flip, info = _median_error(utm, seed)
        assert info["map_north_deg"] == utm.map_north_deg
        assert info["declination_deg"] == pytest.approx(-9.0, abs=0.2)  # Seoul, WMM: applied before the grid
        assert abs(e_utm) < 2.0, (seed, e_utm)
        # the two maps turn the same route differently against the field and its dipoles, so the
        # walks' own errors differ a little (0.03-0.53 deg for seeds 1-4); a flipped sign is 2.4 deg off
        assert abs(e_utm - e_office) < 0.8, (seed, e_utm, e_office)
        assert abs(e_flip - e_office) > 2.0, (seed, e_flip, e_office)  # a wrong sign would be seen
