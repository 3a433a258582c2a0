"""accuracy_deg calibrated (issue 22): the filter's σ scaled for the device heading, the holding spread added per step."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pdr.errors import ConfigError
from pdr.heading.fusion import FusionConfig
from pdr.heading.provider import HeadingProvider, ProviderConfig
from pdr.io import read_trace
from pdr.pipeline.run import PipelineConfig, run_pipeline
from pdr.resources import traces_dir


def _accuracies(scale: float) -> np.ndarray:
    cfg = ProviderConfig(reorder_window_s=0.0, fusion=dataclasses.replace(FusionConfig(), accuracy_scale=scale))
    p, out = HeadingProvider(cfg), []
    for i in range(600):  # flat, still, magnetic east: the filter's σ settles
        t = i * 0.01
        p.update(t, acc=(0.0, 0.0, 9.81), mag=(-20.0, 0.0, -40.0))
        e = p.update(t, gyro=(0.0, 0.0, 0.0))
        if e is not None:
            out.append(e.accuracy_deg)
    return np.array(out)


def test_the_device_accuracy_is_the_filters_sigma_times_the_scale():
    own, scaled = _accuracies(1.0), _accuracies(0.38)
    known = own < 180.0
    assert known.sum() > 100 and np.array_equal(own >= 180.0, scaled >= 180.0)  # 180: no north yet, unscaled
    np.testing.assert_allclose(scaled[known], 0.38 * own[known], rtol=1e-12)
    with pytest.raises(ConfigError, match="accuracy_scale"):
        FusionConfig(accuracy_scale=0.0)


def test_each_steps_walking_sigma_adds_the_holding_spread_in_quadrature():
    tr = read_trace(traces_dir() / "hall_hand.pdr.zip")
    a = run_pipeline(tr, PipelineConfig(walking_sigma_deg=0.0))
    b = run_pipeline(tr, PipelineConfig())
    sa, sb = np.asarray(a.heading_sigma_deg), np.asarray(b.heading_sigma_deg)
    known = sa < 180.0
    assert known.any()
    np.testing.assert_allclose(sb[known], np.hypot(sa[known], PipelineConfig().walking_sigma_deg), rtol=1e-12)
    np.testing.assert_allclose(a.heading_deg, b.heading_deg)  # the headings themselves do not change
    with pytest.raises(ConfigError, match="walking_sigma_deg"):
        PipelineConfig(walking_sigma_deg=-1.0)
