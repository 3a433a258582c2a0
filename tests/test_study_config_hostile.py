"""The study's TOML config is read as the other inputs are (issue 21, item 4).

Every hostile config is one ``error:`` line naming the file (and the key), exit 2, before any
trace is read: a device, a FIFO, a folder, a large file, bytes that are not UTF-8, a NUL byte,
nesting 5,000 deep, lists too long, a list where one value belongs, a boolean where a number
belongs.
"""

from __future__ import annotations

import os
import time

import pytest

from pdr.cli import main
from pdr.errors import ConfigError
from pdr.resources import traces_dir
from pdr.study.config import MAX_CHOICES, MAX_CONFIG_BYTES, MAX_SENSITIVITY_VALUES, load_study_config

WALK = traces_dir() / "hall_hand.pdr.zip"


def _refused(config, tmp_path, capsys, *words):
    t0 = time.perf_counter()
    code = main(["study", str(WALK), "--config", str(config), "--out", str(tmp_path / "out")])
    elapsed = time.perf_counter() - t0
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("error: "), err
    assert "\x1b" not in err[0] and "Traceback" not in err[0]
    for w in words:
        assert w in err[0], (w, err[0])
    assert elapsed < 5.0 and not (tmp_path / "out").exists()
    return err[0]


def _toml(tmp_path, text, name="study.toml"):
    p = tmp_path / name
    p.write_bytes(text.encode("utf-8") if isinstance(text, str) else text)
    return p


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="no /dev/zero")
def test_a_device_is_refused_before_it_is_read(tmp_path, capsys):
    _refused("/dev/zero", tmp_path, capsys, "/dev/zero", "expected a regular file, found a device")


def test_a_fifo_and_a_folder_are_refused_without_waiting(tmp_path, capsys):
    fifo = tmp_path / "study.toml"
    os.mkfifo(fifo)  # no writer: reading it would block forever
    _refused(fifo, tmp_path, capsys, "study.toml", "expected a regular file, found a FIFO")
    _refused(tmp_path, tmp_path, capsys, "expected a regular file, found a folder")


@pytest.mark.parametrize(("text", "words"), [
    (b"# " + b"x" * MAX_CONFIG_BYTES + b"\n", ["expected a TOML study config of at most", "bytes"]),
    (b"[grid]\nheading = [\"compass\"]\n# caf\xe9\n", ["expected UTF-8 text, found byte 0xe9"]),
    (b"[grid]\nheading = [\"compass\"]\x00\n", ["expected text, found a NUL byte on line 2"]),
    (("[sensitivity]\nbias_deg = " + "[" * 5000 + "]" * 5000 + "\n").encode(), ["nesting too deep"]),
    (b"[sensitivity]\nbias_deg = [[0, 1], [2]]\n", ["at most 3 levels", "deeper nesting"]),
    (b"[grid\n", ["expected a TOML study config, found invalid TOML"]),
    (b"[[grid]]\nheading = [\"compass\"]\n", ["grid: expected a table [grid], found a list"]),
])
def test_file_level_refusals(text, words, tmp_path, capsys):
    _refused(_toml(tmp_path, text), tmp_path, capsys, "study.toml", *words)


@pytest.mark.parametrize(("text", "words"), [
    # a list where one value belongs (the first no longer wins)
    ('[options]\nfallback = ["os", "skip"]\n', ["options.fallback: expected one str value, found a list"]),
    ('[options]\nfield_reference = ["wmm"]\n', ["options.field_reference: expected one str value, found a list"]),
    ('[sensitivity]\nheading = ["fusion", "compass"]\n', ["sensitivity.heading: expected one str value"]),
    ('[sensitivity]\ncalibration = ["os"]\n', ["sensitivity.calibration: expected one str value"]),
    ('[sensitivity]\ndeclination = [true]\n', ["sensitivity.declination: expected one bool value"]),
    # a boolean where a number belongs, a number where a boolean belongs
    ("[options]\nparticles = true\n", ["options.particles: expected a whole number in 10..100000, found a boolean"]),
    ("[options]\nseed = 1.5\n", ["options.seed: expected a whole number", "found a number 1.5"]),
    ("[sensitivity]\nbias_deg = [true, false]\n", ["sensitivity.bias_deg: expected numbers", "found a boolean"]),
    ("[sensitivity]\nnoise_seeds = false\n", ["sensitivity.noise_seeds: expected a whole number in 1..100"]),
    ("[grid]\ndeclination = [1, 0]\n", ["grid.declination: expected bool values, found an integer 1"]),
    ('[options]\nprofile = ["a.json"]\n', ["options.profile: expected the path of a stride profile, found a list"]),
    ("[sensitivity]\nbias_deg = [1979-05-27]\n", ["sensitivity.bias_deg: expected numbers", "found a date"]),
    # lists too long
    ("[sensitivity]\nbias_deg = [" + ", ".join(str(i % 40) for i in range(MAX_SENSITIVITY_VALUES + 1)) + "]\n",
     [f"sensitivity.bias_deg: expected at most {MAX_SENSITIVITY_VALUES} numbers, found {MAX_SENSITIVITY_VALUES + 1}"]),
    ("[sensitivity]\nnoise_deg = [" + ", ".join("1" for _ in range(1000)) + "]\n",
     [f"sensitivity.noise_deg: expected at most {MAX_SENSITIVITY_VALUES} numbers, found 1000"]),
    ('[grid]\nheading = [' + ", ".join('"compass"' for _ in range(MAX_CHOICES + 1)) + "]\n",
     [f"grid.heading: expected at most {MAX_CHOICES} choices"]),
    # names shown escaped, many unknown keys summed up
    ('[grid]\n"\\u001b[2Jx" = 1\n', ["[grid]: expected keys", "\\x1b[2Jx"]),
    ("[options]\n" + "".join(f"k{i} = 1\n" for i in range(200)) + "\n", ["and 195 more"]),
])
def test_key_level_refusals_name_the_key(text, words, tmp_path, capsys):
    _refused(_toml(tmp_path, text), tmp_path, capsys, "study.toml", *words)


def test_a_good_config_still_loads(tmp_path):
    p = _toml(tmp_path, '[grid]\ncalibration = ["os", "sphere", "os"]\nheading = ["compass"]\n'
                        '[options]\nfallback = "skip"\nparticles = 200\n'
                        '[sensitivity]\nheading = "compass"\ndeclination = false\nbias_deg = [0, 5, 10]\n')
    cfg = load_study_config(p)
    assert cfg.calibrations == ("os", "sphere") and cfg.fallback == "skip" and cfg.particles == 200
    assert cfg.sensitivity.heading == "compass" and cfg.sensitivity.declination is False
    assert cfg.sensitivity.bias_deg == (0.0, 5.0, 10.0)
    with pytest.raises(ConfigError, match="options.fallback: expected one of os, skip, found 'never'"):
        load_study_config(_toml(tmp_path, '[options]\nfallback = "never"\n', "b.toml"))
