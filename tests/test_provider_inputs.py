"""The provider takes what a user has (issue 19): a plan's path, and says so when there is no gyroscope."""

from __future__ import annotations

import pytest

from pdr.errors import ConfigError
from pdr.floorplan import load_floorplan
from pdr.heading.provider import HeadingProvider, ProviderConfig
from pdr.resources import maps_dir


def test_a_plans_path_is_a_plan():
    path = maps_dir() / "office.geojson"
    by_path = HeadingProvider(floorplan=str(path))
    by_plan = HeadingProvider(floorplan=load_floorplan(path))
    for other in (by_path, HeadingProvider(floorplan=path)):  # (the model's date is now: seconds apart)
        assert other.reference.map_north_deg == by_plan.reference.map_north_deg == 28.0
        assert other.reference.declination_deg == pytest.approx(by_plan.reference.declination_deg, abs=1e-6)
    with pytest.raises(ConfigError, match="floorplan: expected a FloorPlan or the path of a plan, found int"):
        HeadingProvider(floorplan=3)


def test_no_gyroscope_is_refused_after_two_seconds_not_silently_none():
    p = HeadingProvider(config=ProviderConfig(reorder_window_s=0.0))
    for i in range(200):  # 2 s of acc + mag: still waiting
        assert p.update(i * 0.01, acc=(0.0, 0.0, 9.81), mag=(0.0, 20.0, -40.0)) is None
    with pytest.raises(ConfigError, match=r"expected gyroscope samples .* found 2\.\d s of samples with none"):
        for i in range(200, 260):
            p.update(i * 0.01, acc=(0.0, 0.0, 9.81), mag=(0.0, 20.0, -40.0))
    q = HeadingProvider(config=ProviderConfig(reorder_window_s=0.0))
    q.update(0.0, gyro=(0.0, 0.0, 0.0))
    for i in range(1, 400):  # a gyroscope seen once: acc and mag alone later are fine
        q.update(i * 0.01, acc=(0.0, 0.0, 9.81), mag=(0.0, 20.0, -40.0))
