"""The end-to-end study.

:mod:`pdr.study.run` (the grid over traces), :mod:`pdr.study.report` (summary and report) and
:mod:`pdr.study.runner` (in this process, local processes or a Dask cluster). ``from pdr.study
import StudyConfig`` (the names of :mod:`pdr.study.run`) still works, loaded on first use.
"""

from __future__ import annotations

import importlib
from typing import Any


def __getattr__(name: str) -> Any:
    mod = importlib.import_module("pdr.study.run")
    if not name.startswith("_") and hasattr(mod, name):
        return getattr(mod, name)
    raise AttributeError(f"module 'pdr.study' has no attribute {name!r}")
