"""Which north: declination (WMM), meridian convergence (pyproj, sign locked by finite differences), map north."""

from __future__ import annotations

import datetime as dt

import numpy as np
import pytest

from pdr.errors import ConfigError
from pdr.frames import angle_diff_deg
from pdr.heading.reference import (
    HeadingReference,
    declination_deg,
    grid_to_true_deg,
    magnetic_to_true_deg,
    map_to_true_deg,
    meridian_convergence_deg,
    true_to_grid_deg,
    true_to_magnetic_deg,
    true_to_map_deg,
)


def _grid_azimuth_of_true_step(lat: float, lon: float, az_true_deg: float, crs: str) -> float:
    """Project a 1 m geodesic step of known true azimuth; its azimuth on the grid (x east, y north)."""
    import pyproj

    geod = pyproj.Geod(ellps="WGS84")
    lon2, lat2, _ = geod.fwd(lon, lat, az_true_deg, 1.0)
    tr = pyproj.Transformer.from_crs("EPSG:4326", crs, always_xy=True)
    x1, y1 = tr.transform(lon, lat)
    x2, y2 = tr.transform(lon2, lat2)
    return float(np.degrees(np.arctan2(x2 - x1, y2 - y1)))


@pytest.mark.parametrize(
    "lat, lon, crs",
    [(37.5665, 126.978, "EPSG:32652"), (37.5665, 130.5, "EPSG:32652"), (-33.9, 151.2, "EPSG:32756"),
     (37.5665, 126.978, "EPSG:5186"), (52.5, 13.4, "EPSG:25833")],
)
def test_grid_heading_sign_by_finite_differences(lat, lon, crs):
    conv = float(meridian_convergence_deg(lat, lon, crs))
    for az in (0.0, 37.0, 90.0, 211.0):
        want = _grid_azimuth_of_true_step(lat, lon, az, crs)
        got = true_to_grid_deg(az, conv)
        assert abs(angle_diff_deg(got, want)) < 1e-3, (az, got, want, conv)
        assert abs(angle_diff_deg(grid_to_true_deg(got, conv), az)) < 1e-9


def test_convergence_sign_east_of_the_central_meridian_is_positive():
    assert meridian_convergence_deg(37.5, 130.5, "EPSG:32652") > 0  # zone 52: CM 129°E
    assert meridian_convergence_deg(37.5, 127.5, "EPSG:32652") < 0


def test_declination_seoul_and_true_heading():
    d = declination_deg(37.5665, 126.9780, dt.date(2026, 12, 1))
    assert d == pytest.approx(-9.0, abs=0.15)
    assert float(magnetic_to_true_deg(5.0, d)) == pytest.approx(5.0 + d + 360.0)
    assert float(true_to_magnetic_deg(magnetic_to_true_deg(123.0, d), d)) == pytest.approx(123.0)


def test_map_north():
    assert float(true_to_map_deg(10.0, 30.0)) == pytest.approx(340.0)
    assert float(map_to_true_deg(340.0, 30.0)) == pytest.approx(10.0)


def test_heading_reference_chain():
    ref = HeadingReference.for_place(37.5665, 126.978, dt.date(2026, 12, 1), crs="EPSG:32652", map_north_deg=12.0)
    h = np.array([0.0, 90.0, 359.5])
    true = ref.convert(h, "magnetic", "true")
    np.testing.assert_allclose(angle_diff_deg(true, h + ref.declination_deg), 0, atol=1e-9)
    grid = ref.convert(h, "magnetic", "grid")
    np.testing.assert_allclose(angle_diff_deg(grid, true - ref.convergence_deg), 0, atol=1e-9)
    mp = ref.convert(h, "magnetic", "map")
    np.testing.assert_allclose(angle_diff_deg(mp, true - 12.0), 0, atol=1e-9)
    np.testing.assert_allclose(angle_diff_deg(ref.convert(mp, "map", "magnetic"), h), 0, atol=1e-9)
    assert ref.source.startswith("WMM")


def test_errors():
    with pytest.raises(ConfigError, match="projected"):
        meridian_convergence_deg(37.0, 127.0, "EPSG:4326")
    with pytest.raises(ConfigError, match="convergence_deg is unknown"):
        HeadingReference(declination_deg=-9.0).convert(10.0, "magnetic", "grid")
    with pytest.raises(ConfigError, match="expected one of"):
        HeadingReference().convert(10.0, "compass", "true")


# -- issue 13 item 7 on the library path: for_place(crs=...) checks the text before PROJ sees it -----------------------

@pytest.mark.parametrize("crs", ["+init=/etc/passwd:root", "+init=/dev/stdin:x", "+proj=utm +zone=52 +datum=WGS84",
                                 "/etc/passwd", "EPSG:32652 +init=x", "", "   "])
def test_for_place_refuses_a_proj_string_or_path_without_calling_pyproj(monkeypatch, crs):
    import pyproj

    def no_proj(*a, **k):
        raise AssertionError("passed to PROJ")

    for name in ("CRS", "Proj", "Transformer"):
        monkeypatch.setattr(pyproj, name, no_proj)
    monkeypatch.setattr(pyproj.crs.CRS, "from_user_input", no_proj)
    with pytest.raises(ConfigError, match=r"^crs.*expected an authority code such as \"EPSG:32652\".*WKT, or PROJJSON"
                                          r".*found"):
        HeadingReference.for_place(37.5665, 126.978, dt.date(2026, 12, 1), crs=crs)
    with pytest.raises(ConfigError, match="expected an authority code"):
        meridian_convergence_deg(37.5, 127.0, crs)


def test_for_place_names_the_proj_init_string_it_refused():
    with pytest.raises(ConfigError) as e:
        HeadingReference.for_place(37.5665, 126.978, dt.date(2026, 12, 1), crs="+init=/etc/passwd:root")
    msg = str(e.value)
    assert "'+init=/etc/passwd:root'" in msg and "a PROJ string with +init=" in msg and "not passed to PROJ" in msg
    assert "\n" not in msg


@pytest.mark.parametrize("crs", ["EPSG:32652", 32652, "urn:ogc:def:crs:EPSG::32652"])
def test_for_place_accepts_an_authority_code(crs):
    import pyproj

    ref = HeadingReference.for_place(37.5665, 126.978, dt.date(2026, 12, 1), crs=crs)
    want = pyproj.Proj("EPSG:32652").get_factors(126.978, 37.5665).meridian_convergence
    assert ref.convergence_deg == pytest.approx(want, abs=1e-12) and ref.convergence_deg < 0  # west of CM 129°E


def test_for_place_accepts_wkt_and_refuses_other_types():
    import pyproj

    wkt = pyproj.CRS("EPSG:32652").to_wkt()
    ref = HeadingReference.for_place(37.5665, 126.978, dt.date(2026, 12, 1), crs=wkt)
    assert ref.convergence_deg == pytest.approx(float(meridian_convergence_deg(37.5665, 126.978, "EPSG:32652")))
    with pytest.raises(ConfigError, match="expected an EPSG code"):
        meridian_convergence_deg(37.5, 127.0, True)  # a bool is not EPSG:1


def test_one_crs_check_shared_by_the_floor_plan_reader():
    """The floor plan's check is pdr.crs_text's (one copy), not its own."""
    import pdr.crs_text
    import pdr.floorplan.crs as fcrs

    assert fcrs.check_crs_text is pdr.crs_text.check_crs_text
    assert not hasattr(fcrs, "_accepted_crs") and not hasattr(fcrs, "_EMBEDDED")
