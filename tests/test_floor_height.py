"""The floor height from a recording's own barometric changes, and the floor of every step (issue 22, item 5)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pdr.io import read_trace
from pdr.motion.floors import pressure_hpa_at
from pdr.motion.levels import FLOOR_HEIGHT_RANGE_M, estimate_floor_height_m
from pdr.pipeline.config import PipelineConfig
from pdr.pipeline.run import run_pipeline
from pdr.position.levels import floors_per_step
from pdr.resources import traces_dir
from pdr.trace import PRESSURE, SensorStream


@settings(max_examples=60, deadline=None)
@given(h=st.floats(2.8, 4.5), floors=st.lists(st.sampled_from([-2, -1, 1, 2, 3]), min_size=2, max_size=8),
       seed=st.integers(0, 2**31))
def test_the_floors_come_out_whole_for_any_storey_in_the_range(h, floors, seed):
    """Changes of whole floors (0.15 m noise, as a phone's barometer gives) come back as those floors.

    The noise is kept within 2σ (0.3 m): two one-floor changes 0.8 m apart (e.g. +0.4 and −0.4 m, hypothesis found
    h = 3.0, floors [1, 1], seed 435361) are no whole number of any one storey within the 0.35 m the estimate allows,
    and None is then the right answer.
    """
    floors = np.asarray(floors)
    # one change of a single floor: without one, every count sharing a factor (all even, all
    # multiples of 3) fits a storey that many times higher as well (the module docstring's ambiguity)
    floors[0] = 1
    noise = np.clip(np.random.default_rng(seed).normal(0.0, 0.15, floors.size), -0.3, 0.3)
    est = estimate_floor_height_m(floors * h + noise)
    assert est is not None and FLOOR_HEIGHT_RANGE_M[0] <= est <= FLOOR_HEIGHT_RANGE_M[1]
    assert np.array_equal(np.rint((floors * h + noise) / est), floors), (h, est)


def test_no_height_explains_a_ramp_beside_a_floor():
    assert estimate_floor_height_m([4.0, 1.5, -4.0]) is None
    assert estimate_floor_height_m([0.3, -0.2]) is None  # nothing like a floor at all


def test_floors_per_step_applies_each_change_at_its_middle():
    ch = type("C", (), {"t_mid_s": np.array([10.0, 30.0]), "delta_floors": np.array([-2, 2])})()
    t = np.array([0.0, 5.0, 10.0, 20.0, 29.0, 31.0])
    np.testing.assert_array_equal(floors_per_step(ch, t, 1.0), [1, 1, -1, -1, -1, 1])
    np.testing.assert_array_equal(floors_per_step(None, t), np.zeros(6))


def _with_barometer(heights_m):
    """The shipped hall walk with a 10 Hz barometer: down 2 levels of 2.85 m and back (IPIN 2023 trial 52 style)."""
    tr = read_trace(traces_dir() / "hall_hand.pdr.zip")
    acc = tr["accelerometer"]
    t = np.arange(acc.t_s[0], acc.t_s[-1], 0.1)
    frac = (t - t[0]) / (t[-1] - t[0])
    h = np.zeros(t.size)
    for (a, b), dh in heights_m:
        h += dh * np.clip((frac - a) / (b - a), 0.0, 1.0)
    p = pressure_hpa_at(h, 1005.0) + np.random.default_rng(1).normal(0.0, 0.01, t.size)
    sensors = dict(tr.sensors)
    sensors[PRESSURE] = SensorStream(PRESSURE, t, p[:, None])
    return dataclasses.replace(tr, sensors=sensors, truth=dataclasses.replace(tr.truth, floor=None)), t


@pytest.mark.parametrize("given_m, floors, source", [(None, [-2, 2], "estimated"), (4.0, [-1, 1], "given")])
def test_a_57_m_change_is_two_floors_of_its_own_height(given_m, floors, source):
    tr, _ = _with_barometer([((0.25, 0.35), -5.7), ((0.65, 0.75), 5.7)])
    res = run_pipeline(tr, PipelineConfig(floor_height_m=given_m))
    assert [c["floors"] for c in res.info["floor_changes"]] == floors
    assert res.info["floor_height"]["source"].startswith(source)
    if given_m is None:
        assert res.info["floor_height"]["m"] == pytest.approx(2.85, abs=0.1)
    # the floor of every step, in the JSON output too
    assert res.floor is not None and len(res.floor) == len(res)
    assert res.floor[0] == 0 and res.floor.min() == floors[0] and res.floor[-1] == 0
    steps = res.to_dict()["steps"]
    assert {s["floor"] for s in steps} == {0.0, float(floors[0])}


def test_no_barometer_no_floor():
    res = run_pipeline(read_trace(traces_dir() / "hall_hand.pdr.zip"), PipelineConfig())
    assert res.floor is None and "floor_height" not in res.info
