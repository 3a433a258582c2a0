"""Carry mode and walking direction: axis headings, the reference axis, pocket offsets, carry detection."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pdr.frames import walking_axis_device
from pdr.motion.carry import axis_heading_rad, detect_carry, pocket_offsets_rad, reference_axis, swing_deg


def test_rotation_convention_flat_phone_pointing_north_east():
    # R = Rz(−heading) Rx(pitch) Ry(roll), device -> ENU (DESIGN.md); scipy's "ZXY" is intrinsic
    rot = Rotation.from_euler("ZXY", [-45.0, 0.0, 0.0], degrees=True)
    assert np.allclose(rot.apply([0.0, 1.0, 0.0]), [np.sqrt(0.5), np.sqrt(0.5), 0.0])  # +y points NE
    assert np.allclose(rot.inv().apply([0.0, 0.0, 9.81]), [0.0, 0.0, 9.81])  # flat: +9.81 on z
    # pitch raises the top edge: +y gains an up component
    assert Rotation.from_euler("ZXY", [0.0, 30.0, 0.0], degrees=True).apply([0, 1.0, 0])[2] > 0


@pytest.mark.parametrize("pitch_deg", [0.0, 10.0, 30.0, 45.0, 60.0, 70.0, 80.0, 85.0])
def test_walk_axis_heading_is_the_constructed_heading(pitch_deg):
    # independent of pdr.frames: attitudes from scipy's Rotation, sensors from the attitude
    heading_deg = np.arange(0.0, 360.0, 7.5)
    euler = np.column_stack([-heading_deg, np.full(heading_deg.size, pitch_deg), np.zeros(heading_deg.size)])
    rot = Rotation.from_euler("ZXY", euler, degrees=True)  # device -> ENU, roll 0
    acc = rot.inv().apply([0.0, 0.0, 9.81])  # specific force at rest: up
    mag = rot.inv().apply([0.0, 20.0, -40.0])  # magnetic north and down components, µT
    h = axis_heading_rad(acc, mag, walking_axis_device(acc))
    err = np.degrees(np.angle(np.exp(1j * (h - np.radians(heading_deg)))))
    assert np.abs(err).max() < 1e-9


def test_axis_heading_of_any_axis_is_its_enu_azimuth():
    rng = np.random.default_rng(0)
    rot = Rotation.random(200, random_state=1)
    b_enu = np.array([0.0, 20.0, -40.0])
    up = rot.inv().apply(np.array([0, 0, 1.0]))
    mag = rot.inv().apply(b_enu)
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

