"""Trace.slice_relative: the CLI's --t0/--t1 (seconds from the first sample)."""

from __future__ import annotations

import numpy as np
import pytest

from pdr.errors import TraceError
from pdr.trace import ACC, GroundTruth, SensorStream, Trace, TraceMetadata


def _trace() -> Trace:
    t = 100.0 + np.arange(0, 10, 0.02)
    acc = SensorStream(ACC, t, np.tile([0.0, 0.0, 9.81], (t.size, 1)))
    # the first truth point precedes the first sensor sample (as in the Microsoft walks)
    truth = GroundTruth(t_s=np.r_[99.86, 105.0, 109.9], x_m=np.r_[0.0, 1, 2], y_m=np.r_[0.0, 0, 0])
    return Trace({ACC: acc}, TraceMetadata(path="walk.txt"), truth)


def test_no_op_bounds_keep_everything():
    tr = _trace()
    for t0, t1 in [(None, None), (0.0, None), (None, 1000.0), (0.0, 1000.0)]:
        s = tr.slice_relative(t0, t1)
        assert len(s.truth) == 3 and len(s[ACC]) == len(tr[ACC])


def test_window_cuts_sensors_and_truth():
    s = _trace().slice_relative(2.0, 9.95)
    assert s[ACC].t_s[0] == pytest.approx(102.0) and s[ACC].t_s[-1] <= 109.95 + 1e-9
    np.testing.assert_allclose(s.truth.t_s, [105.0, 109.9])


@pytest.mark.parametrize(
    "t0,t1,msg",
    [
        (5.0, 2.0, r"--t1 \(2 s\) is before --t0 \(5 s\)"),
        (1000.0, None, r"--t0: expected a time within the trace's 10.0 s, found 1000 s"),
        (float("nan"), None, "--t0: expected a finite number"),
        (None, float("inf"), "--t1: expected a finite number"),
        (None, -5.0, r"--t1: expected seconds from the first sample \(>= 0\), found -5"),
    ],
)
def test_bad_bounds_name_the_option_and_file(t0, t1, msg):
    with pytest.raises(TraceError, match=msg) as e:
        _trace().slice_relative(t0, t1)
    assert str(e.value).startswith("walk.txt: ")
