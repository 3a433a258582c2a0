"""Helpers the subcommands share: output on the terminal (the library never prints)."""

from __future__ import annotations

import sys
from typing import Any, TextIO

__all__ = ["report_warnings"]


def report_warnings(result: Any, where: str = "", stream: TextIO | None = None) -> None:
    """Print a track's warnings, one ``warning:`` line each, on stderr.

    Parameters
    ----------
    result : TrackResult
        A result of :func:`pdr.pipeline.run_pipeline`; its warnings are
        ``result.info["warnings"]``.
    where : str
        Prefix naming the input (e.g. the trace's path); empty for none.
    stream : file-like, optional
        Where to write; ``sys.stderr`` when not given.
    """
    out = sys.stderr if stream is None else stream
    for w in result.info.get("warnings", ()):
        print(f"warning: {where + ': ' if where else ''}{w}", file=out)
