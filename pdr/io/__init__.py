"""Readers of the recording formats pdr supports, and the project's own format.

:func:`read_trace` picks the reader from the content (overridable with
``format=``); every reader returns a :class:`pdr.trace.Trace` on the
source's own clock, with the repairs it made listed in ``Trace.warnings``,
or raises :class:`pdr.errors.TraceError` naming the file (and line), what
was expected and what was found.

Formats (``FORMATS``): ``microsoft`` (Microsoft Indoor Location 2.0
``.txt``), ``ipin`` (IPIN competition logfile), ``sensorlogger`` (Sensor
Logger app export, folder or ``.zip``), ``pdr`` (own ``*.pdr.zip``),
``oxford`` (Oxford Step Counter ``.csv``).
"""

from __future__ import annotations

import dataclasses
import importlib
import os
import stat
import zipfile
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from pdr.errors import PdrInputError, TraceError
from pdr.io._validate import ZIP_ERRORS
from pdr.trace import Trace

__all__ = ["read_trace", "read_traces", "detect_format", "FORMATS", "write_trace", "pack_trace", "unpack_trace"]

#: format name -> (module, reader function name)
FORMATS: dict[str, tuple[str, str]] = {
    "microsoft": ("pdr.io.microsoft", "read_microsoft"),
    "ipin": ("pdr.io.ipin", "read_ipin"),
    "sensorlogger": ("pdr.io.sensorlogger", "read_sensorlogger"),
    "pdr": ("pdr.io.native", "read_native"),
    "oxford": ("pdr.io.oxford", "read_oxford"),
}


def _reader(fmt: str) -> Callable[[Path], Trace]:
    mod, fn = FORMATS[fmt]
    return getattr(importlib.import_module(mod), fn)


def detect_format(path: str | Path) -> str:
    """The format of a recording, from its content (not its name alone).

    Raises
    ------
    TraceError
        The path does not exist or matches no known format; the message says
        what was looked at.
    """
    p = Path(path)
    if not p.exists():
        raise TraceError(f"{p}: no such file or folder")
    _regular(p)
    if p.is_dir():
        names = {q.name for q in p.iterdir()}
        if names & _SENSORLOGGER_FILES:
            return "sensorlogger"
        raise TraceError(
            f"{p}: a folder, expected a Sensor Logger export holding e.g. Accelerometer.csv, "
            f"found {', '.join(sorted(names)[:6]) or 'nothing'}"
        )
    if zipfile.is_zipfile(p):
        try:
            with zipfile.ZipFile(p) as z:
                names = z.namelist()
        except ZIP_ERRORS as e:
            raise TraceError(f"{p}: expected a readable zip archive, found: {e}") from None
        if "metadata.json" in names:
            return "pdr"
        if {Path(n).name for n in names} & _SENSORLOGGER_FILES:
            return "sensorlogger"
        raise TraceError(
            f"{p}: a zip archive, expected a pdr trace (metadata.json) or a Sensor Logger export "
            f"(Accelerometer.csv...), found members {', '.join(names[:6]) or 'none'}"
        )
    with open(p, "rb") as f:
        head = f.read(65536)
    if not head.strip():
        raise TraceError(f"{p}: empty file, expected a recording")
    if b"\tTYPE_" in head or head.startswith(b"#\tstartTime"):
        return "microsoft"
    text = head.decode("latin-1")
    first = [ln.strip() for ln in text.splitlines() if ln.strip()]
    if any(ln.startswith(("ACCE;", "GYRO;", "MAGN;", "POSI;", "AHRS;", "PRES;", "GNSS;")) for ln in first[:400]) or (
        first and first[0].startswith("%") and ";" in text
    ):
        return "ipin"
    rows = [ln for ln in first[:20] if not ln.startswith("#")]
    if rows and all(len(r.split(",")) == 7 for r in rows[:10]):
        try:
            [float(x) for r in rows[:5] for x in r.split(",")]
            return "oxford"
        except ValueError:
            pass
    shown = first[0][:60] if first else repr(head[:40])
    raise TraceError(
        f"{p}: unknown trace format; looked at the first {len(head)} bytes for Microsoft '<ms>\\tTYPE_...' lines, "
        f"IPIN 'ACCE;...' lines, Oxford 7-column CSV rows, a zip (pdr / Sensor Logger) or a Sensor Logger folder; "
        f"first line: {shown!r}; give the format (--format / format=: {', '.join(FORMATS)})"
    )


_SENSORLOGGER_FILES = {
    "Accelerometer.csv",
    "TotalAcceleration.csv",
    "Gravity.csv",
    "Gyroscope.csv",
    "Magnetometer.csv",
    "AccelerometerUncalibrated.csv",
    "MagnetometerUncalibrated.csv",
    "GyroscopeUncalibrated.csv",
    "Orientation.csv",
}


