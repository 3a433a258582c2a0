"""Strict JSON out and careful JSON in.

Out: a non-finite float (NaN, ±inf) is written as ``null``, never as ``NaN``; every command's JSON
and the study's ``results.json`` go through :func:`dumps_json`. In: :func:`read_json_file` and
:func:`loads_json` read the small JSON files a user gives (calibrations, profiles), refusing what
is not a regular file, too large, not UTF-8 or not JSON, with one error naming the file. A bottom
module (it imports only :mod:`pdr.errors`), so that the library and the CLI share one copy.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from pdr.errors import ConfigError

__all__ = ["dumps_json", "strict_json", "loads_json", "read_json_file", "MAX_JSON_BYTES"]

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


def read_json_file(path: str | Path, what: str) -> tuple[Any, str]:
    """Read a small UTF-8 JSON file (a calibration, a profile); returns (value, where).

    ``where`` is ``"PATH"`` (or ``"PATH: what"``), to prefix the caller's errors.

    Raises
    ------
    ConfigError
        Not a regular file, larger than :data:`MAX_JSON_BYTES`, not UTF-8, not JSON.
    """
    p = Path(path)
    where = f"{p}: {what}" if what else str(p)
    if p.exists() and not p.is_file():
        raise ConfigError(f"{where}: expected a regular file, found something else")
    with p.open("rb") as f:
        raw = f.read(MAX_JSON_BYTES + 1)
    if len(raw) > MAX_JSON_BYTES:
        raise ConfigError(f"{where}: expected a JSON file of at most {MAX_JSON_BYTES} bytes, found more")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ConfigError(f"{where}: expected UTF-8 text, found byte 0x{raw[e.start]:02x} at offset {e.start}") from None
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
