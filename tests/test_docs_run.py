"""Docs that run (issue 19): every `pdr` command shown in README.md and docs/ names flags its command has,
and the README's examples run on real walks (exit 0); its map-matching headline is what `pdr evaluate` prints."""

from __future__ import annotations

import argparse
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from pdr.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.S | re.M)


def _commands(path: Path) -> list[str]:
    """Every `pdr ...` segment of the shell blocks of a page (comments, prompts and pipes split off)."""
    out = []
    for m in FENCE.finditer(path.read_text(encoding="utf-8")):
        if m.group(1) in ("python", "py", "toml", "json", "jsonl"):
            continue
        body = re.sub(r"\\\n\s*", " ", m.group(2))
        for line in body.splitlines():
            line = re.sub(r"\s+#\s.*$", "", line.strip()).removeprefix("$ ")
            for seg in line.split("|"):
                seg = seg.strip()
                for part in seg.split("&&"):
                    part = part.strip()
                    if part.startswith("pdr "):
                        out.append(part)
    return out


def _parsers() -> dict[str, argparse.ArgumentParser]:
    top = build_parser()
    sub = next(a for a in top._actions if isinstance(a, argparse._SubParsersAction))  # noqa: SLF001
    return dict(sub.choices)


def test_every_documented_command_names_flags_it_has():
    parsers = _parsers()
    bad, seen = [], 0
    for page in DOCS:
        for cmd in _commands(page):
            words = cmd.split()
            name = words[1]
            if name in ("--help", "-h", "--version", "COMMAND"):
                continue
            seen += 1
            if name not in parsers:
                bad.append(f"{page.name}: {cmd}: no command {name!r}")
                continue
            have = {o for a in parsers[name]._actions for o in a.option_strings}  # noqa: SLF001
            for flag in re.findall(r"(?<![\w-])--[a-z][a-z0-9-]*", cmd):
                if flag not in have:
                    bad.append(f"{page.name}: {cmd}: {name} has no {flag}")
    assert seen > 20
    assert not bad, "\n".join(bad)


# `pdr serve` runs until it is stopped: tests/test_serve.py runs it on a real port and stops it with Ctrl-C
README_EXAMPLES = [c for c in _commands(ROOT / "README.md") if "../shared" not in c and not c.startswith("pdr serve")]


@pytest.fixture(scope="module")
def sandbox(tmp_path_factory, shared_data):
    """walk.txt, plan.geojson, walks/*.txt (three real Microsoft walks of ms-site1-f1) and turn.txt
    (a simulated walk that begins with two turns in place)."""
    from pdr.cli import main
    from pdr.resources import maps_dir

    floor = shared_data / "ms-site1-f1" / "site1" / "F1"
    walks = sorted((floor / "path_data_files").glob("*.txt"), key=lambda p: p.stat().st_size)[:3]
    d = tmp_path_factory.mktemp("readme")
    # walk.txt: the first of them that a calibration accepts (most real walks hold no calibration
    # motion, and their fits are refused by their own checks: exit 2, as the README says)
    ok = [w for w in walks if main(["calibrate", str(w), "--method", "auto", "--out", str(d / "cal.json")]) == 0]
    assert ok, "no walk of the three gives an accepted calibration"
    shutil.copy(ok[0], d / "walk.txt")
    shutil.copy(floor / "geojson_map.json", d / "plan.geojson")
    (d / "walks").mkdir()
    for w in walks:
        shutil.copy(w, d / "walks" / w.name)
    shutil.copytree(maps_dir(), d / "maps")
    assert main(["simulate", "--map", str(maps_dir() / "office.geojson"), "--duration-s", "40",
                 "--turn-in-place", "2", "--out", str(d / "turn.pdr.zip")]) == 0
    (d / "turn.pdr.zip").rename(d / "turn.txt")  # read by its content, whatever its name
    (d / "figures").mkdir()
    return d


@pytest.mark.parametrize("cmd", README_EXAMPLES)
def test_the_readme_examples_run(sandbox, cmd):
    argv = [sys.executable, "-m", "pdr", *shlex.split(cmd)[1:]]
    if "*" in cmd:  # the shell's glob, as a user's shell would expand it (pdr takes the pattern too)
        argv = [sys.executable, "-m", "pdr", *shlex.split(cmd.replace("walks/*.txt", "walks"))[1:]]
    r = subprocess.run(argv, cwd=sandbox, capture_output=True, text=True, timeout=300, input="")
    assert r.returncode == 0, f"{cmd}\n{r.stderr[-2000:]}"
    assert "Traceback" not in r.stderr


HEADLINE = re.compile(r"the mean error goes from ([\d.]+) m to ([\d.]+) m \(P75 ([\d.]+) → ([\d.]+) m\) and the wall "
                      r"crossings from (\d+) to (\d+)")


def test_the_readme_headline_is_what_pdr_evaluate_prints(shared_data, capsys):
    """The README's map-matching headline, read from the README, against ``pdr evaluate [--match] --json``."""
    import json

    from pdr.cli import main

    found = HEADLINE.search(" ".join((ROOT / "README.md").read_text(encoding="utf-8").split()))
    assert found, "the README's map-matching headline is gone or reworded: update HEADLINE"
    mean_dr, mean_m, p75_dr, p75_m, cross_dr, cross_m = found.groups()
    data = shared_data / "ms-site1-f1"
    got = []
    for extra in ([], ["--match"]):
        assert main(["evaluate", str(data), "--json", *extra]) == 0
        got.append(json.loads(capsys.readouterr().out)["pooled"])
    dr, mm = got
    assert dr["traces"] == mm["traces"] == 30
    for quoted, measured in ((mean_dr, dr["mean_m"]), (mean_m, mm["mean_m"]), (p75_dr, dr["p75_m"]),
                             (p75_m, mm["p75_m"])):
        assert abs(float(quoted) - measured) <= 0.015, (quoted, measured)  # quoted to the centimetre
    assert (int(cross_dr), int(cross_m)) == (dr["wall_crossings"], mm["wall_crossings"])
