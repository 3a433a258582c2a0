"""The streaming heading provider: batch = streaming, causality, ordering, tilt through fast rotation."""

from __future__ import annotations

import math
import tracemalloc

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pdr import HeadingProvider
from pdr.errors import ConfigError, PdrInputError
from pdr.floorplan import load_floorplan
from pdr.frames import walking_axis_device
from pdr.heading.batch import replay_heading
from pdr.heading.fusion import FusionConfig, HeadingFilter
from pdr.heading.provider import ProviderConfig
from pdr.heading_step import TIE_RANK
from pdr.io import read_trace
from pdr.motion.attitude import TiltFilter, tilt_replay
from pdr.motion.filters import gravity_lowpass
from pdr.resources import maps_dir, traces_dir
from pdr.simulate import SimConfig, simulate_walk
from pdr.trace import ACC, GYRO, MAG, MAG_UNCAL

IN_ORDER = ProviderConfig(reorder_window_s=0.0)
KIND = {"acc": 0, "gyro": 1, "mag": 2, "mag_uncal": 3}


def _events(streams: dict) -> list[tuple[float, int, str, np.ndarray]]:
    """Every sample as a push, in the step's order: time, then equal times gyroscope, accelerometer, magnetometers."""
    ev = [(float(t), KIND[k], k, v) for k, (ts, vs) in streams.items() for t, v in zip(ts, vs, strict=True)]
    ev.sort(key=lambda e: (e[0], TIE_RANK[e[1]]))
    return ev


def _stream(streams: dict, provider: HeadingProvider, events=None) -> list:
    out = []
    for t, _, k, v in events if events is not None else _events(streams):
        out += provider.push(t, k, v)
    return out + provider.flush()


def _compare(out: list, b) -> None:
    sel = b.valid
    assert len(out) == int(sel.sum()) > 0
    assert np.array_equal(np.array([e.t_s for e in out]), b.t_s[sel])
    for name, arr in (("heading_deg", b.heading_rad), ("device_heading_deg", b.device_heading_rad)):
        got = np.array([getattr(e, name) for e in out])
        d = (got - np.degrees(arr[sel]) + 180.0) % 360.0 - 180.0
        assert np.abs(d).max() < 1e-9, name
    assert np.abs(np.array([e.accuracy_deg for e in out]) - b.accuracy_deg[sel]).max() < 1e-9
    assert np.array_equal(np.array([e.disturbed for e in out]), b.disturbed[sel])
    assert {e.reference for e in out} == {b.reference}


@pytest.fixture(scope="module")
def sim_walk():
    return simulate_walk(load_floorplan(maps_dir() / "hall.geojson"), SimConfig(seed=5, duration_s=60.0))


def _sim_streams(tr, raw: bool = False) -> dict:
    m = MAG_UNCAL if raw else MAG
    return {"acc": (tr[ACC].t_s, tr[ACC].values), "gyro": (tr[GYRO].t_s, tr[GYRO].values),
            "mag_uncal" if raw else "mag": (tr[m].t_s, tr[m].values[:, :3])}


def _replay(streams: dict, **kw):
    return replay_heading(streams["acc"], streams["gyro"], mag=streams.get("mag"),
                          mag_uncal=streams.get("mag_uncal"), **kw)


def test_batch_equals_streaming_on_a_simulated_walk(sim_walk):
    s = _sim_streams(sim_walk)
    place = (sim_walk.metadata.lat_deg, sim_walk.metadata.lon_deg)
    cfg = ProviderConfig(reorder_window_s=0.0, when_utc=sim_walk.metadata.start_utc)
    fp = load_floorplan(maps_dir() / "hall.geojson")
    b = _replay(s, config=cfg, place=place, floorplan=fp)
    assert b.reference == "grid"
    _compare(_stream(s, HeadingProvider(cfg, place=place, floorplan=fp)), b)


