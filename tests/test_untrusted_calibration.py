"""Hostile calibration, stride-profile and device-profile files (issue 13, items 8, 11, 12).

Each crafted file is refused with exit 2 and one line on stderr naming the file and the field,
never a traceback or exit 1.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from _track_helpers import run_cli as _run  # noqa: E402

from pdr.calibration import MagCalibration  # noqa: E402
from pdr.calibration.model import CalibrationQuality  # noqa: E402
from pdr.calibration.online import DeviceProfile  # noqa: E402
from pdr.errors import ConfigError  # noqa: E402
from pdr.motion.stride import StrideProfile  # noqa: E402

DEEP = "[" * 200_000 + "]" * 200_000
HUGE_INT = "1" + "0" * 4400  # over Python's 4,300-digit int parsing limit
BIG = "1" + "0" * 400  # 10**400 written out: no float holds it


def _refused(argv, capsys, *needles):
    code, _, err = _run(argv, capsys)
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err
    for n in needles:
        assert n in err, err
    return err


def _cal_text(**change) -> str:
    q = CalibrationQuality(residual_pct=1.0, coverage=0.9, coverage_kind="sphere", sphere_coverage=0.9,
                           circle_coverage=1.0, field_ut=50.0, field_kind="total")
    d = MagCalibration("sphere", np.r_[10.0, -5.0, 3.0], np.eye(3), field_ut=50.0, quality=q).to_dict()
    d.update(change)
    return json.dumps(d)


def _raw(text: str, **tokens: str) -> str:
    """``text`` with each quoted placeholder "@name" replaced by a raw JSON token."""
    for k, v in tokens.items():
        text = text.replace(f'"@{k}"', v)
    return text


# ---- item 8: calibration files ---------------------------------------------------------------
CAL_CASES = {
    "deep": (DEEP, "too deep"),
    "deep_member": (_raw(_cal_text(quality={"notes": "@x"}), x=DEEP), "too deep"),
    "huge_int_hard_iron": (_raw(_cal_text(hard_iron_ut=["@x", 0, 0]), x=HUGE_INT), "hard_iron_ut"),
    "big_hard_iron": (_raw(_cal_text(hard_iron_ut=["@x", 0, 0]), x=BIG), "hard_iron_ut"),
    "big_float_hard_iron": (_raw(_cal_text(hard_iron_ut=["@x", 0, 0]), x="1e400"), "hard_iron_ut"),
    "big_field": (_raw(_cal_text(field_ut="@x"), x=BIG), "field_ut"),
    "big_soft_iron": (_raw(_cal_text(soft_iron=[["@x", 0, 0], [0, 1, 0], [0, 0, 1]]), x=BIG), "soft_iron"),
}
for _k in ("residual_pct", "coverage", "field_ut", "dip_deg", "gyro_scale"):
    CAL_CASES[f"big_quality_{_k}"] = (
        _raw(_cal_text(quality={**json.loads(_cal_text())["quality"], _k: "@x"}), x=BIG), f"quality.{_k}")
CAL_CASES["huge_int_quality"] = (
    _raw(_cal_text(quality={**json.loads(_cal_text())["quality"], "n_samples": "@x"}), x=HUGE_INT), "quality.n_samples")
CAL_CASES["nan_sigma"] = (
    _raw(_cal_text(quality={**json.loads(_cal_text())["quality"], "hard_iron_sigma_ut": ["@x", 1, 1]}), x="NaN"),
    "quality.hard_iron_sigma_ut")
CAL_CASES["accepted_not_bool"] = (_cal_text(quality={**json.loads(_cal_text())["quality"], "accepted": "no"}),
                                  "quality.accepted")


@pytest.mark.parametrize("name", sorted(CAL_CASES))
def test_hostile_calibration_json_is_refused(tmp_path, capsys, walk_file, name):
    text, field = CAL_CASES[name]
    p = tmp_path / "cal.json"
    p.write_text(text)
    with pytest.raises(ConfigError, match=field):
        MagCalibration.load(p)
    _refused(["track", walk_file, "--calibration", p], capsys, "cal.json", field)


def test_calibration_not_utf8_is_refused(tmp_path, capsys, walk_file):
    p = tmp_path / "cal.json"
    p.write_bytes(b'{"schema": "\xff\xfe"}')
    _refused(["track", walk_file, "--calibration", p], capsys, "cal.json", "UTF-8", "0xff")


# ---- item 8: stride profiles -----------------------------------------------------------------
def _prof_text(**change) -> str:
    d = json.loads(StrideProfile.default().to_json())
    d.update(change)
    return json.dumps(d)


PROF_CASES = {
    "deep": (DEEP, "too deep"),
    "deep_fit": (_raw(_prof_text(fit={"x": "@x"}), x=DEEP), "too deep"),
    "huge_int_k": (_raw(_prof_text(params={"k": "@x"}), x=HUGE_INT), "params.k"),
    "big_k": (_raw(_prof_text(params={"k": "@x"}), x=BIG), "params.k"),
    "big_min": (_raw(_prof_text(min_m="@x"), x=BIG), "min_m"),
    "big_offset": (_raw(_prof_text(heading_offset_deg="@x"), x=BIG), "heading_offset_deg"),
    "inf_fit": (_raw(_prof_text(fit={"rms_m": "@x"}), x="Infinity"), "fit.rms_m"),
    "big_version": (_raw(_prof_text(version="@x"), x=HUGE_INT), "version"),
}


@pytest.mark.parametrize("name", sorted(PROF_CASES))
def test_hostile_profile_json_is_refused(tmp_path, capsys, walk_file, name):
    text, field = PROF_CASES[name]
    p = tmp_path / "prof.json"
    p.write_text(text)
    with pytest.raises(ConfigError, match=field):
        StrideProfile.load(p)
    _refused(["track", walk_file, "--profile", p], capsys, "prof.json", field)


def test_profile_not_utf8_is_refused(tmp_path, capsys, walk_file):
    p = tmp_path / "prof.json"
    p.write_bytes(b"\x89PNG\r\n\x1a\n")
    _refused(["track", walk_file, "--profile", p], capsys, "prof.json", "UTF-8")


# ---- item 8: device profiles -----------------------------------------------------------------
def _dev_text(**change) -> str:
    d = DeviceProfile(hard_iron_ut=(1.0, 2.0, 3.0), recordings=1).to_dict()
    d.update(change)
    return json.dumps(d)


DEV_CASES = {
    "deep": (DEEP, "too deep"),
    "huge_int_hard_iron": (_raw(_dev_text(hard_iron_ut=["@x", 0, 0]), x=HUGE_INT), "hard_iron_ut"),
    "big_hard_iron": (_raw(_dev_text(hard_iron_ut=["@x", 0, 0]), x=BIG), "hard_iron_ut"),
    "big_scale": (_raw(_dev_text(scale="@x"), x=BIG), "scale"),
    "huge_recordings": (_raw(_dev_text(recordings="@x"), x=HUGE_INT), "recordings"),
    "mirror_soft_iron": (_dev_text(soft_iron=[[-1, 0, 0], [0, -1, 0], [0, 0, -1]]), "soft_iron"),
}


@pytest.mark.parametrize("name", sorted(DEV_CASES))
def test_hostile_device_profile_is_refused(tmp_path, capsys, walk_file, name):
    text, field = DEV_CASES[name]
    p = tmp_path / "dev.json"
    p.write_text(text)
    before = p.read_bytes()
    with pytest.raises(ConfigError, match=field):
        DeviceProfile.load(p)
    _refused(["track", walk_file, "--device-profile", p], capsys, "dev.json", field)
    assert p.read_bytes() == before  # not written over


def test_device_profile_not_utf8_is_refused(tmp_path, capsys, walk_file):
    p = tmp_path / "dev.json"
    p.write_bytes(b'{"format": "pdr-device-profile", "device": "\xc3\x28"}')
    _refused(["track", walk_file, "--device-profile", p], capsys, "dev.json", "UTF-8")


# ---- item 11: implausible calibrations -------------------------------------------------------
def _rot_z(deg: float) -> list:
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]


SOFT_IRON_CASES = {
    "mirror": ((-np.eye(3)).tolist(), "positive definite"),
    "one_axis_mirrored": (np.diag([1.0, 1.0, -1.0]).tolist(), "positive definite"),
    "half_turn": (_rot_z(180.0), "positive definite"),
    "tiny": ((1e-300 * np.eye(3)).tolist(), "50 µT field"),
    "huge": ((1e300 * np.eye(3)).tolist(), "50 µT field"),
    "ill_conditioned": (np.diag([10.0, 10.0, 0.05]).tolist(), "condition number"),
}


@pytest.mark.parametrize("name", sorted(SOFT_IRON_CASES))
def test_implausible_soft_iron_is_refused(tmp_path, capsys, walk_file, name):
    s, why = SOFT_IRON_CASES[name]
    p = tmp_path / "cal.json"
    p.write_text(_cal_text(soft_iron=s))
    with pytest.raises(ConfigError, match=f"cal.json: soft_iron: expected .*{why}"):
        MagCalibration.load(p)
    err = _refused(["track", walk_file, "--calibration", p], capsys, "cal.json", "soft_iron", why)
    assert "RuntimeWarning" not in err


def test_mirrored_horizontal_block_is_refused(tmp_path):
    d = json.loads(_cal_text())
    d.update(method="paper-hv", azimuth_input="horizontal", horizontal_center_ut=[0.0, 0.0],
             horizontal_matrix=[[1.0, 0.0], [0.0, -1.0]])
    p = tmp_path / "cal.json"
    p.write_text(json.dumps(d))
    with pytest.raises(ConfigError, match="horizontal_matrix: expected a positive definite"):
        MagCalibration.load(p)


def test_plausible_soft_iron_still_loads(tmp_path):
    s = (np.diag([1.1, 0.9, 1.0]) @ np.array(_rot_z(10.0))).tolist()  # a small rotation: fine
    p = tmp_path / "cal.json"
    p.write_text(_cal_text(soft_iron=s))
    assert np.allclose(MagCalibration.load(p).soft_iron, s)


@pytest.mark.parametrize("command", ["track", "evaluate", "profile"])
def test_a_calibration_not_accepted_is_applied_with_a_warning(tmp_path, capsys, walk_file, command):
    q = json.loads(_cal_text())["quality"]
    q.update(accepted=False, reasons=["coverage 0.2 < 0.6 (--min-coverage)"])
    p = tmp_path / "cal.json"
    p.write_text(_cal_text(quality=q))
    argv = [command, walk_file, "--calibration", p]
    if command == "profile":
        argv += ["--out", tmp_path / "prof.json"]
    code, _, err = _run(argv, capsys)
    assert code == 0, err
    want = (f"warning: {p}: the calibration did not pass its quality checks "
            "(coverage 0.2 < 0.6 (--min-coverage)); applied as given")
    assert err.count(want) == 1, err
    p.write_text(_cal_text())  # accepted: no warning
    code, _, err = _run(argv, capsys)
    assert code == 0 and "did not pass" not in err, err


# ---- item 12: absurd stride profiles ---------------------------------------------------------
ABSURD_PROFILES = {
    "denormal_clip": ({"min_m": 5e-324, "max_m": 1e-323}, "min_m, max_m: expected"),
    "clip_too_long": ({"max_m": 4.0}, "min_m, max_m: expected"),
    "clip_too_short": ({"min_m": 0.01}, "min_m, max_m: expected"),
    "negative_slope": ({"model": "frequency", "params": {"a_m_per_hz": -0.3, "b_m": 1.5}}, "params.a_m_per_hz"),
    "negative_intercept": ({"model": "frequency", "params": {"a_m_per_hz": 0.4, "b_m": -0.05}}, "params.b_m"),
    "frequency_too_long": ({"model": "frequency", "params": {"a_m_per_hz": 1.0, "b_m": 0.2}}, "params: expected a step of 0.1-3 m at 0.5-4 Hz"),
    "frequency_nan": ({"model": "frequency", "params": {"a_m_per_hz": float("nan"), "b_m": 0.2}},
                      "params.a_m_per_hz: expected a finite number"),
    "k_huge": ({"params": {"k": 1e300}}, "params.k: expected a step of 0.1-3 m"),
    "k_tiny": ({"params": {"k": 1e-300}}, "params.k: expected a step of 0.1-3 m"),
    "k_negative": ({"params": {"k": -1.0}}, "params.k: expected > 0"),
    "k_kim_huge": ({"model": "kim", "params": {"k": 50.0}}, "params.k"),
    "c_huge": ({"model": "constant", "params": {"c_m": 4.0}}, "params.c_m"),
    "offset_out_of_range": ({"heading_offset_deg": 270.0}, "heading_offset_deg: expected -180..180"),
}


@pytest.mark.parametrize("name", sorted(ABSURD_PROFILES))
def test_absurd_profile_is_refused(tmp_path, capsys, walk_file, name):
    change, field = ABSURD_PROFILES[name]
    p = tmp_path / "prof.json"
    p.write_text(_prof_text(**change))  # json writes NaN as a literal, as a hand-edited file may
    with pytest.raises(ConfigError, match=f"prof.json: {field}"):
        StrideProfile.load(p)
    _refused(["track", walk_file, "--profile", p], capsys, "prof.json", field.split(":")[0])


@pytest.mark.parametrize("model", ["constant", "weinberg", "kim", "frequency"])
def test_every_default_profile_is_within_the_physical_ranges(tmp_path, model):
    p = tmp_path / "prof.json"
    StrideProfile.default(model).save(p)
    assert StrideProfile.load(p) == StrideProfile.default(model)


def test_a_frequency_fit_at_one_cadence_keeps_its_parameters_non_negative(tmp_path, capsys, walk_file):
    p = tmp_path / "prof.json"
    code, _, err = _run(["profile", walk_file, "--out", p, "--model", "frequency"], capsys)
    assert code == 0, err
    prof = StrideProfile.load(p)  # what pdr profile writes, pdr track reads
    assert min(prof.params.values()) >= 0.0
    code, _, err = _run(["track", walk_file, "--profile", p], capsys)
    assert code == 0, err


def test_a_reason_of_several_lines_is_refused(tmp_path, capsys, walk_file):
    q = json.loads(_cal_text())["quality"]
    q.update(accepted=False, reasons=["bad\nerror: something else"])
    p = tmp_path / "cal.json"
    p.write_text(_cal_text(quality=q))
    _refused(["track", walk_file, "--calibration", p], capsys, "cal.json", "quality.reasons")


# ---- property: any hostile leaf is loaded or refused with ConfigError, nothing else ---------------
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

HOSTILE_TOKENS = ["NaN", "Infinity", "-Infinity", BIG, "-" + BIG, HUGE_INT, "1e400", "5e-324", "-1", "0",
                  "true", "null", '"x"', "[]", "{}", "[[1]]", '"\\u0000"', "1e-300", "1e300", "-0.0"]


def _leaf_paths(v, path=()):
    if isinstance(v, dict):
        for k, x in v.items():
            yield from _leaf_paths(x, (*path, k))
    elif isinstance(v, list) and v:
        for i, x in enumerate(v):
            yield from _leaf_paths(x, (*path, i))
    yield path


def _replace(v, path, marker):
    if not path:
        return marker
    v = json.loads(json.dumps(v))
    node = v
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = marker
    return v


BASES = {
    "calibration": (json.loads(_cal_text()), MagCalibration.load),
    "profile": (json.loads(StrideProfile.default("frequency").to_json()), StrideProfile.load),
    "device": (json.loads(_dev_text(soft_iron=np.eye(3).tolist(), sigma_ut=[1.0, 1.0, 1.0])), DeviceProfile.load),
}


@settings(max_examples=300, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(kind=st.sampled_from(sorted(BASES)), pick=st.integers(0, 10**6), token=st.sampled_from(HOSTILE_TOKENS))
def test_a_hostile_leaf_is_loaded_or_refused(tmp_path, kind, pick, token):
    base, load = BASES[kind]
    paths = list(_leaf_paths(base))
    text = json.dumps(_replace(base, paths[pick % len(paths)], "@@X@@")).replace('"@@X@@"', token)
    p = tmp_path / f"{kind}.json"
    p.write_text(text)
    try:
        obj = load(p)
    except ConfigError as e:
        assert str(p) in str(e) and "\n" not in str(e)
        return
    if isinstance(obj, MagCalibration):
        assert np.all(np.isfinite(obj.soft_iron)) and np.all(np.isfinite(obj.hard_iron_ut))
    elif isinstance(obj, StrideProfile):
        assert all(np.isfinite(v) for v in obj.params.values()) and 0.1 <= obj.min_m < obj.max_m <= 3.0
        json.loads(obj.to_json(), parse_constant=lambda c: pytest.fail(f"{c} in a loaded profile"))
    else:
        json.dumps(obj.to_dict(), allow_nan=False)


def test_python_ints_beyond_the_float_range_are_config_errors():
    with pytest.raises(ConfigError, match="hard_iron_ut: expected finite numbers"):
        MagCalibration("sphere", [10**400, 0, 0], np.eye(3))
    with pytest.raises(ConfigError, match="quality.residual_pct"):
        CalibrationQuality.from_dict({"residual_pct": 10**400})
    with pytest.raises(ConfigError, match="params.k: expected a finite number"):
        StrideProfile(params={"k": 10**400})


@pytest.mark.parametrize("option", ["--calibration", "--profile", "--device-profile"])
def test_a_device_or_fifo_is_not_read(tmp_path, capsys, walk_file, option):
    import os

    fifo = tmp_path / "cal.fifo"
    os.mkfifo(fifo)  # opening it would block until a writer came
    _refused(["track", walk_file, option, fifo], capsys, "cal.fifo", "regular file")
    _refused(["track", walk_file, option, "/dev/zero"], capsys, "/dev/zero", "regular file")


def test_a_file_over_a_megabyte_is_not_parsed(tmp_path, capsys, walk_file):
    p = tmp_path / "cal.json"
    p.write_text(_cal_text(padding=" " * 1_100_000))
    _refused(["track", walk_file, "--calibration", p], capsys, "cal.json", "at most 1000000 bytes")
