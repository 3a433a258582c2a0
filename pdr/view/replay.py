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

import dataclasses
import html
import json
import math
import re
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from pdr.errors import ConfigError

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

#: Colours of the tracks, by kind; compared tracks take :data:`COMPARE_COLOURS` in turn.
TRACK_COLOURS = {"truth": "#222222", "dead-reckoning": "#1f6fd1", "map-match": "#1a9e3f"}
COMPARE_COLOURS = ("#e8590c", "#9c36b5", "#c2255c", "#0c8599", "#a07a00", "#5c7cfa")
#: A walk whose points lie beyond the plan's extent by more than this share of it is "outside".
OUTSIDE_MARGIN = 0.10


@dataclass(frozen=True)
class ReplayTrack:
    """One track of a walk as the page draws it.

    Attributes
    ----------
    label : str
        Legend text (``truth``, ``dead reckoning``, ``heading=compass``...).
    kind : str
        ``truth``, ``dead-reckoning``, ``map-match`` or ``compare``.
    colour : str
        CSS colour.
    t_s : (K,) float
        Times of the polyline's points, s (the truth's clock).
    xy_m : (K, 2) float
        The walker's positions at ``t_s``, map metres; linear in time between them.
    floor : (K,) float or None
        Level ordinal of each point (None: drawn on every level).
    step_t_s, heading_deg, heading_sigma_deg, disturbed : (M,) arrays or None
        Per step: its end time, its heading (deg clockwise from the frame's +y), its 1-σ
        accuracy (deg) and whether the compass was disturbed; None for the truth.
    metrics : dict
        ``mean_m``, ``p75_m`` (None without truth), ``steps``, ``heading_reference``, ``calibration``.
    """

    label: str
    kind: str
    colour: str
    t_s: np.ndarray
    xy_m: np.ndarray
    floor: np.ndarray | None = None
    step_t_s: np.ndarray | None = None
    heading_deg: np.ndarray | None = None
    heading_sigma_deg: np.ndarray | None = None
    disturbed: np.ndarray | None = None
    metrics: dict = field(default_factory=dict)


@dataclass(frozen=True)
class ReplayWalk:
    """One trace of the page: its tracks, its plan's levels and where it starts.

    Attributes
    ----------
    name : str
        Shown in the walk picker (the trace's path).
    tracks : tuple of ReplayTrack
        The truth first when there is one.
    levels : tuple of FloorPlan
        The plan's levels, lowest first (empty: no plan).
    ordinals : tuple of float
        Each level's ordinal.
    start_level : int
        Index in ``levels`` of the level shown first.
    warnings : tuple of str
        Shown on the page (and printed by ``pdr replay``): a walk outside its plan...
    """

    name: str
    tracks: tuple[ReplayTrack, ...]
    levels: tuple = ()
    ordinals: tuple[float, ...] = ()
    start_level: int = 0
    warnings: tuple[str, ...] = ()

    @property
    def t_range_s(self) -> tuple[float, float]:
        """First and last time of any track, s."""
        t = [tr.t_s for tr in self.tracks if tr.t_s.size]
        if not t:
            return 0.0, 0.0
        return float(min(a[0] for a in t)), float(max(a[-1] for a in t))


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


def plan_levels(fp: Any) -> tuple[tuple, tuple[float, ...], int]:
    """Every level of a floor plan's source, their ordinals and the index of ``fp``'s own level.

    A plan of one level is itself; a plan of several is read whole by
    :func:`pdr.floorplan.load_venue` (one map frame).
    """
    if fp is None:
        return (), (), 0
    if len(fp.levels) < 2:
        ords = [lv.ordinal for lv in fp.level_info if lv.id == fp.level_id]
        return (fp,), (float(ords[0]) if ords and ords[0] is not None else 0.0,), 0
    from pdr.floorplan import load_venue

    venue = load_venue(fp.source)
    names = venue.names
    start = names.index(fp.level) if fp.level in names else 0
    return tuple(venue.levels), tuple(float(o) for o in venue.ordinals), start


def _step_flags(a: np.ndarray | None, n: int, dtype: Any) -> np.ndarray | None:
    if a is None:
        return None
    a = np.asarray(a, dtype=dtype)
    return a if a.shape == (n,) else None


def _calibration_text(res: Any) -> str:
    """What corrected the magnetometer: the (online) calibration and whether it was used, else the stream."""
    info = res.info
    cal = info.get("calibration")
    mag = str(info.get("magnetometer") or "")
    if isinstance(cal, dict):
        method = str(cal.get("method") or "?")
        return f"{method} (online)" if cal.get("used", True) else f"{method} refused; {mag or 'none'} used"
    if info.get("heading_source") == "gyro":
        return "none (gyroscope heading)"
    return {"os": "the phone's own (OS stream)", "raw-minus-os-bias": "raw minus the OS bias",
            "raw": "none (raw)"}.get(mag, mag or "none")


