"""The provider's latency is its reorder window (issue 19: the lag stated and tested)."""

from __future__ import annotations

import numpy as np
import pytest

from pdr.heading.provider import HeadingProvider, ProviderConfig


@pytest.mark.parametrize("window_s", [0.05, 0.0, 0.2])
def test_each_estimate_comes_out_one_reorder_window_after_its_sample(window_s):
    p = HeadingProvider(config=ProviderConfig(reorder_window_s=window_s))
    lags = []
    for i in range(600):
        t = i * 0.01
        out = p.update(t, acc=(0.0, 0.0, 9.81), gyro=(0.0, 0.0, 0.01), mag=(0.0, 20.0, -40.0))
        for e in out if isinstance(out, list) else ([] if out is None else [out]):
            lags.append(t - e.t_s)
    lags = np.asarray(lags)
    assert lags.size > 400  # every sample after the first window gives one
    assert np.all(lags >= window_s - 1e-9) and np.all(lags <= window_s + 0.01 + 1e-9)
