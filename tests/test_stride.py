"""Stride models and the profile fit (known answers), JSON round trip, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from pdr.errors import ConfigError
from pdr.motion.steps import StepEvents
from pdr.motion.stride import MODELS, StrideProfile, design_matrix, fit_profile, stride_lengths


def _steps(n=200, seed=0):
    rng = np.random.default_rng(seed)
    period = rng.uniform(0.45, 0.65, n)
    t = np.cumsum(period)
    p2p = rng.uniform(2.0, 9.0, n)
    mabs = rng.uniform(0.8, 2.5, n)
    return StepEvents(t, period, p2p, mabs, mabs**2, np.zeros(n, int), 100.0)


@pytest.mark.parametrize(
    "model,params",
    [
        ("constant", {"c_m": 0.66}),
        ("weinberg", {"k": 0.45}),
        ("kim", {"k": 0.55}),
        ("frequency", {"a_m_per_hz": 0.25, "b_m": 0.22}),
    ],
)
def test_fit_recovers_known_parameters(model, params):
    ev = _steps()
    true = StrideProfile(model=model, params=params, min_m=0.01, max_m=5.0)
    L = stride_lengths(ev, true)
    # truth points every 10 steps on a straight line: distances = sums of lengths
    idx = np.arange(0, len(ev), 10)
    tt = np.r_[ev.t_s[0] - 0.1, ev.t_s[idx[1:] - 1], ev.t_s[-1]]
    cum = np.r_[0.0, np.cumsum(L)]
    d = np.r_[0.0, cum[idx[1:]], cum[-1]]
    xy = np.c_[d, np.zeros_like(d)]
    prof = fit_profile([(ev, tt, xy)], model)
    for k, v in params.items():
        assert prof.params[k] == pytest.approx(v, rel=1e-6)
    assert prof.fit["rms_m"] < 1e-6
    assert prof.fit["segments"] == len(tt) - 1


def test_models_differ_and_clip():
    ev = _steps()
    outs = {m: StrideProfile.default(m).lengths(ev) for m in MODELS}
    assert not np.allclose(outs["weinberg"], outs["kim"])
    assert outs["constant"][0] == 0.0 and np.all(outs["constant"][1:] == 0.7)  # the first: the push-off
    big = StrideProfile(model="constant", params={"c_m": 3.0})
    assert np.all(big.lengths(ev)[1:] == big.max_m) and big.max_m == 1.4  # the default upper clip, m


@pytest.mark.parametrize("pause_s", [None, 1.5])
def test_a_recordings_first_step_counts_no_length_batch_and_live_alike(monkeypatch, pause_s):
    """Gait initiation (GAIT_START_*): the first step counts 0 (and, with GAIT_PAUSE_S finite, the first
    after a pause); a live track that sees the steps a few at a time (its committed steps as ``before_t_s``)
    gives the same lengths."""
    import pdr.motion.stride as stride

    if pause_s is not None:
        monkeypatch.setattr(stride, "GAIT_PAUSE_S", pause_s)
    ev = _steps(60)
    t = ev.t_s.copy()
    t[30:] += 2.5  # a pause of 2.5 s before step 30
    ev = StepEvents(t, ev.period_s, ev.p2p_mps2, ev.mean_abs_mps2, ev.var_mps2, ev.run_id, ev.rate_hz)
    whole = stride_lengths(ev)
    zero = [0] if pause_s is None else [0, 30]
    plain = np.clip(design_matrix("weinberg", ev.period_s, ev.p2p_mps2, ev.mean_abs_mps2)[:, 0] * 0.42, 0.25, 1.4)
    keep = np.ones(60, bool)
    keep[zero] = False
    assert np.all(whole[zero] == 0.0) and np.allclose(whole[keep], plain[keep])
    pieces = [stride_lengths(ev.subset(np.isin(np.arange(60), idx)), None, t[:idx[0]])
              for idx in (np.arange(0, 7), np.arange(7, 30), np.arange(30, 31), np.arange(31, 60))]
    assert np.array_equal(np.concatenate(pieces), whole)
    assert stride.gait_start_factor(np.zeros(0)).size == 0
    # Weinberg: (a_max - a_min)^(1/4)
    assert np.allclose(
        design_matrix("weinberg", ev.period_s, ev.p2p_mps2, ev.mean_abs_mps2)[:, 0], ev.p2p_mps2**0.25
    )


def test_json_round_trip(tmp_path):
    p = StrideProfile(model="frequency", params={"a_m_per_hz": 0.3, "b_m": 0.1}, heading_offset_deg=4.5)
    f = tmp_path / "p.json"
    p.save(f)
    q = StrideProfile.load(f)
    assert q == p


def test_bad_profiles(tmp_path):
    with pytest.raises(ConfigError, match="model: expected one of"):
        StrideProfile(model="magic", params={})
    with pytest.raises(ConfigError, match="params: expected k for model kim, missing k"):
        StrideProfile(model="kim", params={})
    with pytest.raises(ConfigError, match="invalid JSON"):
        StrideProfile.from_json("{", where="x.json")
    with pytest.raises(ConfigError, match="pdr.stride_profile"):
        StrideProfile.from_json('{"kind": "other"}', where="x.json")
    with pytest.raises(ConfigError, match="found none"):
        fit_profile([], "weinberg")


@pytest.mark.parametrize(
    "change,match",
    [
        ({"heading_offset_deg": float("nan")}, "heading_offset_deg: expected a finite number"),
        ({"heading_offset_deg": float("inf")}, "heading_offset_deg: expected a finite number"),
        ({"heading_offset_deg": "x"}, "heading_offset_deg: expected a finite number"),
        ({"params": {"k": -1.0}}, r"params.k: expected > 0"),
        ({"params": {"k": float("nan")}}, "params.k: expected a finite number"),
        ({"params": {"k": 0.4, "c_m": 1.0}}, "params: expected only k"),
        ({"version": 99}, "version: expected 1, found 99"),
        ({"max_m": 50.0}, "min_m, max_m: expected 0 < min_m < max_m"),
        ({"model": "frequency", "params": {"a_m_per_hz": 0.3}}, "params: expected a_m_per_hz, b_m"),
        ({"gyro_bias_deg_s": 9.0}, r"gyro_bias_deg_s: expected -5..5 deg/s, found 9"),
        ({"gyro_bias_deg_s": float("nan")}, "gyro_bias_deg_s: expected a finite number"),
        ({"gyro_bias_deg_s": True}, "gyro_bias_deg_s: expected a finite number"),
    ],
)
def test_profile_file_refuses_implausible_fields(tmp_path, change, match):
    import json

    d = json.loads(StrideProfile.default().to_json())
    d.update(change)
    p = tmp_path / "prof.json"
    p.write_text(json.dumps(d))  # json writes NaN/Infinity literals, as a hand-edited file may hold
    with pytest.raises(ConfigError, match=f"prof.json: {match}"):
        StrideProfile.load(p)


def test_profile_gyro_bias_round_trips_and_an_older_file_has_none(tmp_path):
    import json

    p = StrideProfile(gyro_bias_deg_s=0.15)
    assert StrideProfile.from_json(p.to_json()) == p
    d = json.loads(p.to_json())
    del d["gyro_bias_deg_s"]  # a profile written before the field
    assert StrideProfile.from_dict(d).gyro_bias_deg_s == 0.0
    with pytest.raises(ConfigError, match="stride profile: gyro_bias_deg_s: expected -5..5 deg/s, found -6"):
        StrideProfile(gyro_bias_deg_s=-6.0)


def test_profile_constructor_refuses_non_finite_offset():
    with pytest.raises(ConfigError, match="heading_offset_deg: expected a finite number, found nan"):
        StrideProfile(heading_offset_deg=float("nan"))
