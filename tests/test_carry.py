"""Carry mode and walking direction: axis headings, the reference axis, pocket offsets, carry detection."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pdr.carry import WALK_AXIS, axis_heading_rad, detect_carry, pocket_offsets_rad, reference_axis, swing_deg
from pdr.frames import walking_heading_rad


def test_axis_heading_matches_frames_and_rotation():
    rng = np.random.default_rng(0)
    rot = Rotation.random(200, random_state=1)
    b_enu = np.array([0.0, 20.0, -40.0])
    up = rot.inv().apply(np.array([0, 0, 1.0]))
    mag = rot.inv().apply(b_enu)
    h = axis_heading_rad(up, mag, WALK_AXIS)
    assert np.allclose(np.angle(np.exp(1j * (h - walking_heading_rad(up * 9.8, mag)))), 0, atol=1e-9)
    # any axis: its ENU image's azimuth (field points to magnetic north = +y here)
    ax = rng.normal(size=3)
    v = rot.apply(ax)
    expect = np.arctan2(v[:, 0], v[:, 1])
    got = axis_heading_rad(up, mag, ax)
    horiz = np.hypot(v[:, 0], v[:, 1]) > 0.2
    assert np.allclose(np.angle(np.exp(1j * (got - expect)))[horiz], 0, atol=1e-9)


def test_reference_axis_is_horizontal():
    up = np.tile([0.0, -0.99, 0.14], (10, 1))
    ax = reference_axis(up)
    assert abs(ax @ (up[0] / np.linalg.norm(up[0]))) < 1e-12
    assert np.linalg.norm(ax) == pytest.approx(1.0)


def test_pocket_offset_recovers_walking_direction():
    # device frame: up = +z; walking along device axis at 50 deg clockwise from device +y (seen from above)
    fs = 100.0
    t = np.arange(0, 20, 1 / fs)
    ph = 2 * np.pi * 1.8 * t
    ang = np.radians(50.0)
    fwd = np.array([np.sin(ang), np.cos(ang), 0.0])
    acc = np.outer(-1.2 * np.sin(ph), fwd) + np.outer(9.81 + 2.5 * np.cos(ph), [0, 0, 1.0])
    acc += np.outer(0.3 * np.sin(ph / 2), [np.cos(ang), -np.sin(ang), 0])  # lateral sway
    up = np.tile([0.0, 0.0, 1.0], (t.size, 1))
    _, off = pocket_offsets_rad(acc, up, np.array([0.0, 1.0, 0.0]), fs)
    assert np.degrees(np.nanmedian(off)) == pytest.approx(50.0, abs=2.0)
    # flipping the phase relation (forward lagging) flips the sense: the sign test is doing the work
    acc_b = np.outer(+1.2 * np.sin(ph), fwd) + np.outer(9.81 + 2.5 * np.cos(ph), [0, 0, 1.0])
    _, off_b = pocket_offsets_rad(acc_b, up, np.array([0.0, 1.0, 0.0]), fs)
    assert abs(np.degrees(np.angle(np.exp(1j * (np.nanmedian(off_b) - ang - np.pi))))) < 3.0


def test_detect_carry_is_the_swing_threshold():
    rng = np.random.default_rng(4)
    t = np.arange(0, 20, 0.01)
    for amp_deg in (2.0, 8.0, 20.0, 40.0):
        a = np.radians(amp_deg) * np.sin(2 * np.pi * 0.9 * t)
        acc = 9.81 * np.c_[np.sin(a), 0 * t, np.cos(a)] + rng.normal(scale=0.2, size=(t.size, 3))
        sw = swing_deg(acc / np.linalg.norm(acc, axis=1, keepdims=True), 100.0)
        assert detect_carry(acc, 100.0, 12.0) == ("pocket" if sw > 12.0 else "hand")
        assert detect_carry(acc, 100.0, 12.0) == ("pocket" if amp_deg >= 20 else "hand")


def test_carry_does_not_import_track():
    import subprocess
    import sys

    code = "import sys, pdr.carry; print('pdr.track' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
