"""The simulator: conventions, truth consistency, sensor statistics, determinism, walls."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation
from shapely.geometry import box

from pdr import frames
from pdr.errors import ConfigError
from pdr.floorplan import FloorPlan
from pdr.geomag import earth_field
from pdr.io.native import write_trace
from pdr.resources import maps_dir
from pdr.simulate import GRAVITY_MPS2, SimConfig, simulate_walk
from pdr.trace import ACC, GYRO, MAG, MAG_UNCAL

L_ROUTE = ((0.0, 0.0), (20.0, 0.0), (20.0, 12.0), (4.0, 12.0))
_BOX = FloorPlan.from_geometry(
    box(-1.5, -1.5, 9.5, 7.5), walls=np.array([[[4.0, 2.0], [4.0, 4.5]]]), name="box"
)


def _rot(truth) -> Rotation:
    q = np.column_stack([truth.series[k] for k in ("qx", "qy", "qz", "qw")])  # scipy: scalar last
    return Rotation.from_quat(q)


@pytest.fixture(scope="module")
def ideal():
    cfg = SimConfig.ideal(route=L_ROUTE, rate_hz=100, seed=3, turn_in_place=1.5, pitch_deg=40.0, stops=1)
    return simulate_walk(None, cfg)


def test_ideal_streams_share_the_truth_clock(ideal):
    for name in (ACC, GYRO, MAG_UNCAL, MAG):
        np.testing.assert_allclose(ideal[name].t_s, ideal.truth.t_s, atol=1e-12)


def test_attitude_against_scipy_rotation(ideal):
    """Truth quaternions (device -> ENU) map the noiseless field onto the WMM vector and, standing, acc onto +g."""
    tr, R = ideal, _rot(ideal.truth)
    md = tr.metadata
    field = earth_field(md.lat_deg, md.lon_deg, md.start_utc).enu_ut
    np.testing.assert_allclose(
        R.apply(np.array(tr[MAG_UNCAL].values)), np.tile(field, (len(R), 1)), atol=1e-9
    )
    still = tr.truth.t_s < 0.99  # the first second: standing still
    f = R[still].apply(np.array(tr[ACC].values[still]))
    np.testing.assert_allclose(f, np.tile([0, 0, GRAVITY_MPS2], (len(f), 1)), atol=1e-9)
    np.testing.assert_allclose(
        np.linalg.norm(np.column_stack([tr.truth.series[k] for k in "qw qx qy qz".split()]), axis=1), 1.0
    )


def test_walking_heading_of_noiseless_sensors_is_the_walk_truth(ideal):
    """pdr.frames.walking_heading_rad on the gravity direction + noiseless field = walk heading truth (roll 0)."""
    tr = ideal
    g_dev = _rot(tr.truth).apply([0.0, 0.0, GRAVITY_MPS2], inverse=True)
    decl = tr.metadata.extra["declination_deg"]
    walk = np.degrees(frames.walking_heading_rad(g_dev, tr[MAG_UNCAL].values)) + decl
    err = frames.angle_diff_deg(walk, tr.truth.series["walk_heading_true_deg"])
    assert np.abs(err).max() < 1e-9
    # standing (turn in place included) the accelerometer itself is the gravity direction
    turning = tr.truth.t_s < 1.0 + 360 * 1.5 / 45.0
    walk_acc = (
        np.degrees(frames.walking_heading_rad(tr[ACC].values[turning], tr[MAG_UNCAL].values[turning])) + decl
    )
    assert (
        np.abs(frames.angle_diff_deg(walk_acc, tr.truth.series["walk_heading_true_deg"][turning])).max()
        < 1e-9
    )
    dev = np.degrees(frames.device_heading_rad(g_dev, tr[MAG_UNCAL].values))
    assert np.abs(frames.angle_diff_deg(dev, tr.truth.series["heading_magnetic_deg"])).max() < 1e-9
    assert np.abs(frames.angle_diff_deg(dev + decl, tr.truth.series["heading_true_deg"])).max() < 1e-9
    pitch, _ = frames.pitch_roll_rad(tr[ACC].values[:50])
    np.testing.assert_allclose(np.degrees(pitch), 40.0, atol=1e-9)


def test_gyroscope_is_the_rate_of_the_truth_attitude(ideal):
    R = _rot(ideal.truth)
    dt = np.diff(ideal.truth.t_s)
    fd = (R[:-1].inv() * R[1:]).as_rotvec() / dt[:, None]  # body rate between samples
    g = ideal[GYRO].values
    err = np.abs(fd - 0.5 * (g[:-1] + g[1:])).max(axis=1)
    assert np.median(err) < 1e-5
    assert np.percentile(err, 98) < 2e-3  # curvature starts at arc ends are steps in rate


def test_turn_in_place_turns_the_body_n_times():
    cfg = SimConfig.ideal(route=((0, 0), (5, 0)), turn_in_place=2.0, rate_hz=50, stops=0)
    tr = simulate_walk(None, cfg)
    w = np.unwrap(np.radians(tr.truth.series["walk_heading_true_deg"]))
    assert np.degrees(w[-1] - w[0]) == pytest.approx(720.0, abs=1e-6)
    assert tr.truth.series["walk_heading_true_deg"][-1] == pytest.approx(90.0)  # walking east


def test_steps_strides_and_positions_agree():
    cfg = SimConfig(route=((0, 0), (60, 0)), rate_hz=100, seed=5, stops=0)
    tr = simulate_walk(None, cfg)
    ev = tr.truth.events
    t, s = ev["step_t_s"], ev["stride_m"]
    assert s.sum() == pytest.approx(60.0, abs=1e-9)
    x_at = np.interp(t, tr.truth.t_s, tr.truth.x_m)
    np.testing.assert_allclose(np.diff(x_at), s[1:], atol=0.02)  # straight east: x advances by the stride
    f = 1.0 / np.diff(t)
    assert f.mean() == pytest.approx(cfg.step_hz, rel=0.03)
    assert 0.01 < f.std() / f.mean() < 0.08
    assert 0.02 < s[1:-1].std() / s[1:-1].mean() < 0.09
    # the vertical acceleration peaks at each step event (heel strike) in the noiseless acc
    ideal = simulate_walk(None, SimConfig.ideal(route=((0, 0), (60, 0)), rate_hz=100, seed=5, stops=0))
    a = np.linalg.norm(ideal[ACC].values, axis=1)
    at = ideal[ACC].t_s
    for ts in t[1:-1]:
        w = (at > ts - 0.15) & (at < ts + 0.15)
        assert abs(at[w][np.argmax(a[w])] - ts) <= 0.02


def test_sensor_error_statistics():
    """Noisy minus noiseless (same seed, same clocks) = scale·x + bias + drift + noise, with the stated sizes."""
    kw = dict(route=L_ROUTE, rate_hz=100, seed=11, jitter_s=0.0005, hard_iron_ut=(10.0, -20.0, 30.0))
    clean = simulate_walk(None, SimConfig.ideal(**kw))
    cfg = SimConfig(
        **kw,
        soft_iron=((1, 0, 0), (0, 1, 0), (0, 0, 1)),
        sway_deg=0.0,
        tremor_deg=0.0,
        impact_deg=0.0,
        gyro_drift_radps=0.0,
        round_output=False,
    )
    noisy = simulate_walk(None, cfg)
    md = noisy.metadata.extra
    for name, noise, bias, scale in (
        (ACC, cfg.acc_noise_mps2, md["acc_bias_mps2"], md["acc_scale"]),
        (GYRO, cfg.gyro_noise_radps, md["gyro_bias_radps"], md["gyro_scale"]),
    ):
        x, y = clean[name].values, noisy[name].values
        np.testing.assert_allclose(noisy[name].t_s, clean[name].t_s)
        resid = y - x * (1 + np.asarray(scale)) - np.asarray(bias)
        assert resid.std(axis=0) == pytest.approx([noise] * 3, rel=0.05)
        assert np.abs(resid.mean(axis=0)).max() < 4 * noise / np.sqrt(len(x))
    r = noisy[MAG_UNCAL].values - clean[MAG_UNCAL].values
    assert r.std(axis=0) == pytest.approx([cfg.mag_noise_ut] * 3, rel=0.05)
    jit = noisy[ACC].t_s - np.arange(len(noisy[ACC])) / 100.0
    assert jit.std() == pytest.approx(0.0005, rel=0.1)
    assert np.all(np.diff(noisy[ACC].t_s) > 0)


def test_gyro_bias_drift_is_a_random_walk():
    kw = dict(route=((0, 0), (150, 0)), rate_hz=50, seed=2)
    base = simulate_walk(None, SimConfig.ideal(**kw))
    tr = simulate_walk(None, SimConfig.ideal(**kw, gyro_drift_radps=1e-3))
    d = tr[GYRO].values - base[GYRO].values
    T = tr.duration_s
    assert 0.3e-3 * np.sqrt(T) < np.abs(d[-1]).max() < 4e-3 * np.sqrt(T)
    assert np.abs(np.diff(d, axis=0)).max() < 1e-3  # increments of σ·√dt


def test_hard_and_soft_iron_and_the_os_stream():
    W = ((1.05, 0.02, 0.0), (0.02, 0.93, 0.01), (0.0, 0.01, 1.02))
    h = (25.0, -40.0, 60.0)
    tr = simulate_walk(None, SimConfig.ideal(route=L_ROUTE, seed=4, rate_hz=50, hard_iron_ut=h, soft_iron=W))
    md = tr.metadata.extra
    np.testing.assert_allclose(md["hard_iron_ut"], h)
    S = np.asarray(md["soft_iron"])
    np.testing.assert_allclose(S, np.linalg.inv(W))
    m_cal = (tr[MAG_UNCAL].values - np.asarray(h)) @ S.T  # DESIGN.md: m_cal = S (m_raw − h)
    np.testing.assert_allclose(np.linalg.norm(m_cal, axis=1), md["field_ut"], rtol=1e-9)
    raw = tr[MAG_UNCAL]
    np.testing.assert_allclose(tr[MAG].values, raw.values - raw.bias)
    assert np.abs(raw.bias[-1] - h).max() < 5.0  # the OS estimate has converged near h
    assert len(np.unique(raw.bias[:, 0])) >= 2  # ... by updates
    no_os = simulate_walk(None, SimConfig.ideal(route=L_ROUTE, seed=4, rate_hz=50, os_calibration=False))
    assert MAG not in no_os.sensors and no_os[MAG_UNCAL].bias is None


def test_steel_columns_disturb_the_field_more_near_them():
    fp = FloorPlan.from_geometry(box(-5, -1.5, 95, 1.5), name="test")
    cfg = SimConfig.ideal(route=((0, 0), (90, 0)), rate_hz=25, seed=9, anomalies=4, stops=0)
    tr = simulate_walk(fp, cfg)
    md = tr.metadata.extra
    dip = np.asarray(md["anomalies_xy_m"])
    assert dip.shape == (4, 2)
    xy = np.column_stack(
        [
            np.interp(tr[MAG_UNCAL].t_s, tr.truth.t_s, tr.truth.x_m),
            np.interp(tr[MAG_UNCAL].t_s, tr.truth.t_s, tr.truth.y_m),
        ]
    )
    dist = np.min(np.linalg.norm(xy[:, None, :] - dip[None], axis=2), axis=1)
    dev = np.abs(np.linalg.norm(tr[MAG_UNCAL].values, axis=1) - md["field_ut"])
    assert dev[dist < 2.0].mean() > 4 * dev[dist > 8.0].mean()
    assert np.corrcoef(np.log(dist), np.log(dev + 1e-3))[0, 1] < -0.5


def test_map_north_turns_map_directions_into_true_headings():
    fp = FloorPlan.from_geometry(box(-5, -5, 5, 50), name="rot", map_north_deg=30.0)
    tr = simulate_walk(fp, SimConfig.ideal(route=((0, 0), (0, 40)), rate_hz=50, stops=0))
    walking = tr.truth.t_s > 2.0
    np.testing.assert_allclose(tr.truth.series["walk_heading_true_deg"][walking][:-60], 30.0, atol=1e-9)
    assert tr.truth.y_m.max() == pytest.approx(40.0)


@pytest.mark.parametrize("carry", ["pocket", "swing"])
def test_other_carries_move_more_than_the_hand(carry):
    kw = dict(route=((0, 0), (40, 0)), rate_hz=100, seed=1, stops=0)
    hand = simulate_walk(None, SimConfig(**kw))
    other = simulate_walk(None, SimConfig(**kw, carry=carry))
    assert (
        np.linalg.norm(other[ACC].values, axis=1).std() > 1.3 * np.linalg.norm(hand[ACC].values, axis=1).std()
    )
    assert np.abs(other[GYRO].values).mean() > 2 * np.abs(hand[GYRO].values).mean()
    pitch, _ = frames.pitch_roll_rad(other[ACC].values)
    if carry == "pocket":  # device y along the thigh: near upright
        assert abs(np.degrees(np.median(pitch)) - 90.0) < 20.0


def test_same_seed_same_trace_other_seed_other_trace():
    cfg = SimConfig(route=L_ROUTE, rate_hz=50, seed=21, anomalies=2)
    fp = FloorPlan.from_geometry(box(-5, -5, 25, 15))
    a, b, c = (
        simulate_walk(fp, cfg),
        simulate_walk(fp, cfg),
        simulate_walk(fp, SimConfig(route=L_ROUTE, rate_hz=50, seed=22)),
    )
    for name in a.sensors:
        assert a[name].values.tobytes() == b[name].values.tobytes()
        assert a[name].t_s.tobytes() == b[name].t_s.tobytes()
        assert a[name].values.tobytes() != c[name].values.tobytes()
    assert a.truth.x_m.tobytes() == b.truth.x_m.tobytes()
    assert dict(a.metadata.extra) == dict(b.metadata.extra)


def test_same_seed_same_bytes_on_disk(tmp_path):
    cfg = SimConfig(route=L_ROUTE, rate_hz=50, seed=21, truth_rate_hz=10)
    p1, p2 = tmp_path / "a.pdr.zip", tmp_path / "b.pdr.zip"
    write_trace(simulate_walk(None, cfg), p1)
    write_trace(simulate_walk(None, cfg), p2)
    assert p1.read_bytes() == p2.read_bytes()


@pytest.mark.parametrize("name", ["office.geojson", "hall.geojson", "museum.imdf"])
def test_random_walks_never_cross_a_wall(name):
    from pdr.floorplan import load_floorplan

    fp = load_floorplan(maps_dir() / name)
    for seed, carry in ((1, "hand"), (2, "swing")):
        tr = simulate_walk(fp, SimConfig(seed=seed, duration_s=90, rate_hz=25, carry=carry, stops=2))
        xy = np.column_stack([tr.truth.x_m, tr.truth.y_m])
        assert not fp.crossings(xy).any()
        assert 80.0 < tr.duration_s < 110.0


def test_route_errors_name_the_problem():
    fp = FloorPlan.from_geometry(
        box(0, 0, 10, 10), walls=np.array([[[5.0, 0.0], [5.0, 8.0]]]), source="plan.geojson"
    )
    with pytest.raises(ConfigError, match=r"plan.geojson: route leg 0 .* crosses a wall"):
        simulate_walk(fp, SimConfig(route=((1, 1), (9, 1))))
    with pytest.raises(ConfigError, match=r"outside the walkable area"):
        simulate_walk(fp, SimConfig(route=((1, 1), (12, 1))))
    simulate_walk(fp, SimConfig(route=((1, 1), (4, 9.5), (6, 9.5), (9, 1)), rate_hz=25))  # around the wall
    # a corner hugging the wall's end: rounded less, so that the walk still never crosses it
    hug = SimConfig(route=((1, 8.1), (5.1, 8.1), (5.1, 1)), rate_hz=25, stops=0)
    tr = simulate_walk(fp, hug)
    assert not fp.crossings(np.column_stack([tr.truth.x_m, tr.truth.y_m])).any()
    free = simulate_walk(FloorPlan.from_geometry(box(0, 0, 10, 10)), hug)  # no wall: fully rounded
    assert (
        np.hypot(free.truth.x_m - 5.1, free.truth.y_m - 8.1).min()
        > np.hypot(tr.truth.x_m - 5.1, tr.truth.y_m - 8.1).min()
    )
    with pytest.raises(ConfigError, match="expected a floor plan or a --route"):
        simulate_walk(None, SimConfig())


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(carry="head"), "--carry: expected one of hand, pocket, swing"),
        (dict(rate_hz=10), "--rate-hz: expected a rate between 25 and 200"),
        (dict(turn_in_place=9), "--turn-in-place"),
        (dict(hard_iron_ut=(1.0, 2.0)), "--hard-iron: expected three values"),
        (dict(hard_iron_ut=(1.0, 2.0, float("nan"))), "--hard-iron: expected three values"),
        (dict(soft_iron=((1, 0, 0), (0, 0, 0), (0, 0, 1))), "--soft-iron: expected an invertible"),
        (dict(turn_rate_dps=0.0), "--turn-rate-dps: expected a turn rate between 10 and 360"),
        (dict(turn_radius_m=0.0), "--turn-radius-m"),
        (dict(forward_osc=0.9), "--forward-osc"),
        (dict(stops=-1), "--stops"),
        (dict(lat_deg=37.0), "latitude and longitude together"),
        (dict(truth_rate_hz=float("inf")), "--truth-rate-hz"),
        (dict(start_utc="yesterday"), "--start-utc"),
        (dict(route=((0, 0),)), "--route"),
    ],
)
def test_bad_config_values(kw, match):
    with pytest.raises(ConfigError, match=match):
        SimConfig(**kw)


def test_gyroscope_follows_sway_tremor_and_jolts():
    """With every attitude motion on, the gyro (noise-free) still is the rate of the truth attitude."""
    cfg = SimConfig.ideal(route=L_ROUTE, rate_hz=200, seed=8, sway_deg=3.0, tremor_deg=0.05, impact_deg=1.5)
    tr = simulate_walk(None, cfg)
    R = _rot(tr.truth)
    fd = (R[:-1].inv() * R[1:]).as_rotvec() / np.diff(tr.truth.t_s)[:, None]
    g = tr[GYRO].values
    gm = 0.5 * (g[:-1] + g[1:])
    rel = np.linalg.norm(fd - gm, axis=1) / np.maximum(np.linalg.norm(gm, axis=1), 0.05)
    assert np.median(rel) < 0.01
    assert np.percentile(rel, 95) < 0.08


def test_config_json_round_trip_reproduces_a_sample_walk():
    from pdr.floorplan import load_floorplan
    from pdr.io import read_trace
    from pdr.resources import traces_dir

    cfg = SimConfig(route=L_ROUTE, soft_iron=((1, 0, 0), (0, 1.1, 0), (0, 0, 1)), hard_iron_ut=(1, 2, 3))
    assert SimConfig.from_json(cfg.to_json()) == cfg
    tr = read_trace(traces_dir() / "office_pocket.pdr.zip")
    again = simulate_walk(
        load_floorplan(maps_dir() / tr.metadata.extra["map_file"]),
        SimConfig.from_json(tr.metadata.extra["simulator_config"]),
    )
    np.testing.assert_array_equal(again[ACC].values, tr[ACC].values)
    with pytest.raises(ConfigError, match="expected SimConfig fields, found \\['colour'\\]"):
        SimConfig.from_json('{"colour": 1}')
    with pytest.raises(ConfigError, match="expected a JSON object"):
        SimConfig.from_json("{")


@settings(max_examples=20, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    carry=st.sampled_from(["hand", "pocket", "swing"]),
    rate=st.sampled_from([25.0, 50.0, 100.0, 200.0]),
    pitch=st.floats(-30, 90),
    roll=st.floats(-45, 45),
    stops=st.integers(0, 3),
    turns=st.sampled_from([0.0, 1.0, 2.0]),
)
def test_any_config_gives_a_consistent_trace(seed, carry, rate, pitch, roll, stops, turns):
    cfg = SimConfig(seed=seed, carry=carry, rate_hz=rate, pitch_deg=pitch, roll_deg=roll, stops=stops,
                    turn_in_place=turns, route=((0, 0), (8, 0), (8, 6), (2, 6), (2, 2)), anomalies=2)  # fmt: skip
    tr = simulate_walk(_BOX, cfg)
    for s in tr.sensors.values():
        assert np.all(np.isfinite(s.values)) and np.all(np.diff(s.t_s) > 0)
        assert s.rate_hz == pytest.approx(rate, rel=0.02)
    md = tr.metadata.extra
    f = (tr[ACC].values - np.asarray(md["acc_bias_mps2"])) / (1 + np.asarray(md["acc_scale"]))
    up = _rot(tr.truth).apply(f)[:, 2]  # same sample index: the times differ by jitter only
    # vertical velocity is bounded, so the mean is g, up to the sampling of the heel-strike jolt
    # (no anti-alias filter: at 25-50 Hz a 20 s walk's sample mean wanders by ~0.1 m/s²)
    assert up.mean() == pytest.approx(GRAVITY_MPS2, abs=0.2)
    t = tr.truth
    assert not _BOX.crossings(np.column_stack([t.x_m, t.y_m])).any()
    q = np.column_stack([t.series[k] for k in ("qw", "qx", "qy", "qz")])
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    assert np.all(q[:, 0] >= 0)
    ev = t.events
    assert np.all(np.diff(ev["step_t_s"]) > 0.2) and np.all(ev["stride_m"] > 0)
    assert ev["stride_m"].sum() == pytest.approx(tr.metadata.extra["distance_m"])
    assert ev["step_t_s"][-1] < t.t_s[-1]


@pytest.mark.parametrize("seed", [-1, 2**64, 1.5])
def test_config_refuses_a_bad_seed(seed):
    from pdr.errors import ConfigError
    from pdr.simulate import SimConfig

    with pytest.raises(ConfigError, match="--seed: expected an integer 0..2"):
        SimConfig(seed=seed)


def test_start_date_outside_the_magnetic_model_names_the_option(capsys):
    from pdr.cli import main

    code = main(["simulate", "--route", "0,0;10,0", "--start-utc", "1900-01-01T00:00:00+00:00",
                 "--out", "never.pdr.zip"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "--start-utc" in err and "World Magnetic Model" in err and "allow_outside" not in err