def test_one_update_per_time_orders_its_samples_as_the_batch_does(sim_walk):
    # every sample of a time in one update(), with no reorder window: the call itself takes the gyroscope's sample
    # first, then the accelerometer's, then the magnetometer's (TIE_ORDER), as the batch merges them; pushed
    # accelerometer first instead, the same samples give other headings (the order matters, and is the step's)
    s = _sim_streams(sim_walk)
    t_acc = s["acc"][0]
    assert np.array_equal(t_acc, s["gyro"][0])  # the simulator's accelerometer and gyroscope share one clock
    b = _replay(s, config=IN_ORDER)
    by_t: dict[float, dict] = {}
    for name, (ts, vs) in s.items():
        for t, v in zip(ts.tolist(), vs.tolist(), strict=True):
            by_t.setdefault(t, {})[name] = tuple(v)
    prov = HeadingProvider(IN_ORDER)
    got = [e for e in (prov.update(t, **by_t[t]) for t in sorted(by_t)) if e is not None]  # one gyro sample a call
    sel = b.valid
    want = np.degrees(b.heading_rad[sel])
    assert len(got) == int(sel.sum())
    d = (np.array([e.heading_deg for e in got]) - want + 180.0) % 360.0 - 180.0
    assert np.abs(d).max() < 1e-9
    acc_first = [(float(t), KIND[k], k, v) for k, (ts, vs) in s.items() for t, v in zip(ts, vs, strict=True)]
    acc_first.sort(key=lambda e: (e[0], e[1]))  # kind order: accelerometer before gyroscope
    other = _stream(s, HeadingProvider(IN_ORDER), events=acc_first)
    assert np.abs((np.array([e.heading_deg for e in other]) - want + 180.0) % 360.0 - 180.0).max() > 1e-6


def test_batch_equals_streaming_with_a_calibration_on_the_raw_field(sim_walk):
    from pdr.calibration import MagCalibration

    ex = sim_walk.metadata.extra
    cal = MagCalibration(method="ellipsoid", hard_iron_ut=np.asarray(ex["hard_iron_ut"]),
                         soft_iron=np.asarray(ex["soft_iron"]), field_ut=50.0)
    s = _sim_streams(sim_walk, raw=True)
    b = _replay(s, config=IN_ORDER, calibration=cal)
    out = _stream(s, HeadingProvider(IN_ORDER, calibration=cal))
    _compare(out, b)
    assert out[0].calibration == "calibration:ellipsoid" and b.field_source == "calibration"
    assert out[-1].calibration in ("calibration:ellipsoid", "refined:gyro-hard-iron")


def test_raw_magnetometer_without_calibration_is_refined_while_walking():
    tr = read_trace(traces_dir() / "office_hand_raw.pdr.zip")
    true_h = np.asarray(tr.metadata.extra["hard_iron_ut"])
    s = {"acc": (tr[ACC].t_s, tr[ACC].values), "gyro": (tr[GYRO].t_s, tr[GYRO].values),
         "mag_uncal": (tr[MAG_UNCAL].t_s, tr[MAG_UNCAL].values[:, :3])}
    b = _replay(s, config=IN_ORDER)
    p = HeadingProvider(IN_ORDER)
    out = _stream(s, p)
    _compare(out, b)
    assert p.refiner.accepted > 10
    assert np.abs(p.refiner.hard_iron_ut - true_h).max() < 6.0  # |h| is 306 µT; soft iron biases it a little
    cal = p.calibration_in_use()
    assert cal.method == "gyro-hard-iron-online" and np.array_equal(cal.hard_iron_ut, p.refiner.hard_iron_ut)
    assert out[0].calibration == "none" and out[-1].calibration == "refined:gyro-hard-iron"
    # without refinement the raw field is no compass: the check refuses it
    off = _replay(s, config=ProviderConfig(reorder_window_s=0.0, refine=None))
    assert off.accepted_fraction < 0.2 < b.accepted_fraction


def test_batch_equals_streaming_on_a_real_walk(shared_data):
    path = sorted((shared_data / "ms-site1-f1" / "site1" / "F1" / "path_data_files").glob("*.txt"))[0]
    tr = read_trace(path)
    s = {"acc": (tr[ACC].t_s, tr[ACC].values), "gyro": (tr[GYRO].t_s, tr[GYRO].values),
         "mag": (tr[MAG].t_s, tr[MAG].values[:, :3])}
    cfg = ProviderConfig(reorder_window_s=0.0, when_utc=tr.metadata.start_utc)
    b = _replay(s, config=cfg, place=(30.2, 120.1))
    _compare(_stream(s, HeadingProvider(cfg, place=(30.2, 120.1))), b)
    assert b.reference == "true"
    assert b.accepted_fraction > 0.5


