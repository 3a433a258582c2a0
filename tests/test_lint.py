"""``ruff check pdr`` passes: style, imports and numpy-convention docstrings (pyproject.toml).

Skipped only where ruff is not installed (it is in the ``[test]`` extra, so CI has it).
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.skipif(importlib.util.find_spec("ruff") is None, reason="ruff is not installed (pip install .[test])")
def test_ruff_check_pdr():
    out = subprocess.run(
        [sys.executable, "-m", "ruff", "check", "--no-cache", "pdr"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0, out.stdout + out.stderr
