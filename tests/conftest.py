"""Shared fixtures: where the real data beside the checkout lives."""

from __future__ import annotations

import os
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

