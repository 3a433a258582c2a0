"""A tilt that linear acceleration does not pull, and a field that must turn as the gyroscope says (issue 22)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from pdr.heading.batch import replay_heading
from pdr.heading.fusion import FusionConfig
from pdr.heading.provider import ProviderConfig
from pdr.motion.attitude import TiltConfig, tilt_replay

G0 = 9.80665


def _tilt_error_deg(config: TiltConfig, accel_mps2: float) -> float:
    """A level phone moved back and forth along +x (no rotation) at 1 Hz: the tilt's RMS error after 10 s, deg."""
    t = np.arange(0.0, 60.0, 0.01)
    acc = np.column_stack([accel_mps2 * np.sin(2 * np.pi * t), 0 * t, G0 + 0 * t])
    kinds = np.tile([0, 1], t.size)
    tt = np.repeat(t, 2)
    v = np.empty((2 * t.size, 3))
    v[0::2], v[1::2] = acc, 0.0
    g, _, _ = tilt_replay(kinds, tt, v, config)
    g = g[0::2][t > 10.0]
    up = g / np.linalg.norm(g, axis=1, keepdims=True)
    return float(np.sqrt(np.mean(np.degrees(np.arccos(np.clip(up[:, 2], -1.0, 1.0))) ** 2)))


def test_a_translation_back_and_forth_does_not_tilt_the_phone():
    inertial = _tilt_error_deg(TiltConfig(), 3.0)
    low_pass_alone = _tilt_error_deg(TiltConfig(raw_agree_deg=0.0), 3.0)
    raw = _tilt_error_deg(TiltConfig(inertial_tau_s=0.0), 3.0)
    # 3 m/s² back and forth: 0.14° (the low-pass alone 0.02°) against 1.7° with the raw pull
    assert low_pass_alone < 0.05 and inertial < 0.3 < 1.0 < raw
    assert _tilt_error_deg(TiltConfig(), 0.0) < 1e-6  # at rest: exact


def test_the_inertial_low_pass_still_follows_a_real_tilt():
    """The phone tilted by 30° about x over 1 s (the gyroscope says so): the tilt follows it at once."""
    t = np.arange(0.0, 20.0, 0.01)
    ang = np.radians(30.0) * np.clip(t - 5.0, 0.0, 1.0)
    rate = np.where((t >= 5.0) & (t < 6.0), np.radians(30.0), 0.0)
    # gravity's reaction in the device frame of a phone rotated by ang about +x
    up_dev = Rotation.from_euler("x", ang[:, None]).inv().apply([0.0, 0.0, 1.0])
    kinds = np.tile([0, 1], t.size)
    v = np.empty((2 * t.size, 3))
    v[0::2], v[1::2] = G0 * up_dev, np.column_stack([rate, 0 * t, 0 * t])
    g, _, _ = tilt_replay(kinds, np.repeat(t, 2), v, TiltConfig())
    up = g[0::2] / np.linalg.norm(g[0::2], axis=1, keepdims=True)
    err = np.degrees(np.arccos(np.clip(np.sum(up * up_dev, axis=1), -1.0, 1.0)))
    assert err[t > 6.2].max() < 1.0  # the turn itself comes from the gyroscope, exactly


def _spin(magnet_ut):
    """A level phone turning about the vertical at 1 rad/s in a clean 45 µT field (+ a magnet carried with it)."""
    t = np.arange(0.0, 30.0, 0.01)
    yaw = 1.0 * t
    world_field = np.array([0.0, 22.0, -39.0])  # north and down, µT (ENU)
    m = Rotation.from_euler("z", yaw[:, None]).inv().apply(world_field) + np.asarray(magnet_ut)
    acc = np.tile([0.0, 0.0, G0], (t.size, 1))
    gyro = np.column_stack([0 * t, 0 * t, np.ones(t.size)])
    return t, acc, gyro, m


