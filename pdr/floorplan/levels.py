"""The levels of a floor plan, and which one a ``level=`` (``--level``) names.

A venue (IMDF, or pdr's schema with a ``levels`` list) identifies a level by its id, its
ordinal (0 = ground, −1 = the first basement) and its name (IMDF: a name and a short name), and
only the id need be unique: a real export had two levels of ordinal 0, one of them with no
units, and two levels both named "1". The rules:

- A level with nothing walkable (no walkable unit, room, corridor, hall or space) is skipped
  with a warning; the plan loads when any level has something.
- Default: the walkable level of ordinal 0, else the lowest walkable one (with a warning when
  several walkable levels share ordinal 0).
- ``level=`` names a level by its id (exact; ids are unique), else by a name, a short name or
  its ordinal written as a number (``"1"``, ``"-1"``). When that matches several levels, the one
  with walkable area is taken if exactly one has it; otherwise it is refused with a message
  listing the candidates (id, ordinal, name), so that one can be given by its id.

Examples
--------
>>> lv = [Level("a", 0.0, "Ground floor", "G"), Level("b", 0.0, "1", "1", walkable=False),
...       Level("c", 1.0, "Floor 1", "1")]
>>> choose_level(lv, "1", "venue")[0].id  # "1" names b and c; only c has walkable area
'c'
>>> choose_level(lv, None, "venue")[0].id
'a'
>>> level_keys(lv)
{'a': 'G', 'c': '1'}
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from pdr.errors import FloorPlanError

__all__ = ["Level", "choose_level", "level_keys", "sort_levels"]


@dataclass(frozen=True)
class Level:
    """One level of a venue.

    Attributes
    ----------
    id : str
        The source's identifier (IMDF feature id, pdr ``levels[].id``): unique.
    ordinal : float or None
        Vertical order, 0 = ground, −1 = the first basement (IMDF ``ordinal``); None when the
        source gives none.
    name : str
        The full name ("Ground floor"; IMDF ``name``), "" when there is none.
    short_name : str
        The short name ("G"; IMDF ``short_name``), "" when there is none.
    walkable : bool
        Whether the level has anything walkable; a level without is skipped (with a warning).
    """

    id: str
    ordinal: float | None
    name: str = ""
    short_name: str = ""
    walkable: bool = True

    @property
    def label(self) -> str:
        """What the level is called in displays: the short name, else the name, else the id."""
        return self.short_name or self.name or self.id

    def describe(self) -> str:
        """``id 'a' (ordinal 0, name 'Ground floor', short name 'G')`` for messages."""
        bits = [f"ordinal {self.ordinal:g}" if self.ordinal is not None else "no ordinal"]
        if self.name and self.name != self.id:
            bits.append(f"name {self.name!r}")
        if self.short_name and self.short_name not in (self.name, self.id):
            bits.append(f"short name {self.short_name!r}")
        return f"id {self.id!r} ({', '.join(bits)})"

    def matches(self, want: str) -> bool:
        """Whether ``want`` is this level's name, short name, or its ordinal written as a number."""
        if want and want in (self.name, self.short_name):
            return True
        try:
            number = float(want)
        except ValueError:
            return False
        return self.ordinal is not None and math.isfinite(number) and number == self.ordinal


def sort_levels(levels: Sequence[Level]) -> list[Level]:
    """Lowest first (by ordinal; levels without one last), the source's order among equals."""
    return sorted(levels, key=lambda lv: (lv.ordinal is None, lv.ordinal if lv.ordinal is not None else 0.0))


def _listed(levels: Sequence[Level]) -> str:
    return "; ".join(lv.describe() for lv in levels)


def choose_level(levels: Sequence[Level], want: str | None, label: str) -> tuple[Level | None, list[str]]:
    """The level ``want`` names (see the module docstring for the rules), and the warnings.

    Parameters
    ----------
    levels : sequence of Level
        Every level of the source, lowest first (:func:`sort_levels`).
    want : str or None
        An id, a name, a short name or an ordinal; None for the default level.
    label : str
        The plan's file, for messages.

    Returns
    -------
    level : Level or None
        None when the source has no levels (and ``want`` is None).
    warnings : list of str
        One per skipped level (nothing walkable), and one when the default is one of several
        walkable levels of ordinal 0.

    Raises
    ------
    FloorPlanError
        ``want`` names no level, only levels with nothing walkable, or several walkable levels
        (the message lists the candidates); no level has anything walkable.
    """
    warnings = [f"{label}: level {lv.describe()} skipped: nothing walkable on it" for lv in levels if not lv.walkable]
    if not levels:
        if want is not None:
            raise FloorPlanError(f"{label}: no level {want!r}: the plan has no levels")
        return None, warnings
    usable = [lv for lv in levels if lv.walkable]
    if not usable:
        raise FloorPlanError(f"{label}: empty plan: expected something walkable on some level, found nothing on "
                             f"the {len(levels)} levels ({_listed(levels)})")
    if want is None:
        zero = [lv for lv in usable if lv.ordinal == 0]
        if len(zero) > 1:
            warnings.append(f"{label}: {len(zero)} walkable levels share ordinal 0 ({_listed(zero)}); loaded "
                            f"{zero[0].id!r}; choose another with --level ID")
        return (zero or usable)[0], warnings
    want = str(want)
    by_id = [lv for lv in levels if lv.id == want]
    found = by_id or [lv for lv in levels if lv.matches(want)]
    if not found:
        raise FloorPlanError(f"{label}: no level {want!r}: expected the id, name, short name or ordinal of one "
                             f"of the levels: {_listed(levels)}")
    walk = [lv for lv in found if lv.walkable]
    if len(walk) == 1:
        return walk[0], warnings
    if not walk:
        what = "the level" if len(found) == 1 else f"the {len(found)} levels"
        raise FloorPlanError(f"{label}: level {want!r}: nothing walkable on {what} it names ({_listed(found)}); "
                             f"levels with walkable area: {_listed(usable)}")
    raise FloorPlanError(f"{label}: level {want!r} is ambiguous: it names {len(walk)} levels with walkable area: "
                         f"{_listed(walk)}; choose one by its id (e.g. --level {walk[0].id})")


def level_keys(levels: Sequence[Level]) -> dict[str, str]:
    """For each walkable level (by id), the shortest name that :func:`choose_level` resolves to it.

    Its short name, name or ordinal where that names it alone (or names it and only empty
    levels besides), else its id: what ``FloorPlan.levels`` lists, so that every entry can be
    given back as ``level=``.
    """
    out = {}
    for lv in levels:
        if not lv.walkable:
            continue
        out[lv.id] = lv.id
        ordinal = f"{lv.ordinal:g}" if lv.ordinal is not None else ""
        for key in (lv.label, lv.name, lv.short_name, ordinal):
            if not key:
                continue
            try:
                if choose_level(levels, key, "")[0] is lv:
                    out[lv.id] = key
                    break
            except FloorPlanError:
                continue
    return out
