"""Step detection: synthetic gaits at 25-200 Hz, standing still, handling, turn in place; Oxford counts."""

from __future__ import annotations

import numpy as np
import pytest

from pdr.errors import ConfigError, TraceError
from pdr.io.oxford import read_oxford
from pdr.motion.filters import uniform_resample
from pdr.motion.steps import StepConfig, detect_steps, detect_steps_trace


def _walk(rate_hz: float, step_hz: float = 1.9, dur_s: float = 30.0, amp: float = 2.5, seed: int = 0):
    rng = np.random.default_rng(seed)
    t = np.arange(0, dur_s, 1.0 / rate_hz)
    ph = 2 * np.pi * step_hz * t
    # heel strike peak + harmonic + noise, on an arbitrary tilt
    mag = 9.81 + amp * np.cos(ph) + 0.6 * amp * np.cos(2 * ph + 0.4) + rng.normal(0, 0.3, t.size)
    d = np.array([0.3, 0.5, 0.81])
    d /= np.linalg.norm(d)
    return t, mag[:, None] * d[None, :], int(np.floor(step_hz * dur_s))


@pytest.mark.parametrize("rate", [25.0, 50.0, 100.0, 200.0])
def test_counts_synthetic_gait_at_any_rate(rate):
    t, acc, n = _walk(rate)
    ev = detect_steps(t, acc)
    assert abs(len(ev) - n) <= 2
    assert ev.rate_hz == pytest.approx(rate, rel=1e-6)
    assert np.allclose(np.median(ev.period_s), 1 / 1.9, rtol=0.03)
    assert np.all(ev.p2p_mps2 > 0) and np.all(ev.mean_abs_mps2 > 0)


def test_pocket_like_alternating_steps_counted_each():
    # strong and weak steps alternate (phone on one thigh): both are steps
    t = np.arange(0, 30, 0.01)
    ph = 2 * np.pi * 1.8 * t
    mag = 9.81 + 2.5 * np.cos(ph) + 1.2 * np.cos(0.5 * ph)
    ev = detect_steps(t, np.c_[0 * t, 0 * t, mag])
    assert abs(len(ev) - 54) <= 2


def test_standing_still_gives_no_steps():
    rng = np.random.default_rng(1)
    t = np.arange(0, 60, 0.01)
    acc = np.c_[0 * t, 0 * t, 9.81 + 0 * t] + rng.normal(0, 0.08, (t.size, 3))
    assert len(detect_steps(t, acc)) == 0


def test_phone_handling_transients_are_not_steps():
    # pick-up, look, put down: three isolated bumps, seconds apart
    t = np.arange(0, 40, 0.01)
    mag = np.full(t.size, 9.81)
    for c in (5.0, 15.0, 27.0):
        mag += 6.0 * np.exp(-0.5 * ((t - c) / 0.15) ** 2)
    ev = detect_steps(t, np.c_[0 * t, 0 * t, mag])
    assert len(ev) == 0
    # the same bumps repeated at a walking rhythm would count (the run rule is what rejects them)
    assert len(detect_steps(t, np.c_[0 * t, 0 * t, 9.81 + 3 * np.cos(2 * np.pi * 1.8 * t)])) > 60


def test_turn_in_place_steps_dropped_with_gyro():
    t = np.arange(0, 20, 0.01)
    ph = 2 * np.pi * 1.6 * t
    acc = np.c_[0 * t, 0 * t, 9.81 + 0.9 * np.cos(ph)]  # weak shuffling steps
    gyro = np.c_[0 * t, 0 * t, np.full(t.size, 2.8)]  # spinning about up
    assert len(detect_steps(t, acc)) > 20  # without the gyroscope they look like steps
    assert len(detect_steps(t, acc, gyro_radps=gyro)) == 0
    # real walking around a corner (strong steps) is kept even while turning
    acc2 = np.c_[0 * t, 0 * t, 9.81 + 3.0 * np.cos(ph)]
    assert len(detect_steps(t, acc2, gyro_radps=gyro)) > 20


def test_irregular_timestamps_are_resampled():
    t, acc, n = _walk(100.0)
    rng = np.random.default_rng(3)
    keep = np.sort(rng.choice(t.size, int(0.8 * t.size), replace=False))
    ev = detect_steps(t[keep], acc[keep])
    assert abs(len(ev) - n) <= 2
    tu, au = uniform_resample(t[keep], acc[keep], 50.0)
    assert np.allclose(np.diff(tu), 0.02)


def test_bad_input():
    t = np.arange(0, 1, 0.01)
    with pytest.raises(TraceError, match="at least 2 s"):
        detect_steps(t, np.zeros((t.size, 3)))
    with pytest.raises(TraceError, match=r"shape \(100, 3\)"):
        detect_steps(t, np.zeros((t.size, 2)))
    t = np.arange(0, 10, 0.1)
    with pytest.raises(TraceError, match="at least 15 Hz"):
        detect_steps(t, np.zeros((t.size, 3)))
    with pytest.raises(ConfigError, match="signal"):
        StepConfig(signal="x")
    with pytest.raises(ConfigError, match="unknown option"):
        StepConfig.from_dict({"bogus": 1})


def test_vertical_signal_option():
    t, acc, n = _walk(100.0)
    assert abs(len(detect_steps(t, acc, StepConfig(signal="vertical"))) - n) <= 2


def _oxford_files(shared_data):
    d = shared_data / "oxford-step-counter" / "validation"
    files = sorted(d.glob("*.csv"))
    assert files, f"{d}: expected the Oxford validation files in ../shared/data"
    return files


def test_oxford_counts(shared_data):
    files = _oxford_files(shared_data)
    errs = []
    for f in files:
        tr = read_oxford(f)
        n = len(detect_steps_trace(tr))
        gt = int(tr.metadata.extra["gt_steps"])
        errs.append(abs(n - gt) / gt * 100)
    assert np.median(errs) <= 3.0
    assert max(errs) <= 8.0


def test_find_peaks_matches_scipy():
    from scipy.signal import find_peaks as scipy_find_peaks

    from pdr.motion.steps import find_peaks

    rng = np.random.default_rng(11)
    for trial in range(60):
        n = int(rng.integers(5, 2000))
        x = np.cumsum(rng.normal(size=n))
        if trial % 2:
            x = np.round(x)  # plateaus (no distance rule: ties would be broken differently)
            d = 1
        else:
            d = int(rng.integers(1, 40))
        pr = float(rng.uniform(0, 4))
        expect = scipy_find_peaks(x, distance=d, prominence=pr if pr > 0 else None)[0]
        assert np.array_equal(find_peaks(x, d, pr), expect), trial
