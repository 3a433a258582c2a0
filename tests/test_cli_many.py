"""``track``, ``info`` and ``calibrate`` take what the other commands take: files, folders and globs (issue 19).

One recording behaves as before (stdout, ``--out FILE``); several write one file each into the
folder ``--out`` names, under names that stay distinct when two recordings share a file name
(then each carries its folder's name),
and a recording that fails is listed at the end while the others are done. ``pdr track``'s
output format is ``--output-format``; the old ``--output FORMAT`` still works with a warning,
and ``--output FILE`` (a user's natural guess) is told which flag writes a file.
"""

from __future__ import annotations

import datetime as dt
import json
import shutil

import pytest
from _track_helpers import run_cli

from pdr.commands._inputs import output_names
from pdr.resources import traces_dir

HALL = traces_dir() / "hall_hand.pdr.zip"
POCKET = traces_dir() / "office_pocket.pdr.zip"


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """Two walks in a folder, and a third of the same file name in a subfolder."""
    d = tmp_path_factory.mktemp("walks")
    shutil.copy(HALL, d / "hall.pdr.zip")
    (d / "sub").mkdir()
    shutil.copy(POCKET, d / "sub" / "hall.pdr.zip")
    (d / "notes.md").write_text("not a recording\n")
    return d


def test_output_names_stay_distinct_and_drop_the_recording_suffix(tmp_path):
    names = output_names([str(tmp_path / "a" / "walk.txt"), str(tmp_path / "b" / "walk.txt"),
                          str(tmp_path / "run.pdr.zip"), str(tmp_path / "export")])
    assert names == ["a__walk", "b__walk", "run", "export"]
    assert len(set(output_names([str(tmp_path / "x" / "w.csv"), str(tmp_path / "y" / "x" / "w.csv")]))) == 2


def test_track_of_a_folder_writes_one_file_per_recording(folder, tmp_path, capsys):
    out = tmp_path / "tracks"
    code, stdout, err = run_cli(["track", folder, "--out", out, "--output-format", "csv"], capsys)
    assert code == 0, err
    files = sorted(p.name for p in out.iterdir())
    assert files == sorted([f"{folder.name}__hall.csv", "sub__hall.csv"])  # the same name: each its folder
    assert stdout == ""
    for f in out.iterdir():
        head = f.read_text().splitlines()
        assert head[0] == "t_s,x_m,y_m,heading_deg,stride_m" and len(head) > 10


def test_track_of_one_file_by_a_glob_is_the_single_file_command(folder, capsys):
    code, stdout, err = run_cli(["track", str(folder / "h*.zip")], capsys)
    assert code == 0, err
    assert json.loads(stdout)["steps"]


def test_track_of_several_without_out_says_what_to_give(folder, capsys):
    code, _, err = run_cli(["track", folder], capsys)
    assert code == 2
    assert "2 recordings" in err and "--out DIR" in err and len(err.strip().splitlines()) == 1


def test_track_of_several_lists_the_one_that_failed_and_does_the_others(folder, tmp_path, capsys):
    bad = tmp_path / "empty.txt"
    bad.write_bytes(b"")
    out = tmp_path / "t"
    code, _, err = run_cli(["track", HALL, bad, "--out", out], capsys)
    assert code == 2
    assert (out / "hall_hand.json").is_file() and not (out / "empty.json").exists()
    errors = [ln for ln in err.splitlines() if ln.startswith("error:")]
    assert errors[0].startswith(f"error: {bad}:") and "1 of 2 recordings not tracked" in errors[-1]


def test_track_out_that_is_a_file_for_several_is_refused(folder, tmp_path, capsys):
    f = tmp_path / "one.json"
    f.write_text("{}")
    code, _, err = run_cli(["track", folder, "--out", f], capsys)
    assert code == 2 and "expected a folder" in err and f.read_text() == "{}"


def test_the_old_output_flag_still_works_with_a_warning(capsys):
    code, stdout, err = run_cli(["track", HALL, "--output", "csv"], capsys)
    assert code == 0
    assert stdout.startswith("t_s,x_m,y_m") and "--output-format csv" in err


def test_output_naming_a_file_is_told_which_flag_writes_one(tmp_path, capsys):
    code, _, err = run_cli(["track", HALL, "--output", tmp_path / "t.json"], capsys)
    assert code == 2 and "--out FILE" in err and "--output-format" in err
    assert not (tmp_path / "t.json").exists()


def test_info_of_several_prints_a_table_each_and_json_a_list(folder, capsys):
    code, stdout, err = run_cli(["info", folder], capsys)
    assert code == 0, err
    assert stdout.count("\ntrace     ") + stdout.startswith("trace     ") == 2
    code, stdout, _ = run_cli(["info", folder, "--json"], capsys)
    reports = json.loads(stdout)
    assert code == 0 and isinstance(reports, list) and len(reports) == 2
    assert {r["read"]["file"] for r in reports} == {str(folder / "hall.pdr.zip"), str(folder / "sub" / "hall.pdr.zip")}
    code, stdout, _ = run_cli(["info", HALL, "--json"], capsys)
    assert code == 0 and isinstance(json.loads(stdout), dict)


def test_calibrate_of_several_writes_one_calibration_each(tmp_path, capsys):
    from _calib_helpers import sim_trace_file

    from pdr.calibration.simulate import simulate_turn_in_place
    from pdr.geomag import earth_field

    seoul = earth_field(37.5665, 126.978, dt.date(2026, 12, 1))

    d = tmp_path / "turns"
    d.mkdir()
    for seed in (3, 4):
        sim = simulate_turn_in_place(seed=seed, field_ut=seoul.total_ut, dip_deg=seoul.inclination_deg)
        sim_trace_file(d, sim, name=f"turn{seed}.pdr.zip")
    out = tmp_path / "cals"
    code, stdout, err = run_cli(["calibrate", d, "--out", out, "--method", "sphere"], capsys)
    assert code == 0, err
    assert sorted(p.name for p in out.iterdir()) == ["turn3.cal.json", "turn4.cal.json"]
    lines = [json.loads(ln) for ln in stdout.splitlines()]
    assert [ln["out"] for ln in lines] == [str(out / "turn3.cal.json"), str(out / "turn4.cal.json")]
