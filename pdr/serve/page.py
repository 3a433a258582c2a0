"""The live page of ``pdr serve``: the replay page's plan view in a live mode (:func:`render_live_page`).

One HTML page with everything inline (style, script, the plan as SVG; no CDN, no request but its
own WebSocket): it opens ``/live`` on its own host (with ``?token=`` from the page's own URL when
the server requires one) and draws what the server's ``state`` messages say: every session's
walker and track so far, the followed one with its heading cone (half-width ``accuracy_deg``,
red while the compass is disturbed), its step count, heading and reference, a notice of lost
messages (``gaps``, ``last_gap``), and the connection's state (it reconnects with a growing
wait, 0.5 s to 10 s). Without a plan it draws a metric grid and fits the view to the track.

Every string from the server (session and device ids, warnings) is set as text
(``textContent``), never as markup. The page exposes ``window.pdrLive`` for scripts and tests
(``ready``, ``status()``, ``sessions()``, ``choose(id)``, ``walker()``, ``state(id)``...; see
``docs/serve-page.md``). Map frame and heading as the replay page's (:mod:`pdr.view.replay`):
x east, y north on the drawing (drawn at ``(x, −y)``), heading clockwise from the map's +y.
"""

from __future__ import annotations

import html
from importlib import resources
from typing import Any

from pdr.view.plan_view import fill_page, plan_data
from pdr.view.replay import json_for_script
from pdr.view.replay_model import plan_levels

__all__ = ["LIVE_PATH", "render_live_page"]

#: The WebSocket path the page connects to, on the page's own host.
LIVE_PATH = "/live"


def _start_level(levels: tuple, start: int, level: str | None) -> int:
    names = [lv.level or lv.name for lv in levels]
    return names.index(level) if level is not None and level in names else start


def render_live_page(plan: Any, level: str | None, token_required: bool, title: str = "pdr serve") -> str:
    """The live page: ``plan`` (every level of its source) as inline SVG, the script that follows ``/live``.

    Parameters
    ----------
    plan : FloorPlan or None
        The plan the walks are drawn on (:func:`pdr.floorplan.load_floorplan`); None: a metric grid.
    level : str or None
        The level shown first (a name of ``plan.levels``); None: the plan's own level.
    token_required : bool
        Whether the server checks a token: the page then passes its own URL's ``token`` query
        parameter on to the WebSocket.
    title : str
        The page's title (escaped).

    Returns
    -------
    str
        The page (UTF-8 text).
    """
    levels, ordinals, start = plan_levels(plan)
    svg, plans = "", []
    if levels:
        svg, meta = plan_data(levels, ordinals, 0)
        plans = [meta]
    data = {"version": 1, "plans": plans, "level": _start_level(levels, start, level),
            "token_required": bool(token_required), "live_path": LIVE_PATH}
    return fill_page(resources.files("pdr.serve").joinpath("live_page.html").read_text(encoding="utf-8"),
                     {"TITLE": html.escape(title), "PLANS": svg, "DATA": json_for_script(data)})
