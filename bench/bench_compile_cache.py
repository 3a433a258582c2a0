"""The heading step's compile cache after a fresh install: cold and warm ``pdr track``, writable or read-only.

The package is copied to a temporary "site-packages" (no ``__pycache__``), and ``python -m pdr
track traces/hall_hand.pdr.zip --output json`` is timed twice in each setting:

1. writable package folder (the usual venv): numba writes its cache beside the step's files
   (``pdr/heading_step/__pycache__``); the first run compiles, the second loads;
2. read-only package folder, run as ``nobody`` (root ignores permissions) with a writable
   ``XDG_CACHE_HOME``: numba falls back to its user cache folder (``$XDG_CACHE_HOME/numba``,
   ``~/.cache/numba``; ``$NUMBA_CACHE_DIR`` when set);
3. read-only package and no writable cache folder at all (``HOME=/nonexistent``): numba refuses
   ``cache=True``; ``pdr.heading_step`` then compiles without a cache, in every process (slow,
   but it runs).

Peer in the same run: ``python -c "import numpy, scipy.signal"``.

    python bench/bench_compile_cache.py   (as root: setting 2 and 3 use setpriv to run as nobody)
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TRACE = ROOT / "traces" / "hall_hand.pdr.zip"


def _run(cmd: list[str], env: dict, user: str | None = None) -> tuple[float, int, str]:
    if user is not None:
        cmd = ["setpriv", f"--reuid={user}", f"--regid={user}", "--clear-groups", *cmd]
    t0 = time.perf_counter()
    # cwd "/": ``python -m pdr`` must not find a checkout's pdr/ in the current folder
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd="/")
    return time.perf_counter() - t0, r.returncode, r.stderr.strip()[-300:]


def _files(d: Path) -> int:
    return sum(1 for p in d.rglob("*.nbi")) if d.exists() else 0


def main() -> int:
    base_env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    tmp = Path(tempfile.mkdtemp(prefix="pdr-cache-"))
    os.chmod(tmp, 0o755)
    try:
        site = tmp / "site"
        shutil.copytree(ROOT / "pdr", site / "pdr", ignore=shutil.ignore_patterns("__pycache__"))
        env = {**base_env, "PYTHONPATH": str(site), "PYTHONDONTWRITEBYTECODE": "1"}
        cmd = [sys.executable, "-m", "pdr", "track", str(TRACE), "--output", "json"]
        peer, _, _ = _run([sys.executable, "-c", "import numpy, scipy.signal"], env)
        print(f"peer: python -c 'import numpy, scipy.signal': {peer:.2f} s\n")
        print("1. writable package folder (cache in pdr/heading_step/__pycache__)")
        for label in ("cold (first run after install)", "warm"):
            dt, rc, err = _run(cmd, env)
            print(f"   {label:32s} {dt:6.2f} s  exit {rc}  cache files {_files(site / 'pdr' / 'heading_step')}" +
                  (f"  {err}" if rc else ""))
        shutil.rmtree(site / "pdr" / "heading_step" / "__pycache__", ignore_errors=True)
        if os.geteuid() != 0 or shutil.which("setpriv") is None:
            print("\n(2, 3: run as root with setpriv to try a read-only package folder)")
            return 0
        user = "65534"  # nobody: the package folder (root's, 755) is read-only for it
        cache = tmp / "cache"
        cache.mkdir()
        os.chown(cache, 65534, 65534)
        print("\n2. read-only package folder, XDG_CACHE_HOME writable (numba's user cache folder)")
        env2 = {**env, "HOME": "/nonexistent", "XDG_CACHE_HOME": str(cache)}
        for label in ("cold", "warm"):
            dt, rc, err = _run(cmd, env2, user)
            print(f"   {label:32s} {dt:6.2f} s  exit {rc}  cache files {_files(cache)}"
                  f"  in the package {_files(site / 'pdr' / 'heading_step')}" + (f"  {err}" if rc else ""))
        print("\n3. read-only package folder and no writable cache folder at all (compiled per process)")
        env3 = {**env, "HOME": "/nonexistent"}
        env3.pop("XDG_CACHE_HOME", None)
        dt, rc, err = _run(cmd, env3, user)
        print(f"   {'run':32s} {dt:6.2f} s  exit {rc}" + (f"  {err}" if rc else ""))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
