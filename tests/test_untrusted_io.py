"""Untrusted input (issue 13): sizes checked before allocation, metadata and caches not trusted."""

from __future__ import annotations

import numpy as np
import pytest

from pdr.errors import TraceError
from pdr.motion.filters import uniform_resample
from pdr.signal import MAX_GRID_SAMPLES, robust_rate_hz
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


# --- items 10 / 8: values outside physical ranges are refused or dropped, naming the field ------------------

IPIN = __import__("pathlib").Path(__file__).parent / "fixtures" / "io" / "ipin_counter.txt"


def _ipin(tmp_path, edit):
    p = tmp_path / "walk.txt"
    p.write_text(edit(IPIN.read_text()))
    return p


def test_ipin_posi_of_1e308_is_dropped_from_the_truth(tmp_path):
    from pdr.io import read_trace

    p = _ipin(tmp_path, lambda s: s.replace("POSI;0.200;1;40.513020;-3.348570", "POSI;0.200;1;1e308;1e308"))
    tr = read_trace(p)
    assert np.allclose(tr.truth.t_s, [2.0, 3.9])
    assert any(w.startswith("truth lat_deg: expected values from -90 to 90, found 1e+308") for w in tr.warnings)


def test_ipin_app_times_shifted_by_1e12_are_refused(tmp_path, capsys):
    import re

    def shift(text):
        return re.sub(r"^(ACCE|GYRO|MAGN|AHRS|PRES|POSI);([0-9.]+);",
                      lambda m: f"{m.group(1)};{float(m.group(2)) + 1e12:.3f};", text, flags=re.M)

    _cli_refuses(capsys, _ipin(tmp_path, shift), "walk.txt", "expected times within", "found 1e+12 s")


def test_ipin_magnetometer_of_minus_1e308_is_masked(tmp_path, capsys):
    from pdr.cli import main

    p = _ipin(tmp_path, lambda s: s.replace("MAGN;0.148;81234.607;-15.07637", "MAGN;0.148;81234.607;-1e308"))
    assert main(["info", str(p)]) == 0
    assert "magnetometer: masked a sensor glitch: 1 sample" in capsys.readouterr().out


def _native_with(tmp_path, meta=None, truth=None, acc=None):
    from pdr.io import write_trace
    from pdr.trace import GroundTruth

    n = 300
    t = _walk_t(n, 100.0)
    a = np.random.default_rng(2).normal([0, 0, 9.81], 0.5, (n, 3))
    if acc is not None:
        a[10] = acc
    tt = t[::50]
    gt = GroundTruth(t_s=tt, x_m=np.arange(tt.size, dtype=float), y_m=np.zeros(tt.size))
    if truth is not None:
        x = gt.x_m.copy()
        x[1] = truth
        gt = GroundTruth(t_s=tt, x_m=x, y_m=np.zeros(tt.size))
    tr = Trace(metadata=TraceMetadata(source_format="pdr", lat_deg=40.5, lon_deg=-3.3), truth=gt,
               sensors={ACC: SensorStream(ACC, t, a)})
    p = write_trace(tr, tmp_path / "w.pdr.zip")
    return _rewrite(p, meta) if meta else p


def test_truth_x_of_1e308_is_dropped(tmp_path):
    from pdr.io import read_trace

    tr = read_trace(_native_with(tmp_path, truth=1e308))
    assert len(tr.truth) == 5 and np.all(np.abs(tr.truth.x_m) < 10)
    assert any(w.startswith("truth x_m: expected values from -1e+07 to 1e+07, found 1e+308") for w in tr.warnings)


@pytest.mark.parametrize(
    ("key", "value", "field"),
    [("lat_deg", '"north"', "lat_deg"), ("lat_deg", "1e308", "lat_deg"), ("lon_deg", "true", "lon_deg"),
     ("start_utc", '"9999-12-31T23:59:59+00:00"', "start_utc")],
)
def test_metadata_out_of_range_is_left_unknown(tmp_path, capsys, key, value, field):
    import json

    from pdr.cli import main
    from pdr.io import read_trace

    p = _native_with(tmp_path, meta=_set(key, value))
    tr = read_trace(p)
    assert any(w.startswith(f"metadata {field}: expected") and w.endswith("left unknown") for w in tr.warnings)
    if field == "start_utc":
        assert tr.metadata.start_utc is None
    else:
        assert not tr.metadata.has_place
    assert main(["info", "--json", str(p)]) == 0
    json.loads(capsys.readouterr().out)


