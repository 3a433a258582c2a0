"""The heading filter through the provider's replay: gyro bias, disturbance rejection, gating, smoothing.

The walks here are a phone lying flat (walking axis = device +y) turning about the vertical, made
from sensor streams: the gyroscope's z rate = −(heading rate), the field turned into the device
frame, so every stage (tilt, field check, compass, filter) runs as it does on a recording.
"""

from __future__ import annotations

import datetime

import numpy as np
import pytest

from pdr.errors import ConfigError
from pdr.frames import angle_diff_deg
from pdr.heading.batch import replay_heading
from pdr.heading.fusion import FusionConfig, rts_smooth
from pdr.heading.provider import ProviderConfig

B_H, B_Z = 25.0, 40.0  # horizontal and downward field, µT (dip 58°)


def _flat(heading_rad, t, gyro_bias_radps=0.0, extra_enu_ut=None, noise_deg=0.0, seed=0):
    """Streams of a flat phone whose +y points along ``heading_rad`` (clockwise from magnetic north)."""
    rng = np.random.default_rng(seed)
    n = t.size
    acc = np.tile([0.0, 0.0, 9.80665], (n, 1)) + rng.normal(0, 0.02, (n, 3))
    rate = np.gradient(heading_rad, t)
    gyro = np.column_stack([np.zeros(n), np.zeros(n), -rate + gyro_bias_radps]) + rng.normal(0, 0.002, (n, 3))
    b = np.tile([0.0, B_H, -B_Z], (n, 1))  # world ENU
    if extra_enu_ut is not None:
        b = b + extra_enu_ut
    seen = heading_rad + np.radians(rng.normal(0, noise_deg, n)) if noise_deg else heading_rad
    c, s = np.cos(seen), np.sin(seen)
    # device x = (cos ψ, −sin ψ) in (east, north), device y = (sin ψ, cos ψ)
    mag = np.column_stack([c * b[:, 0] - s * b[:, 1], s * b[:, 0] + c * b[:, 1], b[:, 2]])
    return (t, acc), (t, gyro), (t, mag)


def _run(heading_rad, t, smooth=False, fusion=None, **kw):
    a, g, m = _flat(heading_rad, t, **kw)
    cfg = ProviderConfig(reorder_window_s=0.0, gyro_bias=None, fusion=fusion or FusionConfig(smooth=smooth))
    return replay_heading(a, g, mag=m, config=cfg, smooth=smooth)


def _err(b, heading_rad, t):
    return angle_diff_deg(np.degrees(b.heading_rad), np.degrees(np.interp(b.t_s, t, heading_rad)))


def _turning(n_s=120.0, fs=50.0):
    t = np.arange(0, n_s, 1 / fs)
    k = t / 30
    turns = np.floor(k) + np.clip((k - np.floor(k)) * 15, 0, 1) - 1  # 2-s turns every 30 s
    return t, np.radians(20 + 90 * turns + 15 * np.sin(t / 7))


def test_gyro_bias_is_learnt_and_removed():
    t, h = _turning(300.0)
    b = _run(h, t, gyro_bias_radps=0.003, noise_deg=5.0)  # 0.17 deg/s
    late = b.t_s > 150
    assert np.sqrt(np.mean(_err(b, h, t)[late] ** 2)) < 2.0
    gyro_only = np.degrees(0.003 * 300)
    assert gyro_only > 40  # what the bias alone would have done


def test_disturbed_stretch_is_refused_and_flagged():
    t, h = _turning(120.0)
    extra = np.zeros((t.size, 3))
    inside = (t > 40) & (t < 60)  # 20 s beside a steel cabinet: +25 µT east, +10 µT up
    extra[inside] = [25.0, 0.0, 10.0]
    b = _run(h, t, extra_enu_ut=extra, noise_deg=3.0)
    e = _err(b, h, t)
    dist = (b.t_s > 41) & (b.t_s < 59)
    assert np.abs(e[dist]).max() < 3.0
    assert b.disturbed[dist].mean() > 0.9 and b.disturbed[b.t_s > 70].mean() < 0.1
    # the compass alone there is off by tens of degrees
    bh = np.array([25.0, B_H, -B_Z + 10.0])
    assert abs(np.degrees(np.arctan2(bh[0], bh[1]))) > 30


