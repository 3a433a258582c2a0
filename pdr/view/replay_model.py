"""The replay page's model: a walk and its tracks (:class:`ReplayWalk`, :class:`ReplayTrack`) from the pipeline's results.

:func:`replay_walk` builds one; :mod:`pdr.view.replay` (the page) re-exports these names, and its
docstring states the frames and clocks.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pdr.errors import ConfigError

__all__ = [
    "COMPARE_COLOURS",
    "OUTSIDE_MARGIN",
    "ReplayTrack",
    "ReplayWalk",
    "TRACK_COLOURS",
    "plan_levels",
    "replay_walk",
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