def _track_of(label: str, kind: str, colour: str, res: Any, trace: Any, fp: Any, name: str) -> ReplayTrack:
    """A :class:`ReplayTrack` of a pipeline result, with its metrics against the truth when there is one."""
    t, xy = res.timed_polyline()
    n = len(res)
    floor = None
    if res.floor is not None and n:
        # each point's floor: that of the step it ends (the start: the first step's)
        k = np.clip(np.searchsorted(np.asarray(res.t_s), t, side="left"), 0, n - 1)
        floor = np.asarray(res.floor, dtype=np.float64)[k]
    metrics: dict[str, Any] = {"steps": n, "heading_reference": res.heading_reference,
                               "calibration": _calibration_text(res), "mean_m": None, "p75_m": None}
    if trace.truth is not None and len(trace.truth) and (trace.truth.has_xy or trace.truth.has_latlon):
        from pdr.pipeline.evaluate import evaluate_one

        st = evaluate_one(trace, res, fp, name).stats
        metrics.update(mean_m=st.get("mean_m"), p75_m=st.get("p75_m"))
    return ReplayTrack(
        label=label, kind=kind, colour=colour, t_s=t, xy_m=xy, floor=floor,
        step_t_s=np.asarray(res.t_s, dtype=np.float64),
        # reference "none" (an accelerometer alone): no direction to draw
        heading_deg=np.full(n, np.nan) if res.heading_reference == "none" else np.asarray(res.heading_deg, float),
        heading_sigma_deg=_step_flags(res.heading_sigma_deg, n, np.float64),
        disturbed=_step_flags(res.disturbed, n, bool),
        metrics=metrics,
    )


def _outside_warning(name: str, levels: tuple, xy: np.ndarray) -> str | None:
    """A warning when most of a walk lies beyond its plan's extent (plus :data:`OUTSIDE_MARGIN`)."""
    if not levels or xy.size == 0:
        return None
    b = np.array([lv.bounds for lv in levels])
    x0, y0, x1, y1 = b[:, 0].min(), b[:, 1].min(), b[:, 2].max(), b[:, 3].max()
    pad = OUTSIDE_MARGIN * max(x1 - x0, y1 - y0, 1.0)
    out = ~((xy[:, 0] >= x0 - pad) & (xy[:, 0] <= x1 + pad) & (xy[:, 1] >= y0 - pad) & (xy[:, 1] <= y1 + pad))
    share = float(np.mean(out))
    if share <= 0.5:
        return None
    return (f"{name}: expected the walk on the floor plan {levels[0].source} (x {x0:.0f}..{x1:.0f} m, "
            f"y {y0:.0f}..{y1:.0f} m), found {100 * share:.0f}% of its points beyond it; drawn anyway")


def replay_walk(
    name: str,
    trace: Any,
    results: list[tuple[str, str, Any]],
    fp: Any = None,
) -> ReplayWalk:
    """The page model of one trace: its truth (when it has one) and its tracks.

    Parameters
    ----------
    name : str
        The walk's name on the page (its file).
    trace : Trace
        The recording (its truth is drawn; without one the tracks are drawn alone).
    results : list of (label, kind, TrackResult)
        The tracks: kind ``dead-reckoning``, ``map-match`` or ``compare`` (the first dead
        reckoning's compass-disturbed steps are marked along the time slider).
    fp : FloorPlan, optional
        The plan the tracks are in (all its levels are drawn).

    Returns
    -------
    ReplayWalk
        With a warning when the walk lies outside the plan (it is drawn all the same).

    Raises
    ------
    ConfigError
        No track given.
    """
    from pdr.errors import PdrInputError
    from pdr.position.track import truth_xy

    if not results:
        raise ConfigError(f"{name}: expected at least one track to replay, found none")
    warnings: list[str] = []
    try:
        levels, ordinals, start = plan_levels(fp)
    except PdrInputError as e:  # degrade: the walk's own level alone
        levels, ordinals, start = (fp,), (0.0,), 0
        warnings.append(f"{name}: the other levels of the plan are not drawn: {e}")
    tracks: list[ReplayTrack] = []
    tr = trace.truth
    if tr is not None and len(tr) and (tr.has_xy or tr.has_latlon):
        tt, txy, _, _ = truth_xy(trace, fp)
        fl = np.asarray(tr.floor, dtype=np.float64) if tr.floor is not None else None
        tracks.append(ReplayTrack("truth", "truth", TRACK_COLOURS["truth"], np.asarray(tt, float), txy, fl,
                                  metrics={"steps": int(tr.events["step_t_s"].size) if "step_t_s" in tr.events
                                           else None}))
    n_cmp = 0
    for label, kind, res in results:
        if kind == "compare":
            colour = COMPARE_COLOURS[n_cmp % len(COMPARE_COLOURS)]
            n_cmp += 1
        else:
            colour = TRACK_COLOURS.get(kind, "#555555")
        tracks.append(_track_of(label, kind, colour, res, trace, fp, name))
    if levels and tracks[0].floor is not None and tracks[0].floor.size and ordinals:
        o = tracks[0].floor[0]
        if np.isfinite(o) and o in ordinals:
            start = ordinals.index(float(o))
    if len(levels) < 2:  # one level: every point is on it
        tracks = [dataclasses.replace(tr, floor=None) for tr in tracks]
    warnings += [w for w in [_outside_warning(name, levels, tracks[0].xy_m)] if w]
    return ReplayWalk(name, tuple(tracks), levels, ordinals, start, tuple(warnings))


