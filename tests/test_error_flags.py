"""Every flag that a message of pdr suggests is a flag a command has (issue 19: no '--format' that track lacks)."""

from __future__ import annotations

import argparse
import ast
import re
from pathlib import Path

import pdr
from pdr.cli import build_parser

ROOT = Path(pdr.__file__).parent
FLAG = re.compile(r"(?<![\w-])--[a-z][a-z0-9-]*[a-z0-9]")


def _parsers() -> dict[str, argparse.ArgumentParser]:
    top = build_parser()
    sub = next(a for a in top._actions if isinstance(a, argparse._SubParsersAction))  # noqa: SLF001
    return dict(sub.choices)


def _flags(p: argparse.ArgumentParser) -> set[str]:
    return {o for a in p._actions for o in a.option_strings}  # noqa: SLF001


def _message_strings(path: Path):
    """String constants (and f-string parts) of ``raise``/``warn``/``append`` calls' arguments, with their line."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, (ast.Raise, ast.Call)):
            for sub in ast.walk(node):
                if isinstance(sub, ast.Constant) and isinstance(sub.value, str):
                    yield sub.lineno, sub.value


def test_every_suggested_flag_exists():
    parsers = _parsers()
    every = set().union(_flags(build_parser()), *map(_flags, parsers.values()))
    missing = []
    for path in sorted(ROOT.rglob("*.py")):
        for line, text in _message_strings(path):
            for flag in FLAG.findall(text):
                if flag not in every:
                    missing.append(f"{path.relative_to(ROOT)}:{line}: {flag}")
    assert not missing, "flags named in messages that no command has:\n" + "\n".join(missing)


def test_the_commands_that_read_recordings_take_format():
    """The readers' 'give the format (--format ...)' reaches every command that reads a recording file."""
    parsers = _parsers()
    for name in ("info", "track", "evaluate", "profile", "replay", "calibrate", "study"):
        assert "--format" in _flags(parsers[name]), name
    assert {"--out"} <= _flags(parsers["calibrate"]) and "--output-format" in _flags(parsers["track"])


def test_the_format_choices_say_what_they_are(capsys):
    try:
        build_parser().parse_args(["track", "--help"])
    except SystemExit:
        pass
    out = capsys.readouterr().out
    assert "sensorlogger: Sensor Logger export" in " ".join(out.split())


def test_every_choice_is_said_in_its_help():
    """argparse shows choices as a bare list: each option's help says what each of its choices means."""
    missing = []
    for name, p in _parsers().items():
        for a in p._actions:  # noqa: SLF001
            if not a.choices or isinstance(a, argparse._SubParsersAction):  # noqa: SLF001
                continue
            text = " ".join((a.help or "").split())
            for c in a.choices:
                if not re.search(rf"(?<![\w-]){re.escape(str(c))}( \(default\))?:", text):
                    missing.append(f"pdr {name} {'/'.join(a.option_strings)}: {c!r} not explained")
    assert not missing, "\n".join(missing)
