"""The one wiring of the stages.

:mod:`pdr.pipeline.run` (prepare, finish, run) calls each stage's entry, in its own folder, with
its typed result: :mod:`pdr.motion.prepare` (base clock, tilt, steps, carry),
:mod:`pdr.calibration.choose`, :mod:`pdr.heading.estimate`, :mod:`pdr.position.prepare` (start,
strides, headings and floors per step); :mod:`~pdr.pipeline.place` says which plan a recording
brings. Above the run: :mod:`~pdr.pipeline.profile` (fitting a stride profile by running it) and
:mod:`~pdr.pipeline.evaluate` (against ground truth). Its config: :mod:`pdr.pipeline.config`.
``from pdr.pipeline import run_pipeline`` (the names of :mod:`pdr.pipeline.run`, and
``fit_profile_traces``) still works; the names are loaded on first use, so importing a submodule
does not load the others.
"""

from __future__ import annotations

import importlib
from typing import Any


def __getattr__(name: str) -> Any:
    mod = importlib.import_module("pdr.pipeline.profile" if name == "fit_profile_traces" else "pdr.pipeline.run")
    if not name.startswith("_") and hasattr(mod, name):
        return getattr(mod, name)
    raise AttributeError(f"module 'pdr.pipeline' has no attribute {name!r}")
