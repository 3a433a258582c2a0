"""One config tree (issue 18): the pipeline's heading step options are a ProviderConfig in PipelineConfig.heading."""

from __future__ import annotations

import dataclasses
import warnings

import pytest

from pdr.calibration.online import RefineConfig
from pdr.errors import ConfigError
from pdr.heading.fusion import FusionConfig
from pdr.heading.provider import ProviderConfig
from pdr.heading.sources import HeadingContext, provider_config_for
from pdr.pipeline.config import PipelineConfig


def test_the_pipeline_holds_the_providers_config():
    cfg = PipelineConfig()
    assert isinstance(cfg.heading, ProviderConfig)
    # the pipeline smooths by default; the provider (streaming) does not
    assert cfg.heading.fusion.smooth and not ProviderConfig().fusion.smooth
    assert cfg.fusion is cfg.heading.fusion and cfg.refine_calibration
    off = cfg.with_heading(refine=None)
    assert not off.refine_calibration and cfg.refine_calibration  # frozen: a copy


def test_per_recording_options_are_the_pipelines_not_the_steps():
    for name, value in (("map_north_deg", 3.0), ("declination_deg", 1.0), ("magnetometer", "raw"),
                        ("heading_offset_deg", 2.0), ("apply_declination", False)):
        with pytest.raises(ConfigError, match=rf"pipeline\.heading\.{name}: set per recording"):
            PipelineConfig(heading=ProviderConfig(**{name: value}))
    with pytest.raises(ConfigError, match="expected a ProviderConfig, found dict"):
        PipelineConfig(heading={"fusion": None})


def test_the_recording_fills_in_its_own(tmp_path):
    import datetime as dt

    cfg = PipelineConfig(declination=4.5, map_north_deg=-12.0).with_heading(
        fusion=FusionConfig(sigma_compass_deg=7.0), refine=None)
    when = dt.datetime(2024, 5, 1, tzinfo=dt.timezone.utc)
    ctx = HeadingContext(trace=None, t_s=None, up=None, fs_hz=100.0, config=cfg, calibration=None, floorplan=None,
                         place=(30.0, 120.0), when_utc=when, axis_device=(0.0, 0.0, 1.0), where="t")
    pc = provider_config_for(ctx)
    assert pc.fusion.sigma_compass_deg == 7.0 and pc.refine is None      # from the tree, whole
    assert (pc.declination_deg, pc.map_north_deg, pc.when_utc, pc.axis_device) == (4.5, -12.0, when, (0.0, 0.0, 1.0))
    assert pc.apply_declination and pc.reorder_window_s == 0.0
    assert dataclasses.replace(pc, when_utc=None, declination_deg=None, map_north_deg=None, axis_device=None,
                               reorder_window_s=cfg.heading.reorder_window_s) == cfg.heading
    none = provider_config_for(dataclasses.replace(ctx, config=cfg.replace(declination=None)))
    assert none.declination_deg is None and not none.apply_declination


def test_the_old_keywords_still_work_and_warn():
    with pytest.warns(DeprecationWarning, match="PipelineConfig.heading"):
        a = PipelineConfig(fusion=FusionConfig(smooth=False), refine_calibration=False)
    assert not a.heading.fusion.smooth and a.heading.refine is None
    with pytest.warns(DeprecationWarning):
        b = PipelineConfig().replace(refine_calibration=False, heading_source="compass")
    assert b.heading.refine is None and b.heading_source == "compass"
    with pytest.warns(DeprecationWarning):
        c = b.replace(refine_calibration=True)
    assert c.heading.refine == RefineConfig()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        PipelineConfig().replace(heading_source="gyro")  # the new spelling: no warning
