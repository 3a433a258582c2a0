"""Microsoft Indoor Location 2.0 reader: real walks, synthetic edge cases, error messages."""

from __future__ import annotations

import numpy as np
import pytest
from _io_helpers import MS_HEADER, ms_lines, ms_text

from pdr.errors import TraceError
from pdr.io import detect_format, read_trace
from pdr.io.microsoft import read_microsoft
from pdr.trace import ACC, GYRO, MAG, MAG_UNCAL, ROTATION_VECTOR


def _walks(shared_data):
    d = shared_data / "ms-site1-f1" / "site1" / "F1" / "path_data_files"
    files = sorted(d.glob("*.txt"))
    if not files:
        pytest.skip("no Microsoft walks")
    return files


def test_real_walks_all_read(shared_data):
    files = _walks(shared_data)
    assert len(files) == 30
    nwp = 0
    for f in files:
        tr = read_trace(f)
        assert tr.metadata.source_format == "microsoft"
        assert tr.metadata.device == "OPPO PBCM10" and tr.metadata.floor_name == "F1"
        for name in (ACC, GYRO, MAG, MAG_UNCAL, ROTATION_VECTOR):
            s = tr[name]
            assert np.all(np.diff(s.t_s) > 0)
            assert s.rate_hz == pytest.approx(50.0, rel=0.02)
        nwp += len(tr.truth)
        assert tr.metadata.start_utc.year == 2019
        # the clock is unix seconds: samples lie within the header's start/end times
        assert tr.t_start_s >= int(tr.metadata.extra["startTime"]) / 1000 - 1
        assert tr.t_end_s <= int(tr.metadata.extra["endTime"]) / 1000 + 1
    assert nwp == 229  # SOURCE.txt: 229 waypoints


def test_real_walk_values(shared_data):
    f = _walks(shared_data)[0].parent / "5dd9ef94c5b77e0006b1735d.txt"
    tr = read_microsoft(f)
    assert len(tr[ACC]) == 2501 and len(tr.truth) == 8
    assert tr[ACC].t_s[0] == 1574562518.356
    assert np.allclose(tr[ACC].values[0], [-0.71377563, 0.79125977, 7.9129486], rtol=0, atol=0)
    u = tr[MAG_UNCAL]
    assert np.allclose(u.bias[0], [-56.295776, -90.86304, -301.50452], rtol=0, atol=0)
    # calibrated = raw - bias (SOURCE.txt: within 6 µT at bias-update instants)
    m = tr[MAG].interp(u.t_s)
    assert np.median(np.abs(m - (u.values - u.bias))) < 0.5
    assert tr.truth.x_m[0] == pytest.approx(204.83986) and tr.truth.t_s[-1] == pytest.approx(1574562565.090)
    assert "TYPE_WIFI: 9111" in tr.metadata.extra["ignored_types"]
    assert tr.metadata.start_utc.isoformat() == "2019-11-24T02:28:38.218000+00:00"


def test_synthetic_matches_and_metadata(tmp_path):
    p = tmp_path / "a.txt"
    p.write_text(ms_text(40))
    assert detect_format(p) == "microsoft"
    tr = read_trace(p)
    assert len(tr[ACC]) == 40 and tr.warnings == ()
    assert tr.metadata.site == "5dd3d7732a57a34356595932" and tr.metadata.extra["APILevel"] == "27"
    assert len(tr.truth) == 2
    assert np.allclose(tr[MAG_UNCAL].bias, [-56.3, -90.9, -301.5], atol=1e-4)


