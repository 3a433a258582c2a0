"""Untrusted input (issue 13): sizes checked before allocation, metadata and caches not trusted."""

from __future__ import annotations

import numpy as np
import pytest

from pdr.errors import TraceError
from pdr.signal import MAX_GRID_SAMPLES, robust_rate_hz, uniform_resample
from pdr.trace import ACC, GYRO, SensorStream, Trace, TraceMetadata


def _walk_t(n=1000, rate=50.0):
    return 1.7e9 + np.arange(n) / rate


# --- item 1: the uniform grid is sized by the samples that belong together ---------------------------


def test_burst_of_near_duplicate_times_does_not_set_the_rate():
    t = _walk_t(400)
    tt = np.sort(np.r_[t, t + 1e-6, t + 2e-6, t + 3e-6])  # 75 % of samples 1 µs after another
    assert np.median(np.diff(tt)) < 1e-5  # the plain median would say 1 MHz: a 28 GiB grid
    assert robust_rate_hz(tt) == pytest.approx(50.0, rel=1e-3)
    tu, vu = uniform_resample(tt, np.zeros((tt.size, 3)))
    assert tu.size <= 401 and vu.shape == (tu.size, 3)


def test_stray_timestamp_refuses_the_grid_naming_stream_span_rate_size():
    t = _walk_t(1000)
    t[0] = 0.0  # one accelerometer line at t = 0
    with pytest.raises(TraceError, match=r"accelerometer: .*grid over 1\.7e\+09 s at 50 Hz .*8\.5e\+10 samples"):
        uniform_resample(t, np.zeros((t.size, 3)), name="accelerometer")


def test_one_sample_far_ahead_refuses_more_than_ten_times_the_samples():
    t = _walk_t(1000)
    t[-1] += 1e6
    with pytest.raises(TraceError, match=r"10× the 1000 samples"):
        uniform_resample(t, np.zeros(t.size))


def test_grid_over_the_absolute_limit_is_refused():
    t = np.linspace(0.0, 1e6, 10_000_000)  # 10 Hz over 1e6 s; asked at 100 Hz -> 1e8 samples
    with pytest.raises(TraceError, match="expected at most 5e\\+07"):
        uniform_resample(t, np.zeros(t.size), 100.0)
    assert MAX_GRID_SAMPLES == 50_000_000


def test_ordinary_gaps_still_resample():
    t = np.r_[np.arange(0, 10, 0.02), np.arange(30, 40, 0.02)]
    tu, _ = uniform_resample(t, np.zeros(t.size))
    assert tu.size == pytest.approx(2000, abs=2)


def test_trace_resample_checks_the_grid():
    t = _walk_t(1000)
    g = t.copy()
    g[-1] += 1e7
    tr = Trace(
        metadata=TraceMetadata(path="walk.pdr.zip", source_format="pdr"),
        sensors={ACC: SensorStream(ACC, t, np.zeros((1000, 3))), GYRO: SensorStream(GYRO, g, np.zeros((1000, 3)))},
    )
    tr.resample([ACC, GYRO])  # the overlap is the walk
    with pytest.raises(TraceError, match=r"walk\.pdr\.zip: accelerometer, gyroscope: .* at 50000 Hz"):
        tr.resample([ACC, GYRO], rate_hz=5e4)


# --- item 2: the own format's metadata is checked before anything is sized by it ------------------------


def _native(tmp_path, n=200):
    from pdr.io import write_trace

    t = _walk_t(n, 100.0)
    rng = np.random.default_rng(1)
    tr = Trace(
        metadata=TraceMetadata(source_format="pdr"),
        sensors={ACC: SensorStream(ACC, t, rng.normal([0, 0, 9.81], 0.5, (n, 3)))},
    )
    return write_trace(tr, tmp_path / "walk.pdr.zip")


def _rewrite(path, edit_meta=None, members=None):
    """Copy ``path`` with metadata.json edited as text and some members replaced (bytes)."""
    import zipfile

    with zipfile.ZipFile(path) as z:
        items = [(i, z.read(i.filename)) for i in z.infolist()]
    with zipfile.ZipFile(path, "w") as z:
        for info, raw in items:
            if info.filename == "metadata.json" and edit_meta is not None:
                raw = edit_meta(raw.decode()).encode()
            if members and info.filename in members:
                raw = members[info.filename]
            z.writestr(info, raw)
    return path


