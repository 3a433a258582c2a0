"""The CLI frame: exit codes and one-line errors."""

from __future__ import annotations

import subprocess
import sys

from pdr.cli import main


def test_no_command_is_usage_error(capsys):
    assert main([]) == 2


def test_unknown_command_is_one_line(capsys):
    assert main(["no-such-command"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:")


def test_help_exits_zero(capsys):
    assert main(["--help"]) == 0
    assert "pdr" in capsys.readouterr().out


def test_python_dash_m():
    r = subprocess.run([sys.executable, "-m", "pdr", "--help"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and "COMMAND" in r.stdout


def test_bare_pdr_says_what_is_missing_on_stderr(capsys):
    assert main([]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["error: pdr: expected a COMMAND (see the list above), found none"]


def test_disk_full_is_a_clear_error(capsys):
    import os

    if not os.path.exists("/dev/full"):
        import pytest

        pytest.skip("no /dev/full here")
    from pdr.resources import traces_dir

    code = main(["track", str(traces_dir() / "hall_hand.pdr.zip"), "--output-format", "csv", "--out", "/dev/full"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and err[-1].startswith("error:") and "No space left" in err[-1]


def test_report_warnings_one_line_each_on_the_given_stream():
    import io
    from types import SimpleNamespace

    from pdr.commands._common import report_warnings

    buf = io.StringIO()
    report_warnings(SimpleNamespace(info={"warnings": ["a", "b"]}), "walk.txt", buf)
    assert buf.getvalue() == "warning: walk.txt: a\nwarning: walk.txt: b\n"
    buf = io.StringIO()
    report_warnings(SimpleNamespace(info={}), stream=buf)
    assert buf.getvalue() == ""


def test_library_never_prints():
    from pathlib import Path

    import pdr

    root = Path(pdr.__file__).parent
    offenders = [
        str(p.relative_to(root))
        for p in root.rglob("*.py")
        if p.name != "cli.py" and "commands" not in p.parts and "print(" in p.read_text(encoding="utf-8")
    ]
    assert offenders == []
