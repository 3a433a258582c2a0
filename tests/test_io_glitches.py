"""Faults in part of a recording are masked with a warning, not a refusal (issue 9, items 3 and 4).

- A magnetometer start-up glitch (an IPIN logfile reading ≈ 1750 µT, accuracy 0, for its first 4 s) is
  masked; the unit checks judge on the plausible samples and blame the right sensor.
- One corrupt timestamp (t = 1e20, t = 0, 1e6 s after the rest) in a Microsoft or IPIN file is dropped
  with a warning naming the stream, the line and the value; a real restart is still refused.
"""

from __future__ import annotations

import re
import time
from pathlib import Path

import numpy as np
import pytest
from _io_helpers import ms_lines, ms_text
from scipy.spatial.transform import Rotation

from pdr.errors import TraceError
from pdr.io import read_trace
from pdr.io._clock import clock_outliers
from pdr.io._validate import (
    Report,
    _gyro_field_scale,
    check_units,
    gyro_field_scale,
    magnetometer_glitches,
    make_stream,
)
from pdr.trace import ACC, GYRO, MAG, MAG_UNCAL, SensorStream

FIX = Path(__file__).parent / "fixtures" / "io"
GLITCH_S = 4.0
GLITCH_UT = np.array([25.0, -18.0, 1750.0])  # |m| ≈ 1750 µT, mostly on the sensor's z axis


def ipin_walk(path: Path, duration_s: float = 24.0, glitch_s: float = 0.0, glitch_everywhere: bool = False,
              seed: int = 9) -> Path:
    """An IPIN logfile: 50 Hz ACCE/GYRO/MAGN of a phone turning (about 0.4 rad/s about z, wobbling about x, y;
    half as fast in the first 4 s) in a fixed Earth field (22 µT north, 40 µT down); the magnetometer reads
    GLITCH_UT (± 2 µT) with accuracy 0 for its first ``glitch_s``, or everywhere."""
    rng = np.random.default_rng(seed)
    n = int(duration_s * 50)
    t = np.arange(n) * 0.02
    w = np.column_stack([0.3 * np.sin(1.3 * t), 0.25 * np.cos(0.9 * t), 0.4 + 0.2 * np.sin(0.21 * t)])
    w *= np.where(t < 4.0, 0.5, 1.0)[:, None]  # turning slower while the sensors start
    rots = [Rotation.identity()]
    for i in range(1, n):
        rots.append(rots[-1] * Rotation.from_rotvec(0.5 * (w[i] + w[i - 1]) * 0.02))
    r = Rotation.concatenate(rots)
    mag = r.inv().apply([0.0, 22.0, -40.0]) + rng.normal(0, 0.3, (n, 3))
    acc = r.inv().apply([0.0, 0.0, 9.81]) + rng.normal(0, 0.05, (n, 3))
    gyr = w + rng.normal(0, 0.002, (n, 3))
    macc = np.full(n, 3)
    bad = np.ones(n, bool) if glitch_everywhere else t < glitch_s
    mag[bad] = GLITCH_UT + rng.normal(0, 2.0, (int(bad.sum()), 3))
    macc[bad] = 0
    boot = 5123.456
    out = ["% LogFile created by the 'GetSensorData' App for Android.", "% Manufacturer: \tsamsung",
           "% Model: \tSM-G930F"]
    for i in range(n):
        app, st = t[i] + 0.105, boot + t[i]
        out.append(f"ACCE;{app:.3f};{st:.3f};{acc[i, 0]:.5f};{acc[i, 1]:.5f};{acc[i, 2]:.5f};3")
        out.append(f"GYRO;{app + 1e-4:.3f};{st:.3f};{gyr[i, 0]:.5f};{gyr[i, 1]:.5f};{gyr[i, 2]:.5f};3")
        out.append(f"MAGN;{app + 2e-4:.3f};{st:.3f};{mag[i, 0]:.5f};{mag[i, 1]:.5f};{mag[i, 2]:.5f};{macc[i]}")
    for k, tt in enumerate(np.arange(1.0, duration_s, 5.0)):
        out.append(f"POSI;{tt:.3f};{k + 1};{40.513 + 1e-5 * k:.6f};{-3.34857:.6f};1;2")
    path.write_text("\n".join(out) + "\n", encoding="utf-8")
    return path


