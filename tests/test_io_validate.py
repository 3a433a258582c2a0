"""Shared validation (pdr/io/_validate.py), format detection and the number parser."""

from __future__ import annotations

import numpy as np
import pytest

from pdr.errors import TraceError
from pdr.io import detect_format, read_trace
from pdr.io._numparse import parse_numbers
from pdr.io._validate import Report, check_units, make_stream
from pdr.trace import ACC, GYRO, MAG, MAG_UNCAL, SensorStream


def test_make_stream_repairs_counted():
    rep = Report("f.txt")
    t = np.array([0.0, 0.02, 0.01, 0.03, 0.03, 0.04, 0.05, 1.0, 1.02, 1.04, np.nan])
    v = np.ones((t.size, 3))
    v[8, 1] = np.inf
    s = make_stream(ACC, t, v, rep)
    assert list(s.t_s) == [0.0, 0.01, 0.02, 0.03, 0.04, 0.05, 1.0, 1.04]
    w = " | ".join(rep.warnings)
    assert "accelerometer: dropped 2 rows with NaN/inf values" in w
    assert "accelerometer: 1 sample out of time order, sorted" in w
    assert "accelerometer: dropped 1 sample with a duplicate timestamp (first kept)" in w
    assert "accelerometer: 1 gap longer than 5 median intervals (10 ms); longest 0.950 s after t=0.050 s" in w
    assert make_stream(ACC, np.array([np.nan]), np.ones((1, 3)), Report("x")) is None


def _s(name, v, bias=None):
    n = 100
    return SensorStream(name, np.arange(n) * 0.01, np.tile(v, (n, 1)), bias=None if bias is None else np.tile(bias, (n, 1)))


@pytest.mark.parametrize(
    "stream,match",
    [
        (_s(MAG, [30000.0, 0, -40000.0]), "magnetometer: .*looks like nT"),
        (_s(MAG, [0.3, 0, -0.4]), "magnetometer: .*looks like gauss"),
        (_s(MAG_UNCAL, [0.3e6, 0, 0.4e6], bias=[0, 0, 0]), "magnetometer_uncalibrated: .*looks like nT"),
        (_s(ACC, [0, 0, 1.0]), r"accelerometer: expected m/s² including gravity.*found 1: looks like g"),
        (_s(ACC, [0, 0, 0.1]), r"accelerometer: expected a specific force including gravity.*found a median \|a\| of 0.1"),
        (_s(GYRO, [0, 0, 57.3]), "gyroscope: .*looks like deg/s"),
    ],
)
def test_unit_checks(stream, match):
    with pytest.raises(TraceError, match="^f.txt: " + match):
        check_units({stream.name: stream}, Report("f.txt"))


def test_unit_checks_pass_plausible():
    check_units({MAG_UNCAL: _s(MAG_UNCAL, [60.0, -80, -340], bias=[40, -90, -300]), ACC: _s(ACC, [0, 0, 9.8]),
                 GYRO: _s(GYRO, [0, 0, 1.0])}, Report("f"))


def test_detect_and_unknown(tmp_path):
    p = tmp_path / "x.bin"
    p.write_bytes(b"\x00\x01garbage")
    with pytest.raises(TraceError, match=r"x.bin: unknown trace format; looked at the first 9 bytes .* first line"):
        detect_format(p)
    with pytest.raises(TraceError, match="no such file"):
        read_trace(tmp_path / "nope.txt")
    with pytest.raises(TraceError, match="unknown format 'csv', expected one of microsoft, ipin"):
        read_trace(p, format="csv")
    (tmp_path / "empty.txt").write_text("  \n")
    with pytest.raises(TraceError, match="empty file"):
        detect_format(tmp_path / "empty.txt")
    d = tmp_path / "folder"
    d.mkdir()
    with pytest.raises(TraceError, match="folder: a folder, expected a Sensor Logger export"):
        detect_format(d)


def test_parse_numbers_exact_like_float():
    rng = np.random.default_rng(0)
    vals = np.r_[rng.normal(size=2000), rng.normal(size=200) * 1e-9, rng.normal(size=200) * 1e15,
                 np.float32(rng.normal(size=500)).astype(float), [0.0, -0.0, 5e-324, 1.7976931348623157e308]]
    texts = [repr(x) for x in vals.tolist()] + ["1E-4", "-7.9345703E-4", "+3", "1.", ".5", "nan", "inf", "abc", "",
                                                "1.2.3", "--1", "1e", "12e+2", "0x10"]
    data = ",".join(texts).encode()
    buf = np.frombuffer(data, np.uint8)
    seps = np.flatnonzero(buf == 44)
    v, ok = parse_numbers(buf, np.r_[0, seps + 1], np.r_[seps, len(data)], data)
    for i, s in enumerate(texts):
        try:
            ref = float(s)
        except ValueError:
            assert not ok[i], s
            continue
        assert ok[i], s
        assert (np.isnan(ref) and np.isnan(v[i])) or np.float64(ref).tobytes() == v[i].tobytes(), s