def test_headings_before_t_do_not_change_when_later_samples_are_added(sim_walk):
    s = _sim_streams(sim_walk)
    full = _replay(s, config=IN_ORDER)
    for cut in (7.3, 25.0, 41.7):
        t_cut = sim_walk[ACC].t_s[0] + cut
        part = {k: (t[t <= t_cut], v[t <= t_cut]) for k, (t, v) in s.items()}
        b = _replay(part, config=IN_ORDER)
        n = b.t_s.size
        assert np.array_equal(full.t_s[:n], b.t_s)
        assert np.abs(full.heading_rad[:n] - b.heading_rad).max() == 0.0
        assert np.array_equal(full.accuracy_deg[:n], b.accuracy_deg)
    # the offline smoother is not causal, and says so by changing earlier headings
    sm_full = _replay(s, config=IN_ORDER, smooth=True)
    sm_part = _replay({k: (t[t <= t_cut], v[t <= t_cut]) for k, (t, v) in s.items()}, config=IN_ORDER, smooth=True)
    assert np.abs(sm_full.heading_rad[: sm_part.t_s.size] - sm_part.heading_rad).max() > 1e-6


def test_samples_up_to_50_ms_out_of_order_give_the_in_order_estimates(sim_walk):
    s = _sim_streams(sim_walk)
    ref = _stream(s, HeadingProvider(IN_ORDER))
    rng = np.random.default_rng(1)
    ev = _events(s)
    arrival = np.array([e[0] for e in ev]) + rng.uniform(0.0, 0.045, len(ev))  # each up to 45 ms late
    shuffled = [ev[i] for i in np.argsort(arrival, kind="stable")]
    assert any(shuffled[i][0] > shuffled[i + 1][0] for i in range(len(shuffled) - 1))
    p = HeadingProvider(ProviderConfig(reorder_window_s=0.05))
    got = _stream(s, p, shuffled)
    assert p.late_samples == 0
    assert [e.t_s for e in got] == [e.t_s for e in ref]
    assert max(abs(a.heading_deg - b.heading_deg) for a, b in zip(got, ref, strict=True)) == 0.0
    # a sample later than the window is dropped and counted, not a crash
    p.push(0.0, "gyro", (0.0, 0.0, 0.0))
    assert p.late_samples == 1


def test_update_api_labels_and_first_fix():
    p = HeadingProvider(config=IN_ORDER, place=(37.5, 127.0))
    assert p.update(0.0, gyro=(0, 0, 0)) is None  # nothing before an accelerometer and a magnetometer sample
    est = None
    for i in range(300):
        t = i * 0.01
        p.update(t, acc=(0.0, 0.0, 9.81), mag=(0.0, 20.0, -40.0))
        est = p.update(t, gyro=(0.0, 0.0, 0.0))
        if i == 1:  # the filter has no north yet (its first node has not closed): the compass so far, σ 180
            assert est.heading_deg == pytest.approx(p.reference.declination_deg % 360.0, abs=1e-6)
            assert est.accuracy_deg == 180.0
    assert est.reference == "true" and not est.disturbed
    assert est.heading_deg == pytest.approx((0.0 + p.reference.declination_deg) % 360.0, abs=1e-6)
    assert est.accuracy_deg < 25.0
    # a magnet: 150 µT more field is refused and flagged
    p.update(3.0, acc=(0.0, 0.0, 9.81), mag=(150.0, 20.0, -40.0))
    assert p.update(3.0, gyro=(0.0, 0.0, 0.0)).disturbed
    p.reset()
    assert p.update(0.0, gyro=(0, 0, 0)) is None
    with pytest.raises(ConfigError, match="sample type"):
        p.push(0.0, "baro", (1, 2, 3))
    with pytest.raises(ConfigError, match="place"):
        HeadingProvider(place=(123.0, 0.0))