# ---------------------------------------------------------------- item 3: a magnetometer start-up glitch


def _magn_values(path: Path) -> np.ndarray:
    """The MAGN lines' x, y, z as written, glitch included."""
    rows = [ln.split(";")[3:6] for ln in path.read_text().splitlines() if ln.startswith("MAGN;")]
    return np.array(rows, dtype=float)


def test_the_fixture_reproduces_the_report(tmp_path):
    """Judged on all of its samples, the glitch makes the gyroscope look like deg/s (what `pdr info` said)."""
    p = ipin_walk(tmp_path / "g.txt", glitch_s=GLITCH_S)
    tr = read_trace(p)
    unmasked = SensorStream(MAG, read_trace(ipin_walk(tmp_path / "c.txt"))[MAG].t_s, _magn_values(p))
    k, turned, _ = _gyro_field_scale(tr[GYRO], unmasked)  # no masking: the old verdict
    assert turned > np.pi and 0.005 < k < 0.05
    k, _, _ = gyro_field_scale(tr[GYRO], unmasked)  # the public test judges on the plausible samples
    assert k == pytest.approx(1.0, abs=0.05)
    assert np.flatnonzero(magnetometer_glitches(unmasked)).tolist() == list(range(200))


def test_ipin_startup_glitch_is_masked_with_one_warning(tmp_path):
    tr = read_trace(ipin_walk(tmp_path / "g.txt", glitch_s=GLITCH_S))
    ref = read_trace(ipin_walk(tmp_path / "c.txt"))
    msgs = [w for w in tr.warnings if "glitch" in w]
    assert len(msgs) == 1
    assert re.fullmatch(
        r"magnetometer: masked a sensor glitch: 200 samples from 0\.00 to 3\.98 s after the trace start "
        r"\(\|m\| 17\d\d to 17\d\d µT, accuracy 0; the rest of the stream reads a median 45\.\d µT; "
        r"plausible: at most 1000 µT, and at the start within 5x of that median\)",
        msgs[0],
    ), msgs[0]
    # the gyroscope is judged rad/s (no refusal, no sign warning), the other warnings are the clean file's
    assert [w for w in tr.warnings if "glitch" not in w] == list(ref.warnings)
    k, turned, _ = gyro_field_scale(tr[GYRO], tr[MAG])
    assert turned > np.pi and k == pytest.approx(1.0, abs=0.05)
    # the remaining samples are untouched, and so is every other stream
    m, r = tr[MAG], ref[MAG]
    assert len(m) == len(r) - 200 and m.t_s[0] - tr.t_start_s == pytest.approx(4.0, abs=0.01)
    assert m.t_s.tobytes() == r.t_s[200:].tobytes() and m.values.tobytes() == r.values[200:].tobytes()
    assert m.accuracy.tobytes() == r.accuracy[200:].tobytes()
    for name in set(ref.sensors) - {MAG}:
        assert tr[name].t_s.tobytes() == ref[name].t_s.tobytes()
        assert tr[name].values.tobytes() == ref[name].values.tobytes()
    assert tr.metadata.extra == ref.metadata.extra


def test_pdr_info_reads_the_glitched_file(tmp_path, capsys):
    from pdr.cli import main

    assert main(["info", str(ipin_walk(tmp_path / "g.txt", glitch_s=GLITCH_S))]) == 0
    out = capsys.readouterr()
    assert "magnetometer: masked a sensor glitch: 200 samples from 0.00 to 3.98 s" in out.out + out.err


