"""A walk replayed on its floor plan: the page model and the one self-contained HTML page.

:func:`replay_walk` turns one trace and its tracks (:class:`~pdr.position.track.TrackResult` of the
pipeline: dead reckoning, map matching, other pipeline choices) into a :class:`ReplayWalk`;
:func:`render_replay` writes any number of walks into one HTML page that works offline with
nothing beside it: the plan as inline SVG (one group per level), the data as inline JSON
(``<script type="application/json">``, every ``<`` in it written as a JSON escape), the script inline (no
CDN, no server, no request of any kind).

Frames and clocks
-----------------
Positions are map metres (x right, y up; the SVG draws ``(x, −y)``); headings are degrees
clockwise from the frame's +y axis, the frame the track was built in (a ``grid`` heading is the
map's); times are the clock of the trace's truth (as :class:`~pdr.position.track.TrackResult`), stored
relative to the walk's first time ``t0_s``. The page places the walker on a track by linear
interpolation in time of the track's :meth:`~pdr.position.track.TrackResult.timed_polyline`, which is
:meth:`~pdr.position.track.TrackResult.position_at`; the truth walker interpolates the truth.

Size
----
Every polyline is thinned by :func:`simplify_timed` (time-aware Douglas–Peucker: a point is
dropped only when interpolating in time between the kept ones moves the walker by less than
``tol_m``), and numbers are rounded (1 cm, 1 ms, 0.1°): an hour's walk at 100 Hz gives a page of
about 1 MB.

The page exposes its state for scripts and tests as ``window.pdrReplay`` (``ready``,
``setTime(t_s)``, ``walkerPositions()``, ``level()``, ``setLevel(name)``, ``setWalk(i)``...; see
``docs/replay.md``).
"""

from __future__ import annotations

import html
import json
import math
from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from pdr.errors import ConfigError
from pdr.view.plan_view import fill_page, plan_data
from pdr.view.replay_model import TRACK_COLOURS, ReplayTrack, ReplayWalk, plan_levels, replay_walk
from pdr.view.replay_svg import plan_svg

__all__ = [
    "TRACK_COLOURS",
    "ReplayTrack",
    "ReplayWalk",
    "simplify_timed",
    "plan_levels",
    "replay_walk",
    "plan_svg",
    "render_replay",
    "write_replay",
    "json_for_script",
]


_CHUNK = 512