def test_innovation_gate_refuses_a_bent_field():
    """A field turned 60° but of the same strength and dip passes the field check; the gate refuses it."""
    t, h = _turning(120.0)
    seen = h.copy()
    bent = (t > 50) & (t < 56)
    seen[bent] += np.radians(60.0)
    a, g, _ = _flat(h, t)
    _, _, m = _flat(seen, t)
    # the gate is 3 σ of the innovation: with the default σ_compass (40°, indoor fields) a 60° bend is
    # within it; a compass trusted to 10° refuses it
    b = replay_heading(a, g, mag=m, config=ProviderConfig(reorder_window_s=0.0, gyro_bias=None,
                                                          fusion=FusionConfig(smooth=False, sigma_compass_deg=10.0)))
    e = _err(b, h, t)
    assert np.abs(e[(b.t_s > 50) & (b.t_s < 60)]).max() < 3.0
    assert b.disturbed[(b.t_s > 51) & (b.t_s < 56)].mean() > 0.8


def test_smoother_corrects_a_wrong_start():
    """The compass is 40° off (a bent field) for the first 20 s: causal starts wrong, smoothing fixes it."""
    t, h = _turning(120.0)
    seen = h.copy()
    seen[t < 20] += np.radians(40.0)
    a, g, _ = _flat(h, t)
    _, _, m = _flat(seen, t)
    fc = FusionConfig(sigma_compass_deg=10.0)
    causal = replay_heading(a, g, mag=m, config=ProviderConfig(reorder_window_s=0.0, gyro_bias=None, fusion=fc))
    smooth = replay_heading(a, g, mag=m, config=ProviderConfig(reorder_window_s=0.0, gyro_bias=None, fusion=fc),
                            smooth=True)
    early = (causal.t_s > 2) & (causal.t_s < 18)
    e_causal = np.median(np.abs(_err(causal, h, t)[early]))
    assert e_causal > 30.0
    # the gyroscope ties the start to the well-measured rest of the walk: the smoothed start is
    # pulled most of the way back (the 20 s of consistent wrong measurements still weigh)
    assert np.median(np.abs(_err(smooth, h, t)[early])) < 0.5 * e_causal
    assert np.abs(_err(smooth, h, t)[(smooth.t_s > 30) & (smooth.t_s < 60)]).max() < 3.0
    # and after the reset the causal filter has the north back
    assert np.abs(_err(causal, h, t)[causal.t_s > 60]).max() < 5.0


def test_wraparound_near_north():
    t = np.arange(0, 60, 0.02)
    h = np.radians(5.0 * np.sin(t / 3))  # wiggling across north
    b = _run(h, t, noise_deg=2.0)
    assert np.abs(np.diff(b.heading_rad)).max() < 0.1  # continuous: no 2π jumps (the first fix's step: 3°)
    assert np.abs(np.diff(b.heading_rad[b.t_s > 1.0])).max() < 0.02
    assert np.abs(_err(b, h, t)[b.t_s > 5]).max() < 3.0


def test_a_locked_out_filter_takes_the_compass_again_after_reset_after_s():
    t, h = _turning(120.0)
    seen = h.copy()
    seen[t > 30] += np.radians(90.0)  # the north moves for good (a wrong map north, a new building)
    a, g, _ = _flat(h, t)
    _, _, m = _flat(seen, t)
    e_reset = replay_heading(a, g, mag=m, config=ProviderConfig(reorder_window_s=0.0, gyro_bias=None,
                                                                fusion=FusionConfig(sigma_compass_deg=10.0)))
    never = replay_heading(a, g, mag=m, config=ProviderConfig(
        reorder_window_s=0.0, gyro_bias=None, fusion=FusionConfig(sigma_compass_deg=10.0, reset_after_s=1e9)))
    late = e_reset.t_s > 60
    seen_deg = np.degrees(np.interp(e_reset.t_s, t, seen))
    assert np.abs(angle_diff_deg(np.degrees(e_reset.heading_rad), seen_deg)[late]).max() < 5.0
    assert np.abs(angle_diff_deg(np.degrees(never.heading_rad), seen_deg)[late]).min() > 45.0