def test_a_magnetometer_glitched_everywhere_is_refused_naming_it(tmp_path):
    p = ipin_walk(tmp_path / "g.txt", duration_s=8.0, glitch_everywhere=True)
    with pytest.raises(TraceError, match=r"g.txt: magnetometer: expected a field of 20-70 µT \(at most 1000 µT "
                                         r"with a phone's hard iron\), found 100 % of the samples implausible "
                                         r"\(median \|m\| 17\d\d µT; beyond 1000 µT, or a start-up stretch 5x off "
                                         r"the rest\): a magnetometer fault, too little left to mask it"):
        read_trace(p)
    # a unit error is still named as one (all samples beyond the range, but by 1000x)
    s = SensorStream(MAG, np.arange(100) * 0.02, np.tile([30000.0, 0, -40000.0], (100, 1)))
    with pytest.raises(TraceError, match="magnetometer: .*looks like nT"):
        check_units({MAG: s}, Report("f"))


def _mag(norms, bias=None, name=MAG):
    n = len(norms)
    v = np.column_stack([np.asarray(norms, float), np.zeros(n), np.zeros(n)])
    return SensorStream(name, np.arange(n) * 0.02, v, bias=None if bias is None else np.tile(bias, (n, 1)))


def test_which_samples_are_a_glitch():
    rng = np.random.default_rng(1)
    level = 48.0 + rng.normal(0, 3, 500)
    # a start-up stretch within the physical range but 8x off the rest; a spike beyond it mid-walk
    v = level.copy()
    v[:30] = 400.0
    v[300:303] = 2500.0
    g = magnetometer_glitches(_mag(v))
    assert np.flatnonzero(g).tolist() == [*range(30), 300, 301, 302]
    # a strong but plausible disturbance mid-walk (4x) is a field, not a glitch; nor is a start 3x off
    v = level.copy()
    v[:50] = 150.0
    v[200:260] = 200.0
    assert not magnetometer_glitches(_mag(v)).any()
    # a raw magnetometer with a big hard iron: judged on |m - bias|
    assert not magnetometer_glitches(_mag(1150.0 + level, bias=[1150.0, 0, 0], name=MAG_UNCAL)).any()
    # start-up zeros
    v = level.copy()
    v[:5] = 0.0
    assert np.flatnonzero(magnetometer_glitches(_mag(v))).tolist() == [0, 1, 2, 3, 4]


def test_a_glitch_in_the_middle_and_at_the_start_in_one_warning(tmp_path):
    text = ms_text(400)
    lines = text.split("\n")
    out = []
    k = 0
    for ln in lines:
        f = ln.split("\t")
        if len(f) > 2 and f[1] == "TYPE_MAGNETIC_FIELD":
            if k < 10 or 200 <= k < 205:
                f[2:5] = ["2000.0", "0.0", "0.0"]
                f[-1] = "0"
            k += 1
        out.append("\t".join(f))
    p = tmp_path / "w.txt"
    p.write_text("\n".join(out))
    tr = read_trace(p)
    msg = next(w for w in tr.warnings if "glitch" in w)
    assert msg.startswith("magnetometer: masked a sensor glitch: 15 samples in 2 stretches, from 0.00 to 0.18 s (10), "
                          "from 4.00 to 4.08 s (5) after the trace start (|m| 2000 to 2000 µT, accuracy 0;"), msg
    assert len(tr[MAG]) == 385 and len(tr["magnetometer_uncalibrated"]) == 400


# ---------------------------------------------------------------- item 4: one corrupt timestamp


def _walk(shared_data: Path) -> Path:
    return sorted((shared_data / "ms-site1-f1" / "site1" / "F1" / "path_data_files").glob("*.txt"))[0]


def _corrupt(src: bytes, kind: bytes, k: int, value: bytes) -> tuple[bytes, int]:
    """The file with the k-th line of ``kind`` given the time ``value``; also that line's 1-based number."""
    ls = src.split(b"\n")
    seen = 0
    for i, ln in enumerate(ls):
        f = ln.split(b"\t")
        if len(f) > 2 and f[1] == kind:
            if seen == k:
                ls[i] = b"\t".join([value, *f[1:]])
                return b"\n".join(ls), i + 1
            seen += 1
    raise AssertionError("no such line")


