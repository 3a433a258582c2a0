"""Zip archives read safely: limits on the inflated size, the inflation ratio and the member count.

A zip's directory declares each member's inflated size before a byte is inflated, and a small
archive can declare (or hide behind a false declaration) gigabytes of highly compressible data:
a *decompression bomb* (a 6 MB Sensor Logger export that inflates to 3 GB of CSV). Every zip
pdr reads (Sensor Logger exports, the own ``*.pdr.zip``, IMDF zips) is opened with
:class:`SafeZip`, which

1. **refuses before inflating**: more members than ``max_members`` (counted from the archive's
   end record before its directory is parsed); a member that declares more than
   ``max_inflated_mb``, or more than ``max_ratio`` times its compressed size (members that
   declare at most :data:`RATIO_FLOOR_BYTES` are exempt from the ratio); members to be read that
   declare more than ``max_inflated_mb`` in all;
2. **enforces the limits while inflating**, since a declaration can lie: a member is inflated in
   chunks of :data:`CHUNK_BYTES` and reading stops as soon as its real size exceeds its
   declared size, or the bytes inflated from the archive exceed ``max_inflated_mb``;
3. **holds one copy**: a member is inflated into one buffer of its declared size
   (:meth:`SafeZip.read`), or streamed to the parser (:meth:`SafeZip.open`).

The limits (:class:`ZipLimits`) come from the environment, so that every command honours them:
``PDR_MAX_INFLATED_MB`` (default 2000 MB of inflated data per archive),
``PDR_MAX_INFLATION_RATIO`` (default 200× per member) and ``PDR_MAX_ZIP_MEMBERS`` (default
10000). Every refusal names the file, the member, the limit and the variable that raises it.
"""

from __future__ import annotations

import io
import os
import zipfile
import zlib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

from pdr.errors import ConfigError, PdrInputError

__all__ = [
    "CHUNK_BYTES",
    "ENV_MAX_INFLATED_MB",
    "ENV_MAX_MEMBERS",
    "ENV_MAX_RATIO",
    "RATIO_FLOOR_BYTES",
    "ZIP_ERRORS",
    "SafeZip",
    "ZipLimits",
    "declared_entries",
]

#: Environment variables that raise the limits (read each time an archive is opened).
ENV_MAX_INFLATED_MB = "PDR_MAX_INFLATED_MB"
ENV_MAX_RATIO = "PDR_MAX_INFLATION_RATIO"
ENV_MAX_MEMBERS = "PDR_MAX_ZIP_MEMBERS"

#: Members that declare at most this many inflated bytes are exempt from the ratio limit (a
#: small file of one repeated byte compresses 1000×, harmlessly).
RATIO_FLOOR_BYTES = 1_000_000

#: Bytes inflated per read; the most a lying member can inflate beyond its declaration.
CHUNK_BYTES = 1 << 20

#: What a damaged zip archive can raise from :mod:`zipfile` (beyond BadZipFile: an unsupported
#: version or compression, an "encrypted" flag, a truncated member, a broken deflate stream).
ZIP_ERRORS = (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError, RuntimeError, OSError, ValueError)

_MB = 1_000_000


