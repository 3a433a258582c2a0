"""No import circle inside the package (STYLE.md practice 1).

Every ``import`` counts, at module level, inside a function (a lazy import is
still a circle) or under ``TYPE_CHECKING``: the graph of pdr modules must have
no cycle. A package's ``__init__`` importing its own submodules is the usual
exception Python resolves; an edge into a package counts only when the
imported name is not one of its submodules.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pdr

ROOT = Path(pdr.__file__).parent


def _modules() -> dict[str, Path]:
    out = {}
    for p in ROOT.rglob("*.py"):
        parts = ("pdr",) + p.relative_to(ROOT).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


def _graph() -> dict[str, set[str]]:
    mods = _modules()

    def known(name: str) -> str | None:
        while name and name not in mods:
            name = name.rpartition(".")[0]
        return name or None

    graph: dict[str, set[str]] = {}
    for name, path in mods.items():
        deps: set[str] = set()
        pkg = name if path.name == "__init__.py" else name.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                    base = ".".join(up + ([base] if base else []))
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base for a in node.names]
            for t in targets:
                d = known(t) if t.startswith("pdr") else None
                # a package's __init__ importing its own submodules is not a circle
                if d and d != name and not (path.name == "__init__.py" and d.startswith(name + ".")):
                    deps.add(d)
        graph[name] = deps
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_circle():
    assert _cycles(_graph()) == []


def test_the_checker_sees_lazy_and_type_checking_imports():
    g = {"pdr.a": {"pdr.b"}, "pdr.b": {"pdr.a"}, "pdr.c": set()}
    assert _cycles(g) == [["pdr.a", "pdr.b"]]
    graph = _graph()
    assert "pdr.floorplan.route" in graph["pdr.floorplan.plan_routes"]  # the one direction
    assert "pdr.floorplan.model" not in graph["pdr.floorplan.route"]
    assert "pdr.position.track" not in graph["pdr.motion.carry"]


def _modules_after(argv: list[str]) -> set[str]:
    """The modules a fresh process has imported after ``pdr.cli.main(argv)``."""
    import json
    import os
    import subprocess
    import sys

    code = ("import json, sys\nfrom pdr.cli import main\ntry:\n    main(json.loads(sys.argv[1]))\n"
            "except SystemExit:\n    pass\nprint(json.dumps(sorted(sys.modules)))")
    env = {**os.environ, "PYTHONPATH": str(ROOT.parent) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    r = subprocess.run([sys.executable, "-c", code, json.dumps(argv)], capture_output=True, text=True, env=env,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    return set(json.loads(r.stdout.splitlines()[-1]))


def test_info_map_and_help_never_import_the_compiler():
    """``pdr info``, ``pdr map`` and ``pdr --help`` stay light: numba is imported with the heading step only."""
    from pdr.resources import maps_dir, traces_dir

    for argv in (["--help"], ["info", str(traces_dir() / "hall_hand.pdr.zip")], ["map", str(maps_dir() / "hall.geojson")]):
        mods = _modules_after(argv)
        assert "pdr.cli" in mods, argv
        assert "numba" not in mods and "pdr.heading_step" not in mods, argv
    # and the step is what brings it in
    assert "numba" in _modules_after(["track", str(traces_dir() / "hall_hand.pdr.zip"), "--output-format", "json"])


def test_only_the_heading_step_imports_numba():
    """numba is imported in one module, ``pdr.heading_step.jit``; everything else imports the step lazily."""
    users = []
    for name, path in _modules().items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import) and any(a.name.split(".")[0] == "numba" for a in node.names):
                users.append(name)
            elif isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "numba":
                users.append(name)
            elif isinstance(node, ast.ImportFrom) and node.module == "pdr.heading" and node.col_offset == 0 and any(
                a.name == "step" for a in node.names
            ):
                users.append(f"{name} (module-level import of the step)")
    assert sorted(set(users)) == ["pdr.heading_step.jit"]