def test_a_nan_gyro_or_accelerometer_sample_does_not_poison_the_heading():
    t, h = _turning(60.0)
    a, g, m = _flat(h, t)
    g[1][100] = np.nan
    a[1][200] = np.nan
    b = replay_heading(a, g, mag=m, config=ProviderConfig(reorder_window_s=0.0))
    assert np.isfinite(b.heading_rad).all() and np.isfinite(b.accuracy_deg).all()
    # (a slow turn under 0.9 deg/s on a table looks still to the gyro-bias stage: a few degrees)
    assert np.abs(_err(b, h, t)[b.t_s > 5]).max() < 5.0


def test_config_checks():
    with pytest.raises(ConfigError, match="dt_s"):
        FusionConfig(dt_s=0)
    with pytest.raises(ConfigError, match="min_accept_fraction"):
        FusionConfig(min_accept_fraction=2)
    for bad in (0.0, -3.0, float("nan"), 181.0, "12"):
        with pytest.raises(ConfigError, match="model_dip_dev_deg"):
            FusionConfig(model_dip_dev_deg=bad)
        with pytest.raises(ConfigError, match="max_dip_dev_deg"):
            FusionConfig(max_dip_dev_deg=bad)
    assert (FusionConfig().model_dip_band_deg, FusionConfig(smooth=False).model_dip_band_deg) == (12.0, 25.0)
    assert FusionConfig(smooth=False, model_dip_dev_deg=7.0).model_dip_band_deg == 7.0
    for bad in (True, float("nan"), 5.5, -9.0, "0.1"):
        with pytest.raises(ConfigError, match="gyro_bias_deg_s"):
            FusionConfig(gyro_bias_deg_s=bad)
    assert FusionConfig(gyro_bias_deg_s=np.float32(0.25)).gyro_bias_deg_s == pytest.approx(0.25)
    assert type(FusionConfig(gyro_bias_deg_s=np.float32(0.25)).gyro_bias_deg_s) is float
    for name in ("rest_bias_sigma_deg_s", "initial_turn_drift_sigma_deg_per_rad", "sigma_turn_drift_deg_per_rad_per_sqrt_s"):
        for bad in (-0.01, float("nan"), float("inf"), 11.0, "0.03", None):
            with pytest.raises(ConfigError, match=name):
                FusionConfig(**{name: bad})
        assert getattr(FusionConfig(**{name: 0}), name) == 0.0  # 0: off


#: the MS mall and its dates (the World Magnetic Model's field there is the check's reference)
MS_PLACE = (30.27, 120.16)
MS_WHEN = datetime.datetime(2019, 11, 25, tzinfo=datetime.timezone.utc)


def _extra_dip_off(t, off_deg):
    """What :func:`_flat`'s field needs added (ENU µT) to be the model's strength at the MS mall with its dip ``off_deg`` lower."""
    from pdr.geomag import earth_field

    f = earth_field(*MS_PLACE, MS_WHEN)
    dip = np.radians(f.inclination_deg - off_deg)
    return np.column_stack([np.zeros(t.size), f.total_ut * np.cos(dip), -f.total_ut * np.sin(dip)]) - [0.0, B_H, -B_Z]


def _disturbed_share(streams, fusion, lo_s, hi_s, place=MS_PLACE):
    """The share of the estimates flagged disturbed between ``lo_s`` and ``hi_s`` (streams: acc, gyro, mag)."""
    cfg = ProviderConfig(reorder_window_s=0.0, gyro_bias=None, when_utc=MS_WHEN, fusion=fusion)
    b = replay_heading(streams[0], streams[1], mag=streams[2], config=cfg, place=place, smooth=fusion.smooth)
    return float(b.disturbed[(b.t_s > lo_s) & (b.t_s < hi_s)].mean())


def test_the_causal_filter_takes_a_dip_18_deg_off_the_model_and_the_smoother_does_not():
    """The model's dip band: 25° causal, 12° smoothed (FusionConfig.model_dip_band_deg); the recording's own dip: 12°."""
    t, h = _turning(120.0)  # the model's dip for 50 s, then 18° lower
    streams = _flat(h, t, extra_enu_ut=_extra_dip_off(t, np.where(t < 50, 0.0, 18.0)), noise_deg=3.0)

    def disturbed_share(fusion, place=MS_PLACE):
        return _disturbed_share(streams, fusion, 55.0, 90.0, place)  # (after ~100 s the running median has the new dip)

    assert disturbed_share(FusionConfig(smooth=False)) < 0.1  # within 25° of the model's dip: taken
    assert disturbed_share(FusionConfig(smooth=False, model_dip_dev_deg=12.0)) > 0.9
    assert disturbed_share(FusionConfig()) > 0.9  # smoothed: 12°
    # without a place the reference is the recording's running dip: 12° (max_dip_dev_deg) causal too
    assert disturbed_share(FusionConfig(smooth=False), place=None) > 0.9
    assert disturbed_share(FusionConfig(smooth=False, max_dip_dev_deg=25.0), place=None) < 0.1


