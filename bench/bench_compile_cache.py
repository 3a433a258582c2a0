"""The heading step's compile cache after a fresh install: cold and warm ``pdr track``, where the cache can be kept.

The package is copied to a temporary "site-packages" (no ``__pycache__``), and ``python -m pdr
track traces/hall_hand.pdr.zip --output-format json`` is timed in each setting:

1. the user's cache folder writable (a temporary ``XDG_CACHE_HOME``; the usual case): the step is
   cached in ``$XDG_CACHE_HOME/pdr/heading-step-<stamp>``; the first run compiles, the second loads,
   and a second copy of the same files elsewhere (a checkout beside its installed wheel) loads too;
2. no user cache folder (``XDG_CACHE_HOME=/dev/null``), the package folder writable: numba's own
   place beside the step's files (``pdr/heading_step/__pycache__``);
3. neither: the package folder read-only (run as ``nobody``, root ignores permissions) and no user
   cache folder: the step compiles without a cache, in every process (slow, but it runs).

Peer in the same run: ``python -c "import numpy, scipy.signal"``.

    python bench/bench_compile_cache.py   (as root: setting 3 uses setpriv to run as nobody)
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


def _copy(dest: Path) -> Path:
    shutil.copytree(ROOT / "pdr", dest / "pdr", ignore=shutil.ignore_patterns("__pycache__"))
    return dest


def _row(label: str, dt: float, rc: int, err: str, where: str) -> None:
    print(f"   {label:36s} {dt:6.2f} s  exit {rc}  {where}" + (f"  {err}" if rc else ""))


def main() -> int:
    base_env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    tmp = Path(tempfile.mkdtemp(prefix="pdr-cache-"))
    os.chmod(tmp, 0o755)
    try:
        site, other, cache = _copy(tmp / "site"), _copy(tmp / "other"), tmp / "cache"
        env = {**base_env, "PYTHONPATH": str(site), "PYTHONDONTWRITEBYTECODE": "1", "XDG_CACHE_HOME": str(cache)}
        cmd = [sys.executable, "-m", "pdr", "track", str(TRACE), "--output-format", "json"]
        peer, _, _ = _run([sys.executable, "-c", "import numpy, scipy.signal"], env)
        print(f"peer: python -c 'import numpy, scipy.signal': {peer:.2f} s\n")
        print("1. the user's cache folder ($XDG_CACHE_HOME/pdr/heading-step-<stamp>)")
        for label, e in (("cold (first run after install)", env), ("warm", env),
                         ("another copy of the same files", {**env, "PYTHONPATH": str(other)})):
            dt, rc, err = _run(cmd, e)
            _row(label, dt, rc, err, f"cache files {_files(cache)}, beside the package {_files(site / 'pdr')}")
        print("\n2. no user cache folder (XDG_CACHE_HOME=/dev/null): beside the package (pdr/heading_step/__pycache__)")
        env2 = {**env, "XDG_CACHE_HOME": "/dev/null"}
        for label in ("cold", "warm"):
            dt, rc, err = _run(cmd, env2)
            _row(label, dt, rc, err, f"beside the package {_files(site / 'pdr')}")
        shutil.rmtree(site / "pdr" / "heading_step" / "__pycache__", ignore_errors=True)
        if os.geteuid() != 0 or shutil.which("setpriv") is None:
            print("\n(3: run as root with setpriv to try a read-only package folder)")
            return 0
        print("\n3. read-only package folder and no user cache folder (compiled in every process)")
        dt, rc, err = _run(cmd, env2, "65534")  # nobody: the package folder (root's, 755) is read-only for it
        _row("run", dt, rc, err, f"beside the package {_files(site / 'pdr')}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