@dataclass(frozen=True)
class ZipLimits:
    """What a zip archive may inflate to before pdr refuses it.

    Attributes
    ----------
    max_inflated_mb : float
        Inflated data per archive, megabytes (10⁶ bytes): every member declared, and the
        members read, in all. ``PDR_MAX_INFLATED_MB``.
    max_ratio : float
        Inflated size / compressed size of one member (members declaring at most
        :data:`RATIO_FLOOR_BYTES` are exempt). ``PDR_MAX_INFLATION_RATIO``.
    max_members : int
        Members listed in the archive's directory. ``PDR_MAX_ZIP_MEMBERS``.

    Examples
    --------
    >>> ZipLimits.from_env({"PDR_MAX_INFLATED_MB": "5000"}).max_inflated_mb
    5000.0
    >>> ZipLimits().max_ratio, ZipLimits().max_members
    (200.0, 10000)
    """

    max_inflated_mb: float = 2000.0
    max_ratio: float = 200.0
    max_members: int = 10_000

    @property
    def max_inflated_bytes(self) -> int:
        """``max_inflated_mb`` in bytes."""
        return int(self.max_inflated_mb * _MB)

    @classmethod
    def from_env(cls, environ: Mapping[str, str] | None = None) -> ZipLimits:
        """The limits, each from its environment variable where set, else the default.

        Raises
        ------
        ConfigError
            A variable that is not a number > 0 (a whole number for ``PDR_MAX_ZIP_MEMBERS``).
        """
        env = os.environ if environ is None else environ
        d = cls()

        def num(var: str, default: float, what: str, whole: bool = False) -> float:
            raw = env.get(var)
            if raw is None or not raw.strip():
                return default
            try:
                v = float(raw)
            except ValueError:
                v = float("nan")
            if not (v > 0 and v != float("inf")) or (whole and v != int(v)):
                raise ConfigError(f"{var}={raw!r}: expected {'a whole number' if whole else 'a number'} > 0 "
                                  f"({what}), found {raw!r}")
            return v

        return cls(
            max_inflated_mb=num(ENV_MAX_INFLATED_MB, d.max_inflated_mb, "megabytes of inflated data per archive"),
            max_ratio=num(ENV_MAX_RATIO, d.max_ratio, "inflated size / compressed size of a member"),
            max_members=int(num(ENV_MAX_MEMBERS, d.max_members, "members per archive", whole=True)),
        )


def _size(n: int) -> str:
    """``512 bytes``, ``65.2 kB``, ``67.1 MB`` (powers of 10)."""
    return f"{n} bytes" if n < 1000 else f"{n / 1000:.1f} kB" if n < _MB else f"{n / _MB:.1f} MB"


def _raise_hint(var: str, now: float) -> str:
    return f"if the archive is trusted, raise the limit with the environment variable {var} (now {now:g})"


def declared_entries(path: str | Path) -> int | None:
    """The member count an archive's end record declares, read without parsing its directory.

    The end-of-central-directory record (and its ZIP64 form) within the last 64 kB of the
    file; None when there is none (:mod:`zipfile` then says what is wrong).
    """
    with open(path, "rb") as f:
        f.seek(0, io.SEEK_END)
        size = f.tell()
        back = min(size, 22 + 65535)
        f.seek(size - back)
        tail = f.read(back)
        i = tail.rfind(b"PK\x05\x06")
        if i < 0 or len(tail) - i < 22:
            return None
        n = int.from_bytes(tail[i + 10 : i + 12], "little")
        j = i - 20
        if n == 0xFFFF and j >= 0 and tail[j : j + 4] == b"PK\x06\x07":
            f.seek(int.from_bytes(tail[j + 8 : j + 16], "little"))
            rec = f.read(56)
            if len(rec) == 56 and rec[:4] == b"PK\x06\x06":
                n = int.from_bytes(rec[32:40], "little")
    return n


class _Member(io.RawIOBase):
    """A member opened for reading that stops at its declared size and the archive's budget."""

    def __init__(self, owner: SafeZip, info: zipfile.ZipInfo) -> None:
        super().__init__()
        self.owner, self.info = owner, info
        self.n = 0
        try:
            self.f = owner.zip.open(info)
        except ZIP_ERRORS as e:
            raise owner.inflate_error(info.filename, e) from None

    def readable(self) -> bool:
        return True

    def read(self, size: int = -1) -> bytes:
        """Up to ``size`` inflated bytes (all that are left when ``size`` < 0), in chunks."""
        if size is None or size < 0:
            parts = []
            while chunk := self.read(CHUNK_BYTES):
                parts.append(chunk)
            return b"".join(parts)
        try:
            data = self.f.read(min(size, CHUNK_BYTES))
        except ZIP_ERRORS as e:
            raise self.owner.inflate_error(self.info.filename, e) from None
        self.n += len(data)
        self.owner.count(self.info, self.n, len(data))
        return data

    def readinto(self, b: bytearray | memoryview) -> int:  # type: ignore[override]
        data = self.read(len(b))
        b[: len(data)] = data
        return len(data)

    def close(self) -> None:
        if not self.closed:
            self.f.close()
        super().close()


