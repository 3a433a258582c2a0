"""Gyro + compass heading filter: bias estimation, disturbance rejection, gating, smoothing."""

from __future__ import annotations

import numpy as np
import pytest

from pdr.errors import ConfigError
from pdr.fusion import FusionConfig, field_quality, fuse_heading, gyro_heading_rate


def _turning(seed=0, n_s=120.0, fs=50.0):
    rng = np.random.default_rng(seed)
    t = np.arange(0, n_s, 1 / fs)
    k = t / 30
    turns = np.floor(k) + np.clip((k - np.floor(k)) * 15, 0, 1) - 1  # 2-s turns every 30 s
    true = np.radians(20 + 90 * turns + 15 * np.sin(t / 7))  # turns, wiggles
    rate = np.gradient(true, t)
    comp = true + np.radians(rng.normal(0, 8, t.size))
    return t, true, rate, comp


def test_gyro_bias_is_removed():
    t, true, rate, comp = _turning()
    bias = 0.02  # rad/s: 69 deg of drift over two minutes if not removed
    r = fuse_heading(t, rate + bias, comp, np.ones(t.size, bool))
    err = np.degrees(r.heading_rad - true)
    assert np.sqrt(np.mean(err**2)) < 3.0
    assert np.median(r.bias_radps) == pytest.approx(bias, abs=0.005)


def test_disturbed_compass_samples_are_ignored():
    t, true, rate, comp = _turning(1)
    bad = (t > 40) & (t < 70)
    comp = comp.copy()
    comp[bad] += np.radians(50)  # a steel pillar bends the field by 50 degrees
    ok_all = np.ones(t.size, bool)
    naive = fuse_heading(t, rate, comp, ok_all)
    rejected = fuse_heading(t, rate, comp, ~bad)
    e_naive = np.abs(np.degrees(naive.heading_rad - true))[bad].max()
    e_rej = np.abs(np.degrees(rejected.heading_rad - true))[bad].max()
    assert e_rej < 4.0 < e_naive
    assert not rejected.node_used[(rejected.node_t_s > 41) & (rejected.node_t_s < 70)].any()


def test_innovation_gate_rejects_a_sudden_jump():
    t, true, rate, comp = _turning(2)
    comp = comp.copy()
    jump = (t > 50) & (t < 56)
    comp[jump] += np.radians(90)
    r = fuse_heading(t, rate, comp, np.ones(t.size, bool), FusionConfig(sigma_compass_deg=10))
    assert np.abs(np.degrees(r.heading_rad - true))[jump].max() < 6.0
    r_open = fuse_heading(
        t, rate, comp, np.ones(t.size, bool), FusionConfig(sigma_compass_deg=10, gate_sigma=1e6)
    )
    assert np.abs(np.degrees(r_open.heading_rad - true))[jump].max() > 10.0


def test_smoother_corrects_a_wrong_start():
    t, true, rate, comp = _turning(3)
    comp = comp.copy()
    comp[t < 5] += np.radians(40)
    causal = fuse_heading(t, rate, comp, np.ones(t.size, bool), FusionConfig(smooth=False))
    smooth = fuse_heading(t, rate, comp, np.ones(t.size, bool))
    sl = t < 5
    assert (
        np.abs(np.degrees(smooth.heading_rad - true))[sl].mean()
        < np.abs(np.degrees(causal.heading_rad - true))[sl].mean()
    )


def test_wraparound_compass_near_north():
    t = np.arange(0, 60, 0.02)
    comp = np.mod(np.radians(np.where(np.arange(t.size) % 2, 359.0, 1.0)), 2 * np.pi)
    r = fuse_heading(t, np.zeros(t.size), comp, np.ones(t.size, bool))
    h = np.degrees(np.angle(np.exp(1j * r.heading_rad)))
    assert np.abs(h).max() < 1.0


