"""The own format *.pdr.zip: lossless round trip, determinism, cache safety, errors."""

from __future__ import annotations

import dataclasses
import datetime as dt
import json
import zipfile

import numpy as np
import pytest

from pdr.errors import TraceError
from pdr.io import detect_format, read_trace, write_trace
from pdr.io.native import read_native
from pdr.trace import (
    ACC,
    GYRO,
    MAG_UNCAL,
    ORIENTATION,
    PRESSURE,
    GroundTruth,
    SensorStream,
    Trace,
    TraceMetadata,
)


def _trace(n=500, seed=0):
    rng = np.random.default_rng(seed)
    t = 1.7e9 + np.cumsum(rng.uniform(0.009, 0.011, n))
    sensors = {
        ACC: SensorStream(ACC, t, rng.normal([0, 0, 9.81], 1.0, (n, 3)), accuracy=np.full(n, 3.0)),
        GYRO: SensorStream(GYRO, t + 1e-3, rng.normal(0, 0.3, (n, 3)) * 10.0 ** rng.integers(-12, 0, (n, 3))),
        MAG_UNCAL: SensorStream(MAG_UNCAL, t, rng.normal([60, -50, -300], 2, (n, 3)),
                                bias=np.tile([40.0, -50.0, -260.0], (n, 1)) + rng.normal(0, 1e-9, (n, 3))),
        PRESSURE: SensorStream(PRESSURE, t[::10], rng.normal(1013.25, 0.1, (n // 10, 1))),
        ORIENTATION: SensorStream(ORIENTATION, t[::5], rng.uniform(-180, 180, (n // 5, 7))),
    }
    tt = t[::50]
    truth = GroundTruth(
        t_s=tt, x_m=rng.normal(0, 10, tt.size), y_m=rng.normal(0, 10, tt.size),
        lat_deg=rng.uniform(-90, 90, tt.size), lon_deg=rng.uniform(-180, 180, tt.size), floor=np.full(tt.size, 2.0),
        series={"heading_true_deg": rng.uniform(0, 360, tt.size), "qw": np.full(tt.size, -0.0)},
        events={"step_t_s": t[::25], "stride_m": rng.uniform(0.5, 0.8, n // 25)},
    )
    md = TraceMetadata(
        source_format="simulated", path="sim/x", device="model phone", site="s1", floor_name="F2",
        start_utc=dt.datetime(2026, 1, 2, 3, 4, 5, 678901, tzinfo=dt.timezone.utc),
        lat_deg=37.5665, lon_deg=126.978, alt_m=38.0, extra={"seed": 7, "note": "ü", "ratio": 0.1 + 0.2, "flag": True},
    )
    return Trace(sensors, md, truth, ("a warning",))


def _same(a: Trace, b: Trace) -> None:
    assert set(a.sensors) == set(b.sensors)
    for k in a.sensors:
        sa, sb = a[k], b[k]
        assert sa.t_s.tobytes() == sb.t_s.tobytes()
        assert sa.values.tobytes() == sb.values.tobytes()
        for f in ("bias", "accuracy"):
            va, vb = getattr(sa, f), getattr(sb, f)
            assert (va is None) == (vb is None)
            if va is not None:
                assert va.tobytes() == vb.tobytes()
    ta, tb = a.truth, b.truth
    for f in ("t_s", "x_m", "y_m", "lat_deg", "lon_deg", "floor"):
        va, vb = getattr(ta, f), getattr(tb, f)
        assert (va is None) == (vb is None)
        if va is not None:
            assert va.tobytes() == vb.tobytes()
    assert {k: v.tobytes() for k, v in ta.series.items()} == {k: v.tobytes() for k, v in tb.series.items()}
    assert {k: v.tobytes() for k, v in ta.events.items()} == {k: v.tobytes() for k, v in tb.events.items()}
    # everything but the path, which is the file each was read from
    assert dataclasses.replace(a.metadata, path="") == dataclasses.replace(b.metadata, path="")
    assert a.warnings == b.warnings


@pytest.mark.parametrize("cache", [True, False])
def test_round_trip_bit_exact(tmp_path, cache):
    tr = _trace()
    p = write_trace(tr, tmp_path / "x", cache=cache)
    assert p.name == "x.pdr.zip"
    assert detect_format(p) == "pdr"
    _same(tr, read_trace(p))


def test_deterministic_bytes(tmp_path):
    a = write_trace(_trace(), tmp_path / "a.pdr.zip").read_bytes()
    b = write_trace(_trace(), tmp_path / "b.pdr.zip").read_bytes()
    assert a == b
    with zipfile.ZipFile(tmp_path / "a.pdr.zip") as z:
        names = z.namelist()
        assert names[0] == "metadata.json"
        assert all(i.date_time == (1980, 1, 1, 0, 0, 0) for i in z.infolist())
        head = z.read("accelerometer.csv").split(b"\n")[0]
        assert head == b"t_s,x_mps2,y_mps2,z_mps2,accuracy"
        assert z.read("magnetometer_uncalibrated.csv").startswith(b"t_s,x_ut,y_ut,z_ut,bias_x_ut,bias_y_ut,bias_z_ut\n")
        assert z.read("pressure.csv").startswith(b"t_s,value_hpa\n")
        assert z.read("truth.csv").startswith(b"t_s,x_m,y_m,lat_deg,lon_deg,floor,heading_true_deg,qw\n")
        assert "events/step_t_s.csv" in names


def test_edited_csv_wins_over_cache(tmp_path):
    tr = _trace(50)
    p = write_trace(tr, tmp_path / "e.pdr.zip")
    q = tmp_path / "edited.pdr.zip"
    with zipfile.ZipFile(p) as zin, zipfile.ZipFile(q, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "accelerometer.csv":
                lines = data.decode().split("\n")
                cells = lines[1].split(",")
                cells[1] = "1.25"
                lines[1] = ",".join(cells)
                data = "\n".join(lines).encode()
            zout.writestr(info, data)
    r = read_native(q)
    assert r[ACC].values[0, 0] == 1.25
    assert any("changed since written" in w for w in r.warnings)


def test_errors(tmp_path):
    bad = tmp_path / "bad.pdr.zip"
    bad.write_bytes(b"PK\x03\x04 not really a zip")
    with pytest.raises(TraceError, match="bad.pdr.zip"):
        read_trace(bad, format="pdr")
    p = write_trace(_trace(50), tmp_path / "ok.pdr.zip", cache=False)
    q = tmp_path / "units.pdr.zip"
    with zipfile.ZipFile(p) as zin, zipfile.ZipFile(q, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "accelerometer.csv":
                data = data.replace(b"x_mps2", b"x_g", 1)
            zout.writestr(info, data)
    with pytest.raises(TraceError, match=r"accelerometer.csv: expected columns t_s,x_mps2.*found t_s,x_g"):
        read_native(q)
    r = tmp_path / "meta.pdr.zip"
    with zipfile.ZipFile(p) as zin, zipfile.ZipFile(r, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "metadata.json":
                m = json.loads(data)
                m["version"] = 99
                data = json.dumps(m).encode()
            zout.writestr(info, data)
    with pytest.raises(TraceError, match="expected version <= 1, found 99"):
        read_native(r)


def test_microsoft_export_round_trip(tmp_path):
    from _io_helpers import ms_text

    src = tmp_path / "m.txt"
    src.write_text(ms_text(30))
    tr = read_trace(src)
    back = read_trace(write_trace(tr, tmp_path / "m.pdr.zip"))
    _same(tr, back)