def test_at_the_start_the_strength_and_dip_bands_are_wider():
    """FusionConfig.start_wide_bands: 20 s smoothed, 0 causal, bands 3× wider in it; a magnet still refused."""
    t, h = _turning(40.0)
    extra = _extra_dip_off(t, np.where(t < 8.0, 30.0, 0.0))  # off both model bands (12°, 25°) at first
    a, g, m = _flat(h, t, extra_enu_ut=extra, noise_deg=3.0)

    def disturbed_share(fusion, streams=(a, g, m)):
        return _disturbed_share(streams, fusion, 1.0, 7.5)

    assert FusionConfig().start_wide_bands == 20.0 and FusionConfig(smooth=False).start_wide_bands == 0.0
    assert disturbed_share(FusionConfig()) < 0.1  # the first 20 s: within 3 × 12°
    assert disturbed_share(FusionConfig(start_wide_bands_s=0.0)) > 0.9  # the whole check: the dip refused
    assert disturbed_share(FusionConfig(smooth=False)) > 0.9
    assert disturbed_share(FusionConfig(smooth=False, start_wide_bands_s=20.0)) < 0.1
    # a magnet beside the phone: 150 µT fails even the wide strength band, with a phone that hardly turns too
    assert disturbed_share(FusionConfig(), (a, g, (m[0], m[1] + np.array([150.0, 0.0, 0.0])))) > 0.9
    # a 30 µT magnet carried with a turning phone (it does not turn with it): the field-turn check refuses it
    spin = 1.0 * t  # rad, 1 rad/s
    a2, g2, m2 = _flat(spin, t, extra_enu_ut=extra, noise_deg=3.0)
    magnet = (m2[0], m2[1] + np.array([30.0, 0.0, 0.0]))  # device frame, µT
    assert disturbed_share(FusionConfig(), (a2, g2, magnet)) > 0.8
    assert disturbed_share(FusionConfig(), (a2, g2, m2)) < 0.1
    for bad in (-1.0, float("nan"), 1e4, "20"):
        with pytest.raises(ConfigError, match="start_wide_bands_s"):
            FusionConfig(start_wide_bands_s=bad)


def test_smoother_matches_the_matrix_rts():
    rng = np.random.default_rng(7)
    k = 60
    dt = rng.uniform(0.4, 0.6, k)
    xs = rng.normal(0, 0.3, (k, 2))
    a = rng.uniform(0.01, 0.2, k)
    c = rng.uniform(-0.001, 0.001, k)
    d = rng.uniform(1e-5, 1e-4, k)
    ps = np.column_stack([a, c, d])
    xp = xs + rng.normal(0, 0.05, (k, 2))
    pp = ps * 1.3
    fx, fp = rts_smooth(xs, ps, xp, pp, dt)
    m = lambda p: np.array([[p[0], p[1]], [p[1], p[2]]])  # noqa: E731
    sx, sp = [xs[-1]], [m(ps[-1])]
    for i in range(k - 2, -1, -1):
        f = np.array([[1.0, -dt[i + 1]], [0.0, 1.0]])
        cc = m(ps[i]) @ f.T @ np.linalg.inv(m(pp[i + 1]))
        sx.insert(0, xs[i] + cc @ (sx[0] - xp[i + 1]))
        sp.insert(0, m(ps[i]) + cc @ (sp[0] - m(pp[i + 1])) @ cc.T)
    assert np.allclose(fx, np.array(sx), atol=1e-10)
    assert np.allclose(fp[:, 0], np.array(sp)[:, 0, 0], atol=1e-12)
    assert np.allclose(fp[:, 1], np.array(sp)[:, 0, 1], atol=1e-12)