def test_a_magnet_carried_with_the_phone_is_refused_a_clean_field_is_not():
    on = ProviderConfig(reorder_window_s=0.0, fusion=FusionConfig(smooth=False, field_turn_max_deg=10.0,
                                                                   max_field_dev_ut=60.0, max_dip_dev_deg=90.0))
    off = ProviderConfig(reorder_window_s=0.0, fusion=FusionConfig(smooth=False, field_turn_max_deg=0.0,
                                                                    max_field_dev_ut=60.0, max_dip_dev_deg=90.0))
    t, acc, gyro, m = _spin([0.0, 0.0, 0.0])
    clean = replay_heading((t, acc), (t, gyro), mag=(t, m), config=on)
    t, acc, gyro, m = _spin([15.0, 0.0, 0.0])
    carried = replay_heading((t, acc), (t, gyro), mag=(t, m), config=on)
    bands_only = replay_heading((t, acc), (t, gyro), mag=(t, m), config=off)
    late = clean.t_s > 5.0
    assert clean.disturbed[late].mean() < 0.05
    assert carried.disturbed[late].mean() > 0.8 > bands_only.disturbed[late].mean()


def _unseen_tilt_error_deg(rate_hz: float, at_s: np.ndarray) -> np.ndarray:
    """At rest, level; at 10 s the accelerometer turns 15° about x and the gyroscope says nothing: the tilt's error at ``at_s``."""
    t = np.arange(0.0, 30.0, 1.0 / rate_hz)
    tilt = np.where(t < 10.0, 0.0, np.radians(15.0))
    acc = G0 * np.column_stack([0 * t, np.sin(tilt), np.cos(tilt)])
    kinds = np.tile([1, 0], t.size)  # equal times: the gyroscope's sample first
    v = np.zeros((2 * t.size, 3))
    v[1::2] = acc
    g, _, _ = tilt_replay(kinds, np.repeat(t, 2), v)
    g = g[1::2]
    up = g / np.linalg.norm(g, axis=1, keepdims=True)
    err = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", up, acc / G0), -1.0, 1.0)))
    return np.interp(at_s, t, err)


def test_the_tilt_corrects_an_unseen_tilt_in_the_same_time_at_any_rate():
    """Every gain of the tilt is a time constant, not a count of samples: 25, 100 and 400 Hz agree."""
    at = 10.0 + np.array([0.5, 1.0, 2.0, 4.0, 8.0, 16.0])
    errs = np.array([_unseen_tilt_error_deg(r, at) for r in (25.0, 100.0, 400.0)])
    assert np.all(np.diff(errs, axis=1) < 0.0)  # it converges
    assert errs[:, 0].min() > 5.0 and errs[:, -1].max() < 1.0  # from the 15° towards 0
    np.testing.assert_allclose(errs, np.broadcast_to(errs[1], errs.shape), atol=0.3)


def _turned_field_heading_deg(rate_hz: float, at_s: np.ndarray) -> np.ndarray:
    """A still, level phone; at 30 s its field turns 20° (the gyroscope says nothing): the heading at ``at_s``, deg."""
    t = np.arange(0.0, 120.0, 1.0 / rate_hz)
    ang = np.where(t < 30.0, 0.0, np.radians(20.0))
    bh, bz = 20.0, -40.0  # a field of 44.7 µT, dip 63°, north along device +y before the turn
    mag = np.column_stack([-bh * np.sin(ang), bh * np.cos(ang), np.full(t.size, bz)])
    acc = np.tile([0.0, 0.0, G0], (t.size, 1))
    b = replay_heading((t, acc), (t, np.zeros((t.size, 3))), (t, mag), config=ProviderConfig())
    h = np.degrees(np.unwrap(b.device_heading_rad))
    return np.interp(at_s, b.t_s, h)


