"""Shared fixtures: where the real data beside the checkout lives."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("PDR_SHARED_DATA", ROOT.parent / "shared" / "data"))
VECTORS = ROOT.parent / "shared" / "vectors"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The ../shared/data folder; skips the test when it is absent (a user's fresh clone)."""
    if not SHARED_DATA.is_dir():
        pytest.skip("../shared/data is absent")
    return SHARED_DATA


@pytest.fixture(scope="session")
def vectors_dir() -> Path:
    """The ../shared/vectors folder; skips when absent."""
    if not VECTORS.is_dir():
        pytest.skip("../shared/vectors is absent")
    return VECTORS


# CI (``PDR_CI=1``, set by .ci/run) runs the property tests on a fixed set of examples, so that a
# submission passes or fails on its merits, not on the examples drawn that day.
try:
    from hypothesis import settings as _hsettings

    _hsettings.register_profile("ci", derandomize=True, database=None, print_blob=True)
    if os.environ.get("PDR_CI"):
        _hsettings.load_profile("ci")
except ImportError:  # pragma: no cover - hypothesis is a test extra
    pass


@pytest.fixture(scope="module")
def walk_file(tmp_path_factory):
    """A synthetic square walk with truth, written as ``square.pdr.zip`` (module scope)."""
    import sys

    sys.path.insert(0, str(Path(__file__).parent))
    from _track_helpers import synth_walk

    from pdr.io.native import write_trace

    p = tmp_path_factory.mktemp("walks") / "square.pdr.zip"
    write_trace(synth_walk(leg_s=8.0), p)
    return p



@pytest.fixture(scope="module")
def browser():
    """One headless Chromium a test module (tests/_browser.py, 1280 × 800); skips when none can be started."""
    from _browser import Browser, why_missing

    why = why_missing()
    if why:
        pytest.skip(why)
    b = Browser(1280, 800)
    yield b
    b.close()


def _warm_envs() -> list[tuple[dict, str]]:
    """The pdr packages the suite runs whose heading steps differ: the checkout's (tests import it) and,
    if its files are not the same, the installed one (CLI runs). Copies of the same files share one cache."""
    from pdr.heading_step.jit import package_stamp

    plain = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    runs = [({**plain, "PYTHONPATH": str(ROOT)}, str(ROOT))]
    r = subprocess.run([sys.executable, "-c", "import pdr; print(pdr.__file__)"], capture_output=True, text=True,
                       env=plain, cwd="/", timeout=120)
    if r.returncode == 0:
        installed = Path(r.stdout.strip()).resolve().parent
        if package_stamp(installed / "heading_step") != package_stamp(ROOT / "pdr" / "heading_step"):
            runs.append((plain, "/"))
    return runs


def pytest_sessionstart(session: pytest.Session) -> None:
    """Compile the heading step once before the workers start (scripts/warm_compile.py, its two parts side by side).

    With an empty numba cache (a fresh install) each worker and each ``python -m pdr`` the tests
    start would compile the same functions at once. An xdist worker skips this: its controller did it.
    """
    if hasattr(session.config, "workerinput") or os.environ.get("NUMBA_DISABLE_JIT"):
        return
    script = str(ROOT / "scripts" / "warm_compile.py")
    t0 = time.perf_counter()
    procs = [subprocess.Popen([sys.executable, script, part], env=env, cwd=cwd, stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, text=True)
             for env, cwd in _warm_envs() for part in ("batch", "provider")]
    for p in procs:
        _, err = p.communicate(timeout=900)
        if p.returncode != 0:  # the tests will say what is wrong; a warm-up only saves time
            print(f"conftest: scripts/warm_compile.py failed ({p.returncode}): {err.strip()[-500:]}", file=sys.stderr)
    print(f"conftest: the heading step compiled or loaded in {time.perf_counter() - t0:.0f} s "
          f"({len(procs)} warm-up processes side by side)", file=sys.stderr)