def test_sensor_value_of_1e308_is_dropped(tmp_path):
    from pdr.io import read_trace

    tr = read_trace(_native_with(tmp_path, acc=[0.0, -1e308, 9.8]))
    assert len(tr[ACC]) == 299
    assert "accelerometer: dropped 1 sample with a value beyond ±1e+09 (not a physical reading)" in tr.warnings


# --- item 1 through the CLI -----------------------------------------------------------------------------------


def _imu_trace(tmp_path, t, name):
    from pdr.io import write_trace
    from pdr.trace import MAG

    rng = np.random.default_rng(3)
    m = t.size
    tr = Trace(
        metadata=TraceMetadata(source_format="pdr"),
        sensors={ACC: SensorStream(ACC, t, rng.normal([0, 0, 9.81], 1.0, (m, 3))),
                 GYRO: SensorStream(GYRO, t, rng.normal(0, 0.1, (m, 3))),
                 MAG: SensorStream(MAG, t, rng.normal([20, 0, -40], 1.0, (m, 3)))},
    )
    return write_trace(tr, tmp_path / name)


def test_track_refuses_a_grid_over_a_long_gap(tmp_path, capsys):
    from pdr.cli import main

    t = _walk_t(3000, 100.0)
    t[1500:] += 1e6  # half the walk 10⁶ s after the other half
    p = _imu_trace(tmp_path, t, "gap.pdr.zip")
    assert main(["track", str(p), "--no-map"]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("error:") and "grid over 1.00003e+06 s at 100 Hz would hold 1e+08 samples" in err


def test_track_on_a_burst_of_near_duplicate_times_stays_small(tmp_path, capsys):
    import tracemalloc

    from pdr.cli import main

    t = _walk_t(750, 100.0)
    p = _imu_trace(tmp_path, np.sort(np.r_[t, t + 1e-6, t + 2e-6, t + 3e-6]), "burst.pdr.zip")
    tracemalloc.start()
    try:
        assert main(["track", str(p), "--no-map"]) in (0, 2)
        assert tracemalloc.get_traced_memory()[1] < 200_000_000
    finally:
        tracemalloc.stop()


def test_native_metadata_nested_deep_or_huge_integers_are_refused(tmp_path, capsys):
    p = _native(tmp_path)
    _rewrite(p, lambda text: text.replace('"warnings": []', '"warnings": ' + "[" * 200_000 + "]" * 200_000, 1))
    _cli_refuses(capsys, p, "walk.pdr.zip", "metadata.json: expected JSON, found arrays or objects nested too deep")
    p = _native(tmp_path)
    _rewrite(p, _set("rows", "9" * 5000))
    _cli_refuses(capsys, p, "walk.pdr.zip", "metadata.json: expected JSON")


# --- item 5: only regular files and folders are read ---------------------------------------------------------


@pytest.mark.parametrize("kind", ["fifo", "device"])
@pytest.mark.parametrize("cmd", ["info", "track"])
def test_a_fifo_or_device_is_refused_not_read(tmp_path, capsys, kind, cmd):
    import os

    from pdr.cli import main

    if kind == "fifo":
        p = tmp_path / "walk.txt"
        os.mkfifo(p)  # opening it would block
    else:
        p = tmp_path / "zero.txt"
        os.symlink("/dev/zero", p)  # reading it would never end
    assert main([cmd, str(p)]) == 2
    err = capsys.readouterr().err.strip()
    found = "a FIFO" if kind == "fifo" else "a character device"
    assert "\n" not in err and f"expected a regular file or a folder, found {found}" in err


# --- a derandomised hostile-metadata sweep: every variant is read or refused (exit 0 or 2) --------------------

_HOSTILE = ["Infinity", "-Infinity", "NaN", "-1", "1e400", '"x"', "null", "[]", "{}", "true", "1" + "0" * 30]
_KEYS = ["k", "rows", "crc32", "cache_crc32", "columns", "bias", "lat_deg", "lon_deg", "alt_m", "start_utc",
         "version", "warnings", "extra"]


@pytest.mark.parametrize("key", _KEYS)
def test_hostile_metadata_values_exit_0_or_2(tmp_path, capsys, key):
    import shutil

    from pdr.cli import main

    base = _native_with(tmp_path)
    for i, value in enumerate(_HOSTILE):
        p = tmp_path / f"h{i}.pdr.zip"
        shutil.copy(base, p)
        _rewrite(p, _set(key, value))
        for cmd in (["info", "--json", str(p)], ["info", str(p)]):
            rc = main(cmd)
            err = capsys.readouterr().err
            assert rc in (0, 2) and "internal error" not in err and "Traceback" not in err, (key, value, err)
