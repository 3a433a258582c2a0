"""pdr.motion.filters: uniform resampling, the zero-phase Butterworth filter, low-pass gravity; the old pdr.signal names."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pdr.errors import TraceError
from pdr.motion.filters import gravity_lowpass, uniform_resample, zero_phase_filter

G = 9.80665


def _angle_err_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    c = np.einsum("ij,ij->i", a, b) / np.linalg.norm(a, axis=1) / np.linalg.norm(b, axis=1)
    return np.degrees(np.arccos(np.clip(c, -1, 1)))


def test_uniform_resample_rate_and_passthrough():
    rng = np.random.default_rng(1)
    t = np.sort(rng.uniform(0, 10, 700))
    v = np.c_[np.sin(t), np.cos(t)]
    tu, vu = uniform_resample(t, v, 50.0)
    assert np.allclose(np.diff(tu), 0.02) and tu[0] == t[0] and tu[-1] <= t[-1]
    assert vu.shape == (tu.size, 2)
    assert np.allclose(vu[:, 0], np.interp(tu, t, v[:, 0]))
    # already uniform: the very arrays come back
    t2 = np.arange(0, 5, 0.01)
    x2 = np.sin(t2)
    tu2, xu2 = uniform_resample(t2, x2)
    assert tu2 is t2 or np.array_equal(tu2, t2)
    assert np.array_equal(xu2, x2)


def test_zero_phase_filter_matches_butterworth_filtfilt_inside():
    from scipy.signal import butter, sosfiltfilt

    rng = np.random.default_rng(12)
    fs = 100.0
    x = rng.normal(size=(6000, 2))
    lp = sosfiltfilt(butter(2, 3.0, fs=fs, output="sos"), x, axis=0)
    bp = sosfiltfilt(butter(2, 0.5, btype="high", fs=fs, output="sos"), lp, axis=0)
    ours = zero_phase_filter(x, fs, 0.5, 3.0)
    inner = slice(1000, -1000)
    assert np.abs(ours - bp)[inner].max() < 1e-4 * np.abs(bp).max()
    # a constant passes a low-pass untouched, ends included
    assert np.allclose(zero_phase_filter(np.full(500, 9.81), fs, high_hz=0.5), 9.81)


def test_gravity_lowpass_is_the_zero_phase_lowpass_and_matches_sosfiltfilt_inside():
    from scipy.signal import butter, sosfiltfilt

    rng = np.random.default_rng(5)
    acc = np.array([0.0, 0.0, G]) + rng.normal(scale=0.5, size=(3000, 3))
    for cutoff in (0.3, 0.5, 1.0):
        g = gravity_lowpass(acc, 50.0, cutoff)
        assert np.array_equal(g, zero_phase_filter(acc, 50.0, high_hz=cutoff))
        ref = sosfiltfilt(butter(2, cutoff, fs=50.0, output="sos"), acc, axis=0)
        assert np.abs(g - ref)[500:-500].max() < 1e-3


def test_gravity_lowpass_removes_the_walking_bounce():
    # a phone turning about a tilted axis, plus a 2 Hz walking bounce and noise
    rng = np.random.default_rng(0)
    t = np.arange(0, 20, 0.01)
    pitch = 30 + 10 * np.sin(2 * np.pi * 0.1 * t)
    roll = 10 * np.sin(2 * np.pi * 0.07 * t)
    rot = Rotation.from_euler("ZXY", np.column_stack([-20 * t, pitch, roll]), degrees=True)  # device -> ENU
    g_dev = rot.inv().apply([0, 0, G])
    bounce = rot.inv().apply(np.column_stack([0 * t, 0 * t, 2.0 * np.sin(2 * np.pi * 2.0 * t)]))
    acc = g_dev + bounce + rng.normal(scale=0.05, size=g_dev.shape)
    g = gravity_lowpass(acc, 100.0, 0.5)
    raw = _angle_err_deg(acc, g_dev)[200:-200]
    filt = _angle_err_deg(g, g_dev)[200:-200]
    assert np.percentile(filt, 95) < 0.5 * np.percentile(raw, 95)


def test_gravity_lowpass_bad_input_raises():
    with pytest.raises(TraceError, match="cutoff_hz"):
        gravity_lowpass(np.zeros((100, 3)), 50.0, 30.0)
    with pytest.raises(TraceError, match="rate_hz"):
        gravity_lowpass(np.zeros((100, 3)), 0.0, 1.0)
    with pytest.raises(TraceError, match=r"\(N, 3\)"):
        gravity_lowpass(np.zeros((100, 2)), 50.0, 1.0)


def test_signal_does_not_import_scipy_signal():
    code = "import sys, pdr.signal, pdr.motion.filters, pdr.motion.steps; print('scipy.signal' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"

