"""Move flat modules of pdr/ into their stage's folder and rewrite every reference (issue 18, "the house by stage").

Idempotent: a module already moved is skipped, and a reference already rewritten is not rewritten again.

    python scripts/restructure.py [--group all|motion|...] [--dry-run]

Kept for the record of the move (what went where); it is run from the project root.
"""

from __future__ import annotations

import argparse
import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: group -> [(old module under pdr, new module under pdr)]
MOVES = {
    "motion": [("attitude", "motion.attitude"), ("carry", "motion.carry"), ("steps", "motion.steps"),
               ("stride", "motion.stride"), ("floors", "motion.floors")],
    "heading": [("compass", "heading.compass"), ("fusion", "heading.fusion"), ("reference", "heading.reference"),
                ("sources", "heading.sources"), ("provider_batch", "heading.batch"), ("provider", "heading.provider")],
    "position": [("mapmatch", "position.mapmatch"), ("matched_track", "position.matched_track"),
                 ("track", "position.track")],
    "pipeline": [("pipeline", "pipeline.run"), ("config", "pipeline.config"), ("evaluate", "pipeline.evaluate")],
    "study": [("study_report", "study.report"), ("study", "study.run"), ("runner", "study.runner")],
    "view": [("plots", "view.plots"), ("replay", "view.replay")],
    "calibration": [("calibration.fits", "calibration.shape_fits")],
    # the compiled step holds the tilt (motion) and the refiner (calibration) as well as the heading:
    # below every stage, so that each imports it downward
    "kernel": [("heading.step", "heading_step")],
}
#: files that move with a module (not Python)
RESOURCES = {"view.replay": ["replay_page.html"]}
#: new submodules of a package that keeps an old module's name: their dotted paths are not old names
KEEP = {"pipeline": ("run", "config", "evaluate", "stages"), "study": ("run", "report", "runner")}
#: package docstrings and lazy re-exports (the old flat module's public names, for one release)
INITS = {
    "pipeline": ("The one wiring of the stages.\n\n"
                 ":mod:`pdr.pipeline.run` (prepare, finish, run), its config (:mod:`pdr.pipeline.config`) and the\n"
                 "evaluation against ground truth (:mod:`pdr.pipeline.evaluate`). ``from pdr.pipeline import\n"
                 "run_pipeline`` (the names of :mod:`pdr.pipeline.run`) still works; the names are loaded on first\n"
                 "use, so importing a submodule does not load the others.", "run"),
    "study": ("The end-to-end study.\n\n"
              ":mod:`pdr.study.run` (the grid over traces), :mod:`pdr.study.report` (summary and report) and\n"
              ":mod:`pdr.study.runner` (in this process, local processes or a Dask cluster). ``from pdr.study\n"
              "import StudyConfig`` (the names of :mod:`pdr.study.run`) still works, loaded on first use.", "run"),
    "motion": ("The phone's motion.\n\nCausal tilt (:mod:`~pdr.motion.attitude`), carry and walking direction\n"
               "(:mod:`~pdr.motion.carry`), steps, stride lengths and floor changes.", None),
    "heading": ("The heading.\n\nThe one compiled step (:mod:`~pdr.heading.step`), compass, fusion, the reference\n"
                "(magnetic -> true -> grid), the heading sources and the streaming provider.", None),
    "view": ("Figures (:mod:`~pdr.view.plots`) and the offline replay page (:mod:`~pdr.view.replay`).", None),
}


def _init_text(pkg: str) -> str:
    doc, sub = INITS.get(pkg, (f"{pkg}: see docs/architecture.md.", None))
    text = f'"""{doc}"""\n' if "\n" not in doc else f'"""{doc}\n"""\n'
    if sub is None:
        return text
    return text + f"""
from __future__ import annotations

import importlib
from typing import Any


def __getattr__(name: str) -> Any:
    mod = importlib.import_module("pdr.{pkg}.{sub}")
    if not name.startswith("_") and hasattr(mod, name):
        return getattr(mod, name)
    raise AttributeError(f"module 'pdr.{pkg}' has no attribute {{name!r}}")
"""


