"""Sensor Logger reader: Android folder, iOS zips, sign and unit conversions, errors."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from pdr.errors import TraceError
from pdr.io import detect_format, read_trace
from pdr.io.sensorlogger import read_sensorlogger
from pdr.trace import ACC, ACC_UNCAL, GRAVITY, GYRO, LINEAR_ACC, MAG, MAG_UNCAL, ORIENTATION, ROTATION_VECTOR

FIX = Path(__file__).parent / "fixtures" / "io"


@pytest.mark.parametrize(
    "name,source",
    [("sl_android", "TotalAcceleration.csv"), ("sl_ios.zip", "Accelerometer.csv + Gravity.csv"),
     ("sl_ios_nogravity.zip", "AccelerometerUncalibrated.csv (g -> m/s²)")],
)
def test_fixtures_android_convention(name, source):
    p = FIX / name
    assert detect_format(p) == "sensorlogger"
    tr = read_trace(p)
    assert tr.metadata.extra["acc_source"] == source
    assert any(source in w for w in tr.warnings)
    acc = tr[ACC].values
    # the fixture phone lies flat, screen up: Android specific force +9.81 on z
    assert np.mean(acc[:, 2]) == pytest.approx(9.81, abs=0.1)
    assert np.median(np.linalg.norm(acc, axis=1)) == pytest.approx(9.85, abs=0.1)
    if tr.has(GRAVITY):
        assert np.mean(tr[GRAVITY].values[:, 2]) == pytest.approx(9.81, abs=0.05)
    # linear acceleration has no gravity, in the Android sign: total = linear + gravity
    assert abs(np.mean(tr[LINEAR_ACC].values[:, 2])) < 0.3
    assert {GYRO, MAG, MAG_UNCAL, ORIENTATION, ROTATION_VECTOR} <= set(tr.sensors)
    assert np.median(np.linalg.norm(tr[MAG].values, axis=1)) == pytest.approx(50.0, abs=1.0)
    assert tr[ROTATION_VECTOR].values.shape[1] == 4
    # clock: unix seconds from the ns 'time' column
    assert tr[ACC].t_s[0] == pytest.approx(1714557600.0, abs=0.01)
    assert tr.metadata.start_utc.isoformat().startswith("2024-05-01T")
    # Location.csv -> place, not truth
    assert tr.metadata.lat_deg == pytest.approx(51.7548) and tr.metadata.alt_m == pytest.approx(71.5)
    assert tr.truth is None


def test_ios_uncalibrated_g_converted():
    tr = read_sensorlogger(FIX / "sl_ios.zip")
    u = tr[ACC_UNCAL].values
    assert np.mean(u[:, 2]) == pytest.approx(9.81, abs=0.1)  # g and iOS sign fixed
    assert tr.metadata.extra["platform"] == "ios" and tr.metadata.device == "iPhone 13"
    # the two acceleration sources agree
    a = tr[ACC].values
    assert np.allclose(np.mean(a, axis=0), np.mean(u, axis=0), atol=0.05)


def test_no_metadata_guess_and_orientation_degrees(tmp_path):
    d = tmp_path / "rec"
    shutil.copytree(FIX / "sl_android", d)
    (d / "Metadata.csv").unlink()
    tr = read_sensorlogger(d)
    assert any("assumed android" in w for w in tr.warnings)
    yaw = tr[ORIENTATION].values[:, 0]
    assert yaw[0] == pytest.approx(30.0, abs=0.5)  # radians in the file -> degrees


def test_acc_in_g_refused(tmp_path):
    d = tmp_path / "rec"
    shutil.copytree(FIX / "sl_android", d)
    lines = (d / "TotalAcceleration.csv").read_text().splitlines()
    out = [lines[0]]
    for ln in lines[1:]:
        c = ln.split(",")
        out.append(",".join(c[:2] + [repr(float(x) / 9.80665) for x in c[2:]]))
    (d / "TotalAcceleration.csv").write_text("\n".join(out) + "\n")
    with pytest.raises(TraceError, match=r"rec: accelerometer from TotalAcceleration.csv: .*looks like g"):
        read_sensorlogger(d)


def test_bad_csv(tmp_path):
    d = tmp_path / "rec"
    shutil.copytree(FIX / "sl_android", d)
    lines = (d / "Gyroscope.csv").read_text().splitlines()
    lines[5] = lines[5] + ",1"
    (d / "Gyroscope.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(TraceError, match=r"Gyroscope.csv:6: expected 5 comma-separated fields \(time,seconds_elapsed,z,y,x\), found 6"):
        read_sensorlogger(d)
    (d / "Gyroscope.csv").write_text("a,b,c\n1,2,3\n")
    with pytest.raises(TraceError, match=r"Gyroscope.csv:1: expected a header with a 'time' column"):
        read_sensorlogger(d)


def test_nothing_to_read(tmp_path):
    d = tmp_path / "empty"
    d.mkdir()
    (d / "Metadata.csv").write_text("platform\nandroid\n")
    with pytest.raises(TraceError, match="expected a Sensor Logger export"):
        read_trace(d)
    with pytest.raises(TraceError, match="expected Sensor Logger CSVs"):
        read_sensorlogger(d)
