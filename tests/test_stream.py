"""pdr stream: JSON lines in, HeadingProvider estimates out; malformed lines skipped by number; options.

Through ``main(["stream", ...])`` with stdin replaced, and as a real process (per-line flushing,
a closed stdout, Ctrl-C).
"""

from __future__ import annotations

import io
import json
import math
import signal
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

import pdr.heading.provider
from pdr.cli import main
from pdr.commands.stream import LIMITS, MAX_WARNINGS, stream
from pdr.heading.provider import HeadingProvider, ProviderConfig
from pdr.resources import maps_dir, traces_dir

ROOT = Path(__file__).resolve().parents[1]
KEYS = {"t_s", "heading_deg", "device_heading_deg", "accuracy_deg", "heading_reference", "disturbed"}


def _samples(tr, mag: str = "magnetometer", kind: str = "mag") -> list[tuple[float, str, list[float]]]:
    """The trace's streams as (t_s, type, xyz), merged in time order (acc, gyro, mag at equal times)."""
    rows = []
    for order, (name, k) in enumerate((("accelerometer", "acc"), ("gyroscope", "gyro"), (mag, kind))):
        s = tr[name]
        rows += [(t, order, k, v) for t, v in zip(s.t_s.tolist(), s.values[:, :3].tolist(), strict=True)]
    rows.sort(key=lambda r: (r[0], r[1]))
    return [(t, k, v) for t, _, k, v in rows]


def _lines(samples) -> list[str]:
    return [json.dumps({"t_s": t, "type": k, "x": v[0], "y": v[1], "z": v[2]}) for t, k, v in samples]


@pytest.fixture(scope="module")
def walk():
    from pdr.io import read_trace

    return read_trace(traces_dir() / "hall_hand.pdr.zip").slice_relative(0.0, 20.0)


@pytest.fixture(scope="module")
def samples(walk):
    return _samples(walk)


def _run(argv, text: str, capsys, monkeypatch):
    monkeypatch.setattr(sys, "stdin", io.StringIO(text))
    code = main(["stream", *map(str, argv)])
    out, err = capsys.readouterr()
    return code, out, err


def _provider_lines(samples, **kw) -> list[str]:
    p = HeadingProvider(**kw)
    ests = []
    for t, k, v in samples:
        ests += p.push(t, k, v)
    ests += p.flush()
    return [json.dumps(e.to_dict()) for e in ests]