def test_smoother_with_the_drift_state_matches_the_matrix_rts():
    """Three states ``[ψ, b, s]`` (the drift per radian turned) against the textbook matrix RTS with ``F = [[1, −dt, −Δρ], …]``."""
    rng = np.random.default_rng(11)
    k = 50
    dt = rng.uniform(0.4, 0.6, k)
    rho = rng.uniform(0.0, 3.0, k)
    xs = rng.normal(0, 0.3, (k, 3))
    mats = []
    for _ in range(k):
        a = rng.normal(0, 1, (3, 3)) * np.array([0.3, 0.01, 0.001])[:, None]
        mats.append(a @ a.T + np.diag([1e-3, 1e-6, 1e-8]))
    pack = lambda m: np.array([m[0, 0], m[0, 1], m[0, 2], m[1, 1], m[1, 2], m[2, 2]])  # noqa: E731
    ps = np.array([pack(m) for m in mats])
    xp = xs + rng.normal(0, 0.05, (k, 3))
    pp = np.array([pack(m * 1.3 + np.diag([1e-4, 1e-7, 1e-9])) for m in mats])
    fx, fp = rts_smooth(xs, ps, xp, pp, dt, rho)
    m = lambda p: np.array([[p[0], p[1], p[2]], [p[1], p[3], p[4]], [p[2], p[4], p[5]]])  # noqa: E731
    sx, sp = [xs[-1]], [m(ps[-1])]
    for i in range(k - 2, -1, -1):
        f = np.array([[1.0, -dt[i + 1], -rho[i + 1]], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
        cc = m(ps[i]) @ f.T @ np.linalg.inv(m(pp[i + 1]))
        sx.insert(0, xs[i] + cc @ (sx[0] - xp[i + 1]))
        sp.insert(0, m(ps[i]) + cc @ (sp[0] - m(pp[i + 1])) @ cc.T)
    assert np.allclose(fx, np.array(sx), rtol=1e-7, atol=1e-10)
    assert np.allclose(fp, np.array([pack(a) for a in sp]), rtol=1e-6, atol=1e-14)
    # with no drift state left (its variance 0) the three-state smoother is the two-state one
    zero = ps.copy(), pp.copy()
    for z in zero:
        z[:, [2, 4, 5]] = 0.0
    x3, _ = rts_smooth(np.column_stack([xs[:, :2], np.zeros(k)]), zero[0], np.column_stack([xp[:, :2], np.zeros(k)]),
                       zero[1], dt, rho)
    x2, _ = rts_smooth(xs[:, :2], zero[0][:, [0, 1, 3]], xp[:, :2], zero[1][:, [0, 1, 3]], dt)
    assert np.allclose(x3[:, :2], x2, atol=1e-12)


def _bias_then_rest_then_magnet(rest_bias_sigma_deg_s):
    """Slope of the heading error (deg/s) with the gyroscope alone, after a rest that followed 80 s of motion.

    A flat phone sways (±20° about the vertical) with a gyroscope bias of 0.1 °/s while it bounces (not still, the
    tilt right): the filter learns the bias from the compass. It then rests 20 s (the rest stage learns the bias
    and corrects the gyroscope), and sways again for 60 s beside a magnet (150 µT: the compass refused).
    """
    fs = 50.0
    t = np.arange(0, 160, 1 / fs)
    moving = (t < 80) | (t >= 100)
    tm = np.where(t < 80, t, np.where(t < 100, 80.0, t - 20.0))  # the sway's own clock: it stops for 20 s
    true = np.radians(30.0 + 20 * np.sin(tm / 9))
    a, g, m = _flat(true, t, gyro_bias_radps=np.radians(0.1), seed=1, noise_deg=2.0)
    acc, mag = a[1].copy(), m[1].copy()
    acc[moving, 2] += 1.0 * np.sin(2 * np.pi * 1.5 * t[moving])
    mag[t >= 100] += [150.0, 0.0, 0.0]
    cfg = ProviderConfig(reorder_window_s=0.0, fusion=FusionConfig(smooth=False, rest_bias_sigma_deg_s=rest_bias_sigma_deg_s))
    b = replay_heading((t, acc), g, mag=(t, mag), config=cfg, smooth=False)
    e, sel = _err(b, true, t), b.t_s > 101
    assert b.disturbed[b.t_s > 101].mean() > 0.9  # the gyroscope alone
    return float(np.polyfit(b.t_s[sel], e[sel], 1)[0])


def test_the_rest_stages_bias_is_handed_to_the_filter():
    """The filter's bias is what the corrected gyroscope still has: a rest that corrects the gyroscope moves it too.

    Not handed over, the bias the filter learnt in motion is taken off a second time after the rest stage has
    taken it off the gyroscope: 0.044 °/s of the 0.1 °/s come back. Handed over (moved by the
    rest stage's change, then measured 0), the gyroscope alone drifts by 0.0005 °/s.
    """
    assert abs(_bias_then_rest_then_magnet(0.03)) < 0.01
    assert abs(_bias_then_rest_then_magnet(0.0)) > 0.03


def test_the_smoother_takes_the_rest_stages_shift_as_an_input():
    """The rest stage's shift of the filter's bias is an input of its node, not a measurement the smoother undoes.

    A flat phone sways with a gyroscope bias of 0.1 °/s (the filter learns it from the compass), beside a magnet
    for 40 s (the compass refused), then rests 40 s (the rest stage learns the bias and the filter's bias moves
    with it). The smoothed heading across the magnet rests on the bias before the rest: with the shift logged
    as part of the node's posterior, the smoother carried the post-rest bias back into the gap (max 2.12°);
    as the node's input, max 1.15° (1.38° RMS → 0.73° against the hand-over off).
    """
    fs = 50.0
    t = np.arange(0, 140, 1 / fs)
    moving = t < 100
    true = np.radians(30.0 + 20 * np.sin(np.minimum(t, 100.0) / 9))
    a, g, m = _flat(true, t, gyro_bias_radps=np.radians(0.1), seed=1, noise_deg=2.0)
    acc, mag = a[1].copy(), m[1].copy()
    acc[moving, 2] += 1.0 * np.sin(2 * np.pi * 1.5 * t[moving])
    gap = (t >= 60) & (t < 100)
    mag[gap] += [150.0, 0.0, 0.0]
    cfg = ProviderConfig(reorder_window_s=0.0, fusion=FusionConfig(smooth=True))
    b = replay_heading((t, acc), g, mag=(t, mag), config=cfg, smooth=True)
    sel = (b.t_s > 60) & (b.t_s < 100)
    assert b.disturbed[sel].mean() > 0.9
    assert np.abs(_err(b, true, t)[sel]).max() < 1.6


def test_a_long_session_follows_a_drift_per_radian_that_changes():
    """Two hours of a phone that turns 5 minutes, then walks straight 5: its drift per radian turned goes +0.03 →
    −0.03 °/rad at one hour.

    Without a random walk the drift's variance only shrinks and the filter, after the change, stays near what it
    learnt before (here +0.0005 °/rad at the end); with the default one (its prior's σ back over an hour) it
    follows the new drift further (−0.011) and keeps its variance open. The bias state, free to wander, takes the
    rest: the drift is told from it only by when the phone turns.
    """
    import math

    from pdr.heading.fusion import HeadingFilter

    dt, n = 0.5, 14400
    walk = FusionConfig().sigma_turn_drift_deg_per_rad_per_sqrt_s
    assert walk > 0.0
    ends, sds = {}, {}
    for q in (0.0, walk):
        rng = np.random.default_rng(3)
        hf = HeadingFilter(FusionConfig(sigma_turn_drift_deg_per_rad_per_sqrt_s=q, gate_sigma=1e6))
        psi, r = 0.0, math.radians(5.0) ** 2
        for i in range(n):
            s_true = math.radians(0.03 if i < n // 2 else -0.03)
            rho = 0.5 if (i // 600) % 2 == 0 else 0.0  # 1 rad/s of turning for 300 s, then 300 s straight
            du = rng.normal(0.0, 0.05) * (rho > 0)
            psi += du  # the truth; the gyroscope reads the turn with the drift in it
            hf.predict(du + s_true * rho, dt, turned_rad=rho)
            hf.update(psi + rng.normal(0.0, math.sqrt(r)), r, dt)
        ends[q], sds[q] = math.degrees(hf.s), math.degrees(math.sqrt(hf.p22))
    assert ends[walk] < ends[0.0] - 0.005  # further toward the new −0.03
    assert sds[walk] > 1.5 * sds[0.0]  # and still open to the next change