def test_heading_provider_memory_is_bounded():
    p = HeadingProvider()
    tracemalloc.start()
    for i in range(30000):
        t = i * 0.01
        p.update(t, acc=(0.1, 0.2, 9.8), gyro=(0.01, -0.02, 0.3), mag=(10.0, 20.0, -40.0))
        if i == 5000:
            base = tracemalloc.get_traced_memory()[0]
    grown = tracemalloc.get_traced_memory()[0] - base
    tracemalloc.stop()
    assert p.pending_samples <= 3 * 6 + 3  # the 50 ms reorder window at 100 Hz, three sensors
    assert grown < 200_000


def _figure_eight(rate_hz: float = 100.0, duration_s: float = 30.0, phase_s: float = 0.0):
    """A phone waved in a figure-eight (0.3 m) while tumbling at 5 rad/s about a wandering body axis.

    ``phase_s``: where in the wave the recording starts (0: the one instant with no linear acceleration).
    Returns t, specific force (device frame), gyroscope samples (rate over the preceding interval),
    true unit up in the device frame, and the attitudes (device → ENU).
    """
    t = np.arange(0.0, duration_s, 1.0 / rate_hz)
    dt = 1.0 / rate_hz
    axis = np.column_stack([np.sin(0.9 * t), np.cos(0.9 * t) * np.cos(0.37 * t), np.sin(0.37 * t) + 0.3])
    w_body = 5.0 * axis / np.linalg.norm(axis, axis=1, keepdims=True)
    steps = Rotation.from_rotvec(w_body[:-1] * dt)
    quats = [Rotation.identity()]
    for r in steps:  # R_{k+1} = R_k exp(ω_k dt)
        quats.append(quats[-1] * r)
    rot = Rotation.concatenate(quats)
    w0 = 2 * np.pi * 0.8
    tp = t + phase_s
    accel = np.column_stack([-(w0**2) * 0.3 * np.sin(w0 * tp), -((2 * w0) ** 2) * 0.15 * np.sin(2 * w0 * tp),
                             np.zeros(t.size)])
    f_dev = rot.inv().apply(accel + [0.0, 0.0, 9.80665])
    w = np.vstack([w_body[:1], w_body[:-1]])  # the rate over (t_{k-1}, t_k], reported at t_k
    up_true = rot.inv().apply([0.0, 0.0, 1.0])
    return t, f_dev, w, up_true, rot


def _tilt_error_deg(t, f, w, up):  # noqa: ANN001, ANN202
    """The tilt's error (deg) at each accelerometer sample over one clock of gyroscope and accelerometer samples.

    Equal times in the step's order (``TIE_ORDER``): the gyroscope's sample, ending the interval, then the accelerometer's.
    """
    kind = np.tile(np.array([1, 0]), t.size)
    vals = np.empty((2 * t.size, 3))
    vals[0::2], vals[1::2] = w, f
    g, _, _ = tilt_replay(kind, np.repeat(t, 2), vals)
    g = g[1::2]
    return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", g / np.linalg.norm(g, axis=1, keepdims=True), up),
                                        -1, 1)))


@pytest.mark.parametrize("phase_s", [0.0, 0.1, 0.2, 0.45, 0.8])
def test_tilt_survives_a_figure_eight_at_5_rad_s_started_anywhere(phase_s):
    # a calibration motion under way when the recording starts: the first sample carries up to 15 m/s² of linear
    # acceleration (none at phase 0). Started from that sample, the tilt kept 13-43° for the half minute (its
    # correction is slow under fast rotation); started as the low-pass's mean (VQF's start), median 0.4-0.9°
    t, f, w, up, _ = _figure_eight(phase_s=phase_s)
    assert np.percentile(np.linalg.norm(w, axis=1), 90) > 4.0
    f_noisy = f + np.random.default_rng(0).normal(0, 0.05, f.shape)
    ang = _tilt_error_deg(t, f_noisy, w, up)
    late = t > 5.0
    assert np.median(ang[late]) < 1.5 and np.percentile(ang[late], 95) < 4.0
    # the 0.5 Hz low-pass of the accelerometer collapses toward zero and points anywhere
    lp = gravity_lowpass(f_noisy, 100.0, 0.5)
    assert np.median(np.linalg.norm(lp, axis=1)[late]) < 6.0
    lp_ang = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", lp / np.linalg.norm(lp, axis=1, keepdims=True), up),
                                          -1, 1)))
    assert np.median(lp_ang[late]) > 20.0