class SafeZip:
    """A zip archive opened for reading under :class:`ZipLimits` (see the module docstring).

    Parameters
    ----------
    path : str or Path
        The archive.
    error : type of PdrInputError
        What a refusal raises (``TraceError`` for recordings, ``FloorPlanError`` for plans).
    limits : ZipLimits, optional
        Default :meth:`ZipLimits.from_env`.

    Raises
    ------
    PdrInputError (the ``error`` class)
        More members than ``limits.max_members``.
    zipfile.BadZipFile, OSError, ...
        Not a readable zip (one of :data:`ZIP_ERRORS`; the caller says what it expected).

    Examples
    --------
    >>> import tempfile, zipfile
    >>> p = Path(tempfile.mkdtemp()) / "a.zip"
    >>> with zipfile.ZipFile(p, "w", zipfile.ZIP_DEFLATED) as z:
    ...     z.writestr("zeros.bin", bytes(10_000_000))
    >>> with SafeZip(p) as z:
    ...     z.check(["zeros.bin"])  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    pdr.errors.PdrInputError: ...a.zip: member 'zeros.bin' declares 10.0 MB inflated from 9.7 kB (...× its
    compressed size), more than the limit of 200× per member; refused before inflating ...
    """

    def __init__(self, path: str | Path, error: type[PdrInputError] = PdrInputError,
                 limits: ZipLimits | None = None) -> None:
        self.path = Path(path)
        self.error = error
        self.limits = ZipLimits.from_env() if limits is None else limits
        self.inflated = 0
        n = declared_entries(self.path)
        if n is not None:
            self._check_count(n, "before reading its directory")
        self.zip = zipfile.ZipFile(self.path)
        try:
            self._check_count(len(self.zip.infolist()), "")
        except PdrInputError:
            self.zip.close()
            raise

    # -- context manager ------------------------------------------------------------------------
    def __enter__(self) -> SafeZip:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the archive."""
        self.zip.close()

    # -- members --------------------------------------------------------------------------------
    def names(self) -> list[str]:
        """Member names, in the archive's order."""
        return self.zip.namelist()

    def getinfo(self, name: str) -> zipfile.ZipInfo:
        """The directory entry of a member; KeyError when there is none."""
        return self.zip.getinfo(name)

    def check(self, names: Iterable[str]) -> None:
        """Refuse, before inflating any of them, members that declare more than the limits.

        Parameters
        ----------
        names : iterable of str
            The members the reader will inflate (names not in the archive are skipped).

        Raises
        ------
        PdrInputError (the ``error`` class)
            A member over the size or ratio limit, or the members over the size limit in all.
        """
        total = 0
        for name in names:
            try:
                info = self.zip.getinfo(name)
            except KeyError:
                continue
            self._check_member(info)
            total += info.file_size
        lim = self.limits
        if total > lim.max_inflated_bytes:
            raise self.error(
                f"{self.path}: the members to read declare {_size(total)} inflated in all, more than the limit of "
                f"{lim.max_inflated_mb:g} MB per archive; refused before inflating (a decompression bomb?); "
                + _raise_hint(ENV_MAX_INFLATED_MB, lim.max_inflated_mb))

    def open(self, name: str) -> io.RawIOBase:
        """A member as a binary stream (for a parser that reads in pieces, e.g. ``numpy.lib.format``).

        Raises
        ------
        KeyError
            No such member.
        PdrInputError (the ``error`` class)
            Over a limit (before or while inflating), or damaged.
        """
        info = self.zip.getinfo(name)
        self._check_member(info)
        return _Member(self, info)

    def read(self, name: str) -> bytearray:
        """A member's inflated bytes, in one buffer of its declared size (no other copy).

        Raises
        ------
        KeyError
            No such member.
        PdrInputError (the ``error`` class)
            Over a limit (before or while inflating), or damaged (e.g. a CRC that does not match).
        """
        info = self.zip.getinfo(name)
        self._check_member(info)
        lim = self.limits
        if self.inflated + info.file_size > lim.max_inflated_bytes:
            raise self._over_budget(info.filename, "the members read so far and this one declare "
                                    f"{_size(self.inflated + info.file_size)} inflated in all")
        buf = bytearray(info.file_size)
        view = memoryview(buf)
        pos = 0
        with _Member(self, info) as f:
            while pos < len(buf):
                k = f.readinto(view[pos:])
                if k == 0:
                    break
                pos += k
            # one more read: past the declared size there must be nothing (and zipfile checks the CRC)
            f.read(1)
        view.release()
        del buf[pos:]
        return buf

    # -- checks ---------------------------------------------------------------------------------
    def count(self, info: zipfile.ZipInfo, member_bytes: int, new_bytes: int) -> None:
        """Account for ``new_bytes`` inflated from ``info`` (``member_bytes`` so far); refuse past a limit."""
        self.inflated += new_bytes
        if member_bytes > info.file_size:
            raise self.error(
                f"{self.path}: member {info.filename!r} inflates to more than the {_size(info.file_size)} the "
                f"archive's directory declares (a damaged or crafted archive); stopped inflating after "
                f"{_size(member_bytes)}")
        if self.inflated > self.limits.max_inflated_bytes:
            raise self._over_budget(info.filename, f"the inflated data reached {_size(self.inflated)}")

    def inflate_error(self, name: str, e: BaseException) -> PdrInputError:
        """The error for a member that zipfile cannot inflate."""
        why = f"{type(e).__name__}: {e}"
        if "CRC" in str(e):
            why += " (its data do not match the archive's directory: a damaged or crafted archive)"
        return self.error(f"{self.path}: member {name!r} cannot be inflated: {why}")

    def _over_budget(self, name: str, what: str) -> PdrInputError:
        lim = self.limits
        return self.error(
            f"{self.path}: member {name!r}: {what}, more than the limit of {lim.max_inflated_mb:g} MB per archive; "
            f"stopped before inflating more (a decompression bomb?); " + _raise_hint(ENV_MAX_INFLATED_MB, lim.max_inflated_mb))

    def _check_count(self, n: int, when: str) -> None:
        lim = self.limits
        if n > lim.max_members:
            raise self.error(
                f"{self.path}: the archive lists {n} members, more than the limit of {lim.max_members}; refused"
                f"{' ' + when if when else ''}; " + _raise_hint(ENV_MAX_MEMBERS, lim.max_members))

    def _check_member(self, info: zipfile.ZipInfo) -> None:
        lim = self.limits
        size, packed = info.file_size, info.compress_size
        if size > lim.max_inflated_bytes:
            raise self.error(
                f"{self.path}: member {info.filename!r} declares {_size(size)} inflated, more than the limit of "
                f"{lim.max_inflated_mb:g} MB per archive; refused before inflating (a decompression bomb?); "
                + _raise_hint(ENV_MAX_INFLATED_MB, lim.max_inflated_mb))
        ratio = size / max(packed, 1)
        if size > RATIO_FLOOR_BYTES and ratio > lim.max_ratio:
            raise self.error(
                f"{self.path}: member {info.filename!r} declares {_size(size)} inflated from {_size(packed)} "
                f"({ratio:.0f}× its compressed size), more than the limit of {lim.max_ratio:g}× per member; refused "
                f"before inflating (a decompression bomb?); " + _raise_hint(ENV_MAX_RATIO, lim.max_ratio))
