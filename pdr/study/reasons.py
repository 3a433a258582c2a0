"""Refusal reasons by kind: a reason's kind and numbers (:func:`reason_parts`), and a tally of many (:func:`tally`).

Re-exported by :mod:`pdr.study.summary`, which lists the refusals of the study with them.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence

import numpy as np

__all__ = ["reason_kind", "reason_parts", "tally"]


# a number in a reason: not inside a word ("3-D" is 3, "p75" is none), a sign only at a word's start
_NUMBER = re.compile(r"(?<![\w.])[-+]?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")


def _unbracket(s: str) -> str:
    """``s`` without its bracketed details, nested ones too."""
    prev = None
    while prev != s:
        prev, s = s, re.sub(r"\([^()]*\)", "", s)
    return s


def reason_parts(reason: str) -> tuple[str, list[float]]:
    """A refusal reason's kind (:func:`reason_kind`) and its numbers, in order (one per ``#``).

    Examples
    --------
    >>> reason_parts("residual 9.5 % of the field exceeds 8 % (the data do not lie on one sphere)")
    ('residual # % of the field exceeds # %', [9.5, 8.0])
    >>> reason_parts("the flat turn spans 4.8-17.3 s of a 3-D tumble")
    ('the flat turn spans #-# s of a #-D tumble', [4.8, 17.3, 3.0])
    """
    r = re.sub(r"^.*?calibration rejected\s*(\([^)]*\))?\s*:\s*", "", reason)
    r = re.sub(r"^[^:]*\.(txt|zip|csv|json)[^:]*:\s*", "", r)
    r = re.sub(r"^(sphere|ellipsoid|conic2d|paper-[a-z-]+|gyro-hard-iron|auto|os|none):\s*", "", r)
    r = re.sub(r"\s+([,;.:])", r"\1", _unbracket(r).replace("#", ""))
    nums = [float(m.group()) for m in _NUMBER.finditer(r)]
    kind = " ".join(_NUMBER.sub("#", r).split()).strip(" ;,.")[:120]
    if not kind:
        return "refused by its quality checks", []
    return kind, nums[: kind.count("#")]


def reason_kind(reason: str) -> str:
    """A refusal reason without its numbers, file and details: what it counts under.

    Examples
    --------
    >>> reason_kind("a.txt: calibration rejected (method sphere, 100 % circle coverage): residual 12.1 % "
    ...             "of the field exceeds 8 % (the data do not lie on one sphere)")
    'residual # % of the field exceeds # %'
    """
    return reason_parts(reason)[0]


def _split_reasons(full: str) -> list[str]:
    """The reasons joined by ``"; "`` outside brackets, each once, without their bracketed details."""
    return [p for p in _unbracket(full).split(";") if p.strip()]


def _num(v: float) -> str:
    """A number as a reason would print it: 3 significant digits, no exponent in 0.001..1e6."""
    a = abs(v)
    if a >= 1000:
        return f"{v:.0f}"
    if a == 0 or a >= 0.001:
        return f"{v:.3g}"
    return f"{v:.2g}"


def _with_numbers(kind: str, numbers: Sequence[dict]) -> str:
    """A kind with each ``#`` replaced by its number's median (and range, when the walks differ).

    Examples
    --------
    >>> _with_numbers("residual # % of the field exceeds # %",
    ...               [{"median": 9.5, "min": 8.2, "max": 25.1}, {"median": 8.0, "min": 8.0, "max": 8.0}])
    'residual 9.5 (8.2–25.1) % of the field exceeds 8 %'
    """
    pieces = kind.split("#")
    out = pieces[0]
    for i, p in enumerate(pieces[1:]):
        if i < len(numbers) and numbers[i].get("median") is not None:
            s = numbers[i]
            dash = "–" if s["min"] >= 0 else " to "
            out += (_num(s["median"]) if s["min"] == s["max"] else
                    f"{_num(s['median'])} ({_num(s['min'])}{dash}{_num(s['max'])})")
        else:
            out += "?"
        out += p
    return out


def tally(reasons: Iterable[str], split: bool = True) -> dict:
    """Reasons by kind: ``{kind: {"count", "text" (the kind with its numbers), "numbers", "example"}}``.

    ``numbers`` holds, per ``#`` of the kind, the median, min and max over the reasons of that kind;
    the kinds are in decreasing count.
    """
    acc: dict[str, dict] = {}
    for full in reasons:
        for part in (_split_reasons(full) if split else [full]) or ["?"]:
            k, nums = reason_parts(part)
            slot = acc.setdefault(k, {"count": 0, "values": [], "example": full[:300]})
            slot["count"] += 1
            slot["values"].append(nums)
    out = {}
    for k, slot in sorted(acc.items(), key=lambda kv: (-kv[1]["count"], kv[0])):
        n_num = k.count("#")
        stats = []
        for j in range(n_num):
            v = np.array([x[j] for x in slot["values"] if j < len(x)], dtype=float)
            stats.append({"median": float(np.median(v)), "min": float(v.min()), "max": float(v.max())} if v.size
                         else {"median": None, "min": None, "max": None})
        out[k] = {"count": slot["count"], "text": _with_numbers(k, stats), "numbers": stats,
                  "example": slot["example"]}
    return out
