"""Output files written safely: never through a link, never onto an input, never seen half-written.

Every file a command or the library writes (figures, reports, pages, tracks, calibrations,
profiles, simulated walks) goes through this module:

- :func:`check_output` refuses, before anything is written, an output path that is an existing
  symbolic link (never followed, never replaced), a folder, a FIFO, socket or block device, the
  same file as one of the inputs (``os.stat`` device and inode, so hard and symbolic links
  count), or a path inside an input folder.
- :func:`write_text`, :func:`write_bytes` and :func:`output_path` check again at write time, write
  a new file of an unpredictable name (``tempfile``: ``O_CREAT | O_EXCL``, or a private folder
  of mode 0700) in the target's folder, then rename it over the target (``os.replace``, atomic
  on one file system): a reader sees the old file or the new one, and a link put in the way
  is replaced, never written through. The new file gets the old file's permission bits, or
  the usual ``0o666 & ~umask``.
- A character device (``/dev/null``, ``/dev/full``) is written in place, as a terminal would be;
  it is never replaced.

A bottom module (standard library and :mod:`pdr.errors` only), so that every stage shares one copy.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import stat
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path

from pdr.errors import ConfigError

__all__ = ["OutputRefused", "check_output", "write_text", "write_bytes", "output_path", "file_id"]

PathLike = str | os.PathLike


class OutputRefused(ConfigError):
    """An output path that must not be written: a link, a folder, one of the inputs (exit 2 in the CLI)."""


def file_id(path: PathLike) -> tuple[int, int] | None:
    """``(st_dev, st_ino)`` of the file ``path`` names (links followed); None when there is none."""
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        return None
    return st.st_dev, st.st_ino


def _named(path: Path, option: str | None) -> str:
    return f"{option} {path}" if option else str(path)


def _kind(mode: int) -> str:
    return ("a folder" if stat.S_ISDIR(mode) else "a FIFO" if stat.S_ISFIFO(mode) else
            "a socket" if stat.S_ISSOCK(mode) else "a block device" if stat.S_ISBLK(mode) else
            "not a regular file")


def _inside(path: Path, folder: Path) -> bool:
    """True when ``path`` (resolved) lies inside the folder ``folder`` (resolved)."""
    try:
        rp = os.path.normcase(os.path.realpath(path))
        rf = os.path.normcase(os.path.realpath(folder))
    except (OSError, ValueError):
        return False
    return os.path.isdir(rf) and rp.startswith(rf.rstrip(os.sep) + os.sep)


def check_output(path: PathLike, inputs: Iterable[PathLike | None] = (), option: str | None = None) -> os.stat_result | None:
    r"""Refuse an output path that must not be written; its ``lstat`` (None when it does not exist yet).

    Parameters
    ----------
    path : path
        The file to write.
    inputs : paths
        What the command reads (recordings, plans, calibrations, configs...); None entries skipped.
    option : str, optional
        The CLI option the path came from, named in the message (``"--out"``).

    Raises
    ------
    OutputRefused
        ``path`` is a symbolic link, a folder, a FIFO, socket or block device, the same file as an
        input (same device and inode), or inside an input folder.

    Examples
    --------
    >>> import os, tempfile
    >>> d = tempfile.mkdtemp()
    >>> src = os.path.join(d, "walk.csv"); _ = open(src, "w").write("t_s\n")
    >>> os.symlink(src, os.path.join(d, "out.json"))
    >>> check_output(os.path.join(d, "out.json"), [], "--out")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    pdr.safe_files.OutputRefused: --out .../out.json: an existing symbolic link; refusing to write through it ...
    """
    p = Path(path)
    where = _named(p, option)
    try:
        st = os.lstat(p)
    except FileNotFoundError:
        st = None
    except (OSError, ValueError) as e:
        raise OutputRefused(f"{where}: cannot be written: {getattr(e, 'strerror', None) or e}") from None
    target = file_id(p) if st is not None else None  # a link followed: onto an input is said as such
    ins = [Path(q) for q in inputs if q is not None and str(q) != ""]
    for q in ins:
        if target is not None and (stat.S_ISREG(st.st_mode) or stat.S_ISLNK(st.st_mode)) and file_id(q) == target:
            raise OutputRefused(f"{where}: refusing to write over the input {q}")
    if st is not None and stat.S_ISLNK(st.st_mode):
        raise OutputRefused(f"{where}: an existing symbolic link; refusing to write through it "
                            f"(remove it or choose another name)")
    if st is not None and not (stat.S_ISREG(st.st_mode) or stat.S_ISCHR(st.st_mode)):
        raise OutputRefused(f"{where}: expected a regular file to write, found {_kind(st.st_mode)}")
    for q in ins:
        if _inside(p, q):
            raise OutputRefused(f"{where}: refusing to write into the input folder {q}")
    return st


def _umask() -> int:
    """The process's umask (read, not changed, where /proc says it)."""
    try:
        with open("/proc/self/status", encoding="ascii", errors="replace") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    old = os.umask(0o022)
    os.umask(old)
    return old


