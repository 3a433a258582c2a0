"""The one wiring of the stages.

:mod:`pdr.pipeline.run` (prepare, finish, run), its config (:mod:`pdr.pipeline.config`) and the
evaluation against ground truth (:mod:`pdr.pipeline.evaluate`). ``from pdr.pipeline import
run_pipeline`` (the names of :mod:`pdr.pipeline.run`) still works; the names are loaded on first
use, so importing a submodule does not load the others.
"""

from __future__ import annotations

import importlib
from typing import Any


def __getattr__(name: str) -> Any:
    mod = importlib.import_module("pdr.pipeline.run")
    if not name.startswith("_") and hasattr(mod, name):
        return getattr(mod, name)
    raise AttributeError(f"module 'pdr.pipeline' has no attribute {name!r}")
