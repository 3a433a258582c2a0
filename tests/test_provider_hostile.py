"""The provider's input from an untrusted source (issue 21 items 1, 2, 7, 8).

Any clock (a far-future first sample, a jump back, a stuck clock), any flood, any value: the provider
raises only its documented errors (PdrInputError subclasses naming the argument), its memory stays
bounded by count, the end-of-input flush costs O(samples held), and every estimate is None or finite.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pdr.errors import PdrInputError
from pdr.heading.provider import HeadingProvider

G = (0.0, 0.0, 9.81)
W = (0.0, 0.0, 0.1)
M = (0.0, 20.0, -40.0)


def _walk(p, t0, n, dt=0.01):
    out = None
    for i in range(n):
        out = p.update(t0 + i * dt, acc=G, gyro=W, mag=M) or out
    return out


def test_a_far_future_first_sample_is_a_segment_not_a_loop():
    p = HeadingProvider()
    p.update(9e10, acc=G)
    _walk(p, 0.0, 500)
    t0 = time.perf_counter()
    p.flush()
    assert time.perf_counter() - t0 < 1.0


def test_an_epoch_clock_then_a_relative_one():
    p = HeadingProvider()
    _walk(p, 1.7e9, 300)
    est = _walk(p, 0.0, 300)
    t0 = time.perf_counter()
    p.flush()
    assert time.perf_counter() - t0 < 1.0
    assert est is None or math.isfinite(est.heading_deg)


def test_a_stuck_clock_holds_a_bounded_buffer():
    p = HeadingProvider()
    for _ in range(HeadingProvider.MAX_PENDING // 3 + 2000):  # three samples a call: past the bound
        p.update(36.0, acc=G, gyro=W, mag=M)
    assert p.dropped_samples > 0
    assert p.pending_samples <= HeadingProvider.MAX_PENDING


def test_a_flood_in_one_window_holds_a_bounded_buffer():
    p = HeadingProvider()
    ts = 10.0 + np.random.default_rng(1).uniform(0.0, 0.05, HeadingProvider.MAX_PENDING + 5000)
    for t in ts:
        p.update(float(t), gyro=W)
    assert p.pending_samples <= HeadingProvider.MAX_PENDING


@pytest.mark.parametrize("bad", ["1.5", True, None, b"1", [1.0]])
def test_a_time_that_is_not_a_real_number_is_refused_by_name(bad):
    with pytest.raises(PdrInputError, match="t_s"):
        HeadingProvider().update(bad, acc=G)


@pytest.mark.parametrize("bad", ["123", (True, 0.0, 9.8), (1.0, 2.0), (1e200, 0.0, 0.0), (float("nan"), 0, 0),
                                 {"x": 1}])
def test_a_sample_that_is_not_three_real_numbers_in_range_is_refused_by_name(bad):
    with pytest.raises(PdrInputError, match="acc"):
        HeadingProvider().update(1.0, acc=bad)


@pytest.mark.parametrize("bad", ["123", (True, 0.0, 9.8), ("1.5", 0.0, 0.0), (1.0, 2.0)])
@pytest.mark.parametrize("name", ["gyro", "mag", "mag_uncal"])
def test_any_sample_of_a_call_of_several_is_refused_by_name(name, bad):
    # a third and fourth sample take another way into the compiled call: checked as the first two are
    samples = {"acc": G, "gyro": W, "mag": M, "mag_uncal": M, name: bad}
    p = HeadingProvider()
    with pytest.raises(PdrInputError, match=name):
        p.update(1.0, **samples)
    assert p.pending_samples == 0


times = st.one_of(st.floats(-1e12, 1e12, allow_nan=False), st.sampled_from([0.0, 36.0, 1e10, -1e10]))
vec = st.tuples(*[st.floats(-100.0, 100.0, allow_nan=False)] * 3)
event = st.tuples(times, st.sampled_from(["acc", "gyro", "mag", "mag_uncal"]), vec)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(event, max_size=300))
def test_any_order_of_any_times_is_handled(events):
    p = HeadingProvider()
    for t, kind, xyz in events:
        try:
            ests = p.push(t, kind, xyz)
        except PdrInputError as e:  # the documented refusal: a value beyond the physical range, named
            assert str(e).startswith(f"{kind}: expected three finite numbers"), e
            continue
        for est in ests:
            assert math.isfinite(est.heading_deg) and 0.0 <= est.heading_deg < 360.0
            assert math.isfinite(est.accuracy_deg) and est.accuracy_deg >= 0.0
        assert p.pending_samples <= HeadingProvider.MAX_PENDING
    t0 = time.perf_counter()
    p.flush()
    assert time.perf_counter() - t0 < 2.0


def test_the_stream_and_the_provider_share_the_sample_limits():
    from pdr.commands.stream import LIMITS
    from pdr.heading_step import SAMPLE_LIMITS

    assert tuple(LIMITS[k] for k in ("acc", "gyro", "mag", "mag_uncal")) == SAMPLE_LIMITS


def test_numpy_numbers_and_ints_are_real_numbers():
    p = HeadingProvider()
    for i in range(300):
        t = np.float64(i * 0.01)
        p.update(t, acc=np.array([0.0, 0.0, 9.81]), gyro=(0, 0, np.float32(0.1)), mag=np.array(M, dtype=np.float16))
    assert p.pending_samples < 50 and p.dropped_samples == 0


def test_a_clock_that_jumps_back_far_is_a_new_session_not_late_forever():
    """A relative clock after a Unix one: a new session once SESSION_CONFIRM samples agree, and estimates go on."""
    p = HeadingProvider()
    _walk(p, 1.7e9, 300)
    s0 = p.sessions
    est = _walk(p, 5.0, 300)
    assert p.sessions == s0 + 1 and p.late_samples == 0
    assert est is not None and 7.0 < est.t_s < 8.1 and math.isfinite(est.heading_deg)


def test_one_sample_far_behind_is_a_stray():
    p = HeadingProvider()
    _walk(p, 1000.0, 300)
    s0 = p.sessions
    p.update(10.0, gyro=W)
    est = _walk(p, 1003.0, 100)
    assert p.sessions == s0 and p.stray_samples == 1 and p.late_samples == 0 and est.t_s > 1003.0


def test_a_zero_accelerometer_sample_after_a_short_one_is_taken_without_a_division_by_zero():
    """Found by the property test above: (0, 0, 3) then (0, 0, 0) at one time, then flush."""
    p = HeadingProvider()
    p.update(0.0, acc=(0.0, 0.0, 3.0))
    p.update(0.0, acc=(0.0, 0.0, 0.0))
    assert p.flush() == []