def simplify_timed(t_s: np.ndarray, xy_m: np.ndarray, tol_m: float, keep: np.ndarray | None = None) -> np.ndarray:
    """Indices of the points to keep so that the walker moves by at most ``tol_m``.

    Time-aware Douglas–Peucker (the synchronised Euclidean distance): a point ``i`` between
    kept points ``a < i < b`` may go when the position interpolated linearly in time,
    ``p_a + (t_i − t_a) / (t_b − t_a) (p_b − p_a)``, is within ``tol_m`` of ``p_i``. So the
    walker the page interpolates between the kept points is within ``tol_m`` of the one
    interpolated between all of them, at every time.

    Parameters
    ----------
    t_s : (K,) float
        Non-decreasing times, s.
    xy_m : (K, 2) float
        Positions, m.
    tol_m : float
        Largest displacement allowed, m (≥ 0).
    keep : (K,) bool, optional
        Points kept whatever their displacement (e.g. where the floor changes).

    Returns
    -------
    (J,) int
        Increasing indices, the first and the last point always among them.

    Examples
    --------
    >>> t = np.arange(5.0)
    >>> simplify_timed(t, np.column_stack([t, 0 * t]), 0.01).tolist()   # uniform motion: ends only
    [0, 4]
    >>> simplify_timed(t, np.array([[0, 0], [1, 0], [1, 0], [1, 0], [2, 0.0]]), 0.01).tolist()
    [0, 1, 3, 4]
    """
    t = np.asarray(t_s, dtype=np.float64)
    x, y = (np.ascontiguousarray(c, dtype=np.float64) for c in np.asarray(xy_m, dtype=np.float64).T)
    n = t.size
    if n <= 2:
        return np.arange(n)
    forced = np.flatnonzero(keep) if keep is not None else np.zeros(0, dtype=int)
    # every CHUNK-th point kept too (one extra point in CHUNK): the splits stay shallow
    anchors = np.unique(np.r_[0, forced, np.arange(0, n, _CHUNK), n - 1]).astype(int)
    kept = np.zeros(n, dtype=bool)
    kept[anchors] = True
    # breadth first: each round splits every open segment at its farthest point (what the
    # recursive algorithm does, one level of it per round, vectorized over the segments)
    j = np.flatnonzero(~kept)  # the points of the segments still open, in order
    while j.size:
        ki = np.flatnonzero(kept)
        pos = np.searchsorted(ki, j)
        a, b = ki[pos - 1], ki[pos]
        dt = t[b] - t[a]
        w = np.divide(t[j] - t[a], dt, out=np.zeros(j.size), where=dt > 0)
        d = np.hypot(x[j] - x[a] - w * (x[b] - x[a]), y[j] - y[a] - w * (y[b] - y[a]))
        new_seg = np.r_[True, a[1:] != a[:-1]]
        seg = np.cumsum(new_seg) - 1
        seg_max = np.maximum.reduceat(d, np.flatnonzero(new_seg))
        split = seg_max > tol_m
        cand = np.flatnonzero((d == seg_max[seg]) & split[seg])
        if not cand.size:
            break
        first = cand[np.r_[True, seg[cand][1:] != seg[cand][:-1]]]  # the earliest farthest point
        kept[j[first]] = True
        j = j[split[seg] & ~kept[j]]
    return np.flatnonzero(kept)


# --------------------------------------------------------------------------- the page


def json_for_script(obj: Any) -> str:
    r"""JSON text safe inside ``<script type="application/json">``: ``<``, ``>``, ``&`` escaped.

    Examples
    --------
    >>> json_for_script({"name": "</script><b>"})
    '{"name":"\\u003c/script\\u003e\\u003cb\\u003e"}'
    """
    text = json.dumps(obj, separators=(",", ":"), allow_nan=False, ensure_ascii=False)
    return (text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")
            .replace("\u2028", "\\u2028").replace("\u2029", "\\u2029"))


def _rounded(a: np.ndarray | None, decimals: int) -> list | None:
    if a is None:
        return None
    a = np.round(np.asarray(a, dtype=np.float64), decimals)
    if decimals == 0:
        return [None if not math.isfinite(v) else int(v) for v in a.tolist()]
    return [v if math.isfinite(v) else None for v in a.tolist()]


def _track_json(tr: ReplayTrack, t0: float, tol_m: float) -> dict:
    xy = np.asarray(tr.xy_m, dtype=np.float64)
    t = np.asarray(tr.t_s, dtype=np.float64)
    keep = None
    if tr.floor is not None and tr.floor.size > 1:
        ch = np.flatnonzero(np.diff(tr.floor) != 0)
        keep = np.zeros(t.size, dtype=bool)
        keep[ch] = keep[ch + 1] = True
    idx = simplify_timed(t, xy, tol_m, keep)
    d: dict[str, Any] = {
        "label": tr.label, "kind": tr.kind, "colour": tr.colour,
        "t": _rounded(t[idx] - t0, 3), "x": _rounded(xy[idx, 0], 2), "y": _rounded(xy[idx, 1], 2),
        "f": _rounded(tr.floor[idx], 2) if tr.floor is not None else None,
        "metrics": {k: (round(v, 3) if isinstance(v, float) and math.isfinite(v) else
                        (None if isinstance(v, float) else v)) for k, v in tr.metrics.items()},
    }
    if tr.step_t_s is not None:
        d["st"] = _rounded(tr.step_t_s - t0, 3)
        d["sh"] = _rounded(tr.heading_deg, 1)
        d["ss"] = _rounded(tr.heading_sigma_deg, 1)
        d["sd"] = _rounded(tr.disturbed.astype(float), 0) if tr.disturbed is not None else None
    return d