def _regular(p: Path) -> None:
    """Refuse a path that is neither a regular file nor a folder: a device or a FIFO would block or never end."""
    mode = p.stat().st_mode
    if not (stat.S_ISREG(mode) or stat.S_ISDIR(mode)):
        kind = ("a character device" if stat.S_ISCHR(mode) else "a block device" if stat.S_ISBLK(mode)
                else "a FIFO" if stat.S_ISFIFO(mode) else "a socket" if stat.S_ISSOCK(mode) else "not a regular file")
        raise TraceError(f"{p}: expected a regular file or a folder, found {kind}")


def read_trace(path: str | Path, format: str | None = None) -> Trace:
    """Read a recording in any supported format.

    Parameters
    ----------
    path : file or folder.
    format : one of ``FORMATS`` to skip detection; default: from the content.

    Returns
    -------
    Trace

    Raises
    ------
    TraceError
        Unknown format (naming what was looked at) or anything a reader refuses.
    """
    p = Path(path)
    if format is None:
        format = detect_format(p)
    elif format not in FORMATS:
        raise TraceError(f"{p}: unknown format {format!r}, expected one of {', '.join(FORMATS)}")
    elif not p.exists():
        raise TraceError(f"{p}: no such file or folder")
    _regular(p)
    try:
        return _reader(format)(p)
    except PdrInputError:
        raise  # a reader's own message already names the file and the fault (ZIP_ERRORS would re-wrap it)
    except (IsADirectoryError, NotADirectoryError, PermissionError) as e:
        raise TraceError(f"{p}: cannot read as {format}: {e.strerror or e}") from None
    except UnicodeDecodeError as e:
        raise TraceError(f"{p}: expected text, found undecodable bytes ({e.reason})") from None
    except ZIP_ERRORS as e:
        if format in ("pdr", "sensorlogger") and p.is_file():  # zipfile: damaged flags, "encrypted" members
            raise TraceError(f"{p}: expected a readable zip archive, found a damaged member: {e}") from None
        raise


def pack_trace(obj: Any) -> Any:
    """A picklable form of a Trace (its dataclasses hold read-only mappingproxy fields); :func:`unpack_trace` undoes it."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return ("dc", type(obj), {f.name: pack_trace(getattr(obj, f.name)) for f in dataclasses.fields(obj)})
    if isinstance(obj, Mapping):
        return ("map", {k: pack_trace(v) for k, v in obj.items()})
    return ("val", obj)


def unpack_trace(p: Any) -> Any:
    """The object :func:`pack_trace` packed."""
    tag = p[0]
    if tag == "dc":
        return p[1](**{k: unpack_trace(v) for k, v in p[2].items()})
    if tag == "map":
        return {k: unpack_trace(v) for k, v in p[1].items()}
    return p[1]


_pack, _unpack = pack_trace, unpack_trace  # the former private names


def _read_one(job: tuple[str, str | None]) -> Any:
    try:
        return _pack(read_trace(job[0], job[1]))
    except TraceError as e:  # sent back as a value: the parent raises the first one, in input order
        return e


def read_traces(paths: Sequence[str | Path], format: str | None = None, workers: int | None = None) -> list[Trace]:
    """Read many recordings, in parallel processes when there are several.

    Parameters
    ----------
    paths : files or folders, any supported format.
    format : as in :func:`read_trace` (the same for every path); default: detected per file.
    workers : processes; default ``os.cpu_count()``, at most one per path. ``1`` (or a
        single path) reads serially in this process.

    Returns
    -------
    list of Trace, in the order of ``paths``; each identical to ``read_trace(path)``.

    Raises
    ------
    TraceError
        The first path (in input order) that fails, with the message ``read_trace`` gives.
    """
    jobs = [(str(p), format) for p in paths]
    n = min(len(jobs), workers if workers is not None else (os.cpu_count() or 1))
    if n <= 1:
        return [read_trace(p, f) for p, f in jobs]
    import concurrent.futures as cf
    import multiprocessing as mp

    ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None
    with cf.ProcessPoolExecutor(max_workers=n, mp_context=ctx) as ex:
        out = list(ex.map(_read_one, jobs, chunksize=max(1, len(jobs) // (4 * n))))
    for r in out:
        if isinstance(r, TraceError):
            raise r
    return [_unpack(r) for r in out]


def write_trace(trace: Trace, path: str | Path, cache: bool = True) -> Path:
    """Write a trace in the project's own format (see :mod:`pdr.io.native`)."""
    from pdr.io.native import write_trace as _w

    return _w(trace, path, cache=cache)