def _mode(st: os.stat_result | None) -> int:
    if st is not None and stat.S_ISREG(st.st_mode):
        return stat.S_IMODE(st.st_mode)
    return 0o666 & ~_umask()


def _temp_prefix(p: Path) -> str:
    return "." + p.name[:80] + "."


def _write_device(p: Path, data: bytes) -> None:
    """Write into a character device in place (``/dev/null``); an error names it (``/dev/full``: disk full)."""
    try:
        fd = os.open(p, os.O_WRONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NOCTTY", 0))
        with os.fdopen(fd, "wb") as f:
            f.write(data)
    except OSError as e:
        raise OSError(e.errno, e.strerror, str(p)) from None


def write_bytes(path: PathLike, data: bytes, inputs: Iterable[PathLike | None] = (), option: str | None = None) -> Path:
    """Write ``data`` to ``path``: a new temporary file in its folder, renamed over it.

    Raises
    ------
    OutputRefused
        See :func:`check_output`.
    OSError
        The folder cannot be written, the disk is full...
    """
    p = Path(path)
    st = check_output(p, inputs, option)
    if st is not None and stat.S_ISCHR(st.st_mode):
        _write_device(p, data)
        return p
    fd, tmp = tempfile.mkstemp(prefix=_temp_prefix(p), suffix=".tmp", dir=p.parent if str(p.parent) else ".")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            if hasattr(os, "fchmod"):
                os.fchmod(f.fileno(), _mode(st))
        check_output(p, inputs, option)
        os.replace(tmp, p)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return p


def write_text(path: PathLike, text: str, inputs: Iterable[PathLike | None] = (), option: str | None = None) -> Path:
    """Write ``text`` (UTF-8) to ``path`` as :func:`write_bytes` does."""
    return write_bytes(path, text.encode("utf-8"), inputs, option)


@contextlib.contextmanager
def output_path(path: PathLike, inputs: Iterable[PathLike | None] = (), option: str | None = None) -> Iterator[Path]:
    """A path to give a writer that wants a file name (matplotlib, zipfile); renamed to ``path`` when it is done.

    The path yielded has ``path``'s name, in a new private folder (mode 0700, unpredictable name)
    inside ``path``'s folder, so no one else can put a link in its way; when the block ends
    without an exception, the file is checked and renamed over ``path`` and the folder removed.
    On an exception nothing is left behind and ``path`` is untouched.

    Examples
    --------
    >>> import os, tempfile
    >>> d = tempfile.mkdtemp()
    >>> with output_path(os.path.join(d, "fig.svg")) as tmp:
    ...     _ = tmp.write_text("<svg/>")
    >>> sorted(os.listdir(d))
    ['fig.svg']
    """
    p = Path(path)
    inputs = list(inputs)
    check_output(p, inputs, option)
    folder = tempfile.mkdtemp(prefix=_temp_prefix(p), suffix=".tmp", dir=p.parent if str(p.parent) else ".")
    tmp = Path(folder) / p.name
    try:
        yield tmp
        st = check_output(p, inputs, option)
        if not tmp.is_file() or tmp.is_symlink():
            raise OutputRefused(f"{_named(p, option)}: the writer left no file to move into place")
        if st is not None and stat.S_ISCHR(st.st_mode):
            _write_device(p, tmp.read_bytes())
        else:
            os.chmod(tmp, _mode(st))
            os.replace(tmp, p)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
