"""Names from the user's files are shown, never acted on (issue 21, item 6).

report.md: a group or trace name is a code span (its backticks fenced by a longer run, its newlines
and control characters escaped), so neither its HTML (``<img src=x onerror=...>``) nor its Markdown
(a fence, a table's ``|``) takes effect; no Markdown renderer is in the venv, so the text is checked
the way CommonMark reads it (code spans found by their backtick runs). report.html escapes every
name. The terminal: ESC, CR, newlines and the bidirectional controls in file, level and trace
names are shown as escapes in every message line.
"""

from __future__ import annotations

import dataclasses
import io
import json
import re
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from test_study_report import CFG, META, _walk  # noqa: E402

from pdr.cli import main  # noqa: E402
from pdr.commands._common import Failure, report_failures, say  # noqa: E402
from pdr.resources import maps_dir  # noqa: E402
from pdr.safe_text import printable  # noqa: E402
from pdr.study.report import _blocks, _markdown, summarize, write_report  # noqa: E402
from pdr.study.report_text import code_span  # noqa: E402

XSS = "<img src=x onerror=alert(1)>"
HOSTILE = [XSS, "two\nlines", "```", "a`b``c", "x | y", "\x1b[2J\rcleared", "\u202eevil", "$\\frac{a}{b}$", " `"]
RAW_CONTROLS = re.compile("[\x00-\x08\x0b-\x1f\x7f\u202e]")


def _outside_code_spans(line: str) -> str:
    """``line`` without its CommonMark code spans (a run of n backticks up to the next run of exactly n)."""
    out, i = [], 0
    while i < len(line):
        if line[i] == "\\" and i + 1 < len(line):
            out.append(line[i:i + 2])
            i += 2
            continue
        if line[i] != "`":
            out.append(line[i])
            i += 1
            continue
        n = len(re.match("`+", line[i:]).group(0))
        close = next((m.start() for m in re.finditer("`+", line[i + n:]) if len(m.group(0)) == n), None)
        if close is None:
            out.append(line[i:i + n])
            i += n
        else:
            i += n + close + n
    return "".join(out)


def _prose_lines(md: str):
    """Every line of ``md`` outside fenced code blocks (a fence: a line of three or more backticks)."""
    fence = None
    for line in md.split("\n"):
        m = re.fullmatch("(`{3,})", line)
        if fence is None and m:
            fence = m.group(1)
        elif fence is not None and line == fence:
            fence = None
        elif fence is None:
            yield line
    assert fence is None, "a fence left open"


GROUPS = [XSS, "two\nlines | x"]


def _hostile_walks(names=HOSTILE, groups=GROUPS):
    """A walk per hostile name (in its file name), in turn in each hostile group."""
    walks = []
    for i, name in enumerate(names):
        w = _walk(i, {"none": 3.0, "os": 2.0, "sphere": 1.0 + 0.1 * i, "ellipsoid": 1.5}, group=groups[i % len(groups)])
        walks.append(dataclasses.replace(w, path=f"/data/x/walk{i}{name}.txt"))
    return walks


def test_names_in_report_md_are_code_spans_and_never_html(tmp_path):
    fails = [{"file": f"/x/{XSS}.txt", "error": "unknown trace format: `a`\nline <b>2</b>"}]
    s = summarize(CFG, _hostile_walks(), fails)
    md = _markdown(_blocks(s, {**META, "command": "pdr study '```' <x> --out r"}), {})
    assert not RAW_CONTROLS.search(md)
    header_cells = None
    for line in _prose_lines(md):
        rest = _outside_code_spans(line)
        assert "<" not in rest and ">" not in rest, line  # no raw HTML outside a code span
        if line.startswith("|"):  # a table row keeps its cells: every | inside a name is escaped
            cells = len(re.findall(r"(?<!\\)\|", line))
            header_cells = cells if line.startswith("| ") and header_cells is None else header_cells
            assert cells >= 2
        else:
            header_cells = None
    for name in GROUPS:  # each group name, each walk's file name is in the report as one code span
        assert code_span(name) in md, name
    for w in _hostile_walks():
        assert code_span(Path(w.path).name).replace("|", "\\|") in md, w.path
    assert code_span(XSS) == "`<img src=x onerror=alert(1)>`"
    assert code_span("two\nlines") == "`two\\nlines`" and code_span("a`b``c") == "```a`b``c```"
    assert "### `two\\nlines | x`, heading fusion\n" in md  # a heading stays one line
    # the walks table: three cells per row, whatever the names hold
    rows = [ln for ln in md.split("\n") if ln.startswith("| `walk")]
    assert rows and all(len(re.findall(r"(?<!\\)\|", ln)) == 4 for ln in rows)