def test_out_of_order_and_duplicates(tmp_path):
    lines = ms_lines(40, seed=3)
    rng = np.random.default_rng(0)
    body = [lines[i] for i in rng.permutation(len(lines))]
    dup = [ln for ln in lines if "TYPE_GYROSCOPE\t" in ln][5]
    body.insert(7, dup)
    p = tmp_path / "b.txt"
    p.write_text(MS_HEADER + "\n".join(body) + "\n")
    tr = read_microsoft(p)
    ref_p = tmp_path / "ref.txt"
    ref_p.write_text(MS_HEADER + "\n".join(lines) + "\n")
    ref = read_microsoft(ref_p)
    for name in ref.sensors:
        assert np.array_equal(tr[name].t_s, ref[name].t_s)
        assert np.array_equal(tr[name].values, ref[name].values)
    w = " | ".join(tr.warnings)
    assert "gyroscope: dropped 1 sample with a duplicate timestamp" in w
    assert "out of time order, sorted" in w


def test_crlf_and_unterminated_same_as_fast_path(tmp_path):
    text = ms_text(30)
    a = tmp_path / "lf.txt"
    a.write_text(text)
    b = tmp_path / "crlf.txt"
    b.write_bytes(text.replace("\n", "\r\n").encode())
    ra, rb = read_microsoft(a), read_microsoft(b)
    for name in ra.sensors:
        assert np.array_equal(ra[name].values, rb[name].values)
        assert np.array_equal(ra[name].t_s, rb[name].t_s)


def test_truncated_last_line_dropped(tmp_path):
    text = MS_HEADER + "\n".join(ms_lines(20))
    p = tmp_path / "t.txt"
    p.write_text(text[: text.rfind("\t")])  # cut the last line inside its fields
    tr = read_microsoft(p)
    assert any("truncated last line" in w for w in tr.warnings)


def test_bad_field_names_line(tmp_path):
    lines = ms_lines(20)
    i = next(k for k, ln in enumerate(lines) if ln.split("\t")[1] == "TYPE_GYROSCOPE" and k > 30)
    parts = lines[i].split("\t")
    parts[3] = "0.12x"
    lines[i] = "\t".join(parts)
    p = tmp_path / "bad.txt"
    p.write_text(MS_HEADER + "\n".join(lines) + "\n")
    with pytest.raises(TraceError, match=rf"bad.txt:{i + 4}: expected a number in field 4.*found '0.12x'"):
        read_microsoft(p)


def test_wrong_field_count_names_line(tmp_path):
    lines = ms_lines(20)
    i = 10
    lines[i] = lines[i].rsplit("\t", 2)[0]
    p = tmp_path / "short.txt"
    p.write_text(MS_HEADER + "\n".join(lines) + "\n")
    with pytest.raises(TraceError, match=rf"short.txt:{i + 4}: expected \d+ tab-separated fields in a TYPE_\w+ line, found \d+"):
        read_microsoft(p)


def test_nan_rows_and_unknown_types(tmp_path):
    lines = ms_lines(30)
    i = next(k for k, ln in enumerate(lines) if "TYPE_ACCELEROMETER\t" in ln and k > 20)
    parts = lines[i].split("\t")
    parts[2] = "NaN"
    lines[i] = "\t".join(parts)
    lines.insert(3, "1574562518999\tTYPE_SOMETHING_NEW\t1\t2")
    p = tmp_path / "n.txt"
    p.write_text(MS_HEADER + "\n".join(lines) + "\n")
    tr = read_microsoft(p)
    assert len(tr[ACC]) == 29
    w = " | ".join(tr.warnings)
    assert "accelerometer: dropped 1 row with NaN/inf values" in w
    assert "ignored 1 line of unknown types" in w


@pytest.mark.parametrize("scale,unit", [(1000.0, "nT"), (0.01, "gauss")])
def test_magnetometer_units(tmp_path, scale, unit):
    p = tmp_path / "u.txt"
    p.write_text(ms_text(20, mag_scale=scale))
    with pytest.raises(TraceError, match=rf"u.txt: magnetometer.*looks like {unit}"):
        read_microsoft(p)


