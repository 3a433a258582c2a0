"""Reading floor-plan files that may be hostile: regular files only, bounded JSON, physical ranges.

- :func:`read_regular`: the bytes of a regular file (a FIFO, device, socket or a symlink out of
  its folder is refused before anything reads it), within the archive size limit of
  :mod:`pdr.archive` (``PDR_MAX_INFLATED_MB``).
- :func:`folder_files`: the ``.geojson`` files of an IMDF folder, walking at most
  ``PDR_MAX_ZIP_MEMBERS`` entries (``pdr map /`` does not crawl the disk) and no symlinked folder.
- :func:`parse_json`: JSON as a floor plan: nesting past the recursion limit, a syntax error or
  text that is not UTF-8 is a :class:`~pdr.errors.FloorPlanError` naming the file; an integer of
  more than 30 digits is read as a float (``10**400`` becomes ``inf``), refused where a number
  belongs.
- The physical ranges the readers check (``MAX_*``).
"""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path
from typing import Any

from pdr.archive import ZipLimits
from pdr.errors import FloorPlanError

__all__ = ["read_regular", "folder_files", "parse_json", "MAX_COORD", "MAX_SIZE_M", "MAX_NORTH_DEG", "MAX_ORDINAL", "MAX_EXTENT_M",
           "MAX_FILE_BYTES", "check_file_size"]

#: Largest |coordinate| a plan may hold, in its own units (metres, feet, CRS units or degrees): 10⁸.
MAX_COORD = 1e8
#: Largest wall ``thickness_m`` and column/obstacle ``radius_m``, metres.
MAX_SIZE_M = 1000.0
#: Largest |``map_north_deg``|, degrees.
MAX_NORTH_DEG = 360.0
#: Largest |level ordinal|.
MAX_ORDINAL = 1000.0
#: Largest single GeoJSON file of a plan (a file, a folder's or a zip's member), bytes: 200 MB
#: (parsing takes about 10× its size in memory).
MAX_FILE_BYTES = 200_000_000
#: Widest plan (the walkable area's bounding box, either side), metres: 100 km.
MAX_EXTENT_M = 100_000.0


def _json_int(text: str) -> int | float:
    """A JSON integer; one of more than 30 digits becomes a float (``inf`` past 1e308), refused where checked."""
    return int(text) if len(text) <= 30 else float(text)


def parse_json(text: bytes | str, label: str) -> Any:
    """``json.loads`` of a floor-plan file; every failure a FloorPlanError naming ``label``."""
    try:
        return json.loads(text, parse_int=_json_int)
    except RecursionError:
        raise FloorPlanError(f"{label}: not valid GeoJSON: nested too deep for a floor plan "
                             f"(more than the parser's recursion limit of levels)") from None
    except json.JSONDecodeError as e:
        raise FloorPlanError(
            f"{label}: not valid GeoJSON: JSON syntax error at line {e.lineno} column {e.colno}: {e.msg}"
        ) from None
    except UnicodeDecodeError as e:
        raise FloorPlanError(f"{label}: not valid GeoJSON: not UTF-8 text ({e.reason} at byte {e.start})") from None
    except ValueError as e:  # e.g. a number json cannot convert
        raise FloorPlanError(f"{label}: not valid GeoJSON: {e}") from None


def read_regular(q: Path, label: str, root: Path | None = None, budget: list[int] | None = None,
                  limit: int | None = None) -> bytes:
    """The bytes of a regular file; a device, FIFO, socket or folder is refused before it is read.

    Inside a folder (``root``) a symlink may point only to a regular file inside that folder.
    ``budget`` is a one-element list of bytes still allowed (the archive limit of :mod:`pdr.archive`).
    ``limit=0``: check only, read nothing.

    Raises
    ------
    FloorPlanError
        Not a regular file, a symlink out of ``root``, over the size budget, or unreadable.
    """
    where = f"{label}: entry {str(q.relative_to(root))!r}" if root is not None else label
    if root is not None:  # the entry or a folder on its way may be a symlink
        try:
            target = q.resolve(strict=True)
            inside = target.is_relative_to(root.resolve(strict=True))
        except (OSError, RuntimeError):
            inside = False
        if not inside:
            raise FloorPlanError(f"{where}: a symlink out of the folder; expected a regular file inside it")
    try:
        # O_NONBLOCK: opening a FIFO does not wait for a writer; the fstat below then refuses it
        fd = os.open(q, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as e:
        raise FloorPlanError(f"{where}: cannot be read: {e.strerror}") from None
    with os.fdopen(fd, "rb") as f:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            kind = ("a FIFO" if stat.S_ISFIFO(st.st_mode) else "a device" if stat.S_ISCHR(st.st_mode)
                    or stat.S_ISBLK(st.st_mode) else "a socket" if stat.S_ISSOCK(st.st_mode) else
                    "a folder" if stat.S_ISDIR(st.st_mode) else "not a regular file")
            raise FloorPlanError(f"{where}: expected a regular file, found {kind}; not read")
        if limit == 0:
            return b""
        if budget is None:
            budget = [ZipLimits.from_env().max_inflated_bytes]
        check_file_size(st.st_size, where)
        if st.st_size > budget[0]:
            lim = ZipLimits.from_env().max_inflated_mb
            raise FloorPlanError(f"{where}: {st.st_size} bytes, over the limit of {lim:g} MB per floor plan "
                                 f"(PDR_MAX_INFLATED_MB); not read")
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
        data = f.read(st.st_size + 1)
    if len(data) > st.st_size:
        raise FloorPlanError(f"{where}: grew while it was read; expected a file that stays put")
    budget[0] -= len(data)
    return data


def folder_files(root: Path, label: str, suffix: str = ".geojson") -> list[Path]:
    """The files under ``root`` whose names end in ``suffix``, sorted; symlinked folders are not entered.

    Raises
    ------
    FloorPlanError
        More entries (files and folders, any name) than the archive member limit of
        :mod:`pdr.archive` (``PDR_MAX_ZIP_MEMBERS``), before the walk goes further.
    """
    limit = ZipLimits.from_env().max_members
    seen = 0
    found: list[Path] = []
    for top, dirs, files in os.walk(root):  # followlinks=False
        seen += len(dirs) + len(files)
        if seen > limit:
            raise FloorPlanError(f"{label}: a folder of more than {limit:,} entries; expected an IMDF folder of "
                                 f"feature files (the limit is PDR_MAX_ZIP_MEMBERS)")
        found += [Path(top) / f for f in files if f.endswith(suffix)]
    return sorted(found)


def check_file_size(size: int, where: str) -> None:
    """Refuse a GeoJSON file of more than :data:`MAX_FILE_BYTES` before it is read."""
    if size > MAX_FILE_BYTES:
        raise FloorPlanError(f"{where}: {size:,} bytes, over the limit of {MAX_FILE_BYTES / 1e6:g} MB per "
                             f"floor-plan file; not read")
