"""Conventions of pdr.frames, each checked by an independent construction."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pdr.errors import TraceError
from pdr.frames import (
    UPRIGHT_BLEND_END_DEG,
    UPRIGHT_BLEND_START_DEG,
    WALK_AXIS_FLAT,
    WALK_AXIS_UPRIGHT,
    angle_diff_deg,
    azimuth_of_device_axis_rad,
    circular_mean_deg,
    device_heading_rad,
    pitch_roll_rad,
    walking_axis_device,
    walking_heading_rad,
    world_from_device,
    wrap_360_deg,
)

G = 9.80665
# a field with dip 54.6 deg, magnetic north = world +y (ENU)
B_ENU = 51.4 * np.array([0.0, np.cos(np.radians(54.6)), -np.sin(np.radians(54.6))])


def _sensors(rot: Rotation) -> tuple[np.ndarray, np.ndarray]:
    """Specific force and field in the device frame for attitudes rot (device -> ENU)."""
    acc = rot.inv().apply(np.array([0.0, 0.0, G]))
    mag = rot.inv().apply(B_ENU)
    return acc, mag


def test_world_from_device_matches_rotation():
    rot = Rotation.random(500, random_state=1)
    acc, mag = _sensors(rot)
    r = world_from_device(acc, mag)
    np.testing.assert_allclose(r, rot.as_matrix(), atol=1e-9)


def test_device_heading_is_azimuth_of_device_y():
    rot = Rotation.random(2000, random_state=2)
    acc, mag = _sensors(rot)
    y_world = rot.apply(np.array([0.0, 1.0, 0.0]))
    keep = np.abs(y_world[:, 2]) < 0.95  # azimuth of a near-vertical axis is ill-defined
    expected = np.degrees(np.arctan2(y_world[:, 0], y_world[:, 1]))
    got = np.degrees(device_heading_rad(acc, mag))
    assert np.abs(angle_diff_deg(got, expected)[keep]).max() < 1e-6


def test_flat_phone_pointing_east_heads_90():
    # yaw of -90 deg about up turns device +y from north to east
    rot = Rotation.from_euler("z", -90, degrees=True)
    acc, mag = _sensors(rot)
    assert acc[2] == pytest.approx(G)
    assert float(np.degrees(device_heading_rad(acc, mag))) == pytest.approx(90.0)
    assert float(np.degrees(walking_heading_rad(acc, mag))) == pytest.approx(90.0)


def test_walking_heading_continuous_from_flat_to_upright():
    yaw_deg = 37.0
    pitches = np.linspace(0, 90, 91)
    # heading yaw (clockwise) = rotation of -yaw about up; then pitch the top edge up about device x
    rot = Rotation.from_euler("z", -yaw_deg, degrees=True) * Rotation.from_euler("x", pitches[:, None], degrees=True)
    acc, mag = _sensors(rot)
    got = np.degrees(walking_heading_rad(acc, mag))
    np.testing.assert_allclose(angle_diff_deg(got, yaw_deg), 0.0, atol=1e-6)
    pitch, roll = pitch_roll_rad(acc)
    np.testing.assert_allclose(np.degrees(pitch), pitches, atol=1e-6)
    np.testing.assert_allclose(roll, 0.0, atol=1e-9)


def test_heading_vectors_file(vectors_dir):
    d = np.loadtxt(vectors_dir / "heading_vectors.csv", delimiter=",", comments="#", skiprows=6)
    got = np.degrees(walking_heading_rad(d[:, 0:3], d[:, 3:6]))
    assert np.abs(angle_diff_deg(got, d[:, 7])).max() < 1e-3
    flat = d[:, 6] == 0
    got_dev = np.degrees(device_heading_rad(d[flat, 0:3], d[flat, 3:6]))
    assert np.abs(angle_diff_deg(got_dev, d[flat, 7])).max() < 1e-3


def _load_vectors(path) -> dict[str, np.ndarray]:
    """Columns of a shared vectors CSV by header name ('#' comment lines first, then a header)."""
    lines = [ln for ln in path.read_text(encoding="utf-8").splitlines() if ln and not ln.startswith("#")]
    names = lines[0].split(",")
    d = np.loadtxt(lines[1:], delimiter=",", ndmin=2)
    assert d.shape[1] == len(names), f"{path.name}: {len(names)} header columns, {d.shape[1]} values"
    return {n: d[:, i] for i, n in enumerate(names)}


def _acc_mag(cols: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    acc = np.column_stack([cols[f"acc_{k}_mps2"] for k in "xyz"])
    mag = np.column_stack([cols[f"mag_{k}_ut"] for k in "xyz"])
    return acc, mag


def test_walking_direction_roll_file(vectors_dir):
    d = _load_vectors(vectors_dir / "walking_direction_roll.csv")
    acc, mag = _acc_mag(d)
    assert len(acc) == 118 and np.abs(d["roll_deg"]).max() == 30.0  # the rows with roll are there
    got = np.degrees(walking_heading_rad(acc, mag))
    assert np.abs(angle_diff_deg(got, d["heading_deg"])).max() < 0.01
    # the file's pitch and roll are those of pitch_roll_rad (the Z-X-Y attitude of DESIGN.md)
    pitch, roll = pitch_roll_rad(acc)
    np.testing.assert_allclose(np.degrees(pitch), d["pitch_deg"], atol=1e-4)
    has_roll = d["pitch_deg"] < 89.0  # roll is undefined upright
    assert np.abs(angle_diff_deg(np.degrees(roll[has_roll]), d["roll_deg"][has_roll])).max() < 1e-4


def _hand_attitude(heading_deg, pitch_deg, roll_deg) -> Rotation:
    """DESIGN.md's attitude of a phone in the hand, device -> ENU: R = Rz(−heading) Rx(pitch) Ry(roll)."""
    h, p, r = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (heading_deg, pitch_deg, roll_deg)))
    # scipy: upper-case axes are intrinsic, "ZXY" with angles (a, b, c) is Rz(a) Rx(b) Ry(c)
    return Rotation.from_euler("ZXY", np.stack([-h, p, r], axis=-1), degrees=True)


