"""The wired pipeline on synthetic walks with known truth (hand, pocket, disturbed field, gyro only)."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest
import shapely

sys.path.insert(0, str(Path(__file__).parent))
from _track_helpers import synth_walk  # noqa: E402

from pdr.errors import ConfigError, TraceError  # noqa: E402
from pdr.motion.stride import StrideProfile  # noqa: E402
from pdr.pipeline.evaluate import evaluate  # noqa: E402
from pdr.pipeline.profile import fit_profile_traces  # noqa: E402
from pdr.pipeline.run import PipelineConfig, run_pipeline  # noqa: E402
from pdr.trace import ACC, GYRO, SensorStream, Trace  # noqa: E402

PROF = StrideProfile(model="constant", params={"c_m": 0.7})


@pytest.fixture(scope="module")
def hand():
    return synth_walk()


def _pooled(tr, res):
    return evaluate([tr], [res]).pooled


def test_hand_walk_closes_the_square(hand):
    res = run_pipeline(hand, PipelineConfig(), profile=PROF)
    p = _pooled(hand, res)
    assert res.heading_reference == "true"
    assert res.carry == "hand"
    assert p["step_count_error_pct"] == 0.0
    assert p["mean_m"] < 1.0 and p["max_m"] < 1.5
    assert abs(p["heading_mean_deg"]) < 3.0
    assert res.start_xy_m == (0.0, 0.0) and res.start_t_s == hand.truth.t_s[0]
    # the declination is applied: without it the heading is off by it
    raw = run_pipeline(hand, PipelineConfig(declination=None), profile=PROF)
    assert raw.heading_reference == "magnetic"
    d = np.angle(np.exp(1j * np.radians(res.heading_deg - raw.heading_deg)), deg=True)
    assert np.median(d) == pytest.approx(res.info["declination_deg"], abs=0.2)


def test_pocket_walk_direction_from_acceleration():
    tr = synth_walk(carry="pocket", swing_deg=30, mount_deg=(40, 10, 0), seed=2)
    res = run_pipeline(tr, PipelineConfig(), profile=PROF)
    assert res.carry == "pocket"
    p = _pooled(tr, res)
    # the mounted pocket phone keeps a bias of 3.8-4.0° (seeds 1-3), with the gyro-aided tilt as with
    # the 0.5 Hz low-pass of the accelerometer (3.8-3.9°)
    assert abs(p["heading_mean_deg"]) < 4.5
    assert p["mean_m"] < 2.0
    # held as if in the hand, the heading comes from device +y (pitched down: DESIGN's walking axis),
    # which points at the ground in a pocket: only the thigh's tilt gives it a direction, and it is worse
    wrong = run_pipeline(tr, PipelineConfig(carry="hand"), profile=PROF)
    assert _pooled(tr, wrong)["mean_m"] > 1.5 * p["mean_m"]


def test_fusion_rejects_a_disturbed_corridor():
    tr = synth_walk(disturbance=(5, 20, -5, 30, np.array([25.0, 0.0, 10.0])), seed=3)
    fused = _pooled(tr, run_pipeline(tr, PipelineConfig(), profile=PROF))
    compass = _pooled(tr, run_pipeline(tr, PipelineConfig(heading_source="compass"), profile=PROF))
    assert fused["mean_m"] < 1.0 < 3.0 < compass["mean_m"]


def test_gyro_only_is_relative_unless_given(hand):
    res = run_pipeline(hand, PipelineConfig(heading_source="gyro"), profile=PROF)
    assert res.heading_reference == "relative"
    res2 = run_pipeline(hand, PipelineConfig(heading_source="gyro", initial_heading_deg=0.0), profile=PROF)
    assert res2.heading_reference == "given"
    assert _pooled(hand, res2)["mean_m"] < 1.5


def test_profile_fit_from_traces_recovers_stride_and_offset():
    trs = [synth_walk(seed=s, stride_m=0.62, mount_deg=(8.0, 0, 0)) for s in (4, 5)]
    prof = fit_profile_traces(trs, PipelineConfig(), "constant")
    assert prof.params["c_m"] == pytest.approx(0.62, rel=0.04)
    # the phone is turned 8 deg counter-clockwise (about up) on the walking direction:
    # the walk is 8 deg clockwise of the device's walking axis
    assert prof.heading_offset_deg == pytest.approx(8.0, abs=2.0)


def test_profile_fit_learns_the_phones_gyro_yaw_bias():
    """A gyroscope 0.2 deg/s off about its z axis (flat in the hand: the heading turns 0.2 deg/s too fast)."""
    from pdr.heading.fusion import FusionConfig

    trs = [synth_walk(seed=s, stride_m=0.62, leg_s=20.0, headings_deg=(0, 90, 0, 90, 180, 270),
                      gyro_bias_radps=np.array([0.0, 0.0, np.radians(-0.2)])) for s in (4, 5)]
    prof = fit_profile_traces(trs, PipelineConfig(), "constant")
    assert 0.1 <= prof.gyro_bias_deg_s <= 0.25
    g = prof.fit["gyro_bias"]
    assert g["mean_m"] < 0.5 * g["mean_m_without"]
    # the profile reaches the heading filter: the same track as the configuration stating the bias
    tr = trs[0]
    by_profile = run_pipeline(tr, PipelineConfig(), profile=prof)
    stated = run_pipeline(tr, PipelineConfig().with_heading(fusion=FusionConfig(gyro_bias_deg_s=prof.gyro_bias_deg_s)),
                          profile=dataclasses.replace(prof, gyro_bias_deg_s=0.0))
    np.testing.assert_array_equal(by_profile.heading_deg, stated.heading_deg)
    assert _pooled(tr, by_profile)["mean_m"] < _pooled(tr, run_pipeline(
        tr, PipelineConfig(), profile=dataclasses.replace(prof, gyro_bias_deg_s=0.0)))["mean_m"]
    # a configuration that states its own bias keeps it, 0 too
    own = run_pipeline(tr, PipelineConfig().with_heading(fusion=FusionConfig(gyro_bias_deg_s=-0.3)), profile=prof)
    assert not np.allclose(own.heading_deg, by_profile.heading_deg)
    zero = run_pipeline(tr, PipelineConfig().with_heading(fusion=FusionConfig(gyro_bias_deg_s=0.0)), profile=prof)
    unbiased = run_pipeline(tr, PipelineConfig(), profile=dataclasses.replace(prof, gyro_bias_deg_s=0.0))
    np.testing.assert_array_equal(zero.heading_deg, unbiased.heading_deg)
    assert by_profile.info["profile"]["gyro_bias_deg_s"] == prof.gyro_bias_deg_s
    # the compass does not use the filter: every bias gives the same tracks, and none is learnt
    comp = fit_profile_traces(trs, PipelineConfig(heading_source="compass"), "constant")
    assert comp.gyro_bias_deg_s == 0.0 and comp.fit["gyro_bias"]["mean_m"] == comp.fit["gyro_bias"]["mean_m_without"]
    assert fit_profile_traces(trs, PipelineConfig(), "constant", fit_gyro_bias=False).gyro_bias_deg_s == 0.0
    # the gyroscope alone takes the same bias off its sweep: ψ(t) − b (t − t₀), and drifts less on the biased walk
    gyro = PipelineConfig(heading_source="gyro", initial_heading_deg=0.0)
    g0 = run_pipeline(tr, gyro, profile=dataclasses.replace(prof, gyro_bias_deg_s=0.0))
    gb = run_pipeline(tr, gyro, profile=prof)
    dt_s = np.asarray(g0.t_s) - tr[ACC].t_s[0]
    d_deg = np.mod(np.asarray(gb.heading_deg) - np.asarray(g0.heading_deg) + 180.0, 360.0) - 180.0
    slope, _ = np.polyfit(dt_s, d_deg, 1)  # a step takes its heading a fixed time before its own time
    assert slope == pytest.approx(-prof.gyro_bias_deg_s, rel=1e-3)
    assert np.ptp(d_deg - slope * dt_s) < 3e-3  # the track rounds its headings to 0.001 deg
    assert _pooled(tr, gb)["mean_m"] < 0.7 * _pooled(tr, g0)["mean_m"]
    # a bias beyond the grid (a gyroscope the OS calibrates less well): the search steps on out to it
    far = [synth_walk(seed=s, stride_m=0.62, leg_s=20.0, headings_deg=(0, 90, 0, 90, 180, 270),
                      gyro_bias_radps=np.array([0.0, 0.0, np.radians(-0.7)])) for s in (4, 5)]
    assert 0.6 <= fit_profile_traces(far, PipelineConfig(), "constant").gyro_bias_deg_s <= 0.8
    # an unbiased gyroscope: none learnt, or one that hardly matters
    clean = [synth_walk(seed=s, stride_m=0.62, leg_s=20.0, headings_deg=(0, 90, 0, 90, 180, 270)) for s in (4, 5)]
    assert abs(fit_profile_traces(clean, PipelineConfig(), "constant").gyro_bias_deg_s) <= 0.05


def test_profile_fit_learns_the_phones_gyro_scale_and_every_heading_takes_it():
    """A gyroscope reading 2 % short (every turn 2 % too small): the fitted factor on its turn is about 1.02."""
    from pdr.errors import ConfigError
    from pdr.heading.fusion import FusionConfig
    from pdr.motion.stride import StrideProfile

    turns = (0, 90, 180, 270, 0, 270, 180, 90, 0)  # once round clockwise, once back: a scale error, not a bias
    trs = [synth_walk(seed=s, stride_m=0.62, leg_s=12.0, headings_deg=turns, gyro_scale=0.98) for s in (4, 5)]
    prof = fit_profile_traces(trs, PipelineConfig(), "constant")
    assert 1.01 <= prof.gyro_scale <= 1.03
    g = prof.fit["gyro_scale"]
    assert g["mean_m"] < g["mean_m_without"]
    tr = trs[0]
    by_profile = run_pipeline(tr, PipelineConfig(), profile=prof)
    stated = run_pipeline(tr, PipelineConfig().with_heading(fusion=FusionConfig(gyro_scale=prof.gyro_scale)),
                          profile=dataclasses.replace(prof, gyro_scale=1.0))
    np.testing.assert_array_equal(by_profile.heading_deg, stated.heading_deg)
    assert by_profile.info["profile"]["gyro_scale"] == prof.gyro_scale
    # the gyroscope alone: its sweep times the factor, exactly
    gyro = PipelineConfig(heading_source="gyro", initial_heading_deg=0.0)
    g1 = run_pipeline(tr, gyro, profile=dataclasses.replace(prof, gyro_bias_deg_s=0.0, gyro_scale=1.0))
    gk = run_pipeline(tr, gyro, profile=dataclasses.replace(prof, gyro_bias_deg_s=0.0))
    np.testing.assert_allclose(np.unwrap(np.radians(gk.heading_deg)),
                               prof.gyro_scale * np.unwrap(np.radians(g1.heading_deg)), atol=2e-4)
    assert _pooled(tr, gk)["mean_m"] < _pooled(tr, g1)["mean_m"]
    # a profile's scale round-trips through its JSON, and one outside 0.9..1.1 is refused naming the field
    assert StrideProfile.from_json(prof.to_json()).gyro_scale == prof.gyro_scale
    with pytest.raises(ConfigError, match="gyro_scale: expected 0.9..1.1"):
        StrideProfile.from_json(prof.to_json().replace(f'"gyro_scale": {prof.gyro_scale}', '"gyro_scale": 1.2'))
    with pytest.raises(ConfigError, match="fusion: gyro_scale"):
        FusionConfig(gyro_scale=float("nan"))
    # an exact gyroscope: none learnt, or one that hardly matters
    clean = [synth_walk(seed=s, stride_m=0.62, leg_s=12.0, headings_deg=turns) for s in (4, 5)]
    assert abs(fit_profile_traces(clean, PipelineConfig(), "constant").gyro_scale - 1.0) <= 0.005


@pytest.mark.parametrize("stand_s", [2.0, 15.0])
def test_the_rest_stage_takes_over_the_profiles_gyro_bias_as_it_learns_it(stand_s):
    """Standing still first, the rest stage learns the bias the profile gave: it is not corrected twice."""
    tr = synth_walk(seed=4, stride_m=0.62, leg_s=20.0, headings_deg=(0, 90, 0, 90, 180, 270),
                    gyro_bias_radps=np.array([0.0, 0.0, np.radians(-0.2)]), stand_s=stand_s)
    prof = StrideProfile(model="constant", params={"c_m": 0.62})
    without = _pooled(tr, run_pipeline(tr, PipelineConfig(), profile=prof))["mean_m"]
    with_ = _pooled(tr, run_pipeline(tr, PipelineConfig(), profile=dataclasses.replace(prof, gyro_bias_deg_s=0.2)))
    if stand_s < 5.0:  # the rest stage learns a part in 2 s: the prior keeps the rest
        assert with_["mean_m"] < 0.5 * without
    else:  # it learns all of it: the prior is handed over, nothing is counted twice
        assert with_["mean_m"] == pytest.approx(without, rel=0.05)


def test_start_outside_map_is_an_error(hand):
    from pdr.floorplan import FloorPlan

    fp = FloorPlan.from_geometry(shapely.box(-5, -5, 30, 30), name="box")
    res = run_pipeline(hand, PipelineConfig(start_xy_m=(1.0, 1.0)), fp, profile=PROF)
    assert res.heading_reference == "grid" and res.start_xy_m == (1.0, 1.0)
    with pytest.raises(ConfigError, match="outside"):
        run_pipeline(hand, PipelineConfig(start_xy_m=(100.0, 1.0)), fp, profile=PROF)


def test_missing_streams_are_clear_errors(hand):
    no_acc = Trace({GYRO: hand[GYRO]}, hand.metadata)
    with pytest.raises(TraceError, match="expected a accelerometer stream"):
        run_pipeline(no_acc)
    acc_only = Trace({ACC: hand[ACC]}, hand.metadata)
    with pytest.raises(TraceError, match="expected a magnetometer"):
        run_pipeline(acc_only, PipelineConfig(heading_source="compass"))
    with pytest.raises(TraceError, match="expected a gyroscope"):
        run_pipeline(acc_only, PipelineConfig(heading_source="gyro"))
    counted = run_pipeline(acc_only, profile=PROF)  # a step counter: steps and strides only
    assert counted.heading_reference == "none" and len(counted) == len(hand.truth.events["step_t_s"])
    assert any("no gyroscope or magnetometer" in w for w in counted.info["warnings"])
    from pdr.trace import MAG

    mag_only = Trace({ACC: hand[ACC], MAG: hand[MAG]}, hand.metadata, hand.truth)
    res = run_pipeline(mag_only, profile=PROF)
    assert res.info["heading_source"] == "compass" and res.heading_reference == "true"
    with pytest.raises(ConfigError, match="heading_source"):
        PipelineConfig(heading_source="stars")
    short = Trace({ACC: SensorStream(ACC, np.arange(0, 1, 0.01), np.tile([0, 0, 9.8], (100, 1)))})
    with pytest.raises(TraceError, match="at least 2 s"):
        run_pipeline(short)


@pytest.mark.parametrize("pitch_deg", [0.0, 45.0, 85.0])
def test_any_pitch_between_flat_and_upright(pitch_deg):
    # device tilted about its x axis: flat walks along +y, upright along the back camera (-z)
    tr = synth_walk(mount_deg=(0.0, pitch_deg, 0.0), seed=6)
    res = run_pipeline(tr, PipelineConfig(carry="hand"), profile=PROF)
    p = _pooled(tr, res)
    assert abs(p["heading_mean_deg"]) < 3.0 and p["mean_m"] < 1.2


def test_microsoft_walks_leave_one_out(shared_data):
    """A regression guard on real data (the full 30-walk figure is bench/bench_path_ms.py)."""
    from pdr.floorplan import find_microsoft_map, load_floorplan
    from pdr.io import read_trace

    d = shared_data / "ms-site1-f1" / "site1" / "F1" / "path_data_files"
    files = sorted(d.glob("*.txt"))[:6]
    assert len(files) == 6, f"{d}: expected the ms-site1-f1 walks beside the checkout"
    traces = [read_trace(f) for f in files]
    fp = load_floorplan(find_microsoft_map(files[0]))
    errs = []
    for i in range(2):
        others = traces[:i] + traces[i + 1 :]
        prof = fit_profile_traces(others, PipelineConfig(), "weinberg", [fp] * len(others))
        assert 0.3 < prof.params["k"] < 0.6 and abs(prof.heading_offset_deg) < 20
        res = run_pipeline(traces[i], PipelineConfig(), fp, profile=prof)
        assert res.heading_reference == "grid" and res.carry == "hand"
        errs.append(evaluate([traces[i]], [res], [fp]).pooled["mean_m"])
    assert np.mean(errs) < 6.0


def test_oxford_carry_detection(shared_data):
    from pdr.io import read_trace
    from pdr.motion.carry import detect_carry, swing_deg

    d = shared_data / "oxford-step-counter" / "validation"
    files = sorted(d.glob("*pocket*.csv")) + sorted(d.glob("*hand*.csv"))
    assert files, f"{d}: expected the Oxford validation files in ../shared/data"
    thr = PipelineConfig().swing_threshold_deg
    for f in files:
        a = read_trace(f)[ACC].values
        a = a[np.linalg.norm(a, axis=1) > 1.0]
        sw = swing_deg(a / np.linalg.norm(a, axis=1, keepdims=True), 100.0)
        assert (sw > thr) == ("pocket" in f.name), (f.name, sw)
        assert detect_carry(a, 100.0, thr) == ("pocket" if "pocket" in f.name else "hand")


@pytest.mark.parametrize("v", [float("nan"), float("inf"), 1e9])
def test_config_refuses_non_finite_initial_heading(v):
    from pdr.errors import ConfigError
    from pdr.pipeline.run import PipelineConfig

    with pytest.raises(ConfigError, match=r"--initial-heading.*expected a finite number"):
        PipelineConfig(heading_source="gyro", initial_heading_deg=v)


@pytest.mark.parametrize("v", [0.0, float("nan"), 1000.0])
def test_config_refuses_bad_gravity_cutoff(v):
    from pdr.errors import ConfigError
    from pdr.pipeline.run import PipelineConfig

    with pytest.raises(ConfigError, match="gravity_cutoff_hz: expected a finite number in"):
        PipelineConfig(gravity_cutoff_hz=v)


def test_profile_fit_on_a_still_walk_names_the_traces():
    import datetime as dt

    from pdr.errors import ConfigError
    from pdr.pipeline.profile import fit_profile_traces
    from pdr.trace import ACC, GroundTruth, SensorStream, Trace, TraceMetadata

    t = np.arange(0.0, 20.0, 0.01)
    tr = Trace(
        {ACC: SensorStream(ACC, t, np.tile([0.0, 0.0, 9.81], (t.size, 1)))},
        TraceMetadata(path="still.pdr.zip", start_utc=dt.datetime(2026, 1, 1, tzinfo=dt.timezone.utc)),
        GroundTruth(t_s=np.array([0.0, 19.0]), x_m=np.zeros(2), y_m=np.zeros(2)),
    )
    with pytest.raises(ConfigError, match=r"^still\.pdr\.zip: stride profile: expected walks .*found none"):
        fit_profile_traces([tr], fit_heading_offset=False)


def test_bad_metadata_latitude_names_the_trace_and_source():
    import dataclasses
    import datetime as dt

    from pdr.errors import TraceError
    from pdr.pipeline.run import PipelineConfig, run_pipeline
    from pdr.trace import ACC, GYRO, SensorStream, Trace, TraceMetadata

    t = np.arange(0.0, 5.0, 0.01)
    md = TraceMetadata(path="badlat.pdr.zip", start_utc=dt.datetime(2026, 1, 1, tzinfo=dt.timezone.utc))
    md = dataclasses.replace(md, lat_deg=999.0, lon_deg=10.0)
    acc = SensorStream(ACC, t, np.tile([0.0, 0.0, 9.81], (t.size, 1)))
    tr = Trace({ACC: acc, GYRO: SensorStream(GYRO, t, np.zeros((t.size, 3)))}, md)
    with pytest.raises(TraceError, match=r"badlat\.pdr\.zip: place from the trace metadata: latitude: expected"):
        run_pipeline(tr, PipelineConfig())


@pytest.mark.parametrize("mode", ["raw", "os"])
def test_explicit_magnetometer_without_that_stream_is_refused(mode):
    from pdr.errors import TraceError
    from pdr.pipeline.run import PipelineConfig, run_pipeline
    from pdr.trace import ACC, GYRO, SensorStream, Trace, TraceMetadata

    t = np.arange(0.0, 5.0, 0.01)
    acc = SensorStream(ACC, t, np.tile([0.0, 0.0, 9.81], (t.size, 1)))
    tr = Trace({ACC: acc, GYRO: SensorStream(GYRO, t, np.zeros((t.size, 3)))}, TraceMetadata(path="nomag.pdr.zip"))
    with pytest.raises(TraceError, match=rf"nomag\.pdr\.zip: magnetometer '{mode}' \(--magnetometer {mode}\): "
                                         r"expected .* magnetometer stream .*found only accelerometer, gyroscope"):
        run_pipeline(tr, PipelineConfig(magnetometer=mode))
