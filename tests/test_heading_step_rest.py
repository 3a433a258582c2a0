"""The gyroscope bias stage's stillness test (pdr.heading_step.bias_correct): a resting sensor whose noise
crosses the bands on single samples is still learnt; a slow turn is not."""

from __future__ import annotations

import numpy as np

from pdr.motion.attitude import GyroBias, GyroBiasConfig

G0 = 9.80665
RATE_HZ = 285.0


def _rest(bias_radps, seconds, gyro_noise, acc_noise, seed=0):
    """A sensor at rest (flat, up = +z): gyroscope = bias + white noise, accelerometer = g·up + white noise."""
    rng = np.random.default_rng(seed)
    n = int(seconds * RATE_HZ)
    t = np.arange(n) / RATE_HZ
    w = np.asarray(bias_radps) + rng.normal(0.0, gyro_noise, (n, 3))
    a = np.array([0.0, 0.0, G0]) + rng.normal(0.0, acc_noise, (n, 3))
    return t, w, a


def _learn(t, w, a, cfg=None):
    gb = GyroBias(cfg)
    for i in range(len(t)):
        gb.accelerometer(*a[i])
        gb.correct(t[i], *w[i])
    return np.array(gb.bias_radps)


def _longest_raw_still_s(w, a, cfg):
    """The longest run of samples that each pass the bands on their own (no low-pass), s."""
    ok = (np.linalg.norm(w, axis=1) < cfg.still_rate_radps) & (np.abs(np.linalg.norm(a, axis=1) - G0) < cfg.still_acc_band_mps2)
    d = np.diff(np.r_[0, ok.astype(int), 0])
    runs = np.flatnonzero(d == -1) - np.flatnonzero(d == 1)
    return (runs.max() if runs.size else 0) / RATE_HZ


def test_a_noisy_rest_is_learnt_although_single_samples_leave_the_bands():
    cfg = GyroBiasConfig()
    bias = np.radians([0.1, -0.1, 0.45])  # |b| 0.48 deg/s, under the 0.86 deg/s band (BROAD 15's sensor)
    t, w, a = _rest(bias, 20.0, gyro_noise=np.radians(0.2), acc_noise=0.08)
    # the premise: sample by sample no still stretch lasts still_min_s (the old test never learnt here)
    assert _longest_raw_still_s(w, a, cfg) < cfg.still_min_s
    got = _learn(t, w, a, cfg)
    assert np.all(np.abs(np.degrees(got - bias)) < 0.03), np.degrees(got)


def test_a_slow_turn_is_not_learnt_as_bias():
    cfg = GyroBiasConfig()
    t, w, a = _rest(np.zeros(3), 20.0, gyro_noise=np.radians(0.05), acc_noise=0.02, seed=1)
    w[:, 2] += np.radians(2.0)  # a steady 2 deg/s turn about up: above the band, whatever the low-pass
    assert np.allclose(_learn(t, w, a, cfg), 0.0)


def test_a_shaken_sensor_is_not_still():
    cfg = GyroBiasConfig()
    t, w, a = _rest(np.radians([0.3, 0.0, 0.0]), 20.0, gyro_noise=np.radians(0.05), acc_noise=0.02, seed=2)
    a[:, 0] += 1.5 * np.sin(2 * np.pi * 2.0 * t)  # a 2 Hz shake of 1.5 m/s²: | |a| − g | up to ~0.11, mean ~0.06
    a[:, 2] += 0.5  # and the accelerometer 0.5 m/s² off g: outside the 0.2 m/s² band after any low-pass
    assert np.allclose(_learn(t, w, a, cfg), 0.0)


def test_the_start_of_a_motion_is_not_learnt():
    cfg = GyroBiasConfig()
    bias = np.radians([0.0, 0.0, 0.3])
    t, w, a = _rest(bias, 12.0, gyro_noise=np.radians(0.05), acc_noise=0.02, seed=3)
    start = t >= 10.0  # then a turn that speeds up at 4 deg/s²: under the band for its first ~0.2 s
    w[start, 2] += np.radians(4.0) * (t[start] - 10.0)
    got = _learn(t, w, a, cfg)
    assert abs(np.degrees(got[2] - bias[2])) < 0.01, np.degrees(got)
