"""The one heading step (pdr.heading_step): compiled and uncompiled give the same headings."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

# a short walk of a flat phone turning: streaming and batch, OS and raw magnetometer (calibrated)
SCRIPT = r"""
import json, sys
import numpy as np
from pdr import HeadingProvider
from pdr.calibration import MagCalibration
from pdr.heading.provider import ProviderConfig
from pdr.heading.batch import replay_heading

def streams(seed=0, n=600):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.01
    psi = np.radians(30.0) + 0.6 * np.sin(t / 1.5)
    acc = np.tile([0.0, 0.0, 9.80665], (n, 1)) + rng.normal(0, 0.05, (n, 3))
    gyro = np.column_stack([np.zeros(n), np.zeros(n), -np.gradient(psi, t)]) + rng.normal(0, 0.003, (n, 3))
    c, s = np.cos(psi), np.sin(psi)
    mag = np.column_stack([-s * 25.0, c * 25.0, np.full(n, -40.0)]) + rng.normal(0, 0.3, (n, 3))
    return t, acc, gyro, mag

t, acc, gyro, mag = streams()
h = np.array([3.0, -2.0, 1.0])
raw = mag + h
cal = MagCalibration(method="sphere", hard_iron_ut=h, soft_iron=np.eye(3), field_ut=47.2)
cfg = ProviderConfig(reorder_window_s=0.05, fusion=ProviderConfig().fusion.__class__(smooth=False, dt_s=0.2))
out = {}
for name, kw, m in (("os", {}, "mag"), ("raw", {"calibration": cal}, "mag_uncal")):
    p = HeadingProvider(cfg, **kw)
    est = []
    for i in range(t.size):
        e = p.update(float(t[i]), acc=acc[i], gyro=gyro[i], **{m: (mag if m == "mag" else raw)[i]})
        if e is not None:
            est.append([e.t_s, e.heading_deg, e.device_heading_deg, e.accuracy_deg, float(e.disturbed)])
    est += [[e.t_s, e.heading_deg, e.device_heading_deg, e.accuracy_deg, float(e.disturbed)] for e in p.flush()]
    b = replay_heading((t, acc), (t, gyro), config=cfg, **{m: (t, mag if m == "mag" else raw)}, **kw)
    out[name] = {"stream": est, "batch": [b.t_s.tolist(), b.heading_rad.tolist(), b.accuracy_deg.tolist()]}