TEXT = ("*.py", "*.md", "*.toml", "*.txt", "*.html", "*.json", "*.cfg", "*.ini", "run")


def _files() -> list[Path]:
    out = []
    for d in ("pdr", "tests", "bench", "scripts", "docs"):
        for pat in TEXT:
            out += [p for p in (ROOT / d).rglob(pat) if p.is_file() and "__pycache__" not in p.parts]
    out += [ROOT / "README.md", ROOT / "pyproject.toml", ROOT / ".ci" / "run"]
    keep = {Path(__file__).resolve(), (ROOT / "docs" / "architecture.md").resolve()}  # the record of the move
    return sorted(set(p for p in out if p.exists() and p.resolve() not in keep))


def _rewrite(text: str, moves: list[tuple[str, str]]) -> str:
    names = sorted((o for o, _ in moves), key=len, reverse=True)
    new = dict(moves)
    alt = "|".join(re.escape(n) for n in names)

    def dotted(m: re.Match) -> str:
        old = m.group(1)
        rest = text[m.end():]
        k = KEEP.get(old, ())
        if k and re.match(r"\.(" + "|".join(k) + r")\b", rest):
            return m.group(0)  # already the new path
        return "pdr." + new[old]

    out = re.sub(r"\bpdr\.(" + alt + r")(?![\w])", dotted, text)
    if any(n == "view.replay" for _, n in moves):
        out = out.replace('resources.files("pdr").joinpath("replay_page.html")',
                          'resources.files("pdr.view").joinpath("replay_page.html")')
    out = re.sub(r"\bpdr/(" + alt.replace(r"\.", "/") + r")\.py\b",
                 lambda m: "pdr/" + new[m.group(1).replace("/", ".")].replace(".", "/") + ".py", out)
    for old, nw in moves:
        if "." in old:
            pkg_old, _, mod_old = old.rpartition(".")
            if "." not in nw:  # a submodule moved to the top: `from pdr.PKG import MOD` -> `from pdr import NEW as MOD`
                out = re.sub(r"\bfrom pdr\." + re.escape(pkg_old) + r" import " + re.escape(mod_old) + r"\b",
                             f"from pdr import {nw} as {mod_old}", out)
            continue
        pkg, _, mod = nw.rpartition(".")
        out = re.sub(r"\bfrom pdr import " + re.escape(old) + r"\b", f"from pdr.{pkg} import {mod}" if mod == old
                     else f"from pdr.{pkg} import {mod} as {old}", out)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--group", default="all")
    ap.add_argument("--dry-run", action="store_true")
    a = ap.parse_args(argv)
    groups = list(MOVES) if a.group == "all" else a.group.split(",")
    moves = [m for g in groups for m in MOVES[g]]
    new_inits: list[Path] = []
    for old, new in moves:
        src = ROOT / "pdr" / (old.replace(".", "/") + ".py")
        dst = ROOT / "pdr" / (new.replace(".", "/") + ".py")
        if not src.exists():
            continue
        dst.parent.mkdir(parents=True, exist_ok=True)
        init = dst.parent / "__init__.py"
        if not init.exists() and not a.dry_run:
            new_inits.append(init)
            init.write_text("")
        print(f"git mv {src.relative_to(ROOT)} {dst.relative_to(ROOT)}")
        if not a.dry_run:
            subprocess.run(["git", "mv", str(src), str(dst)], cwd=ROOT, check=True)
        for res in RESOURCES.get(new, []):
            rs, rd = src.parent / res, dst.parent / res
            if rs.exists() and not a.dry_run:
                subprocess.run(["git", "mv", str(rs), str(rd)], cwd=ROOT, check=True)
    changed = 0
    for f in _files():
        try:
            t = f.read_text()
        except UnicodeDecodeError:
            continue
        n = _rewrite(t, moves)
        if n != t:
            changed += 1
            if not a.dry_run:
                f.write_text(n)
    for init in new_inits:  # written after the rewrite: their text names the new paths as they are
        init.write_text(_init_text(init.parent.name))
        subprocess.run(["git", "add", str(init)], cwd=ROOT, check=True)
    print(f"{changed} files rewritten")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
