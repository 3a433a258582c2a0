"""Calibration fits against known distortions, quality checks, errors, JSON, and the issue's targets."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from _calib_helpers import gravity, heading_rmse_deg

from pdr.calibration import (
    METHODS,
    ExpectedField,
    MagCalibration,
    Tolerances,
    assess_calibration,
    fit_calibration,
    fit_conic2d,
    fit_ellipsoid,
    fit_sphere,
    hard_iron_minmax,
    paper_soft_iron_2d,
    simulate_turn_in_place,
    sphere_coverage,
)
from pdr.calibration.shape_fits import rot2
from pdr.errors import CalibrationError, ConfigError

TABLE2 = [
    dict(field_ut=(40.0, 45.0), pitch_deg=45.0, roll_deg=30.0),
    dict(field_ut=(60.0, 65.0), pitch_deg=45.0, roll_deg=45.0),
]


def _sphere_points(n: int, seed: int) -> np.ndarray:
    v = np.random.default_rng(seed).normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


# ---- the fits on exact data -----------------------------------------------------------------
def test_sphere_fit_recovers_centre_and_radius():
    p = 45.0 * _sphere_points(500, 1) + [100.0, -250.0, 30.0]
    c, r = fit_sphere(p)
    np.testing.assert_allclose(c, [100.0, -250.0, 30.0], atol=1e-9)
    assert r == pytest.approx(45.0)


def test_ellipsoid_fit_inverts_a_known_soft_and_hard_iron():
    rng = np.random.default_rng(2)
    from pdr.calibration.simulate import random_soft_iron

    a = random_soft_iron(rng, 1.3, 30.0)
    h = np.array([-120.0, 80.0, 290.0])
    p = (50.0 * _sphere_points(3000, 3)) @ a.T + h
    c, s, big = fit_ellipsoid(p)
    np.testing.assert_allclose(c, h, atol=1e-6)
    np.testing.assert_allclose(s @ a, np.eye(3), atol=1e-8)  # S = A⁻¹ (det 1 keeps the scale)
    assert big == pytest.approx(50.0)
    np.testing.assert_allclose(np.linalg.norm((p - c) @ s.T, axis=1), 50.0, rtol=1e-8)


def test_conic2d_fit_recovers_a_rotated_ellipse():
    t = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    e = np.column_stack([30 * np.cos(t), 20 * np.sin(t)]) @ rot2(np.radians(30)).T + [12.0, -7.0]
    c, b, r = fit_conic2d(e)
    np.testing.assert_allclose(c, [12.0, -7.0], atol=1e-8)
    assert r == pytest.approx(np.sqrt(600.0))
    np.testing.assert_allclose(np.linalg.norm((e - c) @ b.T, axis=1), r, rtol=1e-8)
    np.testing.assert_allclose(b, b.T, atol=1e-12)


def test_paper_two_pass_soft_iron_turns_the_ellipse_into_a_circle():
    t = np.linspace(0, 2 * np.pi, 720, endpoint=False)
    e = np.column_stack([30 * np.cos(t), 24 * np.sin(t)]) @ rot2(np.radians(30)).T + [5.0, 9.0]
    off = hard_iron_minmax(e)
    np.testing.assert_allclose(off, [5.0, 9.0], atol=0.05)
    m, r, parts = paper_soft_iron_2d(e - off)
    assert parts["theta_deg"] == pytest.approx(30.0, abs=1.0)
    rad = np.linalg.norm((e - off) @ m.T, axis=1)
    assert np.ptp(rad) / r < 0.01


# ---- fit_calibration: methods, quality, JSON ------------------------------------------------
def test_every_method_runs_and_saves(tmp_path):
    sim = simulate_turn_in_place(seed=4, **TABLE2[0])
    g = gravity(sim)
    tol = Tolerances(accept_any_field=True)
    for method in METHODS:
        if method in ("ellipsoid", "gyro-hard-iron"):
            continue  # need a tumble (tested below; gyro-hard-iron in test_calibration_gyro.py)
        cal = fit_calibration(sim.mag_ut, g, method=method, expected=sim.expected, tolerances=tol,
                              os_bias_ut=np.tile(sim.hard_iron_ut, (5, 1)))
        path = cal.save(tmp_path / f"{method}.json")
        back = MagCalibration.load(path)
        assert back == cal
        np.testing.assert_array_equal(back.heading_rad(sim.mag_ut, g), cal.heading_rad(sim.mag_ut, g))
        d = json.loads(path.read_text())
        for key in ("residual_pct", "coverage", "field_ut", "dip_deg", "expected_field_ut", "expected_dip_deg",
                    "accepted"):
            assert key in d["quality"]
        assert len(d["hard_iron_ut"]) == 3 and np.shape(d["soft_iron"]) == (3, 3)


def test_apply_is_s_times_m_minus_h():
    cal = MagCalibration("x", [1.0, 2.0, 3.0], [[2.0, 0, 0], [0, 1.0, 0.5], [0, 0.5, 1.0]])
    m = np.random.default_rng(0).normal(size=(7, 3))
    np.testing.assert_allclose(cal.apply(m), (cal.soft_iron @ (m - cal.hard_iron_ut).T).T)
    # a non-symmetric S by hand (S, not its transpose): m = (2, 3, 4), h = (1, 1, 1) -> m - h = (1, 2, 3)
    ns = MagCalibration("x", [1.0, 1.0, 1.0], [[2.0, 0.3, 0.0], [0.0, 1.0, 0.5], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(ns.apply(np.array([[2.0, 3.0, 4.0]])), [[2.6, 3.5, 3.0]])


def test_ellipsoid_recovers_known_distortion_from_a_tumble():
    sim = simulate_turn_in_place(seed=5, tumble=True)
    assert sphere_coverage(sim.mag_ut - sim.hard_iron_ut) >= 0.8
    cal = fit_calibration(sim.mag_ut, gravity(sim), method="auto", expected=sim.expected)
    assert cal.method == "ellipsoid"
    np.testing.assert_allclose(cal.hard_iron_ut, sim.hard_iron_ut, atol=0.3)
    np.testing.assert_allclose(cal.soft_iron @ sim.soft_iron_distortion, np.eye(3), atol=0.01)
    q = cal.quality
    assert q.accepted and q.coverage >= 0.8 and q.residual_pct < 2.5
    assert q.dip_deg == pytest.approx(sim.expected.dip_deg, abs=0.5)


def test_auto_on_a_turn_in_place_picks_a_2d_fit():
    sim = simulate_turn_in_place(seed=6, **TABLE2[1])
    cal = fit_calibration(sim.mag_ut, gravity(sim), method="auto", expected=sim.expected)
    assert cal.method == "conic2d" and cal.azimuth_input == "horizontal"
    assert cal.quality.coverage_kind == "circle" and cal.quality.coverage > 0.95


# ---- targets ---------------------------------------------------------------------------------
@pytest.mark.parametrize("cond", TABLE2, ids=["place1", "place2"])
def test_target_paper_pipeline_at_its_calibration_tilt(cond):
    """Table 2 conditions (1° hand wobble): the better of pipelines (a), (b) <= 1.5° RMSE."""
    for seed in (0, 1, 2):
        sim = simulate_turn_in_place(seed=seed, wobble_deg=1.0, **cond)
        g = gravity(sim)
        tol = Tolerances(accept_any_field=True)
        rm = [heading_rmse_deg(fit_calibration(sim.mag_ut, g, method=m, tolerances=tol), sim)
              for m in ("paper-hv", "paper-sensor")]
        assert min(rm) <= 1.5, (seed, rm)


def test_target_ellipsoid_any_tilt_after_one_tumble():
    sim = simulate_turn_in_place(seed=7, tumble=True)
    cal = fit_calibration(sim.mag_ut, gravity(sim), method="ellipsoid", expected=sim.expected)
    for tilt in (0.0, 15.0, 30.0, 45.0, 60.0):
        test = simulate_turn_in_place(seed=100 + int(tilt), pitch_deg=tilt, roll_deg=tilt / 2,
                                      hard_iron_ut=sim.hard_iron_ut, soft_iron=sim.soft_iron_distortion,
                                      field_ut=sim.expected.total_ut, n_turns=1)
        assert heading_rmse_deg(cal, test) <= 0.5, tilt


def test_paper_2d_method_degrades_when_the_tilt_changes():
    sim = simulate_turn_in_place(seed=8, wobble_deg=0.0, **TABLE2[0])
    cal = fit_calibration(sim.mag_ut, gravity(sim), method="paper-hv", tolerances=Tolerances(accept_any_field=True))
    other = simulate_turn_in_place(seed=9, pitch_deg=10.0, roll_deg=0.0, hard_iron_ut=sim.hard_iron_ut,
                                   soft_iron=sim.soft_iron_distortion, field_ut=sim.expected.total_ut)
    assert heading_rmse_deg(cal, sim) < 2.0
    assert heading_rmse_deg(cal, other) > 5.0


# ---- errors and rejections ------------------------------------------------------------------
def test_failures_name_the_cause():
    sim = simulate_turn_in_place(seed=10)
    m, g = sim.mag_ut, gravity(sim)
    with pytest.raises(CalibrationError, match="too few samples: found 5"):
        fit_calibration(m[:5], g[:5], method="conic2d")
    bad = m.copy()
    bad[3] = np.nan
    with pytest.raises(CalibrationError, match="1 of .* NaN"):
        fit_calibration(bad, g)
    with pytest.raises(CalibrationError, match="constant"):
        fit_calibration(np.tile(m[0], (200, 1)), g[:200])
    with pytest.raises(CalibrationError, match="one plane"):
        fit_calibration(m, g, method="sphere")  # turn in place, no expected field
    arc = sim.heading_deg
    part = (np.mod(arc - arc[0], 360) < 120) & (np.arange(arc.size) < arc.size // 2)
    with pytest.raises(CalibrationError, match=r"short arc: the data cover \d+ % of the heading circle"):
        fit_calibration(m[part], g[part], method="conic2d")
    with pytest.raises(CalibrationError, match="% of the sphere"):
        fit_calibration(m, g, method="ellipsoid")
    with pytest.raises(CalibrationError, match="accelerometer"):
        fit_calibration(m, None, method="paper-hv")
    with pytest.raises(CalibrationError, match="method: expected one of"):
        fit_calibration(m, g, method="magic")


def test_disagreement_with_the_model_is_a_warning_unless_it_is_the_reference():
    sim = simulate_turn_in_place(seed=11, tumble=True, field_ut=62.0)
    g = gravity(sim)
    wmm = ExpectedField(total_ut=51.0, dip_deg=53.5, source="wmm")
    # indoors the field is often 20-30 % from the model: a fit consistent with itself is accepted, warned
    cal = fit_calibration(sim.mag_ut, g, method="ellipsoid", expected=wmm)
    assert cal.quality.accepted and cal.quality.reference == "self"
    assert any(re.search(r"\+21\.\d % from the expected 51\.0 µT \(wmm\).*--field-reference wmm", w)
               for w in cal.quality.warnings)
    strict = Tolerances(field_reference="wmm")
    with pytest.raises(CalibrationError, match=r"\+21\.\d % from the expected 51\.0 µT.*--field-tolerance"):
        fit_calibration(sim.mag_ut, g, method="ellipsoid", expected=wmm, tolerances=strict)
    cal = fit_calibration(sim.mag_ut, g, method="ellipsoid", expected=wmm,
                          tolerances=Tolerances(field_tolerance=0.25, field_reference="wmm"))
    assert cal.quality.accepted
    cal = fit_calibration(sim.mag_ut, g, method="ellipsoid", expected=wmm,
                          tolerances=Tolerances(accept_any_field=True, field_reference="wmm"))
    assert not cal.quality.accepted and "--accept-any-field" in cal.quality.reasons[0]
    off_dip = ExpectedField(total_ut=62.0, dip_deg=40.0, source="wmm")
    with pytest.raises(CalibrationError, match=r"dip 53\.\d° is \+13\.\d° from the expected 40\.0°.*--dip-tolerance"):
        fit_calibration(sim.mag_ut, g, method="ellipsoid", expected=off_dip, tolerances=strict)
    # a field the user states is a gate
    user = ExpectedField(total_ut=51.0, dip_deg=53.5, source="user")
    with pytest.raises(CalibrationError, match=r"from the expected 51\.0 µT \(user\)"):
        fit_calibration(sim.mag_ut, g, method="ellipsoid", expected=user)


def test_report_only_returns_a_refused_fit_with_its_reasons():
    sim = simulate_turn_in_place(seed=11, tumble=True, field_ut=62.0)
    strict = Tolerances(field_reference="wmm", report_only=True)
    wmm = ExpectedField(total_ut=51.0, dip_deg=53.5, source="wmm")
    cal = fit_calibration(sim.mag_ut, gravity(sim), method="ellipsoid", expected=wmm, tolerances=strict)
    assert not cal.quality.accepted and "from the expected 51.0" in cal.quality.reasons[0]
    assert np.allclose(cal.hard_iron_ut, sim.hard_iron_ut, atol=1.0)


def test_none_is_never_refused():
    sim = simulate_turn_in_place(seed=11, tumble=True, field_ut=62.0)
    cal = fit_calibration(sim.mag_ut, gravity(sim), method="none",
                          expected=ExpectedField(total_ut=20.0, dip_deg=0.0, source="user"))
    assert cal.quality.accepted and cal.quality.reasons == () and cal.quality.warnings


def test_without_a_place_the_field_is_judged_on_its_own_consistency():
    sim = simulate_turn_in_place(seed=12, tumble=True, field_ut=45.0)
    g = gravity(sim)
    cal = fit_calibration(sim.mag_ut, g, method="ellipsoid")
    assert cal.quality.accepted and cal.quality.reference == "self"
    assert cal.quality.expected_field_ut is None
    weird = simulate_turn_in_place(seed=12, tumble=True, field_ut=120.0)
    with pytest.raises(CalibrationError, match="outside the Earth's 20–70 µT"):
        fit_calibration(weird.mag_ut, gravity(weird), method="ellipsoid")


def test_assess_flags_a_changed_hard_iron():
    sim = simulate_turn_in_place(seed=13, tumble=True)
    g = gravity(sim)
    cal = fit_calibration(sim.mag_ut, g, method="ellipsoid")
    same = assess_calibration(cal, sim.mag_ut, g)
    assert same.accepted
    moved = assess_calibration(cal, sim.mag_ut + [0.0, 0.0, 25.0], g)  # the magnet removed
    assert not moved.accepted
    assert any("from the expected" in r or "residual" in r for r in moved.reasons)


def test_bad_calibration_json_names_the_file(tmp_path):
    p = tmp_path / "cal.json"
    p.write_text('{"schema": "pdr.mag_calibration/1", "method": "sphere", "hard_iron_ut": [1, 2], '
                 '"soft_iron": [[1,0,0],[0,1,0],[0,0,1]]}')
    with pytest.raises(ConfigError, match=r"cal\.json.*hard_iron_ut: expected shape \(3,\), found \(2,\)"):
        MagCalibration.load(p)
    p.write_text("{nope")
    with pytest.raises(ConfigError, match="invalid JSON at line 1"):
        MagCalibration.load(p)


@pytest.mark.parametrize(
    "change,match",
    [
        ({"soft_iron": [[0, 0, 0], [0, 0, 0], [0, 0, 0]]}, "soft_iron: expected an invertible matrix"),
        ({"soft_iron": [[1, 0, 0], [0, 1], [0, 0, 1]]}, r"soft_iron: expected numbers of shape \(3, 3\)"),
        ({"hard_iron_ut": "abc"}, r"hard_iron_ut: expected numbers of shape \(3,\)"),
        ({"hard_iron_ut": [1e6, 0, 0]}, r"hard_iron_ut: expected \|h\| <= 2000"),
        ({"horizontal_center_ut": [0, 0], "horizontal_matrix": [[0, 0], [0, 0]], "azimuth_input": "horizontal"},
         "horizontal_matrix: expected an invertible matrix"),
        ({"schema": "something/9"}, "schema: expected 'pdr.mag_calibration/1', found 'something/9'"),
        ({"schema": None}, "schema: expected 'pdr.mag_calibration/1', found None"),
        ({"method": "bogus"}, "method: expected one of none, os"),
        ({"heading_reference": "true"}, "heading_reference: expected 'magnetic', found 'true'"),
        ({"field_ut": 0}, r"field_ut: expected a number in \(0, 1000\]"),
        ({"field_ut": -50}, r"field_ut: expected a number in \(0, 1000\]"),
        ({"quality": 5}, "quality: expected an object or null"),
    ],
)
def test_calibration_file_refuses_implausible_values(tmp_path, change, match):
    d = MagCalibration("sphere", [1.0, 2.0, 3.0], np.eye(3), field_ut=45.0).to_dict()
    d.update(change)
    p = tmp_path / "cal.json"
    p.write_text(json.dumps(d))
    with pytest.raises(ConfigError, match=r"cal\.json: .*" + match):
        MagCalibration.load(p)
