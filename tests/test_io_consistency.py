"""Trace-level consistency checks on reading: clock restarts, gyroscope units against the field."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pdr.errors import TraceError
from pdr.io._validate import Report, check_units, gyro_field_scale, make_stream
from pdr.trace import GYRO, MAG_UNCAL, SensorStream


def _turning_phone(n: int = 6000, rate_hz: float = 50.0, seed: int = 0):
    """A phone turning about every axis in a constant world field, plus a hard iron."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / rate_hz
    w = np.column_stack([0.08 * np.sin(0.7 * t), 0.05 * np.cos(0.31 * t), 0.12 * np.sin(0.23 * t + 1)])
    # integrate the attitude (device -> world) from the body rate
    rots = [Rotation.identity()]
    for i in range(1, n):
        rots.append(rots[-1] * Rotation.from_rotvec(0.5 * (w[i] + w[i - 1]) / rate_hz))
    r = Rotation.concatenate(rots)
    b_world = np.array([0.0, 30.0, -40.0])
    h = np.array([-48.0, -81.0, -292.0])
    m = r.inv().apply(b_world) + h + rng.normal(0, 0.3, (n, 3))
    return t, w, m, h


def test_gyro_scale_is_one_in_rad_s_and_finds_the_hard_iron():
    t, w, m, h = _turning_phone()
    k, turned, h_fit = gyro_field_scale(SensorStream(GYRO, t, w), SensorStream(MAG_UNCAL, t, m))
    assert k == pytest.approx(1.0, abs=0.05)
    assert turned > 2 * np.pi
    np.testing.assert_allclose(h_fit, h, atol=3.0)


def test_gyro_in_deg_s_is_refused_even_when_calm():
    t, w, m, _ = _turning_phone()
    rep = Report("walk.csv")
    sensors = {GYRO: SensorStream(GYRO, t, np.degrees(w)), MAG_UNCAL: SensorStream(MAG_UNCAL, t, m)}
    assert np.median(np.linalg.norm(np.degrees(w), axis=1)) < 15  # the median test alone passes it
    with pytest.raises(TraceError, match=r"walk.csv: gyroscope: expected rad/s, found rates 5[5-9]x too large .* deg/s"):
        check_units(sensors, rep)


def test_gyro_with_flipped_sign_is_warned():
    t, w, m, _ = _turning_phone()
    rep = Report("walk.csv")
    check_units({GYRO: SensorStream(GYRO, t, -w), MAG_UNCAL: SensorStream(MAG_UNCAL, t, m)}, rep)
    assert any("opposite sign" in x for x in rep.warnings)


def test_a_restarted_clock_is_refused_but_stray_lines_are_sorted():
    t = np.arange(0, 40, 0.02)
    v = np.zeros((t.size, 3))
    shifted = t.copy()
    shifted[t.size // 2 :] -= 20.0  # the second half recorded again over the first
    with pytest.raises(TraceError, match=r"w.txt: gyroscope: expected timestamps that increase.*restarted"):
        make_stream(GYRO, shifted, v, Report("w.txt"))
    stray = np.r_[t[1:], t[0]]  # one line at the end that belongs at the start
    rep = Report("w.txt")
    s = make_stream(GYRO, stray, v, rep)
    assert np.all(np.diff(s.t_s) > 0) and any("1 sample out of time order" in x for x in rep.warnings)


def test_damaged_zip_headers_are_trace_errors(tmp_path):
    """zipfile raises NotImplementedError for a garbled 'version needed' field: still a TraceError."""
    import dataclasses
    import zipfile
    from pathlib import Path

    from pdr.io import read_trace
    from pdr.io.native import write_trace

    tr = read_trace(Path(__file__).parent / "fixtures" / "io" / "ipin_counter.txt")
    tr = dataclasses.replace(tr, metadata=dataclasses.replace(tr.metadata, path="x"))  # same bytes anywhere
    good = write_trace(tr, tmp_path / "x.pdr.zip", cache=False).read_bytes()
    rng = np.random.default_rng(0)
    escaped = 0
    for i in range(376):  # seeded: these corruptions make zipfile raise NotImplementedError
        pos = int(rng.integers(0, len(good)))
        cut = bool(rng.integers(0, 2))
        junk = rng.bytes(int(rng.integers(0, 17)))
        if i not in (35, 90, 239, 375):
            continue
        data = good[:pos] if cut else good[:pos] + junk + good[pos + len(junk) :]
        p = tmp_path / f"bad{i}.pdr.zip"
        p.write_bytes(data)
        try:
            with zipfile.ZipFile(p) as z:
                for n in z.namelist():
                    z.read(n)
        except NotImplementedError:
            escaped += 1
        except Exception:  # noqa: BLE001 - only counting the case that used to escape
            pass
        with pytest.raises(TraceError, match=f"bad{i}.pdr.zip"):
            read_trace(p)
    assert escaped == 4  # the cases really are the ones zipfile does not report as BadZipFile