def test_field_quality_and_rate_sign():
    up = np.tile([0.0, 0.0, 1.0], (3, 1))
    # expected field: 50 uT, 60 deg dip (down = -z)
    m_ok = np.array([0, 25.0, -43.30127])
    m = np.vstack([m_ok, m_ok * 1.5, [0, 43.3, -25.0]])
    ok, tot, dip = field_quality(m, up, 50.0, 60.0, FusionConfig())
    assert ok.tolist() == [True, False, False]
    assert dip[0] == pytest.approx(60.0, abs=1e-3)
    # counter-clockwise about up (positive z rate, flat phone) lowers the azimuth
    assert gyro_heading_rate(np.array([[0, 0, 0.5]]), np.array([[0, 0, 1.0]]))[0] == pytest.approx(-0.5)


def test_config_checks():
    with pytest.raises(ConfigError, match="dt_s"):
        FusionConfig(dt_s=0)


def test_forward_pass_and_smoother_match_filterpy_and_matrix_rts():
    from filterpy.kalman import KalmanFilter

    from pdr.fusion import _kalman_forward, _rts

    rng = np.random.default_rng(7)
    k = 60
    dt = rng.uniform(0.4, 0.6, k)
    du = rng.normal(0, 0.1, k)
    z = np.cumsum(du) + rng.normal(0, 0.2, k)
    r = rng.uniform(0.02, 0.1, k)
    has = rng.random(k) > 0.3
    q_h, q_b = 1e-4, 1e-6
    xs, ps, xp, pp, used = _kalman_forward(du, dt, z, r, has, (0.1, 0.0), (0.3, 1e-3), q_h, q_b, 1e9)
    kf = KalmanFilter(dim_x=2, dim_z=1)
    kf.x = np.array([[0.1], [0.0]])
    kf.P = np.diag([0.3, 1e-3])
    kf.H = np.array([[1.0, 0.0]])
    kf.B = np.array([[1.0], [0.0]])
    mx, mp, mxp, mpp, mf = [], [], [], [], []
    for i in range(k):
        kf.F = np.array([[1.0, -dt[i]], [0.0, 1.0]])
        kf.Q = np.diag([q_h * dt[i], q_b * dt[i]])
        kf.predict(u=np.array([[du[i]]]))
        mxp.append(kf.x.copy())
        mpp.append(kf.P.copy())
        mf.append(kf.F.copy())
        if has[i]:
            zi = kf.x[0, 0] + (np.mod(z[i] - kf.x[0, 0] + np.pi, 2 * np.pi) - np.pi)
            kf.update(np.array([[zi]]), R=np.array([[r[i]]]))
        mx.append(kf.x.copy())
        mp.append(kf.P.copy())
    mx = np.array(mx)[:, :, 0]
    mp = np.array(mp)
    assert np.allclose(xs, mx, atol=1e-12)
    assert (
        np.allclose(ps[:, 0], mp[:, 0, 0])
        and np.allclose(ps[:, 1], mp[:, 0, 1])
        and np.allclose(ps[:, 2], mp[:, 1, 1])
    )
    assert used.tolist() == has.tolist()
    # matrix RTS with the same priors
    sx, sp = [mx[-1]], [mp[-1]]
    for i in range(k - 2, -1, -1):
        c = mp[i] @ mf[i + 1].T @ np.linalg.inv(mpp[i + 1])
        sx.insert(0, mx[i] + c @ (sx[0] - mxp[i + 1][:, 0]))
        sp.insert(0, mp[i] + c @ (sp[0] - mpp[i + 1]) @ c.T)
    fx, fp = _rts(xs, ps, xp, pp, dt)
    assert np.allclose(fx, np.array(sx), atol=1e-10)
    assert np.allclose(fp[:, 0], np.array(sp)[:, 0, 0], atol=1e-12)


def test_recovers_from_a_wrong_start_locked_out_by_the_gate():
    t, true, rate, comp = _turning(4)
    comp = comp.copy()
    comp[t < 20] += np.radians(150)  # the OS calibration had not converged yet
    r = fuse_heading(t, rate, comp, np.ones(t.size, bool), FusionConfig(smooth=False))
    late = t > 60
    assert np.abs(np.angle(np.exp(1j * (r.heading_rad - true))[late], deg=True)).max() < 6.0
    never = fuse_heading(t, rate, comp, np.ones(t.size, bool), FusionConfig(smooth=False, reset_after_s=1e9))
    assert np.abs(np.angle(np.exp(1j * (never.heading_rad - true))[late], deg=True)).min() > 60.0