def test_the_heading_takes_a_turned_field_in_the_same_time_at_any_rate():
    """The filter's nodes, gate and reset run on time, not on sample counts: 25, 100 and 200 Hz agree."""
    at = np.array([29.0, 35.0, 45.0, 60.0, 90.0, 119.0])
    hs = np.array([_turned_field_heading_deg(r, at) for r in (25.0, 100.0, 200.0)])
    np.testing.assert_allclose(hs, np.broadcast_to(hs[1], hs.shape), atol=0.5)
    # north before the turn; then device +y is 20° clockwise of the field's north, and the heading goes there
    # (at 119 s 22°: the bias state took part of the move for a drift, as a Kalman filter with a bias does)
    assert abs(hs[1, 0]) < 0.5 and 2.0 < hs[1, 1] < hs[1, 2] < hs[1, 3] < hs[1, 4] and 15.0 < hs[1, -1] < 25.0


def _swung_on_an_arc(rate_hz: float = 100.0) -> tuple[float, float]:
    """A level phone swung ±45° at 0.5 Hz about a vertical axis 0.1 m from it, in a clean field (dip 63°).

    Returns the mean error after 20 s, deg, of the provider's device heading and of the compass tilted with
    ``g`` (the tilt the gyroscope's turn uses, which takes the raw sample where it agrees with the low-pass).
    """
    from pdr.frames import azimuth_of_device_axis_rad

    t = np.arange(0.0, 120.0, 1.0 / rate_hz)
    amp, w, r = np.radians(45.0), np.pi, 0.1
    psi, dpsi, ddpsi = amp * np.sin(w * t), amp * w * np.cos(w * t), -amp * w * w * np.sin(w * t)
    c, s = np.cos(psi), np.sin(psi)  # device x radially out (cos ψ, sin ψ, 0) in ENU, device y along the arc
    ax = r * (-ddpsi * s - dpsi**2 * c)  # d²/dt² of r (cos ψ, sin ψ): the centripetal and tangential parts
    ay = r * (ddpsi * c - dpsi**2 * s)
    acc = np.column_stack([ax * c + ay * s, -ax * s + ay * c, np.full(t.size, G0)])  # specific force, device frame
    gyro = np.column_stack([0 * t, 0 * t, dpsi])
    mag = np.column_stack([20.0 * s, 20.0 * c, np.full(t.size, -40.0)])  # (0, 20, −40) µT ENU in the device frame
    b = replay_heading((t, acc), (t, gyro), (t, mag), config=ProviderConfig())
    truth = np.interp(b.t_s, t, -psi)  # device +y's azimuth, clockwise from north

    def mean_err(h: np.ndarray) -> float:
        return float(np.degrees(np.mean(((h - truth + np.pi) % (2 * np.pi) - np.pi)[b.t_s > 20.0])))

    j = np.round(b.t_s * rate_hz).astype(int)
    return mean_err(b.device_heading_rad), mean_err(azimuth_of_device_axis_rad(b.up, mag[j], np.array([0.0, 1.0, 0.0])))


def test_a_phone_swung_on_an_arc_keeps_its_compass_unbiased():
    """The compass is tilted with the inertial low-pass, which averages the swing's acceleration out (it is periodic).

    ``g`` leans towards the swing's centripetal pull where the raw sample agrees with the low-pass (1–2° of tilt
    fixed in the device frame): a compass tilted with it reads 1.2° off on the mean (−1.09° for the heading that
    took it, before); with the low-pass the heading's mean error is 0.01°.
    """
    heading, compass_with_g = _swung_on_an_arc()
    assert abs(heading) < 0.2
    assert compass_with_g < -0.6  # the bias the low-pass keeps out of the compass is there to keep out


def test_the_angle_between_two_axes_about_up_matches_an_independent_levelling():
    """``turn_between``: clockwise about up from r's horizontal direction to a's, by levelling with scipy."""
    from pdr.heading_step.axis import turn_between

    rng = np.random.default_rng(11)
    for _ in range(200):
        u, r, a = (v / np.linalg.norm(v) for v in rng.normal(size=(3, 3)))
        level, _ = Rotation.align_vectors([[0.0, 0.0, 1.0]], [u])  # device frame → a frame with up along +z
        (rx, ry, _), (ax, ay, _) = level.apply(r), level.apply(a)
        expected = np.arctan2(ax, ay) - np.arctan2(rx, ry)  # azimuths clockwise from +y (north)
        got = turn_between(*u, *r, *a)
        assert abs((got - expected + np.pi) % (2 * np.pi) - np.pi) < 1e-9


