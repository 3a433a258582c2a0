"""pdr.motion.floors: barometric floor changes, on pressure built independently (the ISA barometric formula)."""

from __future__ import annotations

import numpy as np
import pytest

from pdr.errors import TraceError
from pdr.motion.floors import FloorDetector, detect_floor_changes, pressure_hpa_at, relative_height_m


def isa_hpa(h_m: np.ndarray, p0: float = 1013.25) -> np.ndarray:
    """ICAO standard atmosphere (troposphere): p = p0 (1 − 2.25577e-5 h)^5.25588 (not the code's formula)."""
    return p0 * (1.0 - 2.25577e-5 * (np.asarray(h_m) + 44330.8 * (1 - (p0 / 1013.25) ** 0.190263))) ** 5.25588


def record(height, duration_s=300.0, hz=25.0, drift_hpa_per_h=1.0, noise_hpa=0.04, spikes=0, seed=0, p0=1009.0):
    """A phone barometer: jittered 25 Hz clock, drift, noise, 0.01 hPa steps, door/HVAC spikes."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration_s, 1.0 / hz) + rng.uniform(-0.004, 0.004, int(duration_s * hz))
    p = isa_hpa(height(t)) - isa_hpa(0.0) + p0 + drift_hpa_per_h * t / 3600.0
    p = p + rng.normal(0.0, noise_hpa, t.size)
    for i in rng.integers(0, t.size - 10, spikes):
        p[i:i + int(rng.integers(1, 12))] += rng.choice([-1.0, 1.0]) * rng.uniform(0.2, 0.6)
    return t, np.round(p, 2)


def ramp(t, t0, dur, rise):
    return rise * np.clip((t - t0) / dur, 0.0, 1.0)


def test_hypsometric_height_is_about_0_12_hpa_per_metre():
    h = np.array([0.0, 1.0, 4.0, 10.0, 100.0])
    got = relative_height_m(np.arange(5.0) * 2.0, isa_hpa(h))
    assert np.allclose(got, h, rtol=0.01, atol=0.01)  # isothermal vs ISA lapse: < 1 % over 100 m
    assert abs((isa_hpa(0.0) - isa_hpa(1.0)) - 0.120) < 0.001
    assert np.allclose(relative_height_m(np.arange(2.0) * 2, pressure_hpa_at(np.array([0.0, 7.0]))), [0.0, 7.0])


@pytest.mark.parametrize("seed", range(5))
def test_level_walk_with_drift_noise_and_spikes_gives_no_change(seed):
    for drift in (1.0, -1.0):
        t, p = record(lambda t: 0.0 * t, duration_s=1800.0, drift_hpa_per_h=drift, noise_hpa=0.05, spikes=40, seed=seed)
        fc = detect_floor_changes(t, p)
        assert len(fc) == 0, (fc.height_change_m, fc.t_start_s)
        assert np.abs(fc.height_m).max() < 0.5  # drift-free height: 1 hPa/h is 8 m in an hour otherwise
        assert abs(relative_height_m(t, p)[-1]) > 3.0  # the raw height drifts (the test can fail)


@pytest.mark.parametrize("seed", range(5))
def test_one_stairs_climb_is_plus_one(seed):
    # 4.2 m at 0.21 m/s over 20 s, a 3 s landing in the middle
    def h(t):
        return ramp(t, 100.0, 10.0, 2.1) + ramp(t, 113.0, 10.0, 2.1)
    t, p = record(h, spikes=5, seed=seed)
    fc = detect_floor_changes(t, p, floor_height_m=4.0)
    assert fc.delta_floors.tolist() == [1]
    assert abs(fc.height_change_m[0] - 4.2) < 0.4
    assert 95.0 < fc.t_start_s[0] < 103.0 and 120.0 < fc.t_end_s[0] < 128.0
    assert 104.0 < fc.t_mid_s[0] < 116.0
    assert fc.floor_offset_at(np.array([50.0, 200.0])).tolist() == [0, 1]
    assert abs(fc.height_m[-1] - 4.2) < 0.4 and abs(fc.height_m[0]) < 1e-9


@pytest.mark.parametrize("seed", range(5))
def test_elevator_down_two_floors_is_minus_two(seed):
    def h(t):  # 8 m at 1.6 m/s, with a smooth start and stop
        u = np.clip((t - 150.0) / 6.0, 0.0, 1.0)
        return -8.0 * (3 * u**2 - 2 * u**3)
    t, p = record(h, seed=seed, drift_hpa_per_h=-1.0)
    fc = detect_floor_changes(t, p)
    assert fc.delta_floors.tolist() == [-2] and not fc.off_multiple.any()
    assert abs(fc.height_change_m[0] + 8.0) < 0.4


def test_up_and_down_with_spikes_at_10_hz():
    def h(t):
        return ramp(t, 60.0, 18.0, 4.0) + ramp(t, 200.0, 18.0, 4.0) - ramp(t, 400.0, 4.0, 8.0)
    t, p = record(h, duration_s=500.0, hz=10.0, spikes=20, seed=3)
    fc = detect_floor_changes(t, p)
    assert fc.delta_floors.tolist() == [1, 1, -2]
    assert fc.floor_offset_at(np.array([30.0, 150.0, 300.0, 450.0])).tolist() == [0, 1, 2, 0]


def test_a_spike_is_ignored_and_a_half_floor_is_flagged():
    t, p = record(lambda t: 0.0 * t, noise_hpa=0.02)
    p = p.copy()
    p[2000:2015] += 0.6  # 0.6 s door spike: 5 m of apparent height
    assert len(detect_floor_changes(t, p)) == 0
    t, p = record(lambda t: ramp(t, 100.0, 20.0, 5.8), noise_hpa=0.02)  # 1.45 floors of 4 m
    fc = detect_floor_changes(t, p)
    assert fc.delta_floors.tolist() == [1] and fc.off_multiple.tolist() == [True]
    assert any("far from a whole number" in w for w in fc.warnings)
    fc = detect_floor_changes(t, p, floor_height_m=3.0)  # the right floor height: 2 floors, not flagged
    assert fc.delta_floors.tolist() == [2] and not fc.off_multiple.any()


def test_too_few_samples_give_no_changes_and_a_warning():
    fc = detect_floor_changes(np.arange(4.0), np.full(4, 1000.0))
    assert len(fc) == 0 and "expected at least 5 samples" in fc.warnings[0]
    assert fc.height_m.shape == (4,)
    fc = detect_floor_changes(np.array([]), np.array([]))
    assert len(fc) == 0 and fc.warnings


@pytest.mark.parametrize(
    ("t", "p", "match"),
    [
        (np.arange(20.0), np.r_[np.full(10, 1000.0), np.nan, np.full(9, 1000.0)], r"finite pressure values, found nan hPa at sample 10"),
        (np.r_[np.arange(10.0), np.nan, np.arange(11.0, 20)], np.full(20, 1000.0), r"finite time values"),
        (np.r_[np.arange(10.0), 5.0, np.arange(11.0, 20)], np.full(20, 1000.0), r"strictly increasing times, found 5\.0+ s after 9\.0+ s at sample 10"),
        (np.arange(20.0), np.full(20, 101325.0), r"within 300-1100 hPa, found 101325 hPa at sample 0"),
        (np.arange(20.0), np.full(20, 101.3), r"found 101.3 hPa"),
        (np.arange(20.0), np.full(19, 1000.0), r"same length"),
    ],
)
def test_bad_input_is_refused_naming_what_was_found(t, p, match):
    with pytest.raises(TraceError, match=match):
        detect_floor_changes(t, p)


def test_bad_settings_are_refused():
    with pytest.raises(TraceError, match="floor_height_m"):
        detect_floor_changes(np.arange(20.0), np.full(20, 1000.0), floor_height_m=0.0)
    with pytest.raises(TraceError, match="v_off_mps"):
        FloorDetector(v_on_mps=0.02, v_off_mps=0.05)
