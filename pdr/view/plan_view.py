"""The plan view shared by the replay page and the live page: its markup, style and script, the plan's data.

A page template holds ``@@PDR_PLAN_CSS@@`` (in its ``<style>``), ``@@PDR_STAGE@@`` (the map: the plan's
SVG groups, the tracks and walkers, the north arrow, the scale bar, the zoom buttons) and
``@@PDR_PLAN_JS@@`` (in its ``<script>``: ``pdrPlanView(...)``, the view box, zoom and pan, the grid, the
walker with its heading cone); :func:`fill_page` puts them in, then the page's own fills.
:func:`plan_data` is one plan's SVG (:func:`~pdr.view.replay_svg.plan_svg`, one group per level) and
what the script knows of it.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from functools import cache
from importlib import resources
from typing import Any

import numpy as np

from pdr.view.replay_svg import plan_svg

__all__ = ["fill_page", "plan_data", "plan_view_parts"]

_PLACEHOLDER = re.compile(r"@@PDR_([A-Z_]+)@@")


@cache
def plan_view_parts() -> dict[str, str]:
    """The shared markup (``STAGE``), style (``PLAN_CSS``) and script (``PLAN_JS``) of the plan view."""
    files = resources.files("pdr.view")
    return {name: files.joinpath(f).read_text(encoding="utf-8").rstrip("\n")
            for name, f in (("STAGE", "plan_view.html"), ("PLAN_CSS", "plan_view.css"), ("PLAN_JS", "plan_view.js"))}


def fill_page(template: str, fills: Mapping[str, str]) -> str:
    """``template`` with the plan view's parts, then every ``@@PDR_NAME@@`` replaced by ``fills[NAME]``.

    Each pass replaces in one sweep (a fill's own text is never scanned again), so text from the
    data (a name holding ``@@PDR_DATA@@``) stays as it is.

    Raises
    ------
    KeyError
        A placeholder with no fill.
    """
    parts = plan_view_parts()
    text = _PLACEHOLDER.sub(lambda m: parts.get(m.group(1), m.group(0)), template)
    return _PLACEHOLDER.sub(lambda m: fills[m.group(1)], text)


def plan_data(levels: Sequence[Any], ordinals: Sequence[float], plan_index: int) -> tuple[str, dict]:
    """One plan's SVG groups and its description for the page's script.

    Parameters
    ----------
    levels : sequence of FloorPlan
        The plan's levels, one map frame (:func:`~pdr.view.replay_model.plan_levels`).
    ordinals : sequence of float
        Each level's ordinal.
    plan_index : int
        The plan's index in the page (the groups' ``data-plan``).

    Returns
    -------
    svg : str
        One ``<g class="level">`` per level, hidden.
    meta : dict
        ``name``, ``north_deg`` (the plan's ``map_north_deg``), ``levels`` (``name``, ``ordinal``) and
        ``bounds`` (x0, y0, x1, y1 over the levels, m).
    """
    svg = "".join(plan_svg(lv, plan_index, j) for j, lv in enumerate(levels))
    b = np.array([lv.bounds for lv in levels])
    meta = {
        "name": levels[0].name, "north_deg": float(levels[0].map_north_deg),
        "levels": [{"name": lv.level or lv.name, "ordinal": o} for lv, o in zip(levels, ordinals, strict=True)],
        "bounds": [round(float(v), 2) for v in (b[:, 0].min(), b[:, 1].min(), b[:, 2].max(), b[:, 3].max())],
    }
    return svg, meta
