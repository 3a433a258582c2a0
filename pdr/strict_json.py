"""Strict JSON out and careful JSON in.

Out: a non-finite float (NaN, ±inf) is written as ``null``, never as ``NaN``; every command's JSON
and the study's ``results.json`` go through :func:`dumps_json`. In: :func:`read_json_file` and
:func:`loads_json` read the small JSON files a user gives (calibrations, profiles), refusing what
is not a regular file, too large, not UTF-8 or not JSON, with one error naming the file;
:func:`read_text_file` is that reading for any small text file (the study's TOML config too). A bottom
module (it imports only :mod:`pdr.errors`), so that the library and the CLI share one copy.
"""

from __future__ import annotations

import json
import math
import os
import stat
from pathlib import Path
from typing import Any

from pdr.errors import ConfigError

__all__ = ["dumps_json", "strict_json", "loads_json", "read_json_file", "read_text_file", "MAX_JSON_BYTES"]

#: Largest calibration / profile file read, bytes.
MAX_JSON_BYTES = 1_000_000


def _int_or_float(s: str) -> int | float:
    """A JSON integer: an int when short, else a float (``inf`` past 1e308), never a 4,300-digit int."""
    return int(s) if len(s) <= 30 else float(s)


def loads_json(text: str, where: str) -> Any:
    """``json.loads`` that raises :class:`~pdr.errors.ConfigError` naming ``where`` on any bad text.

    Long integers come back as floats (``inf`` when beyond the float range) so the
    caller's finiteness checks name the field; ``NaN`` / ``Infinity`` come back as
    floats for the same reason. Nesting too deep to parse is refused.
    """
    try:
        return json.loads(text, parse_int=_int_or_float)
    except json.JSONDecodeError as e:
        raise ConfigError(f"{where}: expected JSON, found invalid JSON at line {e.lineno}, column {e.colno}: {e.msg}") from None
    except RecursionError:
        raise ConfigError(f"{where}: expected JSON a few levels deep, found nesting too deep to parse") from None
    except ValueError as e:
        raise ConfigError(f"{where}: expected JSON, found invalid JSON: {e}") from None


def _kind(mode: int) -> str:
    return ("a FIFO" if stat.S_ISFIFO(mode) else "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else
            "a socket" if stat.S_ISSOCK(mode) else "a folder" if stat.S_ISDIR(mode) else "something else")


def read_text_file(path: str | Path, where: str, max_bytes: int, kind: str = "file") -> str:
    """The text of a small UTF-8 file a user gives (a config, a calibration), checked before it is read.

    The file is opened without waiting (``O_NONBLOCK``: a FIFO does not block) and must be a
    regular file (no FIFO, device such as ``/dev/zero``, socket or folder) of at most
    ``max_bytes``; its bytes must be UTF-8 with no NUL.

    Parameters
    ----------
    path : path
    where : str
        What the messages start with (the path, maybe with what it is).
    max_bytes : int
        The size cap.
    kind : str
        What the file is, in the size message (``"JSON file"``, ``"TOML study config"``).

    Raises
    ------
    ConfigError
        Not a regular file, larger than ``max_bytes``, not UTF-8, a NUL byte.
    OSError
        The file is missing or unreadable (the CLI names it).
    """
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode):
        os.close(fd)
        raise ConfigError(f"{where}: expected a regular file, found {_kind(st.st_mode)}")
    with os.fdopen(fd, "rb") as f:
        if st.st_size > max_bytes:
            raise ConfigError(f"{where}: expected a {kind} of at most {max_bytes} bytes, found {st.st_size}")
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
        raw = f.read(max_bytes + 1)
    if len(raw) > max_bytes:
        raise ConfigError(f"{where}: expected a {kind} of at most {max_bytes} bytes, found more")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ConfigError(f"{where}: expected UTF-8 text, found byte 0x{raw[e.start]:02x} at offset {e.start}") from None
    nul = text.find("\0")
    if nul >= 0:
        line = text.count("\n", 0, nul) + 1
        raise ConfigError(f"{where}: expected text, found a NUL byte on line {line}")
    return text


def read_json_file(path: str | Path, what: str) -> tuple[Any, str]:
    """Read a small UTF-8 JSON file (a calibration, a profile); returns (value, where).

    ``where`` is ``"PATH"`` (or ``"PATH: what"``), to prefix the caller's errors.

    Raises
    ------
    ConfigError
        Not a regular file, larger than :data:`MAX_JSON_BYTES`, not UTF-8, not JSON
        (:func:`read_text_file`).
    """
    p = Path(path)
    where = f"{p}: {what}" if what else str(p)
    text = read_text_file(p, where, MAX_JSON_BYTES, "JSON file")
    return loads_json(text, where), where


def strict_json(v: Any) -> Any:
    """``v`` with every non-finite float (NaN, ±inf) replaced by None, for strict JSON.

    Dicts, lists and tuples are walked (tuples become lists); other values are kept.

    Examples
    --------
    >>> strict_json({"a": [1.0, float("nan")], "b": float("-inf"), "c": "NaN"})
    {'a': [1.0, None], 'b': None, 'c': 'NaN'}
    """
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, dict):
        return {k: strict_json(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [strict_json(x) for x in v]
    return v


def dumps_json(obj: Any, **kwargs: Any) -> str:
    """``json.dumps(obj, **kwargs)`` as strict JSON: a non-finite float is written as ``null``.

    The common case (every number finite) is one ``json.dumps`` call; only an object
    that holds a NaN or an infinity is walked by :func:`strict_json` and dumped again.

    Parameters
    ----------
    obj : JSON-able
        Dicts, lists, str, int, float, bool, None.
    **kwargs
        Passed to :func:`json.dumps` (``indent``, ``ensure_ascii``...); ``allow_nan`` is
        always False.

    Returns
    -------
    str
        The JSON text, which ``json.loads`` reads with no ``NaN`` / ``Infinity`` constant.

    Examples
    --------
    >>> dumps_json({"x_m": float("nan"), "y_m": [1.5, float("inf")]})
    '{"x_m": null, "y_m": [1.5, null]}'
    """
    kwargs["allow_nan"] = False
    try:
        return json.dumps(obj, **kwargs)
    except ValueError:  # "Out of range float values are not JSON compliant"
        return json.dumps(strict_json(obj), **kwargs)