def test_tilt_forgets_a_first_sample_pulled_by_a_step():
    # a phone held still and tilted, the recording started on a step's push (2.5 m/s² sideways for 0.1 s): from the
    # first sample, the low-pass's two stages kept it for seconds (median 12.7° at 1-1.5 s, 9.2° at 2-3 s, 2.3° at
    # 4-6 s); the start's mean dilutes it from the second sample on (0.3°)
    t = np.arange(0.0, 6.0, 0.01)
    up = Rotation.from_euler("xy", [25.0, -10.0], degrees=True).inv().apply([0.0, 0.0, 1.0])
    f = np.tile(9.80665 * up, (t.size, 1))
    side = np.cross(up, [0.0, 0.0, 1.0])
    f[t < 0.1] += 2.5 * side / np.linalg.norm(side)
    f += np.random.default_rng(1).normal(0, 0.05, f.shape)
    ang = _tilt_error_deg(t, f, np.zeros((t.size, 3)), np.tile(up, (t.size, 1)))
    assert np.median(ang[(t > 1.0) & (t < 1.5)]) < 1.0 and ang[(t > 1.0) & (t < 1.5)].max() < 1.5
    assert np.median(ang[t > 2.0]) < 0.6 and ang[t > 2.0].max() < 1.5


def test_tilt_filter_equals_its_replay():
    rng = np.random.default_rng(3)
    n = 5000
    t = np.sort(rng.uniform(0, 50, n))
    kind = rng.integers(0, 3, n)
    v = rng.normal(size=(n, 3))
    v[kind == 0] = v[kind == 0] * 2 + [0, 0, 9.8]
    v[kind == 1] *= 3.0
    f = TiltFilter()
    out = np.zeros((n, 3))
    for i in range(n):
        if kind[i] == 0:
            f.correct(t[i], *v[i])
        elif kind[i] == 1:
            f.predict(t[i], *v[i])
        out[i] = f.g or (0.0, 0.0, 0.0)
    g, ready, _ = tilt_replay(kind, t, v)
    assert np.abs(g - out).max() < 1e-10
    assert np.array_equal(ready, np.cumsum(kind == 0) > 0)


def test_scalar_walking_axis_matches_frames():
    up = Rotation.random(2000, random_state=4).apply([0.0, 0.0, 1.0])
    vec = walking_axis_device(up)
    from pdr.heading_step import walk_axis_yz

    sca = np.array([(0.0, *walk_axis_yz(u[1])) for u in up])
    assert np.abs(vec - sca).max() < 1e-12


@pytest.mark.parametrize(("b0_deg_s", "s0_deg_per_rad", "walk"), [(0.0, 0.0, 0.05), (0.25, 0.0, 0.0003), (0.0, 0.02, 0.0003),
                                                                (0.0, 0.02, 0.05)])