# --------------------------------------------------------------------------- SVG of the plan


def _num(v: float) -> str:
    s = f"{v:.2f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def _ring_d(coords: np.ndarray) -> str:
    pts = [f"{_num(x)} {_num(-y)}" for x, y in coords[:-1, :2]]
    return "M" + "L".join(pts) + "Z" if pts else ""


def _polygon_d(geom: Any) -> str:
    from shapely import get_parts

    out = []
    for poly in get_parts(geom):
        if poly.geom_type != "Polygon" or poly.is_empty:
            continue
        out += [_ring_d(np.asarray(r.coords)) for r in (poly.exterior, *poly.interiors)]
    return "".join(out)


def _segments_d(seg: np.ndarray) -> str:
    return "".join(f"M{_num(a[0])} {_num(-a[1])}L{_num(b[0])} {_num(-b[1])}" for a, b in seg)


def plan_svg(fp: Any, plan_index: int, level_index: int) -> str:
    """SVG of one level: a ``<g class="level">`` with the walkable area, walls, doors, columns, room names.

    The group is hidden (``display="none"``) until the page shows it; coordinates are map metres
    with y negated (SVG's y points down); names are escaped.
    """
    parts = [f'<g class="level" data-plan="{plan_index}" data-level="{level_index}" display="none">',
             f'<path class="walkable" fill-rule="evenodd" d="{_polygon_d(fp.walkable)}"/>']
    if len(fp.walls):
        parts.append(f'<path class="walls" d="{_segments_d(np.asarray(fp.walls))}"/>')
    if fp.doors:
        parts.append(f'<path class="doors" d="{_segments_d(np.array([[d.a_xy, d.b_xy] for d in fp.doors]))}"/>')
    if fp.columns:
        d = "".join(f"M{_num(c.x_m - r)} {_num(-c.y_m - r)}h{_num(2 * r)}v{_num(2 * r)}h{_num(-2 * r)}Z"
                    for c in fp.columns for r in [max(float(c.radius_m), 0.15)])
        parts.append(f'<path class="columns" d="{d}"/>')
    if len(fp.rooms) <= 60:
        for r in fp.rooms:
            if r.kind in ("column", "obstacle") or r.polygon.area <= 4.0:
                continue
            p = r.polygon.representative_point()
            parts.append(f'<text class="room" x="{_num(p.x)}" y="{_num(-p.y)}">{html.escape(r.name)}</text>')
    parts.append("</g>")
    return "".join(parts)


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
                i = plans[key]
                svg += [plan_svg(lv, i, j) for j, lv in enumerate(w.levels)]
                b = np.array([lv.bounds for lv in w.levels])
                plan_meta.append({
                    "name": w.levels[0].name, "north_deg": float(w.levels[0].map_north_deg),
                    "levels": [{"name": lv.level or lv.name, "ordinal": o} for lv, o in zip(w.levels, w.ordinals,
                                                                                            strict=True)],
                    "bounds": [round(float(v), 2) for v in (b[:, 0].min(), b[:, 1].min(), b[:, 2].max(),
                                                            b[:, 3].max())],
                })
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
    fills = {"TITLE": html.escape(title), "PLANS": "".join(svg), "DATA": json_for_script(data)}
    return re.sub(r"@@PDR_(TITLE|PLANS|DATA)@@", lambda m: fills[m.group(1)], _page_template())


def write_replay(path: str | Path, walks: list[ReplayWalk] | tuple[ReplayWalk, ...], title: str = "pdr replay",
                 tol_m: float = 0.02) -> Path:
    """Write :func:`render_replay` to ``path`` (UTF-8); returns the path."""
    path = Path(path)
    path.write_text(render_replay(walks, title, tol_m), encoding="utf-8")
    return path