def test_hand_attitude_euler_sequence():
    # against the three matrices written out by hand
    def rx(a):
        c, s = np.cos(a), np.sin(a)
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])

    def ry(a):
        c, s = np.cos(a), np.sin(a)
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])

    def rz(a):
        c, s = np.cos(a), np.sin(a)
        return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])

    h, p, r = np.radians([37.0, 45.0, 20.0])
    np.testing.assert_allclose(
        _hand_attitude(37.0, 45.0, 20.0).as_matrix(), rz(-h) @ rx(p) @ ry(r), atol=1e-12
    )
    # facing east, flat: device +y points east
    np.testing.assert_allclose(_hand_attitude(90.0, 0.0, 0.0).apply([0, 1.0, 0]), [1, 0, 0], atol=1e-12)
    # facing north, upright: +y up, the back camera (−z) north
    up = _hand_attitude(0.0, 90.0, 0.0)
    np.testing.assert_allclose(up.apply([0, 1.0, 0]), [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(up.apply([0, 0, -1.0]), [0, 1, 0], atol=1e-12)
    # the roll is about the phone's own long axis after the pitch: +y stays where the pitch put it,
    # and a positive roll lowers the right edge
    rolled = _hand_attitude(0.0, 45.0, 20.0)
    np.testing.assert_allclose(rolled.apply([0, 1.0, 0]), [0, np.sqrt(0.5), np.sqrt(0.5)], atol=1e-12)
    assert rolled.apply([1.0, 0, 0])[2] < 0


def _hand_sensors(heading_deg, pitch_deg, roll_deg):
    return _sensors(_hand_attitude(heading_deg, pitch_deg, roll_deg))


def test_walking_heading_exact_under_roll_up_to_60_deg_pitch():
    rng = np.random.default_rng(11)
    p, r = np.meshgrid(np.arange(0.0, 90.0), np.arange(-40.0, 41.0, 2.5), indexing="ij")
    p, r = p.ravel(), r.ravel()
    h = rng.uniform(0.0, 360.0, p.size)
    acc, mag = _hand_sensors(h, p, r)
    err = angle_diff_deg(np.degrees(walking_heading_rad(acc, mag)), h)
    flat = p <= UPRIGHT_BLEND_START_DEG
    assert np.abs(err[flat]).max() < 1e-9
    # in the blend the result lies between the +y answer (exact) and the upright one (off by −roll)
    assert np.all(np.abs(err) <= np.abs(r) + 1e-9)
    assert np.all(err * np.sign(r) <= 1e-9)
    # pitched down ("flat-like": device +y) it is exact too
    pd = rng.uniform(-85.0, 0.0, 500)
    rd = rng.uniform(-40.0, 40.0, 500)
    hd = rng.uniform(0.0, 360.0, 500)
    acc, mag = _hand_sensors(hd, pd, rd)
    assert np.abs(angle_diff_deg(np.degrees(walking_heading_rad(acc, mag)), hd)).max() < 1e-9


def test_old_fixed_axis_was_wrong_under_roll():
    """The fixed axis (+y) + (−z) is off by atan2(−sin r, cos p + cos r sin p); the new one is exact."""
    acc, mag = _hand_sensors(100.0, 45.0, 20.0)
    old = np.degrees(azimuth_of_device_axis_rad(acc, mag, WALK_AXIS_FLAT + WALK_AXIS_UPRIGHT))
    p, r = np.radians(45.0), np.radians(20.0)
    expected = np.degrees(np.arctan2(-np.sin(r), np.cos(p) + np.cos(r) * np.sin(p)))
    assert float(angle_diff_deg(old, 100.0)) == pytest.approx(expected, abs=1e-9)
    assert expected == pytest.approx(-14.0, abs=0.1)
    new = np.degrees(walking_heading_rad(acc, mag))
    assert float(angle_diff_deg(new, 100.0)) == pytest.approx(0.0, abs=1e-9)


def test_walking_heading_continuous_into_upright_with_roll():
    pitches = np.arange(55.0, 90.0 + 1e-9, 0.5)
    for roll in np.arange(-38.0, 38.1, 2.0):
        acc, mag = _hand_sensors(123.0, pitches, roll)
        got = np.degrees(walking_heading_rad(acc, mag))
        assert np.abs(angle_diff_deg(got[1:], got[:-1])).max() < 1.0, roll
        # upright, a roll is a turn: the back camera's azimuth is heading − roll
        assert float(angle_diff_deg(got[-1], 123.0 - roll)) == pytest.approx(0.0, abs=1e-6)
    # no roll: every pitch is exact
    acc, mag = _hand_sensors(123.0, pitches, 0.0)
    got = np.degrees(walking_heading_rad(acc, mag))
    np.testing.assert_allclose(angle_diff_deg(got, 123.0), 0.0, atol=1e-9)


def test_walking_axis_is_exactly_plus_y_below_60_deg():
    rng = np.random.default_rng(3)
    rot = Rotation.random(5000, random_state=4)
    up = rot.inv().apply([0.0, 0.0, 1.0]) * rng.uniform(1e-3, 1e3, (5000, 1))  # any length
    pitch, _ = pitch_roll_rad(up)
    below = np.degrees(pitch) < UPRIGHT_BLEND_START_DEG
    assert below.sum() > 4000 and (~below).sum() > 100
    ax = walking_axis_device(up)
    assert ax.shape == up.shape
    assert np.array_equal(ax[below], np.tile([0.0, 1.0, 0.0], (below.sum(), 1)))
    # above: (0, 1 − s, −s) with s in (0, 1], rising with the pitch
    s = -ax[~below, 2]
    assert np.all(ax[~below, 0] == 0.0) and np.allclose(ax[~below, 1], 1.0 - s, atol=0, rtol=0)
    assert np.all((s >= 0.0) & (s <= 1.0))
    order = np.argsort(pitch[~below])
    assert np.all(np.diff(s[order]) >= 0.0)
    # independent of the vector's length
    np.testing.assert_allclose(walking_axis_device(up * 9.81), ax, atol=1e-15)


def test_walking_axis_ends_and_smooth_start():
    def at(pitch_deg):
        p = np.radians(np.asarray(pitch_deg, dtype=float))
        return walking_axis_device(np.stack([np.zeros_like(p), np.sin(p), np.cos(p)], axis=-1))

    assert walking_axis_device(np.array([0.0, 0.0, 9.81])).tolist() == [0.0, 1.0, 0.0]
    assert walking_axis_device(np.array([0.0, 9.81, 0.0])).tolist() == [0.0, 0.0, -1.0]
    assert at(UPRIGHT_BLEND_END_DEG).tolist() == [0.0, 0.0, -1.0]
    assert walking_axis_device(np.array([0.0, -9.81, 0.0])).tolist() == [0.0, 1.0, 0.0]  # top edge down
    # C¹ at the start of the blend: s grows like (Δp)², so its slope there is zero
    ds = -at(np.array([60.0 + 1e-3, 60.0 + 2e-3]))[:, 2]
    assert ds[1] == pytest.approx(4 * ds[0], rel=1e-3) and ds[0] < 1e-6
    # zero vector: NaN, not a warning or an exception
    with np.errstate(all="raise"):
        assert np.isnan(walking_axis_device(np.zeros((2, 3)))).all()
    with pytest.raises(TraceError, match=r"up: expected \(N, 3\) or \(3,\) vectors, found shape \(4, 2\)"):
        walking_axis_device(np.zeros((4, 2)))


def test_walking_heading_blocks_give_the_same_numbers():
    rng = np.random.default_rng(5)
    n = 3 * 16384 + 7  # several blocks and a short last one
    acc = rng.normal(size=(n, 3))
    mag = rng.normal(size=(n, 3))
    got = walking_heading_rad(acc, mag)
    assert got.shape == (n,)
    assert np.array_equal(got, azimuth_of_device_axis_rad(acc, mag, walking_axis_device(acc)))
    # broadcasting a single field, and single samples
    one = walking_heading_rad(acc, mag[0])
    assert np.array_equal(one[:5], walking_heading_rad(acc[:5], np.tile(mag[0], (5, 1))))
    assert np.ndim(walking_heading_rad(acc[0], mag[0])) == 0


def test_roll_sign_right_edge_down():
    # roll about device y by +30 deg (right-handed) lowers the right edge (+x)
    rot = Rotation.from_euler("y", 30, degrees=True)
    acc, _ = _sensors(rot)
    pitch, roll = pitch_roll_rad(acc)
    assert float(np.degrees(roll)) == pytest.approx(30.0)
    assert rot.apply([1.0, 0, 0])[2] < 0


def test_angle_helpers():
    assert float(wrap_360_deg(-1e-15)) == 0.0
    assert float(wrap_360_deg(725.0)) == pytest.approx(5.0)
    np.testing.assert_allclose(angle_diff_deg(np.array([350.0, 10.0]), np.array([10.0, 350.0])), [-20.0, 20.0])
    assert float(circular_mean_deg(np.array([350.0, 10.0]))) == pytest.approx(0.0, abs=1e-9)


def test_calibration_does_not_import_compass():
    """DESIGN stage order: calibration -> compass; no stage imports a later one (the shared eq. 5
    helpers live in pdr.frames, and pdr.heading.compass re-exports the same objects)."""
    import ast
    from pathlib import Path

    import pdr.calibration
    import pdr.frames
    import pdr.heading.compass

    for f in Path(pdr.calibration.__file__).parent.glob("*.py"):
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
            mods = [a.name for a in node.names] if isinstance(node, ast.Import) else (
                [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            assert not any(m == "pdr.heading.compass" or m.startswith("pdr.heading.compass.") for m in mods), f
    for name in ("dip_angle_deg", "horizontal_vector_ut", "azimuth_from_horizontal_rad", "calibrated_heading_rad"):
        assert getattr(pdr.heading.compass, name) is getattr(pdr.frames, name)


def test_headings_never_reach_360():
    # np.mod of a tiny negative angle is 2π itself; the API promises [0, 360)
    acc, mag = np.array([0.0, 0.0, 9.81]), np.array([1e-15, 30.0, -40.0])
    h = float(device_heading_rad(acc, mag))
    assert 0.0 <= h < 2 * np.pi
