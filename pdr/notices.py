"""Hooks through which the command line tells of a long wait the library starts (the library itself never prints).

:data:`first_compile`: called once a process, as pdr's compiled heading step starts to compile (a cold
cache: the first run after an install or after an edit of the step's files, 15-30 s), not when it loads
from the cache (:mod:`pdr.heading_step.jit`). ``pdr`` appends one that says so on a terminal.
"""

from __future__ import annotations

from collections.abc import Callable

first_compile: list[Callable[[], None]] = []