def _same_but(tr, ref, name, drop):
    for s in ref.sensors:
        a, b = tr[s], ref[s]
        if s == name:
            keep = np.ones(len(b), bool)
            keep[drop] = False
            b = SensorStream(s, b.t_s[keep], b.values[keep])
        assert a.t_s.tobytes() == b.t_s.tobytes() and a.values.tobytes() == b.values.tobytes(), s


@pytest.mark.parametrize(
    "kind,k,value,shown",
    [
        (b"TYPE_GYROSCOPE", 700, b"100000000000000000000000", "1e+20"),  # t = 1e20 s
        (b"TYPE_ACCELEROMETER", 0, b"0", "0.000"),  # the first sample at t = 0
        (b"TYPE_MAGNETIC_FIELD", -1, None, None),  # the last one 1e6 s after the rest
    ],
)
def test_one_corrupt_line_in_a_real_microsoft_walk(shared_data, tmp_path, kind, k, value, shown):
    src = _walk(shared_data).read_bytes()
    ref = read_trace(_walk(shared_data))
    name = {b"TYPE_GYROSCOPE": GYRO, b"TYPE_ACCELEROMETER": ACC, b"TYPE_MAGNETIC_FIELD": MAG}[kind]
    n = len(ref[name])
    k = k % n
    if value is None:
        last_ms = int(round(ref[name].t_s[-1] * 1000))
        value = str(last_ms + 10**9).encode()
        shown = f"{(last_ms + 10**9) / 1000:.3f}"
    data, line = _corrupt(src, kind, k, value)
    p = tmp_path / "walk.txt"
    p.write_bytes(data)
    tr = read_trace(p)
    msg = [w for w in tr.warnings if "corrupt timestamp" in w]
    assert msg == [
        f"{name}: dropped 1 sample with a corrupt timestamp (line {line}: t={shown} s), far from its neighbours "
        f"and outside the rest of the stream ({ref[name].t_s[1 if k == 0 else 0]:.3f} to "
        f"{ref[name].t_s[-2 if k == n - 1 else -1]:.3f} s)"
    ]
    assert [w for w in tr.warnings if "corrupt timestamp" not in w] == list(ref.warnings)
    _same_but(tr, ref, name, k)
    assert tr.duration_s == pytest.approx(ref.duration_s, abs=0.05)


def test_pdr_track_on_the_corrupted_walk_is_quick(shared_data, tmp_path, capsys):
    """The stray time is gone before the pipeline sizes its uniform grid (pdr.motion.filters.uniform_resample)."""
    import json

    from pdr.cli import main

    data, _ = _corrupt(_walk(shared_data).read_bytes(), b"TYPE_ACCELEROMETER", 900, b"100000000000000000000000")
    p = tmp_path / "walk.txt"
    p.write_bytes(data)
    t0 = time.perf_counter()
    assert main(["track", str(p), "--output-format", "json"]) == 0
    assert time.perf_counter() - t0 < 30.0
    out = capsys.readouterr()
    steps = json.loads(out.out)["steps"]
    ref = read_trace(_walk(shared_data))
    assert ref.t_start_s - 1 < steps[0]["t_s"] and steps[-1]["t_s"] < ref.t_end_s + 1
    assert "accelerometer: dropped 1 sample with a corrupt timestamp (line" in out.err


def test_one_corrupt_line_in_a_small_microsoft_file(tmp_path):
    lines = ms_lines(200)
    i = next(j for j, ln in enumerate(lines) if ln.split("\t")[1] == "TYPE_GYROSCOPE" and j > 500)
    f = lines[i].split("\t")
    lines[i] = "\t".join(["1" + "0" * 23, *f[1:]])
    ref_p, p = tmp_path / "ref.txt", tmp_path / "w.txt"
    ref_p.write_text(ms_text(200))
    from _io_helpers import MS_HEADER

    p.write_text(MS_HEADER + "\n".join(lines) + "\n")
    tr, ref = read_trace(p), read_trace(ref_p)
    line = i + 4  # three header lines
    msg = [w for w in tr.warnings if "corrupt" in w]
    assert len(msg) == 1 and msg[0].startswith(f"gyroscope: dropped 1 sample with a corrupt timestamp (line {line}: "
                                               f"t=1e+20 s), far from its neighbours")
    assert len(tr[GYRO]) == len(ref[GYRO]) - 1
    # the checked path (taken for CRLF line ends) names the same line
    p.write_bytes(p.read_bytes().replace(b"\n", b"\r\n"))
    assert [w for w in read_trace(p).warnings if "corrupt" in w] == msg