def _device_y_error_deg(t: np.ndarray, body: Rotation, gyro: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(row times, |heading error| deg) of the provider tracking device +y of a phone turned as ``body``.

    ``body``: device → ENU per sample of ``t``; ``gyro`` its rate in the device frame; a clean field, dip 63°.
    """
    acc, mag = body.inv().apply([0.0, 0.0, G0]), body.inv().apply([0.0, 20.0, -40.0])  # ENU: up, the field
    b = replay_heading((t, acc), (t, gyro), (t, mag), config=ProviderConfig(axis_device=(0.0, 1.0, 0.0)))
    y = body.apply([0.0, 1.0, 0.0])
    truth = np.arctan2(y[:, 0], y[:, 1])[np.searchsorted(t, b.t_s)]
    return b.t_s, np.abs(np.degrees((b.device_heading_rad - truth + np.pi) % (2 * np.pi) - np.pi))


def _through_the_vertical_error_deg(gyro_scale: float) -> tuple[float, float]:
    """Device +y pitched up to 0.5° from the vertical in 1 s, held 10 s, pitched back (gyroscope x scaled).

    Returns the largest heading error of device +y (the tracked axis), deg, from 3 to 10 s and from 10 to 39 s
    after the phone is level again.
    """
    t = np.arange(0.0, 60.0, 0.01)
    pitch = np.radians(89.5) * (np.clip(t - 10.0, 0.0, 1.0) - np.clip(t - 21.0, 0.0, 1.0))
    body = Rotation.from_euler("z", np.radians(30.0)) * Rotation.from_rotvec(np.column_stack([pitch, 0 * t, 0 * t]))
    gyro = np.column_stack([gyro_scale * np.gradient(pitch, t), 0 * t, 0 * t])
    ts, err = _device_y_error_deg(t, body, gyro)
    return float(err[(ts > 24.0) & (ts < 31.0)].max()), float(err[ts > 31.0].max())


def test_an_axis_taken_through_the_vertical_keeps_its_heading():
    """A steep axis turns as its most level device axis does, plus the angle to it at the current up.

    With a gyroscope 2 % over, the pitch-up overshoots: the tilt has device +y past the vertical (its azimuth
    180° round) until the accelerometer brings it back. The old step turned the axis by the gyroscope alone,
    so it kept the 180° once level again (179.7° from 3 to 10 s after, 0.93° still later, the compass
    pulling it back); now the tilt's correction turns it back too (0.07°, then 0.03°).
    """
    assert max(_through_the_vertical_error_deg(1.0)) < 0.1
    soon, later = _through_the_vertical_error_deg(1.02)
    assert soon < 0.3 and later < 0.1


def _steep_turn_error_deg() -> tuple[np.ndarray, np.ndarray]:
    """Device +y held 75° up (steep) and turned about the vertical by 90° at 10–20 s: (row times, |heading error| deg)."""
    t = np.arange(0.0, 60.0, 0.01)
    yaw = np.radians(90.0) * np.clip((t - 10.0) / 10.0, 0.0, 1.0)
    body = Rotation.from_rotvec(np.column_stack([0 * t, 0 * t, yaw])) * Rotation.from_euler("x", np.radians(75.0))
    gyro = body.inv().apply(np.column_stack([0 * t, 0 * t, np.gradient(yaw, t)]))  # the body rate, device frame
    return _device_y_error_deg(t, body, gyro)


def test_a_steep_axis_takes_its_north_from_the_compass_and_turns_right():
    """Steep, the compass reads the level device axis's azimuth and adds the gyroscope's angle to the tracked one.

    Held 75° up, device +y's north comes from the compass at the first fix and stays right through a 90° turn
    about the vertical (the gyroscope's turn through the level axis, the compass through the same angle).
    """
    t, err = _steep_turn_error_deg()
    assert err[t > 2.0].max() < 0.5