def test_empty_and_header_only(tmp_path):
    p = tmp_path / "e.txt"
    p.write_text("")
    with pytest.raises(TraceError, match="e.txt: empty file"):
        read_microsoft(p)
    p.write_text(MS_HEADER)
    with pytest.raises(TraceError, match=r"e.txt: expected sensor lines '<unix_ms>\\tTYPE_ACCELEROMETER"):
        read_microsoft(p)


def test_fast_and_checked_paths_agree(shared_data):
    from pdr.io._validate import Report
    from pdr.io.microsoft import _checked_rows, _fast_rows

    for f in _walks(shared_data)[:5]:
        data = f.read_bytes()
        fast = _fast_rows(data, str(f))
        assert fast is not None  # real files take the fast path
        checked = _checked_rows(data, str(f), Report(str(f)))
        assert fast[0].keys() == checked[0].keys()
        for k in fast[0]:
            assert fast[0][k].tobytes() == checked[0][k].tobytes()
        assert fast[1] == checked[1] and fast[2] == checked[2]


def test_read_traces_parallel_identical(shared_data, tmp_path):
    from pdr.io import read_traces

    files = _walks(shared_data)[:4]
    par = read_traces(files, workers=2)
    for f, tr in zip(files, par, strict=True):
        ref = read_trace(f)
        assert tr.sensors.keys() == ref.sensors.keys() and tr.warnings == ref.warnings
        assert tr.metadata == ref.metadata
        for k in ref.sensors:
            a, b = tr[k], ref[k]
            assert a.t_s.tobytes() == b.t_s.tobytes() and a.values.tobytes() == b.values.tobytes()
            assert (a.bias is None) == (b.bias is None) and (a.bias is None or a.bias.tobytes() == b.bias.tobytes())
        assert tr.truth.x_m.tobytes() == ref.truth.x_m.tobytes()
    bad = tmp_path / "bad.txt"
    bad.write_text("")
    with pytest.raises(TraceError, match="bad.txt: empty file"):
        read_traces([files[0], bad, tmp_path / "missing.txt"], workers=2)
    assert len(read_traces(files[:1])) == 1


def test_fast_path_matches_checked_on_damaged_files(shared_data):
    """Seeded random damage (odd numbers, bytes, tabs): whatever the fast path accepts equals the checked path."""
    import random

    from pdr.io._validate import Report
    from pdr.io.microsoft import _checked_rows, _fast_rows

    base = b"\n".join(_walks(shared_data)[3].read_bytes().split(b"\n")[:600]) + b"\n"
    subs = [b"1E-5", b"-3.5e2", b"+.5", b"nan", b"inf", b"-0", b"1.", b"12345678901234567", b"1.2.3", b"", b" 1",
            b"1_0", b"-1.5E+3", b"9007199254740993", b"7", b"-.25", b"1e400"]
    rnd = random.Random(5)
    nfast = 0
    for _ in range(120):
        ls = base.split(b"\n")
        for _ in range(rnd.randint(1, 4)):
            i = rnd.randrange(len(ls) - 1)
            p = ls[i].split(b"\t")
            if rnd.random() < 0.6 and len(p) > 2:
                p[rnd.randrange(len(p))] = rnd.choice(subs)
                ls[i] = b"\t".join(p)
            elif ls[i]:
                j = rnd.randrange(len(ls[i]))
                ls[i] = ls[i][:j] + rnd.choice([b"\t", b".", b"-", b"E", b"x", b""]) + ls[i][j + 1 :]
        data = b"\n".join(ls)
        fast = _fast_rows(data, "x")
        if fast is None:
            continue
        nfast += 1
        checked = _checked_rows(data, "x", Report("x"))
        assert fast[0].keys() == checked[0].keys()
        for k in fast[0]:
            assert fast[0][k].tobytes() == checked[0][k].tobytes(), k
        assert fast[1] == checked[1] and fast[2] == checked[2]
    assert nfast >= 30  # the fast path takes many of them (odd but valid numbers included)