def test_output_is_heading_provider_push_line_for_line(samples, capsys, monkeypatch):
    code, out, err = _run([], "\n".join(_lines(samples)) + "\n", capsys, monkeypatch)
    assert code == 0 and err == ""
    got = out.splitlines()
    want = _provider_lines(samples)
    assert len(got) == len(want) > 900
    # the same text as json.dumps(HeadingEstimate.to_dict()) (the fast formatter), hence equal to 1e-9
    assert got == want
    a, b = json.loads(got[-1]), json.loads(want[-1])
    assert all(abs(a[k] - b[k]) <= 1e-9 for k in ("t_s", "heading_deg", "device_heading_deg", "accuracy_deg"))
    d = json.loads(got[len(got) // 2])
    assert set(d) == KEYS
    assert all(type(d[k]) is float for k in ("t_s", "heading_deg", "device_heading_deg", "accuracy_deg"))
    assert type(d["disturbed"]) is bool and d["heading_reference"] == "magnetic"
    assert all(0.0 <= json.loads(x)["heading_deg"] < 360.0 for x in got)


def test_reference_true_with_a_place_and_grid_with_a_map(samples, walk, capsys, monkeypatch):
    text = "\n".join(_lines(samples[:3000]))
    lat, lon = walk.metadata.lat_deg, walk.metadata.lon_deg
    code, out, err = _run(["--lat", lat, "--lon", lon, "--date", "2026-03-02"], text, capsys, monkeypatch)
    assert code == 0 and err == ""
    cfg = ProviderConfig(when_utc=walk.metadata.start_utc.replace(hour=0))
    assert out.splitlines() == _provider_lines(samples[:3000], config=cfg, place=(lat, lon))
    assert json.loads(out.splitlines()[-1])["heading_reference"] == "true"
    code, out, err = _run(["--map", maps_dir() / "office.geojson"], text, capsys, monkeypatch)
    assert code == 0 and err == ""
    assert {json.loads(x)["heading_reference"] for x in out.splitlines()} == {"grid"}
    code, out, err = _run(["--map", maps_dir() / "museum.imdf", "--level", "1"], text, capsys, monkeypatch)
    assert code == 0 and json.loads(out.splitlines()[-1])["heading_reference"] == "grid"


def test_a_walkers_profile_gives_its_holding_offset_and_gyro_bias(samples, tmp_path, capsys, monkeypatch):
    """--profile: the provider with the profile's holding offset on every heading, its gyro bias as the prior, its scale."""
    from pdr.heading.fusion import FusionConfig
    from pdr.motion.stride import StrideProfile

    path = tmp_path / "me.json"
    StrideProfile(model="constant", params={"c_m": 0.7}, heading_offset_deg=3.0, gyro_bias_deg_s=0.15).save(path)
    text = "\n".join(_lines(samples)) + "\n"
    code, out, err = _run(["--profile", path], text, capsys, monkeypatch)
    assert code == 0 and err == ""
    cfg = ProviderConfig(heading_offset_deg=3.0, fusion=FusionConfig(smooth=False, gyro_bias_deg_s=0.15))
    assert out.splitlines() == _provider_lines(samples, config=cfg)
    plain = _provider_lines(samples)
    assert out.splitlines() != plain
    # the offset alone: the first heading is 3 deg clockwise of the plain one (the bias has not yet turned it)
    first, first_plain = json.loads(out.splitlines()[0]), json.loads(plain[0])
    assert (first["heading_deg"] - first_plain["heading_deg"]) % 360.0 == pytest.approx(3.0, abs=1e-6)
    # its gyro scale too: the factor on the gyroscope's turn
    StrideProfile(model="constant", params={"c_m": 0.7}, gyro_scale=1.02).save(path)
    code, scaled, _ = _run(["--profile", path], text, capsys, monkeypatch)
    assert code == 0
    assert scaled.splitlines() == _provider_lines(samples, config=ProviderConfig(
        fusion=FusionConfig(smooth=False, gyro_scale=1.02))) != plain
    # a profile with neither: the same lines as none
    StrideProfile(model="constant", params={"c_m": 0.7}).save(path)
    assert _run(["--profile", path], text, capsys, monkeypatch)[1].splitlines() == plain


def test_calibration_applies_to_mag_uncal_and_mag_is_then_ignored(walk, tmp_path, capsys, monkeypatch):
    from pdr.calibration import MagCalibration

    ex = walk.metadata.extra
    cal = MagCalibration(method="ellipsoid", hard_iron_ut=np.asarray(ex["hard_iron_ut"]),
                         soft_iron=np.asarray(ex["soft_iron"]), field_ut=50.0)
    path = cal.save(tmp_path / "cal.json")
    raw = _samples(walk, "magnetometer_uncalibrated", "mag_uncal")[:3000]
    both = sorted(raw + [s for s in _samples(walk) if s[1] == "mag"][:1000], key=lambda s: s[0])
    code, out, err = _run(["--calibration", path], "\n".join(_lines(both)), capsys, monkeypatch)
    assert code == 0
    assert out.splitlines() == _provider_lines(raw, calibration=cal)
    assert err.count("\n") == 1 and "'mag' samples (OS-calibrated) are ignored" in err


def test_degraded_inputs_are_said_once_on_stderr(walk, samples, tmp_path, capsys, monkeypatch):
    from pdr.calibration import MagCalibration
    from pdr.calibration.model import CalibrationQuality

    # raw magnetometer without a calibration: used uncorrected, said once; ignored once 'mag' comes
    raw = _samples(walk, "magnetometer_uncalibrated", "mag_uncal")[:1500]
    later = [s for s in samples if s[1] == "mag" and s[0] > raw[-1][0]][:5]
    text = "\n".join(_lines(raw + later + [(later[-1][0] + 0.01, "mag_uncal", [1.0, 2.0, 3.0])]))
    code, out, err = _run([], text, capsys, monkeypatch)
    assert code == 0 and out
    lines = err.strip().splitlines()
    assert len(lines) == 2
    assert lines[0].startswith("warning: pdr stream: line 3: 'mag_uncal' samples without --calibration: used")
    assert lines[1].startswith(f"warning: pdr stream: line {len(raw) + 6}: 'mag_uncal' samples are ignored")
    # a date without a place has no effect; a refused calibration is applied as given, with a warning
    code, out, err = _run(["--date", "2026-03-02"], "", capsys, monkeypatch)
    assert code == 0 and "--date 2026-03-02: no place" in err and err.count("\n") == 1
    code, out, err = _run(["--date", "2040-01-01", "--lat", "37", "--lon", "127"], "", capsys, monkeypatch)
    assert code == 0 and "--date 2040-01-01:" in err and "extrapolated" in err and err.count("\n") == 1
    cal = MagCalibration("sphere", [1.0, 2.0, 3.0], np.eye(3), field_ut=45.0,
                         quality=CalibrationQuality(5.0, 0.2, "sphere", 0.2, 0.3, 45.0, "total", accepted=False,
                                                    reasons=("too little rotation",)))
    path = cal.save(tmp_path / "refused.json")
    code, out, err = _run(["--calibration", path], "", capsys, monkeypatch)
    assert code == 0 and err.strip() == (f"warning: {path}: the calibration did not pass its quality checks "
                                         "(too little rotation); applied as given")
    # samples that never make an estimate (no magnetometer)
    code, out, err = _run([], "\n".join(_lines([s for s in samples if s[1] != "mag"])), capsys, monkeypatch)
    assert code == 0 and out == "" and "warning: pdr stream: no heading estimate from" in err


def test_malformed_lines_are_named_by_number_and_skipped(samples, capsys, monkeypatch):
    good = _lines(samples[:600])
    t = samples[300][0]
    bad = {
        5: ("not json", "line 5: expected a JSON object, found 'not json'"),
        9: ('{"t_s": 1.0, "type": "acc", "x": 1, "y": 2}', "line 9: expected the key 'z', found keys"),
        12: ('{"t_s": 1.0, "type": "baro", "x": 1, "y": 2, "z": 3}', "line 12: 'type': expected one of"),
        20: ('{"t_s": NaN, "type": "acc", "x": 1, "y": 2, "z": 3}', "line 20: 't_s': expected a finite number"),
        21: ('{"t_s": 1.0, "type": "gyro", "x": "1", "y": 2, "z": 3}', "line 21: 'x': expected a number, found the"),
        22: ('{"t_s": 1.0, "type": "gyro", "x": true, "y": 2, "z": 3}', "line 22: 'x': expected a number, found true"),
        30: (json.dumps({"t_s": t, "type": "acc", "x": 150.0, "y": 150.0, "z": 0.0}),
             f"line 30: 'acc': expected |(x, y, z)| <= {LIMITS['acc']:g} m/s², found 212.132"),
        31: (json.dumps({"t_s": t, "type": "gyro", "x": 51.0, "y": 0, "z": 0}), "line 31: 'gyro': expected"),
        32: (json.dumps({"t_s": t, "type": "mag", "x": 0, "y": 0, "z": -5001}), "line 32: 'mag': expected"),
        33: ('[1, 2, 3]', "line 33: expected a JSON object"),
        40: ("x" * 5000, "line 40: expected a line of at most 4096 characters, found a longer one"),
        41: ('{"t_s": 1e400, "type": "acc", "x": 1, "y": 2, "z": 3}', "line 41: 't_s': expected a finite number"),
        # a sample time going back more than the reorder window: the provider would drop it as late
        500: (json.dumps({"t_s": samples[100][0], "type": "acc", "x": 0.0, "y": 0.0, "z": 9.8}),
              "line 500: expected t_s >= "),
    }
    lines = list(good)
    for n in sorted(bad):
        lines.insert(n - 1, bad[n][0])
    lines.insert(14, "")  # blank lines: ignored, but counted
    lines.insert(15, "   ")
    shift = {n: n + (2 if n > 15 else 0) for n in bad}
    code, out, err = _run([], "\n".join(lines) + "\n", capsys, monkeypatch)
    assert code == 0
    msgs = err.strip().splitlines()
    assert len(msgs) == len(bad)
    for m, n in zip(msgs, sorted(bad), strict=True):
        want = bad[n][1].replace(f"line {n}:", f"line {shift[n]}:")
        assert m.startswith("pdr stream: " + want), (m, want)
    assert "a late sample is dropped" in msgs[-1]
    assert out.splitlines() == _provider_lines(samples[:600])


def test_output_line_is_json_dumps_of_to_dict_and_never_nan():
    from types import SimpleNamespace

    from pdr.commands.stream import _line

    d = {"t_s": 1.5, "heading_deg": 359.99999999999994, "device_heading_deg": 1e-300, "accuracy_deg": 180.0,
         "heading_reference": "grid", "disturbed": True}
    assert _line(SimpleNamespace(to_dict=lambda: d)) == json.dumps(d) + "\n"
    bad = dict(d, accuracy_deg=float("nan"), t_s=3)
    assert json.loads(_line(SimpleNamespace(to_dict=lambda: bad))) == dict(bad, accuracy_deg=None)
    more = dict(d, extra="x")
    assert _line(SimpleNamespace(to_dict=lambda: more)) == json.dumps(more) + "\n"


def test_warnings_are_capped_then_counted(capsys, monkeypatch):
    text = "\n".join(f"garbage {i}" for i in range(100))
    code, out, err = _run([], text, capsys, monkeypatch)
    msgs = err.strip().splitlines()
    assert code == 0 and out == ""
    assert len(msgs) == MAX_WARNINGS + 2
    assert msgs[MAX_WARNINGS].startswith(f"pdr stream: line {MAX_WARNINGS + 1}: more than {MAX_WARNINGS} lines")
    assert msgs[-1] == f"pdr stream: {100 - MAX_WARNINGS} more malformed lines not shown (100 of 100 lines skipped in all)"


def test_empty_input_exits_0_with_no_output(capsys, monkeypatch):
    assert _run([], "", capsys, monkeypatch) == (0, "", "")
    assert _run([], "\n\n  \n", capsys, monkeypatch) == (0, "", "")


@pytest.mark.parametrize(
    ("argv", "expect"),
    [
        (["--lat", "37.5"], "--lat: expected --lon with it"),
        (["--lon", "127"], "--lon: expected --lat with it"),
        (["--lat", "95", "--lon", "127"], "--lat: expected degrees in -90..90, found 95"),
        (["--lat", "nan", "--lon", "127"], "--lat: expected degrees in -90..90, found nan"),
        (["--lat", "37", "--lon", "400"], "--lon: expected degrees in -180..180, found 400"),
        (["--date", "2026-13-01"], "--date: expected a date YYYY-MM-DD, found '2026-13-01'"),
        (["--date", "yesterday"], "--date: expected a date YYYY-MM-DD"),
        (["--reorder-window-s", "9"], "--reorder-window-s: expected seconds in 0..5, found 9"),
        (["--reorder-window-s", "x"], "argument --reorder-window-s: invalid float value"),
        (["--calibration", "/nonexistent/cal.json"], "/nonexistent/cal.json"),
        (["--map", "/nonexistent/map.geojson"], "/nonexistent/map.geojson"),
        (["--level", "2"], "--level 2: expected --map with it"),
        (["--map", "maps/office.geojson", "--level", "9F"], "level"),
        (["--profile", "/nonexistent/me.json"], "/nonexistent/me.json"),
        (["--profile", "tests/conftest.py"], "tests/conftest.py: expected JSON"),
        (["--bogus"], "unrecognized arguments: --bogus"),
    ],
)
def test_bad_options_exit_2_with_one_line(argv, expect, capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    code, out, err = _run(argv, '{"t_s": 0, "type": "acc", "x": 0, "y": 0, "z": 9.8}\n', capsys, monkeypatch)
    lines = err.strip().splitlines()
    assert code == 2 and out == "" and len(lines) == 1, err
    assert lines[0].startswith("error:") and expect in lines[0], lines[0]


def test_a_bad_calibration_file_exits_2(tmp_path, capsys, monkeypatch):
    p = tmp_path / "cal.json"
    p.write_text('{"schema": "pdr.mag_calibration/1", "method": "sphere", "hard_iron_ut": [1, 2]}')
    code, out, err = _run(["--calibration", p], "", capsys, monkeypatch)
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1 and str(p) in err


def test_memory_stays_bounded_over_60_s_at_100_hz(capsys, monkeypatch):
    import tracemalloc

    rng = np.random.default_rng(3)
    n, dt, window = 6000, 0.01, 0.05
    t = np.arange(n) * dt
    yaw = 0.3 * t
    acc = np.column_stack([np.zeros(n), np.zeros(n), np.full(n, 9.81)]) + rng.normal(0, 0.05, (n, 3))
    gyro = np.column_stack([np.zeros(n), np.zeros(n), np.full(n, 0.3)]) + rng.normal(0, 0.002, (n, 3))
    mag = np.column_stack([-20 * np.sin(yaw), 20 * np.cos(yaw), np.full(n, -40.0)]) + rng.normal(0, 0.3, (n, 3))
    rows = []
    for k, (kind, v) in enumerate((("acc", acc), ("gyro", gyro), ("mag", mag))):
        tk = t + rng.uniform(0, 0.03, n)  # each sample arrives up to 30 ms late: out of order within the window
        rows += [(a, k, kind, b) for a, b in zip(tk.tolist(), v.tolist(), strict=True)]
    rows.sort(key=lambda r: (r[0] + (0.03 if r[1] == 2 else 0.0), r[1]))
    text = "\n".join(_lines([(r[0], r[2], r[3]) for r in rows])) + "\n"

    seen = {"heap": 0, "mem": []}

    class Recording(HeadingProvider):
        def push(self, t_s, kind, xyz):
            out = super().push(t_s, kind, xyz)
            seen["heap"] = max(seen["heap"], self.pending_samples)
            return out

    class Probe(io.StringIO):  # stdin that notes the traced memory at 10 % and at the end of the input
        def readline(self, size=-1):
            line = super().readline(size)
            if self.tell() >= 0.1 * len(text) and len(seen["mem"]) == 0 or not line:
                seen["mem"].append(tracemalloc.get_traced_memory()[0])
            return line

    class Sink(io.TextIOBase):  # stdout that counts the lines and keeps none (a capture would grow)
        lines = 0

        def write(self, s):
            Sink.lines += s.count("\n")
            return len(s)

    monkeypatch.setattr(pdr.heading.provider, "HeadingProvider", Recording)
    monkeypatch.setattr(sys, "stdin", Probe(text))
    monkeypatch.setattr(sys, "stdout", Sink())
    tracemalloc.start()
    try:
        code = main(["stream", "--reorder-window-s", str(window)])
    finally:
        tracemalloc.stop()
    err = capsys.readouterr().err
    assert code == 0 and err == "", err
    assert Sink.lines > 5900
    # the reorder buffer holds at most the window (plus the lateness) of three 100 Hz sensors
    assert 0 < seen["heap"] <= 3 * 100 * (window + 0.03) + 6
    growth = seen["mem"][-1] - seen["mem"][0]
    assert growth < 100_000, growth


def test_stream_function_never_raises_on_arbitrary_lines():
    hypothesis = pytest.importorskip("hypothesis")
    st = hypothesis.strategies

    line = st.one_of(
        st.text(max_size=80).map(lambda s: s.replace("\n", " ")),
        st.fixed_dictionaries({
            "t_s": st.one_of(st.floats(allow_nan=True), st.integers(), st.text(max_size=3), st.none()),
            "type": st.sampled_from(["acc", "gyro", "mag", "mag_uncal", "x", ""]),
            "x": st.floats(allow_nan=True, allow_infinity=True), "y": st.floats(-100, 100),
            "z": st.one_of(st.floats(-100, 100), st.booleans()),
        }).map(json.dumps),
    )

    @hypothesis.settings(max_examples=60, deadline=None)
    @hypothesis.given(st.lists(line, max_size=30))
    def check(lines):
        out, err = io.StringIO(), io.StringIO()
        text = "\n".join(lines)
        s = stream(HeadingProvider(), io.StringIO(text), out, err)
        assert s.lines == text.count("\n") + (1 if text and not text.endswith("\n") else 0)
        for row in out.getvalue().splitlines():
            d = json.loads(row)
            assert set(d) == KEYS and math.isfinite(d["heading_deg"])
        assert s.skipped + s.samples + s.ignored <= s.lines

    check()


# --- as a real process ----------------------------------------------------------------------------


def _readline(stream, timeout_s: float, everything: bool = False) -> str | None:
    """One line (or everything up to the end) of ``stream``, or None after ``timeout_s``."""
    got: list = []
    th = threading.Thread(target=lambda: got.append(stream.read() if everything else stream.readline()), daemon=True)
    th.start()
    th.join(timeout_s)
    return got[0] if got else None


def _start(*argv):
    return subprocess.Popen([sys.executable, "-m", "pdr", "stream", *argv], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)


def test_process_flushes_every_line_and_ends_at_end_of_input(samples):
    p = _start("--reorder-window-s", "0")
    try:
        p.stdin.buffer.write(b"\xff\xfe\x00 not UTF-8\n")  # one malformed line, not the end of the stream
        p.stdin.write("\n".join(_lines(samples[:150])) + "\n")
        p.stdin.flush()  # stdin stays open: the estimates must come out now
        first = _readline(p.stdout, 60.0)
        assert first is not None, "no output line within 60 s while stdin is open"
        assert set(json.loads(first)) == KEYS
        p.stdin.close()  # end of input
        # the rest through the same buffered reader (communicate() would skip what it holds)
        rest = _readline(p.stdout, 60.0, everything=True)
        assert p.wait(timeout=60) is not None
        err = p.stderr.read()
    finally:
        p.kill()
    assert p.returncode == 0 and err.startswith("pdr stream: line 1: expected a JSON object, found") and \
        err.count("\n") == 1, err
    cfg = ProviderConfig(reorder_window_s=0.0)
    assert [first.rstrip("\n")] + rest.splitlines() == _provider_lines(samples[:150], config=cfg)


def test_process_closed_stdout_and_ctrl_c_end_quietly(samples):
    text = "\n".join(_lines(samples)) + "\n"
    p = _start()
    try:  # like `pdr stream | head -1`
        p.stdin.write(text[:20000])
        p.stdin.flush()
        assert _readline(p.stdout, 60.0) is not None
        p.stdout.close()
        try:
            p.stdin.write(text[20000:])
            p.stdin.close()
        except BrokenPipeError:
            pass
        assert p.wait(timeout=60) == 0
        err = p.stderr.read()
    finally:
        p.kill()
    assert err == ""
    p = _start()
    try:  # Ctrl-C while waiting for input
        p.stdin.write(text[:20000])
        p.stdin.flush()
        assert _readline(p.stdout, 60.0) is not None
        p.send_signal(signal.SIGINT)
        assert p.wait(timeout=60) == 130
        err = p.stderr.read()
    finally:
        p.kill()
    assert "Traceback" not in err and err == ""