def _disturbed_spans(tr: ReplayTrack, t0: float) -> list[list[float]]:
    """The compass-disturbed stretches of a track, [[start, end], ...] s from ``t0`` (merged)."""
    if tr.disturbed is None or tr.step_t_s is None or not tr.disturbed.any():
        return []
    st = tr.step_t_s
    begin = np.r_[tr.t_s[0] if tr.t_s.size else st[0], st[:-1]]
    spans: list[list[float]] = []
    for i in np.flatnonzero(tr.disturbed):
        a, b = float(begin[i] - t0), float(st[i] - t0)
        if spans and a <= spans[-1][1] + 1e-9:
            spans[-1][1] = b
        else:
            spans.append([a, b])
    return [[round(a, 3), round(b, 3)] for a, b in spans]


def _page_template() -> str:
    return resources.files("pdr.view").joinpath("replay_page.html").read_text(encoding="utf-8")


def render_replay(walks: list[ReplayWalk] | tuple[ReplayWalk, ...], title: str = "pdr replay",
                  tol_m: float = 0.02) -> str:
    """The HTML page of ``walks``: plans as inline SVG, data as inline JSON, the script inline.

    Parameters
    ----------
    walks : sequence of ReplayWalk
        At least one; walks on the same plan share its SVG.
    title : str
        The page's title (escaped).
    tol_m : float
        Largest displacement of a walker by the thinning of the polylines, m (:func:`simplify_timed`).

    Returns
    -------
    str
        The page.

    Raises
    ------
    ConfigError
        No walk given.
    """
    if not walks:
        raise ConfigError("replay: expected at least one walk, found none")
    plans: dict[tuple, int] = {}
    plan_meta: list[dict] = []
    svg: list[str] = []
    data_walks = []
    for w in walks:
        p = None
        if w.levels:
            key = tuple((lv.source, lv.level) for lv in w.levels)
            if key not in plans:
                plans[key] = len(plan_meta)
                group, meta = plan_data(w.levels, w.ordinals, plans[key])
                svg.append(group)
                plan_meta.append(meta)
            p = plans[key]
        t0, t1 = w.t_range_s
        primary = next((tr for tr in w.tracks if tr.kind == "dead-reckoning"),
                       next((tr for tr in w.tracks if tr.kind != "truth"), None))
        data_walks.append({
            "name": w.name, "plan": p, "level": int(w.start_level), "t0": t0, "duration": round(t1 - t0, 3),
            "tracks": [_track_json(tr, t0, tol_m) for tr in w.tracks],
            "disturbed": _disturbed_spans(primary, t0) if primary is not None else [],
            "warnings": list(w.warnings),
        })
    data = {"version": 1, "title": title, "plans": plan_meta, "walks": data_walks}
    return fill_page(_page_template(), {"TITLE": html.escape(title), "PLANS": "".join(svg),
                                        "DATA": json_for_script(data)})


def write_replay(path: str | Path, walks: list[ReplayWalk] | tuple[ReplayWalk, ...], title: str = "pdr replay",
                 tol_m: float = 0.02, inputs: Sequence[str | Path | None] = ()) -> Path:
    """Write :func:`render_replay` to ``path`` (UTF-8); returns the path.

    Written by :func:`pdr.safe_files.write_text`: a symbolic link at ``path``, or ``path`` being
    one of ``inputs``, is refused (:class:`~pdr.safe_files.OutputRefused`); the page replaces
    the old file in one rename.
    """
    from pdr.safe_files import write_text

    return write_text(path, render_replay(walks, title, tol_m), inputs)
