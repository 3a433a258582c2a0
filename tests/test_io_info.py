"""`pdr info`: table and JSON output, exit codes on bad input."""

from __future__ import annotations

import json
from pathlib import Path

from pdr.cli import main

FIX = Path(__file__).parent / "fixtures" / "io"


def test_info_table(capsys):
    assert main(["info", str(FIX / "ipin_counter.txt")]) == 0
    out = capsys.readouterr().out
    assert "format    ipin" in out
    assert "accelerometer" in out and "truth     3 points (latlon_deg), floors 1" in out
    assert "warnings  none" in out


def test_info_json(capsys):
    assert main(["info", "--json", str(FIX / "sl_ios.zip")]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["format"] == "sensorlogger" and d["read"]["as"] == "sensorlogger"
    assert d["sensors"]["accelerometer"]["samples"] == 200
    assert d["extra"]["acc_source"] == "Accelerometer.csv + Gravity.csv"
    assert any("Accelerometer.csv + Gravity.csv" in w for w in d["warnings"])


def test_info_forced_format_and_truth_times(capsys):
    assert main(["info", "--json", "--format", "ipin", str(FIX / "ipin_nocounter.txt")]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["truth"]["t_first_s"] == 0.2 and d["truth"]["t_last_s"] == 3.9


def test_info_bad_input_exit_2(tmp_path, capsys):
    p = tmp_path / "notes.txt"
    p.write_text("hello world\n")
    assert main(["info", str(p)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "notes.txt: unknown trace format" in err and err.count("\n") == 1
    assert main(["info", str(tmp_path / "missing.txt")]) == 2
    assert "no such file" in capsys.readouterr().err
    assert main(["info", "--format", "microsoft", str(FIX / "ipin_counter.txt")]) == 2
    assert "ipin_counter.txt" in capsys.readouterr().err


def test_info_real_walk(shared_data, capsys):
    f = shared_data / "ms-site1-f1" / "site1" / "F1" / "path_data_files" / "5dd9ef94c5b77e0006b1735d.txt"
    assert main(["info", str(f)]) == 0
    out = capsys.readouterr().out
    assert "magnetometer_uncalibrated      2501" in out and "yes" in out
    assert "truth     8 points (map_xy_m)" in out