print(json.dumps(out))
"""


def _run(disable_jit: bool) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_DISABLE_JIT"}
    if disable_jit:
        env["NUMBA_DISABLE_JIT"] = "1"
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    r = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, env=env, timeout=600, cwd=ROOT)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout.splitlines()[-1])


def test_numba_disable_jit_runs_the_same_step_and_gets_the_same_headings():
    slow, fast = _run(True), _run(False)
    for name in ("os", "raw"):
        a, b = np.array(slow[name]["stream"]), np.array(fast[name]["stream"])
        assert a.shape == b.shape and a.shape[0] > 500
        assert np.array_equal(a[:, 0], b[:, 0])
        d = (a[:, 1:3] - b[:, 1:3] + 180.0) % 360.0 - 180.0
        assert np.abs(d).max() < 1e-9 and np.abs(a[:, 3] - b[:, 3]).max() < 1e-9
        assert np.array_equal(a[:, 4], b[:, 4])
        sa, sb = (np.array(x[name]["batch"]) for x in (slow, fast))
        assert np.abs(sa - sb).max() < 1e-9
        # and the batch is the stream (the same step), in both
        sel = np.isin(sb[0], b[:, 0])
        assert np.abs((np.degrees(sb[1][sel]) - b[:, 1] + 180.0) % 360.0 - 180.0).max() < 1e-9


def _copy_of_the_package(dest: Path) -> Path:
    import shutil

    shutil.copytree(ROOT / "pdr", dest / "pdr", ignore=shutil.ignore_patterns("__pycache__"))
    return dest


def _hits_misses(copy: Path, cache: Path) -> tuple[int, int]:
    """``walk_axis_yz`` (axis.py, quick to compile) called once in a fresh process of the package at
    ``copy``, the cache under ``cache``: its cache hits and misses."""
    code = ("from pdr.heading_step.axis import walk_axis_yz as f\nf(0.5)\n"
            "print(sum(f.stats.cache_hits.values()), sum(f.stats.cache_misses.values()))")
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    env.update(PYTHONPATH=str(copy), XDG_CACHE_HOME=str(cache))
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=600, cwd=copy)
    assert r.returncode == 0, r.stderr[-3000:]
    return tuple(int(v) for v in r.stdout.split())


def test_a_change_in_any_file_of_the_step_recompiles_every_function(tmp_path):
    """The cache is keyed on the whole package: a compiled function carries the code of its callees.

    ``walk_axis_yz`` (axis.py) is loaded from the cache while nothing changes, and compiled again
    when another file of the package (refine.py) changes, which numba's own key (its file) would miss.
    Another copy of the same files (a checkout and its installed wheel) loads what the first compiled.
    """
    a, b, cache = _copy_of_the_package(tmp_path / "a"), _copy_of_the_package(tmp_path / "b"), tmp_path / "cache"
    assert _hits_misses(a, cache) == (0, 1)  # compiled
    assert _hits_misses(a, cache) == (1, 0)  # loaded
    assert _hits_misses(b, cache) == (1, 0)  # the same files elsewhere: loaded, not compiled again
    assert [d.name[:13] for d in (cache / "pdr").iterdir()] == ["heading-step-"]
    assert not (a / "pdr" / "heading_step" / "__pycache__").exists() or not any(
        (a / "pdr" / "heading_step" / "__pycache__").glob("*.nbi"))  # nothing beside the package's files
    with (b / "pdr" / "heading_step" / "refine.py").open("a", encoding="utf-8") as f:
        f.write("\n# changed\n")
    assert _hits_misses(b, cache) == (0, 1)  # another file changed: compiled again
    assert _hits_misses(a, cache) == (1, 0)  # and the unchanged copy keeps its own


def _jit_value(name: str, env: dict, cwd: Path) -> str:
    """``pdr.heading_step.jit.<name>`` as a fresh process with ``env`` started in ``cwd`` sees it (its last printed word)."""
    r = subprocess.run([sys.executable, "-c", f"from pdr.heading_step.jit import {name}; print({name})"],
                       capture_output=True, text=True, env=env, timeout=600, cwd=cwd)
    assert r.returncode == 0, r.stderr[-3000:]
    return r.stdout.split()[-1]


def test_a_new_version_removes_the_cache_folders_unused_for_a_month(tmp_path):
    """A new stamp's folder is made, and other stamps' folders untouched for 30 days go; a recent one stays."""
    import shutil
    import time

    root = tmp_path / "cache" / "pdr"
    old, recent = root / "heading-step-0123old", root / "heading-step-0123recent"
    for d, age_days in ((old, 40.0), (recent, 2.0)):
        d.mkdir(parents=True)
        (d / "x.nbi").write_bytes(b"")
        os.utime(d, (time.time() - age_days * 86400.0,) * 2)
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    env.update(PYTHONPATH=str(ROOT), XDG_CACHE_HOME=str(tmp_path / "cache"))
    here = Path(_jit_value("STAMP_DIR", env, tmp_path))
    assert here.parent == root and here.is_dir()
    assert not old.exists() and recent.is_dir()
    # and of many recent ones, only the newest few are kept
    many = [root / f"heading-step-{i:04d}" for i in range(8)]
    for i, d in enumerate(many):
        d.mkdir()
        os.utime(d, (time.time() - (10 - i) * 3600.0,) * 2)
    shutil.rmtree(here)
    keep = int(_jit_value("KEEP_OTHER_STAMPS", env, tmp_path))
    assert sorted(d.name for d in root.iterdir() if d != here) == [d.name for d in many[-keep:]]  # the newest


def test_a_relative_cache_home_is_ignored_not_written_beside_the_process(tmp_path):
    """``XDG_CACHE_HOME`` empty or relative: the cache goes to ``~/.cache/pdr``, never into the current folder."""
    home = tmp_path / "home"
    home.mkdir()
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    for xdg in ("", "relative/cache"):
        env.update(PYTHONPATH=str(ROOT), XDG_CACHE_HOME=xdg, HOME=str(home))
        assert Path(_jit_value("STAMP_DIR", env, tmp_path)).parent == home / ".cache" / "pdr"
        assert not (tmp_path / "pdr").exists() and not (tmp_path / "relative").exists()


def test_the_first_compile_is_said_on_a_terminal_once_and_only_for_pdrs_own(monkeypatch):
    """A cold cache compiles for 15-30 s: the command line says why on a terminal, once; nothing when piped; the
    library itself only calls the hooks (it never prints), and only for its own compiles."""
    import io
    from types import SimpleNamespace

    from pdr import cli, notices
    from pdr.heading_step import jit

    class Tty(io.StringIO):
        def isatty(self) -> bool:
            return True

    def compile_of(module: str) -> SimpleNamespace:
        return SimpleNamespace(data={"dispatcher": SimpleNamespace(py_func=SimpleNamespace(__module__=module))})

    from numba.core import event

    assert jit.COMPILE_LISTENER in event._registered["numba:compile"]  # registered, not only defined
    calls = []

    def broken() -> None:  # a user's hook that fails: the compile it announces must not
        raise RuntimeError("a hook's fault")

    monkeypatch.setattr(notices, "first_compile", [broken, lambda: calls.append(1)])
    notice = jit._CompileNotice()
    notice.on_start(compile_of("someone_elses.kernels"))  # another package's numba: not ours to explain
    notice.on_start(compile_of(None))  # a function made by exec has no module
    notice.on_start(compile_of("pdrx.kernels"))
    assert calls == []
    notice.on_start(compile_of("pdr.heading_step.core"))
    notice.on_start(compile_of("pdr.heading_step.filter"))
    assert calls == [1]
    for stream, expected in ((Tty(), cli.COMPILE_NOTICE + "\n"), (io.StringIO(), "")):
        monkeypatch.setattr(sys, "stderr", stream)
        cli._say_compiling()
        assert stream.getvalue() == expected
    monkeypatch.setattr(sys, "stderr", None)  # pythonw: no stderr at all
    cli._say_compiling()
    monkeypatch.setattr(notices, "first_compile", [])
    assert cli.main(["demo", "--list"]) == 0 and cli.main(["demo", "--list"]) == 0  # two runs, one hook
    assert notices.first_compile == [cli._say_compiling]