def test_one_corrupt_line_in_an_ipin_file(tmp_path):
    ls = (FIX / "ipin_counter.txt").read_text().split("\n")
    i = [j for j, ln in enumerate(ls) if ln.startswith("GYRO;")][60]
    f = ls[i].split(";")
    f[2] = "1e20"  # the SensorTimestamp, which the stream is integrated on
    ls[i] = ";".join(f)
    p = tmp_path / "i.txt"
    p.write_text("\n".join(ls))
    tr = read_trace(p)
    ref = read_trace(FIX / "ipin_counter.txt")
    msg = [w for w in tr.warnings if "corrupt" in w]
    assert len(msg) == 1 and msg[0].startswith(f"gyroscope: dropped 1 sample with a corrupt timestamp (line {i + 1}: "
                                               "t=1e+20 s)"), msg
    _same_but(tr, ref, GYRO, 60)


def test_a_real_restart_is_still_refused(tmp_path):
    """Two recordings run together: the clock goes back 10 s and stays back."""
    a = ms_lines(300)  # 6 s
    b = ms_lines(300, t0_ms=1574562518356 - 4000, seed=1)  # 10 s before the end of the first
    from _io_helpers import MS_HEADER

    p = tmp_path / "two.txt"
    p.write_text(MS_HEADER + "\n".join(a + b) + "\n")
    with pytest.raises(TraceError, match=r"two.txt: accelerometer: expected timestamps that increase .*found the "
                                         r"clock going back up to 9\.980 s \(\d+ samples.*a restarted or overlapping"):
        read_trace(p)


def test_many_corrupt_timestamps_are_refused():
    t = np.arange(0, 40, 0.02)
    t[::40] = 1e20  # 50 of 2000
    with pytest.raises(TraceError, match=r"w.txt: gyroscope: expected timestamps that increase, found 50 samples far "
                                         r"from their neighbours .*\(the first at sample 1: t=1e\+20 s\): too many"):
        make_stream(GYRO, t, np.zeros((t.size, 3)), Report("w.txt"))


def test_isolated_and_stray_timestamps():
    t = np.arange(0.0, 100.0, 0.02)
    tol = 1.0
    cases = {
        "interior 1e20": (np.r_[t[:100], 1e20, t[100:]], [100]),
        "two adjacent zeros": (np.r_[1000 + t[:100], 0.0, 0.0, 1000 + t[100:]], [100, 101]),
        "first at 0 on a unix clock": (np.r_[0.0, 1.5e9 + t], [0]),
        "last 1e6 s after": (np.r_[t, t[-1] + 1e6], [t.size]),
        "last 30 s after (a gap, kept)": (np.r_[t, t[-1] + 30.0], []),
        "first 30 s before (a gap, kept)": (np.r_[-30.0, t], []),
        "interior 30 s after the end": (np.r_[t[:100], t[-1] + 30.0, t[100:]], [100]),
        "stray inside the span (sorted)": (np.r_[t[:100], 50.0, t[100:]], []),
        "a restart (long)": (np.r_[t, t[: t.size // 2]], []),
    }
    for what, (tt, want) in cases.items():
        corrupt, _ = clock_outliers(tt, tol)
        assert np.flatnonzero(corrupt).tolist() == want, what
    # a stray forward line inside the span is sorted, not taken for a restart
    tt = np.r_[t[:100], 80.01, t[100:]]
    rep = Report("w.txt")
    s = make_stream(GYRO, tt, np.zeros((tt.size, 3)), rep)
    assert len(s) == tt.size and rep.warnings == ["gyroscope: 1 sample out of time order, sorted"]
