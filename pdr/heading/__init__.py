"""The heading: the one compiled per-sample step (:mod:`pdr.heading_step`).

Importing this package is light: the compiler (numba) is imported only with
:mod:`pdr.heading_step`, which :class:`pdr.HeadingProvider` and the batch replay import when they
are first used. ``NUMBA_DISABLE_JIT=1`` runs the same functions as plain Python (slowly), for
reading, debugging and coverage.
"""

__all__: list[str] = []