def test_the_files_on_disk_html_and_figures(tmp_path, monkeypatch):
    import pdr.study.report as sr

    monkeypatch.setattr(sr, "_figures", lambda *a: {})  # drawn below, and in tests/test_study.py
    walks = _hostile_walks(HOSTILE[:4])
    s = summarize(CFG, walks, [])
    write_report(tmp_path, CFG, walks, s, META)
    page = (tmp_path / "report.html").read_text()
    assert "<img src=x" not in page and "&lt;img src=x onerror=alert(1)&gt;" in page
    assert "<code>&lt;img src=x onerror=alert(1)&gt;</code>" in page
    assert not RAW_CONTROLS.search(page) and not RAW_CONTROLS.search((tmp_path / "report.md").read_text())
    res = json.loads((tmp_path / "results.json").read_text())
    assert XSS in {t["group"] for t in res["traces"]}  # the JSON keeps the names as they are


def test_a_name_in_a_figure_is_text_not_mathtext():
    from pdr.study.report import _label
    from pdr.view.figure_files import figure_bytes
    from pdr.view.plots import new_axes

    ax = new_axes((2.0, 1.0))
    for name in ("$\\frac{a", "$x$ \x1b[2J $", "a$b$c"):
        ax.set_title(_label(name))
        assert figure_bytes(ax.figure, ".png", dpi=30)[:4] == b"\x89PNG"  # an unclosed $ would raise here
    assert _label("$x$\n") == "\\$x\\$\\n"


def test_terminal_lines_escape_control_characters():
    buf = io.StringIO()
    say("warning: level \x1b[2J\r\n\u202eX: skipped", buf)
    assert buf.getvalue() == "warning: level \\x1b[2J\\r\\n\\u202eX: skipped\n"
    buf = io.StringIO()
    report_failures([Failure("walk\x1b]0;owned\x07.txt", "bad\rline")], "1 of 2 failed", 2, buf)
    assert buf.getvalue().splitlines() == ["error: walk\\x1b]0;owned\\x07.txt: bad\\rline", "error: 1 of 2 failed"]
    assert printable("café ünïcode ✓") == "café ünïcode ✓"  # only controls change


def test_commands_show_escaped_names(tmp_path, capsys):
    a, b = tmp_path / "a\x1b[31m.txt", tmp_path / "b\nc.txt"
    a.write_text("not a recording\n")
    b.write_text("")
    assert main(["evaluate", str(a), str(b)]) == 2
    err = capsys.readouterr().err
    assert "\x1b" not in err and "a\\x1b[31m.txt" in err and "b\\nc.txt" in err
    assert all(line.startswith("error: ") for line in err.strip().splitlines())
    plan = json.loads((maps_dir() / "office.geojson").read_text())
    text = json.dumps(plan).replace('"2F"', json.dumps("2F\x1b[2J\r"))
    p = tmp_path / "evil.geojson"
    p.write_text(text)
    assert main(["map", str(p)]) == 0
    out = capsys.readouterr().out
    assert "\x1b" not in out and "\r" not in out and "levels: 2F\\x1b[2J\\r" in out


@pytest.mark.parametrize("name", HOSTILE)
def test_code_span_round_trip(name):
    span = code_span(name)
    assert "\n" not in span and _outside_code_spans(span) == ""
