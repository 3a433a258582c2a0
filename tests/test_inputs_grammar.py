"""One grammar for the commands that take several recordings: files, folders (recursively) and globs (issue 19)."""

from __future__ import annotations

import json
import shutil

import pytest

from pdr.cli import main
from pdr.commands._inputs import expand_recording_paths, expand_recordings
from pdr.errors import ConfigError
from pdr.resources import traces_dir


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    """a/hall.pdr.zip, a/sub/office.pdr.zip, a/notes.txt, a/.hidden/museum.pdr.zip."""
    root = tmp_path_factory.mktemp("walks")
    (root / "a" / "sub").mkdir(parents=True)
    (root / "a" / ".hidden").mkdir()
    shutil.copy(traces_dir() / "hall_hand.pdr.zip", root / "a" / "hall.pdr.zip")
    shutil.copy(traces_dir() / "office_hand_raw.pdr.zip", root / "a" / "sub" / "office.pdr.zip")
    shutil.copy(traces_dir() / "museum_swing.pdr.zip", root / "a" / ".hidden" / "museum.pdr.zip")
    (root / "a" / "notes.txt").write_text("not a recording\n")
    return root


def test_files_folders_and_globs_name_the_same_recordings(tree):
    a = tree / "a"
    files = [str(a / "hall.pdr.zip"), str(a / "sub" / "office.pdr.zip")]
    assert expand_recording_paths([str(a)]) == files                      # recursive, hidden and non-recordings skipped
    assert expand_recording_paths([str(a / "**" / "*.pdr.zip")]) == files  # a glob, recursive with **
    assert expand_recording_paths(files) == files
    assert expand_recording_paths([files[0], str(a)]) == files            # each once
    assert [g for _, g in expand_recordings([str(a)])] == ["a", "a"]


def test_a_folder_or_glob_with_nothing_is_an_error_naming_it(tree):
    with pytest.raises(ConfigError, match=r"nothing\*\.zip: expected recordings matching this pattern, found none"):
        expand_recordings([str(tree / "nothing*.zip")])
    (tree / "empty").mkdir(exist_ok=True)
    with pytest.raises(ConfigError, match="empty: expected a folder holding recordings, found none"):
        expand_recordings([str(tree / "empty")])


def test_evaluate_takes_a_folder_as_its_files(tree, capsys):
    a = tree / "a"
    assert main(["evaluate", str(a / "hall.pdr.zip"), str(a / "sub" / "office.pdr.zip"), "--json"]) == 0
    by_files = json.loads(capsys.readouterr().out)
    assert main(["evaluate", str(a), "--json"]) == 0
    by_folder = json.loads(capsys.readouterr().out)
    assert by_folder == by_files and len(by_files["traces"]) == 2
    assert main(["evaluate", str(tree / "nothing*.zip")]) == 2
    assert "expected recordings matching this pattern" in capsys.readouterr().err
