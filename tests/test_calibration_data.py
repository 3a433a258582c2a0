"""The calibration data in a recording, which of it each method is fitted on, and the gyroscope checks (issue 17)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pdr.calibration.data import (
    METHODS_2D,
    METHODS_3D,
    CalibrationData,
    CalibrationWindow,
    NotApplicable,
    find_calibration_data,
    flat_turn_windows,
    window_for_method,
)
from pdr.calibration.from_trace import fit_method
from pdr.calibration.gyro import turning_residual_pct
from pdr.calibration.quality import Tolerances, turning_error_deg
from pdr.simulate import SimConfig, simulate_walk

ROUTE = ((0.0, 0.0), (30.0, 0.0), (30.0, 20.0), (0.0, 20.0))
SOFT = ((1.05, 0.02, 0.0), (0.02, 0.96, 0.0), (0.0, 0.0, 1.0))


def _walk(**kw):
    cfg = SimConfig(route=ROUTE, seed=kw.pop("seed", 4), rate_hz=50, stops=0, soft_iron=SOFT, **kw)
    return simulate_walk(None, cfg)


@pytest.fixture(scope="module")
def both():
    """A figure-eight (20 s) then two turns in place, then the walk: the paper's and the competitions' motions."""
    return _walk(calibration_motion_s=20.0, turn_in_place=2)


@pytest.fixture(scope="module")
def turn_only():
    return _walk(turn_in_place=2)


@pytest.fixture(scope="module")
def plain():
    return _walk()


def test_both_motions_are_found_where_they_are(both):
    d = find_calibration_data(both)
    assert len(d.tumbles) == 1 and len(d.flat_turns) == 1 and d.corners is None
    tb, ft = d.tumble, d.flat_turn
    t0 = both.t_start_s
    assert 0.0 <= tb.t0_s - t0 < 6.0 and 14.0 < tb.t1_s - t0 < 24.0  # the figure-eight (its envelope ramps up)
    assert ft.t0_s > tb.t1_s and 650.0 < ft.turned_deg < 760.0       # two full turns, after it
    assert "tumble / figure-eight" in d.describe() and "flat turn" in d.describe()


def test_each_method_is_fitted_on_the_data_made_for_it(both):
    d = find_calibration_data(both)
    for m in METHODS_3D:
        assert window_for_method(m, d).kind == "tumble"
    for m in METHODS_2D:
        assert window_for_method(m, d).kind == "flat-turn"
    assert window_for_method("auto", d).kind == "tumble"
    assert window_for_method("none", d) is None and window_for_method("os", d) is None


def test_a_method_without_its_data_is_not_applicable(turn_only):
    d = find_calibration_data(turn_only)
    assert d.tumble is None and d.flat_turn is not None
    for m in METHODS_3D:
        w = window_for_method(m, d)
        assert isinstance(w, NotApplicable) and "no tumble / figure-eight" in w.reason
    tumble_only = dataclasses.replace(d, tumbles=(CalibrationWindow("tumble", 1.0, 20.0),), flat_turns=())
    for m in METHODS_2D:
        w = window_for_method(m, tumble_only)
        assert isinstance(w, NotApplicable) and w.reason.startswith("no flat turn in this recording")
    res = fit_method(turn_only, "ellipsoid", d)
    assert res.status == "not-applicable" and res.calibration is None and "no tumble" in res.reason


def test_without_any_motion_every_method_is_fitted_on_the_walk_and_labelled(plain):
    d = find_calibration_data(plain)
    assert not d.has_motion and d.describe().startswith("no calibration motion")
    for m in (*METHODS_3D, "auto"):
        assert window_for_method(m, d).label.startswith("fitted on the walk")
    lab = window_for_method("paper-hv", d).label
    assert lab.startswith("fitted across the walk's corners") or lab.startswith("fitted on the walk")


def test_a_named_window_is_used_by_every_method(both):
    d = find_calibration_data(both, named_s=(2.0, 12.0))
    for m in (*METHODS_3D, *METHODS_2D, "auto"):
        w = window_for_method(m, d)
        assert w.kind == "window" and w.t0_s == pytest.approx(both.t_start_s + 2.0)
    with pytest.raises(Exception, match="--calibration-window"):
        find_calibration_data(both, named_s=(5000.0, 6000.0))


def test_fits_on_their_own_data_find_the_hard_iron(both):
    h = np.asarray(both.metadata.extra["hard_iron_ut"])
    d = find_calibration_data(both)
    for m in ("ellipsoid", "sphere", "gyro-hard-iron"):
        res = fit_method(both, m, d)
        assert res.status == "accepted", (m, res.reason)
        assert np.linalg.norm(res.calibration.hard_iron_ut - h) < 3.0, m
        assert res.calibration.quality.turning_residual_pct < 15.0
    for m in ("paper-hv", "paper-sensor"):
        res = fit_method(both, m, d)
        assert res.status == "accepted" and res.window.kind == "flat-turn", (m, res.reason)
        assert res.calibration.quality.turning_error_deg < 5.0


def test_the_gyroscope_check_refuses_a_wrong_hard_iron(both):
    """Independent of any model: a calibration whose field does not turn with the gyroscope is refused."""
    d = find_calibration_data(both)
    good = fit_method(both, "ellipsoid", d)
    inp = good.inputs
    cal = good.calibration
    wrong = dataclasses.replace(cal, hard_iron_ut=cal.hard_iron_ut + np.array([12.0, -8.0, 5.0]))
    ok = turning_residual_pct(inp.t_s, cal.apply(inp.mag_ut), inp.gyro_radps)
    bad = turning_residual_pct(inp.t_s, wrong.apply(inp.mag_ut), inp.gyro_radps)
    assert ok < 10.0 < bad
    assert bad > Tolerances().max_turning_residual_pct * 0.8


def test_turning_error_sees_a_hard_iron_error_on_a_flat_turn():
    t = np.linspace(0.0, 16.0, 801)
    sweep = np.radians(45.0) * t                        # 720° clockwise
    field = 25.0 * np.column_stack([np.sin(-sweep), np.cos(-sweep)])  # the horizontal field in the device frame
    err = np.array([5.0, 0.0])                          # 20 % of the horizontal field left in
    bad = field + err
    heading = lambda v: np.arctan2(-v[:, 0], v[:, 1]) * -1.0  # noqa: E731 - device heading = −(field azimuth)
    assert turning_error_deg(heading(field), sweep, t) < 1e-6
    assert 6.0 < turning_error_deg(heading(bad), sweep, t) < 12.0


def test_flat_turn_needs_a_level_phone_and_a_full_circle():
    t = np.arange(0, 20, 0.01)
    w = np.zeros((t.size, 3))
    w[200:1600, 2] = 0.5
    up = np.tile([0.0, 0.0, 1.0], (t.size, 1))
    a = np.full(t.size, 9.81)
    assert len(flat_turn_windows(t, w, up, a)) == 1
    tilted = np.tile([0.0, np.sin(np.radians(60)), np.cos(np.radians(60))], (t.size, 1))
    assert flat_turn_windows(t, w, tilted, a) == []       # not level
    w_half = w.copy()
    w_half[900:] = 0.0
    assert flat_turn_windows(t, w_half, up, a) == []      # 200° only
    walking = a + 2.0 * np.sin(2 * np.pi * 1.8 * t)
    assert flat_turn_windows(t, w, up, walking) == []     # walking, not standing


def test_none_is_the_raw_stream_and_never_refused(both):
    res = fit_method(both, "none", find_calibration_data(both))
    assert res.status == "accepted" and res.calibration.method == "none"
    assert np.allclose(res.calibration.hard_iron_ut, 0.0)


def test_calibration_data_round_trip_to_json(both):
    d = find_calibration_data(both)
    j = d.to_dict()
    assert j["tumbles"][0]["kind"] == "tumble" and j["flat_turns"][0]["turned_deg"] > 600
    assert isinstance(CalibrationData((), (), None, CalibrationWindow("walk", 0, 1)).describe(), str)


def test_the_provider_takes_a_calibration_recording_and_the_fits_own_field(both, tmp_path):
    from pdr import HeadingProvider
    from pdr.io import write_trace

    path = tmp_path / "cal.pdr.zip"
    write_trace(both, path)
    p = HeadingProvider(calibration=str(path))
    cal = p.calibration
    assert cal.method in ("gyro-hard-iron", "ellipsoid") and p.field_source == "calibration"
    assert np.linalg.norm(cal.hard_iron_ut - np.asarray(both.metadata.extra["hard_iron_ut"])) < 3.0
    noisy = dataclasses.replace(both, sensors={k: v for k, v in both.sensors.items() if k != "gyroscope"})
    bad = tmp_path / "nogyro.pdr.zip"
    write_trace(noisy.slice(noisy.t_start_s + 60.0, noisy.t_start_s + 62.0), bad)
    with pytest.raises(Exception, match="calibration .*nogyro"):
        HeadingProvider(calibration=str(bad))
