"""pdr.geomag against the official WMM2025 test values (WMM2025 technical report, Table 6)."""

from __future__ import annotations

import datetime as dt

import pytest

from pdr.errors import TraceError
from pdr.geomag import decimal_year, earth_field

# year, height km, lat, lon, X, Y, Z, H, F (nT), I, D (deg): NOAA/BGS WMM2025 report, Table 6
# (the file WMM2025_TEST_VALUES.txt published with the model).
WMM2025_TABLE6 = [
    (2025.0, 0.0, 80.0, 0.0, 6521.6, 145.9, 54791.5, 6523.2, 55178.5, 83.21, 1.28),
    (2025.0, 0.0, 0.0, 120.0, 39677.8, -109.6, -10580.2, 39677.9, 41064.3, -14.93, -0.16),
    (2025.0, 0.0, -80.0, 240.0, 6117.5, 15751.9, -52022.5, 16898.1, 54698.2, -72.00, 68.78),
    (2025.0, 100.0, 80.0, 0.0, 6216.0, 92.4, 52598.8, 6216.7, 52964.9, 83.26, 0.85),
    (2025.0, 100.0, 0.0, 120.0, 37688.6, -96.2, -10152.1, 37688.7, 39032.1, -15.08, -0.15),
    (2025.0, 100.0, -80.0, 240.0, 5907.6, 14780.3, -49540.7, 15917.1, 52035.0, -72.19, 68.21),
    (2027.5, 0.0, 80.0, 0.0, 6500.8, 294.5, 54869.4, 6507.5, 55253.9, 83.24, 2.59),
    (2027.5, 0.0, 0.0, 120.0, 39701.6, -167.4, -10381.8, 39702.0, 41036.9, -14.65, -0.24),
    (2027.5, 0.0, -80.0, 240.0, 6200.7, 15730.3, -51783.7, 16908.3, 54474.2, -71.92, 68.49),
    (2027.5, 100.0, 80.0, 0.0, 6196.7, 233.8, 52670.5, 6201.1, 53034.3, 83.29, 2.16),
    (2027.5, 100.0, 0.0, 120.0, 37711.5, -148.7, -9969.8, 37711.8, 39007.4, -14.81, -0.23),
    (2027.5, 100.0, -80.0, 240.0, 5984.0, 14760.1, -49317.7, 15927.0, 51825.7, -72.10, 67.93),
]


@pytest.mark.parametrize("row", WMM2025_TABLE6, ids=[f"{r[0]}-{r[1]:g}km-{r[2]:g}-{r[3]:g}" for r in WMM2025_TABLE6])
def test_wmm2025_official_test_values(row):
    year, h_km, lat, lon, x, y, z, h, f, inc, dec = row
    e = earth_field(lat, lon, year, alt_m=h_km * 1000.0)
    assert e.model == "WMM-2025"
    assert e.declination_deg == pytest.approx(dec, abs=0.01)
    assert e.inclination_deg == pytest.approx(inc, abs=0.01)
    assert e.total_ut == pytest.approx(f / 1000.0, abs=0.0002)  # 0.2 nT
    assert e.horizontal_ut == pytest.approx(h / 1000.0, abs=0.0002)
    assert e.down_ut == pytest.approx(z / 1000.0, abs=0.0002)
    east, north, up = e.enu_ut
    assert north == pytest.approx(x / 1000.0, abs=0.0005) and east == pytest.approx(y / 1000.0, abs=0.0005)
    assert up == pytest.approx(-z / 1000.0, abs=0.0002)


def test_seoul_december_2026():
    e = earth_field(37.5665, 126.9780, dt.datetime(2026, 12, 14, tzinfo=dt.timezone.utc))
    assert e.declination_deg == pytest.approx(-9.0, abs=0.15)
    assert 45.0 < e.total_ut < 55.0 and 50.0 < e.inclination_deg < 57.0


def test_epoch_chosen_by_date():
    assert earth_field(30.3, 120.1, dt.date(2019, 11, 24)).model == "WMM-2015v2"
    assert earth_field(30.3, 120.1, dt.date(2021, 6, 1)).model == "WMM-2020"
    assert decimal_year(dt.date(2027, 7, 2)) == pytest.approx(2027.5, abs=0.002)


def test_outside_the_models_span_raises_unless_allowed():
    with pytest.raises(TraceError, match=r"expected a date within the World Magnetic Model's span 2010-2030, found 2031"):
        earth_field(37.5, 127.0, 2031.2)
    with pytest.raises(TraceError, match="found 2009"):
        earth_field(37.5, 127.0, dt.date(2009, 5, 1))
    e = earth_field(37.5, 127.0, 2031.2, allow_outside=True)
    assert e.extrapolated and e.model == "WMM-2025"
    with pytest.raises(TraceError, match="latitude"):
        earth_field(91.0, 0.0, 2026.0)
