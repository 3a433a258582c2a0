"""The heading filter's third state, the compass's own slowly varying error (issue 22).

Against independent constructions: filterpy's KalmanFilter with the same F, Q, H, R; the matrix RTS; and,
with the error's σ 0, the two-state filter written out as it was (the same results, bit for bit).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pdr import HeadingProvider
from pdr.floorplan import load_floorplan
from pdr.heading.batch import replay_heading
from pdr.heading.fusion import FusionConfig, HeadingFilter, rts_smooth
from pdr.heading.provider import ProviderConfig
from pdr.resources import maps_dir
from pdr.simulate import SimConfig, simulate_walk
from pdr.trace import ACC, GYRO, MAG

DT = 0.5
ERR = {"compass_error_sigma_deg": 6.0, "compass_error_tau_s": 15.0}


def _filterpy_3(hf: HeadingFilter, se2: float, tau_s: float):
    from filterpy.kalman import KalmanFilter

    phi = math.exp(-DT / tau_s)
    kf = KalmanFilter(dim_x=3, dim_z=1)
    kf.F = np.array([[1.0, -DT, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, phi]])
    kf.H = np.array([[1.0, 0.0, 1.0]])
    kf.Q = np.diag([hf.q_h * DT, hf.q_b * DT, se2 * (1.0 - phi * phi)])
    kf.B = np.array([[1.0], [0.0], [0.0]])
    return kf


def test_three_state_filter_matches_filterpy_step_by_step():
    cfg = FusionConfig(gate_sigma=1e6, **ERR)
    hf = HeadingFilter(cfg)
    se2 = math.radians(ERR["compass_error_sigma_deg"]) ** 2
    kf = _filterpy_3(hf, se2, ERR["compass_error_tau_s"])
    rng = np.random.default_rng(3)
    first = True
    for _ in range(300):
        du = rng.normal(0, 0.05)
        z, r = rng.normal(0.3, 0.2), rng.uniform(0.001, 0.3)
        hf.predict(du, DT)
        kf.predict(u=np.array([[du]]))
        hf.update(z, r, DT)
        if first:  # the first fix: ψ = z − e − v, e from its prior
            kf.x = np.array([[z], [0.0], [0.0]])
            kf.P = np.array([[r + se2, 0.0, -se2], [0.0, hf.p11_0, 0.0], [-se2, 0.0, se2]])
            first = False
        else:
            kf.update(np.array([[z]]), R=np.array([[r]]))
        assert [hf.psi, hf.b, hf.e] == pytest.approx(kf.x[:, 0].tolist(), abs=1e-12)
        s = hf.state
        from pdr import heading_step as step

        got = s[[step.KF_P00, step.KF_P01, step.KF_P11, step.KF_P02, step.KF_P12, step.KF_P22]]
        want = kf.P[[0, 0, 1, 0, 1, 2], [0, 1, 1, 2, 2, 2]]
        assert got == pytest.approx(want, abs=1e-12)
    assert abs(hf.e) > 1e-3  # the error state took part


def _two_state_as_it_was(q_h: float, q_b: float, p11_0: float, steps) -> list[tuple[float, ...]]:  # noqa: ANN001
    """The former two-state filter (no gate), in its own operation order: the reference for σ_e = 0."""
    psi = b = p01 = 0.0
    p00, p11, init, out = math.pi * math.pi, p11_0, False, []
    for du, z, r in steps:
        psi = psi + du - b * DT
        p00, p01, p11 = p00 - 2.0 * DT * p01 + DT * DT * p11 + q_h * DT + 0.0, p01 - DT * p11, p11 + q_b * DT
        if not init:
            psi, b, p00, p01, p11, init = z, 0.0, r, 0.0, p11_0, True
        else:
            nu = (z - psi + math.pi) % (2.0 * math.pi) - math.pi
            s_ = p00 + r
            k0, k1 = p00 / s_, p01 / s_
            psi, b = psi + k0 * nu, b + k1 * nu
            p00, p01, p11 = (1.0 - k0) * p00, (1.0 - k0) * p01, p11 - k1 * p01
        out.append((psi, b, p00, p01, p11))
    return out


def test_with_no_compass_error_the_filter_is_the_two_state_one_exactly():
    hf = HeadingFilter(FusionConfig(gate_sigma=1e6, compass_error_sigma_deg=0.0, compass_error_tau_s=5.0))
    rng = np.random.default_rng(11)
    steps = [(rng.normal(0, 0.05), rng.normal(0.3, 0.2), rng.uniform(0.001, 0.3)) for _ in range(300)]
    want = _two_state_as_it_was(hf.q_h, hf.q_b, hf.p11_0, steps)
    for (du, z, r), w in zip(steps, want, strict=True):
        hf.predict(du, DT)
        hf.update(z, r, DT)
        assert (hf.psi, hf.b, hf.p00, hf.p01, hf.p11) == w  # bit for bit
        assert hf.e == 0.0


def _matrix_rts(xs, ps, xp, pp, dt, phi):  # noqa: ANN001, ANN202
    def m(p):  # noqa: ANN001, ANN202
        return np.array([[p[0], p[1], p[3]], [p[1], p[2], p[4]], [p[3], p[4], p[5]]])

    sx, sp = [xs[-1]], [m(ps[-1])]
    for i in range(xs.shape[0] - 2, -1, -1):
        f = np.array([[1.0, -dt[i + 1], 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, phi[i + 1]]])
        c = m(ps[i]) @ f.T @ np.linalg.inv(m(pp[i + 1]))
        sx.insert(0, xs[i] + c @ (sx[0] - xp[i + 1]))
        sp.insert(0, m(ps[i]) + c @ (sp[0] - m(pp[i + 1])) @ c.T)
    return np.array(sx), np.array(sp)


def test_three_state_smoother_matches_the_matrix_rts():
    rng = np.random.default_rng(5)
    k, tau = 80, 12.0
    dt = rng.uniform(0.4, 0.6, k)
    phi = np.exp(-dt / tau)
    lo = rng.normal(0, 1, (k, 3, 3)) * np.array([0.3, 0.01, 0.1])[None, :, None]
    full = lo @ lo.transpose(0, 2, 1) + np.diag([1e-3, 1e-6, 1e-3])[None]  # symmetric positive definite
    pk = lambda p: np.stack([p[:, 0, 0], p[:, 0, 1], p[:, 1, 1], p[:, 0, 2], p[:, 1, 2], p[:, 2, 2]], axis=1)  # noqa: E731
    ps, pp = pk(full), pk(full * 1.4)
    xs = rng.normal(0, 0.3, (k, 3))
    xp = xs + rng.normal(0, 0.05, (k, 3))
    fx, fp = rts_smooth(xs, ps, xp, pp, dt, compass_error_tau_s=tau)
    sx, sp = _matrix_rts(xs, ps, xp, pp, dt, phi)
    assert np.allclose(fx, sx, atol=1e-10)
    assert np.allclose(fp, pk(sp), atol=1e-10)
    # two states are the three with e's variance 0: the same numbers, exactly
    two_x, two_p = rts_smooth(xs[:, :2], ps[:, :3], xp[:, :2], pp[:, :3], dt)
    pad = lambda a, w: np.pad(a, ((0, 0), (0, w)))  # noqa: E731
    three_x, three_p = rts_smooth(pad(xs[:, :2], 1), pad(ps[:, :3], 3), pad(xp[:, :2], 1), pad(pp[:, :3], 3), dt, 7.0)
    assert np.array_equal(two_x, three_x[:, :2]) and np.array_equal(two_p, three_p[:, :3])
    assert not three_x[:, 2].any()


def _gauss_markov(rng, n: int, sigma: float, tau_s: float) -> np.ndarray:  # noqa: ANN001
    phi = math.exp(-DT / tau_s)
    e = np.empty(n)
    e[0] = rng.normal(0, sigma)
    w = rng.normal(0, sigma * math.sqrt(1 - phi * phi), n)
    for i in range(1, n):
        e[i] = phi * e[i - 1] + w[i]
    return e


def test_a_correlated_compass_error_is_not_read_as_a_gyro_bias():
    """Simulated: an exact gyroscope (no bias), a compass off by a Gauss–Markov error of 6° over 15 s.

    The two-state filter follows the error and learns a bias that is not there; the three-state one
    knows the error is the compass's and keeps both heading and bias closer to the truth.
    """
    rng = np.random.default_rng(2)
    n = 2400  # 20 minutes of nodes
    err = _gauss_markov(rng, n, math.radians(6.0), 15.0)
    du = rng.normal(0, 0.2, n)
    psi = np.cumsum(du)
    z = psi + err + rng.normal(0, math.radians(2.0), n)
    r = math.radians(3.0) ** 2
    res = {}
    for name, kw in (("two", {}), ("three", ERR)):
        hf = HeadingFilter(FusionConfig(gate_sigma=1e6, **kw))
        h, b = np.empty(n), np.empty(n)
        for i in range(n):
            hf.predict(du[i], DT)
            hf.update(z[i], r, DT)
            h[i], b[i] = hf.psi, hf.b
        res[name] = (np.sqrt(np.mean((h[200:] - psi[200:]) ** 2)), np.sqrt(np.mean(b[200:] ** 2)))
    assert res["three"][0] < 0.8 * res["two"][0]
    assert res["three"][1] < 0.8 * res["two"][1]


@pytest.fixture(scope="module")
def walk_streams():
    tr = simulate_walk(load_floorplan(maps_dir() / "hall.geojson"), SimConfig(seed=5, duration_s=60.0))
    return {"acc": (tr[ACC].t_s, tr[ACC].values), "gyro": (tr[GYRO].t_s, tr[GYRO].values),
            "mag": (tr[MAG].t_s, tr[MAG].values[:, :3])}


def test_batch_equals_streaming_and_stays_causal_with_the_compass_error(walk_streams):
    s = walk_streams
    cfg = ProviderConfig(reorder_window_s=0.0, fusion=FusionConfig(smooth=False, **ERR))
    b = replay_heading(s["acc"], s["gyro"], mag=s["mag"], config=cfg)
    p = HeadingProvider(cfg)
    ev = sorted(((float(t), o, k, v) for o, k in enumerate(("acc", "gyro", "mag"))
                 for t, v in zip(*s[k], strict=True)), key=lambda e: (e[0], e[1]))
    out = [e for t, _, k, v in ev for e in p.push(t, k, v)] + p.flush()
    sel = b.valid
    assert len(out) == int(sel.sum()) > 0
    d = (np.array([e.heading_deg for e in out]) - np.degrees(b.heading_rad[sel]) + 180.0) % 360.0 - 180.0
    assert np.abs(d).max() < 1e-9
    assert np.abs(np.array([e.accuracy_deg for e in out]) - b.accuracy_deg[sel]).max() < 1e-9
    off = replay_heading(s["acc"], s["gyro"], mag=s["mag"], config=ProviderConfig(
        reorder_window_s=0.0, fusion=FusionConfig(smooth=False, compass_error_sigma_deg=0.0)))
    assert np.abs(off.heading_rad - b.heading_rad).max() > 1e-6  # the state does something
    t_cut = s["acc"][0][0] + 31.3
    part = {k: (t[t <= t_cut], v[t <= t_cut]) for k, (t, v) in s.items()}
    bp = replay_heading(part["acc"], part["gyro"], mag=part["mag"], config=cfg)
    assert np.array_equal(b.heading_rad[:bp.t_s.size], bp.heading_rad)  # a prefix: causal
    sm = replay_heading(s["acc"], s["gyro"], mag=s["mag"], config=cfg, smooth=True)
    assert np.isfinite(sm.heading_rad).all() and np.abs(sm.heading_rad - b.heading_rad).max() > 1e-6


def test_compass_error_options_are_checked():
    from pdr.errors import ConfigError

    with pytest.raises(ConfigError):
        FusionConfig(compass_error_sigma_deg=-1.0)
    with pytest.raises(ConfigError):
        FusionConfig(compass_error_tau_s=0.0)
