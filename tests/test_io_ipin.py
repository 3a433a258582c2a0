"""IPIN logfile reader: both published variants, clock mapping, truth, errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pdr.errors import TraceError
from pdr.io import detect_format, read_trace
from pdr.io.ipin import read_ipin
from pdr.trace import ACC, AHRS, GYRO, MAG, PRESSURE, ROTATION_VECTOR

FIX = Path(__file__).parent / "fixtures" / "io"


@pytest.mark.parametrize("name", ["ipin_counter.txt", "ipin_nocounter.txt"])
def test_fixtures(name):
    p = FIX / name
    assert detect_format(p) == "ipin"
    tr = read_trace(p)
    assert tr.warnings == ()
    assert {ACC, GYRO, MAG, PRESSURE, AHRS, ROTATION_VECTOR} <= set(tr.sensors)
    assert len(tr[ACC]) == 200 and len(tr[MAG]) == 100
    assert tr.rate_hz(ACC) == pytest.approx(50.0, rel=0.02)
    assert np.median(np.linalg.norm(tr[ACC].values, axis=1)) == pytest.approx(9.8, abs=0.3)
    assert tr[PRESSURE].values[0, 0] == pytest.approx(1013.2, abs=0.2)
    # truth: POSI lat/lon/floor on the App clock, with or without the Counter field
    assert np.allclose(tr.truth.t_s, [0.2, 2.0, 3.9])
    assert np.allclose(tr.truth.lat_deg, [40.51302, 40.51303, 40.51304])
    assert np.allclose(tr.truth.lon_deg, [-3.34857, -3.34855, -3.34853])
    assert list(tr.truth.floor) == [1.0, 1.0, 1.0]
    assert tr.metadata.extra["building"] == "2"
    assert tr.metadata.device == "samsung SM-G930F"
    assert tr.metadata.lat_deg == pytest.approx(40.51302)
    assert tr.metadata.start_utc.isoformat().startswith("2019-09-24T09:20")


def test_sensor_clock_mapped_onto_app_clock():
    tr = read_ipin(FIX / "ipin_counter.txt")
    t = tr[ACC].t_s
    # the fixture's App clock = SensorTimestamp - 81234.567 + 0.105 + U(0, 4 ms) delivery delay
    assert t[0] == pytest.approx(0.107, abs=0.003)
    # integration on SensorTimestamp: the intervals are the sensor's (20 ms ± 0.3 ms), not the App clock's jitter
    assert np.std(np.diff(t)) < 0.0006
    assert tr.metadata.extra["clock_offset_ACCE_s"] == pytest.approx(-81234.567 + 0.107, abs=0.003)


def test_magn_double_semicolon_and_trailing(tmp_path):
    text = (FIX / "ipin_counter.txt").read_text()
    lines = text.split("\n")
    i = next(k for k, ln in enumerate(lines) if ln.startswith("MAGN;"))
    f = lines[i].split(";")
    lines[i] = ";".join(f[:4]) + ";;" + ";".join(f[4:])  # MAGN;..;Mag_X;;Mag_Y;Mag_Z;acc
    p = tmp_path / "v.txt"
    p.write_text("\n".join(lines))
    tr = read_ipin(p)
    assert np.allclose(tr[MAG].values, read_ipin(FIX / "ipin_counter.txt")[MAG].values)


def test_bad_lines(tmp_path):
    text = (FIX / "ipin_counter.txt").read_text().split("\n")
    i = next(k for k, ln in enumerate(text) if ln.startswith("GYRO;") and k > 40)
    bad = list(text)
    bad[i] = bad[i].replace(";3", ";3;7;8")
    p = tmp_path / "b.txt"
    p.write_text("\n".join(bad))
    with pytest.raises(TraceError, match=rf"b.txt:{i + 1}: expected GYRO;.*found 8"):
        read_ipin(p)
    bad = list(text)
    bad[i] = bad[i].replace(";0.0", ";zz", 1) if ";0.0" in bad[i] else bad[i][:20] + "zz" + bad[i][22:]
    p.write_text("\n".join(bad))
    with pytest.raises(TraceError, match=rf"b.txt:{i + 1}: expected a number"):
        read_ipin(p)


def test_truncated_last_line_and_unknown(tmp_path):
    text = (FIX / "ipin_nocounter.txt").read_text()
    p = tmp_path / "t.txt"
    p.write_text(text.replace("WIFI;", "XXXX;", 1) + "\nACCE;4.1;81238.6;0.1")
    tr = read_ipin(p)
    w = " | ".join(tr.warnings)
    assert "dropped the truncated last line" in w
    assert "ignored 1 line of unknown types" in w


def test_empty(tmp_path):
    p = tmp_path / "e.txt"
    p.write_text("% only a header\n")
    with pytest.raises(TraceError, match="e.txt: expected IPIN lines 'ACCE;AppTimestamp"):
        read_ipin(p)
