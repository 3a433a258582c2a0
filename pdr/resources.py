"""Where the floor plans (maps/) and sample walks (traces/) shipped with pdr live.

In a checkout they are the top-level ``maps/`` and ``traces/`` folders; in an
installed wheel they are packaged as ``pdr/_data/maps`` and ``pdr/_data/traces``.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["maps_dir", "traces_dir"]

_PKG = Path(__file__).resolve().parent


def _find(name: str) -> Path:
    for cand in (_PKG / "_data" / name, _PKG.parent / name):
        if cand.is_dir():
            return cand
    return _PKG.parent / name


def maps_dir() -> Path:
    """Folder of the floor plans shipped with pdr."""
    return _find("maps")


def traces_dir() -> Path:
    """Folder of the sample walks shipped with pdr."""
    return _find("traces")