def _cli_refuses(capsys, path, *match):
    from pdr.cli import main

    assert main(["info", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err, err
    for m in match:
        assert m in err, err
    return err


def _set(key, value):
    import re

    return lambda text: re.sub(rf'"{key}": [^,\n]+', f'"{key}": {value}', text, count=1)


@pytest.mark.parametrize(
    ("key", "value"),
    [("k", "100000000"), ("k", "Infinity"), ("rows", "Infinity"), ("crc32", "Infinity"), ("rows", "-1"),
     ("crc32", "1e400"), ("k", "true"), ("rows", "1000000000000")],
)
def test_native_metadata_sizes_are_checked(tmp_path, capsys, key, value):
    p = _rewrite(_native(tmp_path), _set(key, value))
    err = _cli_refuses(capsys, p, "walk.pdr.zip", "metadata.json stream 'accelerometer'", repr(key))
    assert "expected" in err and "found" in err


def test_native_cache_header_claiming_a_huge_shape_is_not_allocated(tmp_path):
    import io

    from pdr.io import read_trace

    p = _native(tmp_path)
    good = read_trace(p)[ACC].values.copy()
    bio = io.BytesIO()
    bio.write(b"\x93NUMPY\x01\x00")
    header = "{'descr': '<f8', 'fortran_order': False, 'shape': (1000000000000, 4), }"
    header = header + " " * (117 - len(header)) + "\n"
    bio.write(len(header).to_bytes(2, "little") + header.encode())
    _rewrite(p, None, {"cache/accelerometer.npy": bio.getvalue()})
    tr = read_trace(p)  # the header differs from metadata.json: the CSV is read
    np.testing.assert_array_equal(tr[ACC].values, good)
    # metadata.json agreeing with the cache's claim is refused against the CSV's real size
    _rewrite(p, _set("rows", "1000000000000"))
    with pytest.raises(TraceError, match=r"walk\.pdr\.zip: metadata\.json stream 'accelerometer': expected 'rows' an integer"):
        read_trace(p)


# --- item 9: a cache is checked against its own checksum -------------------------------------------------


def test_cache_disagreeing_with_its_csv_is_not_trusted(tmp_path):
    import io
    import zipfile

    from pdr.io import read_trace

    p = _native(tmp_path)
    good = read_trace(p)
    assert not any("cache" in w for w in good.warnings)
    with zipfile.ZipFile(p) as z:
        arr = np.load(io.BytesIO(z.read("cache/accelerometer.npy")))
    arr[:, [1, 2]] = arr[:, [2, 1]]  # x and y swapped; the CSV (and its CRC) untouched
    bio = io.BytesIO()
    np.save(bio, arr)
    _rewrite(p, None, {"cache/accelerometer.npy": bio.getvalue()})
    tr = read_trace(p)
    np.testing.assert_array_equal(tr[ACC].values, good[ACC].values)
    assert any("cache/accelerometer.npy: changed since written" in w for w in tr.warnings), tr.warnings


def test_cache_crc_is_checked_and_stored(tmp_path):
    import json
    import zipfile
    import zlib

    p = _native(tmp_path)
    with zipfile.ZipFile(p) as z:
        e = json.loads(z.read("metadata.json"))["streams"][ACC]
        assert e["cache_crc32"] == zlib.crc32(z.read("cache/accelerometer.npy"))
    _rewrite(p, _set("cache_crc32", "Infinity"))
    with pytest.raises(TraceError, match=r"metadata\.json stream 'accelerometer': expected 'cache_crc32' an integer"):
        from pdr.io import read_trace

        read_trace(p)


# --- item 13: pdr info --json is strict JSON ----------------------------------------------------------------


def test_info_json_writes_null_not_nan(tmp_path, capsys):
    import json

    from pdr.cli import main
    from pdr.io import write_trace

    t = _walk_t(200, 100.0)
    tr = Trace(
        metadata=TraceMetadata(source_format="pdr", extra={"gain": float("nan"), "span": [1.0, float("inf")],
                                                           "low": float("-inf")}),
        sensors={ACC: SensorStream(ACC, t, np.zeros((200, 3)) + 9.81)},
    )
    p = write_trace(tr, tmp_path / "nan.pdr.zip")
    assert main(["info", "--json", str(p)]) == 0
    out = capsys.readouterr().out
    for bad in ("NaN", "Infinity"):
        assert bad not in out
    doc = json.loads(out, parse_constant=lambda c: pytest.fail(f"non-JSON constant {c}"))
    assert doc["extra"]["gain"] is None and doc["extra"]["low"] is None