def test_heading_filter_matches_filterpy_step_by_step(b0_deg_s, s0_deg_per_rad, walk):
    """Predict, compass update and the rest stage's word on the bias, against filterpy's matrix filter.

    ``x = [ψ, b, s]``, ``F = [[1, −dt, −Δρ], [0, 1, 0], [0, 0, 1]]`` with a random turn ``Δρ`` per node,
    ``Q = diag(q_h, q_b, q_s) dt``; with the drift state's prior 0 the filter is the two-state one (``s`` and
    its covariances stay 0, whatever its random walk).
    """
    from filterpy.kalman import KalmanFilter

    cfg = FusionConfig(gate_sigma=1e6, gyro_bias_deg_s=b0_deg_s, rest_bias_sigma_deg_s=0.02,
                       initial_turn_drift_sigma_deg_per_rad=s0_deg_per_rad,
                       sigma_turn_drift_deg_per_rad_per_sqrt_s=walk)  # b0: the bias's prior mean (a profile's)
    hf = HeadingFilter(cfg)
    b0 = np.radians(b0_deg_s)
    assert hf.b == pytest.approx(b0, abs=1e-15)
    rng = np.random.default_rng(7)
    dt = 0.5
    kf = KalmanFilter(dim_x=3, dim_z=1)
    kf.H = np.array([[1.0, 0.0, 0.0]])
    assert hf.q_s == (pytest.approx(np.radians(walk) ** 2) if s0_deg_per_rad > 0.0 else 0.0)
    kf.Q = np.diag([hf.q_h * dt, hf.q_b * dt, hf.q_s * dt])
    kf.B = np.array([[1.0], [0.0], [0.0]])
    first = True
    for i in range(200):
        du, rho = rng.normal(0, 0.05), rng.uniform(0.0, 3.0)
        z, r = rng.normal(0.3, 0.2), rng.uniform(0.01, 0.3)
        hf.predict(du, dt, turned_rad=rho)
        kf.F = np.array([[1.0, -dt, -rho], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
        kf.predict(u=np.array([[du]]))
        hf.update(z, r, dt)
        if first:  # the first fix sets the state (no look-ahead): x0 = [z, b0, 0], P0 = diag(R, σ_b0², σ_s0²)
            kf.x = np.array([[z], [b0], [0.0]])
            kf.P = np.diag([r, hf.p11_0, np.radians(s0_deg_per_rad) ** 2])
            first = False
        else:
            kf.update(np.array([[z]]), R=np.array([[r]]))
        if i % 17 == 5:  # the rest stage moved the bias: b moves by the shift, then is measured 0
            shift = rng.normal(0, 0.002)
            hf.rest(shift)
            kf.x[1, 0] += shift
            kf.update(np.array([[0.0]]), R=np.array([[np.radians(0.02) ** 2]]), H=np.array([[0.0, 1.0, 0.0]]))
        assert [hf.psi, hf.b, hf.s] == pytest.approx(kf.x[:, 0], abs=1e-12)
        assert [hf.p00, hf.p01, hf.p02, hf.p11, hf.p12, hf.p22] == pytest.approx(
            [kf.P[0, 0], kf.P[0, 1], kf.P[0, 2], kf.P[1, 1], kf.P[1, 2], kf.P[2, 2]], abs=1e-12)
    if s0_deg_per_rad == 0.0:
        assert hf.s == hf.p02 == hf.p12 == hf.p22 == 0.0


@pytest.mark.parametrize("phase_s", [0.0, 0.1, 0.45, 0.8])
def test_fast_rotation_through_the_provider_keeps_the_heading(phase_s):
    """The phone tumbled at 5 rad/s for 19 s, then held still: the heading is the attitude's, not lost.

    Whatever the wave's phase at the start. With the tilt started from the first sample (its linear
    acceleration kept for the whole tumble) the heading was 1.7° off at phase 0 (no linear
    acceleration at the first sample) but 4.5-145° at the others (phases 0-1 s in steps of 0.1-0.2 s).
    """
    t, f, w, up, rot = _figure_eight(duration_s=19.0, phase_s=phase_s)
    field = np.array([0.0, 20.0, -40.0])
    t2 = t[-1] + 0.01 + np.arange(0, 10, 0.01)
    r_end = rot[-1]
    f2 = np.tile(r_end.inv().apply([0.0, 0.0, 9.80665]), (t2.size, 1))
    m2 = np.tile(r_end.inv().apply(field), (t2.size, 1))
    s = {"acc": (np.r_[t, t2], np.vstack([f, f2])), "gyro": (np.r_[t, t2], np.vstack([w, np.zeros((t2.size, 3))])),
         "mag": (np.r_[t, t2], np.vstack([rot.inv().apply(field), m2]))}
    b = _replay(s, config=IN_ORDER)
    y_w = r_end.apply([0.0, 1.0, 0.0])
    assert abs(y_w[2]) < 0.9  # +y has a horizontal direction
    want = math.degrees(math.atan2(y_w[0], y_w[1]))
    end = b.t_s > t2[0] + 2
    err = ((np.degrees(b.device_heading_rad[end]) - want) + 180) % 360 - 180
    assert np.abs(err).max() < 10.0  # now 0.2-9.1° over eight phases
    assert b.accepted_fraction > 0.9  # the tilt is right through the tumble, so is the dip


def test_one_magnetometer_stream_is_used_never_both(sim_walk):
    s = _sim_streams(sim_walk)
    s["mag_uncal"] = (sim_walk[MAG_UNCAL].t_s, sim_walk[MAG_UNCAL].values[:, :3])
    both = _replay(s, config=IN_ORDER)
    _compare(_stream(s, HeadingProvider(IN_ORDER)), both)
    only_os = _replay({k: v for k, v in s.items() if k != "mag_uncal"}, config=IN_ORDER)
    assert np.abs(both.heading_rad - only_os.heading_rad).max() < 1e-9  # mag arrives first: raw ignored
    raw = _replay(s, config=ProviderConfig(reorder_window_s=0.0, magnetometer="raw"))
    only_raw = _replay({k: v for k, v in s.items() if k != "mag"}, config=IN_ORDER)
    assert np.abs(raw.heading_rad - only_raw.heading_rad).max() < 1e-9
    _compare(_stream(s, HeadingProvider(ProviderConfig(reorder_window_s=0.0, magnetometer="raw"))), raw)


def test_zero_accelerometer_samples_at_start_up_do_not_crash_or_refuse(sim_walk):
    import dataclasses as dc

    from pdr.pipeline.run import PipelineConfig, run_pipeline
    from pdr.trace import SensorStream

    s = _sim_streams(sim_walk)
    a_t, a_v = s["acc"]
    a_v = a_v.copy()
    a_v[:3] = 0.0  # Android often starts a stream with zeros
    s["acc"] = (a_t, a_v)
    out = _stream(s, HeadingProvider(IN_ORDER))
    _compare(out, _replay(s, config=IN_ORDER))
    tr = dc.replace(sim_walk, sensors={**sim_walk.sensors, ACC: SensorStream(ACC, a_t, a_v)})
    res = run_pipeline(tr, PipelineConfig())
    assert len(res) > 50 and any("no trustworthy tilt" in w for w in res.info["warnings"])


def test_a_broken_raw_sample_does_not_stop_the_refinement():
    tr = read_trace(traces_dir() / "office_hand_raw.pdr.zip")
    m_t, m_v = tr[MAG_UNCAL].t_s, tr[MAG_UNCAL].values[:, :3].copy()
    m_v[int(np.searchsorted(m_t, m_t[0] + 5.0))] = np.nan
    s = {"acc": (tr[ACC].t_s, tr[ACC].values), "gyro": (tr[GYRO].t_s, tr[GYRO].values), "mag_uncal": (m_t, m_v)}
    p = HeadingProvider(IN_ORDER)
    # the provider refuses the broken sample by name (issue 21: the API validates like the CLI); a
    # caller that skips it, as pdr stream skips the line, streams what the batch gives with it
    out = []
    for t, _, k, v in _events(s):
        try:
            out += p.push(t, k, v)
        except PdrInputError as e:
            assert k == "mag_uncal" and str(e).startswith("mag_uncal: expected three finite numbers")
    _compare(out + p.flush(), _replay(s, config=IN_ORDER))
    assert p.refiner.accepted > 10


def test_a_long_pause_or_a_wild_timestamp_starts_a_new_session(sim_walk):
    import time

    s = _sim_streams(sim_walk)
    jump = {k: (np.where(t > t[0] + 30.0, t + 1e6, t), v) for k, (t, v) in s.items()}
    p = HeadingProvider(IN_ORDER)
    t0 = time.perf_counter()
    out = _stream(jump, p)
    assert time.perf_counter() - t0 < 30.0 and p.sessions == 2
    b = _replay(jump, config=IN_ORDER)
    assert b.sessions == 2
    _compare(out, b)
    # one wild line in a stream is a stray: dropped, the stream goes on, nothing hangs
    q = HeadingProvider()
    for i in range(200):
        q.update(i * 0.01, acc=(0.0, 0.0, 9.81), gyro=(0.0, 0.0, 0.0), mag=(0.0, 20.0, -40.0))
    assert q.update(1e9, gyro=(0.0, 0.0, 0.0)) is None
    est = [q.update(2.0 + i * 0.01, acc=(0.0, 0.0, 9.81), gyro=(0.0, 0.0, 0.0), mag=(0.0, 20.0, -40.0))
           for i in range(20)]
    assert q.sessions == 1 and q.stray_samples == 1 and q.late_samples == 0 and est[-1] is not None


def test_the_estimate_names_the_magnetometer_in_use(sim_walk):
    out = _stream(_sim_streams(sim_walk), HeadingProvider(IN_ORDER))
    assert {e.calibration for e in out} == {"os"}
