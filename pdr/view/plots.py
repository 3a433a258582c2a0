"""Pictures: a floor plan, a track on it against the truth, error over time, error CDF.

Matplotlib is imported inside the functions (no pyplot, no global state): with ``ax=None`` each
function makes a new :class:`matplotlib.figure.Figure` (Agg canvas), so it works headless.
Every function returns the artists it drew (tests check artists, not pixels); the figure is
``artists[...].figure`` or ``ax.figure``. Save with :func:`save_figure` (PNG, SVG or PDF by
extension). Map frame: metres, x right, y up, with a north arrow for ``map_north_deg``.

A track is drawn zoomed to the walk (its and its truth's extent plus a margin) with the plan
around it, or (``zoom=False``) with the whole plan in view; steps that cross a wall are
highlighted by a pale band under the track line (one collection, counted in the legend), so
that the track stays readable however many there are. Legends sit outside the data (below the
axes, under the x label); times run from the recording's start. Colours are the Okabe–Ito palette
(:data:`PALETTE`: distinguishable with every common colour-vision deficiency). Figures made here
use constrained layout and are saved with ``bbox_inches="tight"``, so tick labels, axis labels,
titles and legends stay inside the picture.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from pdr.view.figure_files import check_figure_path, check_output_dir, save_figure

if TYPE_CHECKING:
    from pdr.floorplan import FloorPlan

__all__ = [
    "new_axes", "plot_floorplan", "plot_track", "plot_match", "walk_view", "plot_error_time", "plot_error_cdf", "save_figure",
    "check_figure_path", "check_output_dir", "legend_outside", "PALETTE",
]

#: Okabe & Ito (2008), "Color Universal Design": the lines of every figure, in this order.
PALETTE = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#F0E442", "#000000")
TRUTH_COLOUR, TRACK_COLOUR = "#0072B2", "#D55E00"


def legend_outside(ax: Any, **kw: Any) -> Any:
    """The axes' legend below its data, under the x label (constrained layout makes room), or None without labels."""
    handles, labels = ax.get_legend_handles_labels()
    if not handles:
        return None
    return ax.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, -0.13), borderaxespad=0.0,
                     ncol=min(3, len(handles)), fontsize=kw.pop("fontsize", 7), frameon=False, **kw)


def new_axes(figsize: tuple[float, float] = (8.0, 6.0), nrows: int = 1, ncols: int = 1) -> Any:
    """A new Figure (Agg canvas, no pyplot) and its axes (one Axes, or an array of them)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=True)
    return axes


def _ring_path(geom: Any) -> Any:
    """A matplotlib Path of a (multi)polygon with holes (exterior CCW, holes CW)."""
    from matplotlib.path import Path as MPath
    from shapely import get_parts
    from shapely.geometry.polygon import orient

    verts, codes = [], []
    for poly in get_parts(geom):
        if poly.geom_type != "Polygon" or poly.is_empty:
            continue
        poly = orient(poly, 1.0)
        for ring in (poly.exterior, *poly.interiors):
            c = np.asarray(ring.coords)[:, :2]
            verts.append(c)
            codes.append(np.r_[MPath.MOVETO, np.full(len(c) - 2, MPath.LINETO), MPath.CLOSEPOLY])
    if not verts:
        return MPath(np.zeros((1, 2)), [MPath.MOVETO])
    return MPath(np.concatenate(verts), np.concatenate(codes).astype(np.uint8))


def plot_floorplan(
    ax: Any = None,
    fp: FloorPlan | None = None,
    *,
    rooms: bool = True,
    doors: bool = True,
    columns: bool = True,
    north_arrow: bool = True,
    title: str | None = None,
) -> dict[str, Any]:
    """Draw a floor plan: walkable area, walls, doors, columns, room names and a north arrow.

    Parameters
    ----------
    ax : matplotlib Axes, optional
        Where to draw; None makes a new figure.
    fp : FloorPlan
        The plan, map metres.
    rooms, doors, columns, north_arrow : bool
        Which layers to draw. The north arrow points to *true* north in the map frame
        (azimuth ``−map_north_deg`` from the map's +y axis); it is drawn in the axes' top-right
        corner, so it stays in view whatever the limits.
    title : str, optional
        Axes title (default: the plan's name and level).

    Returns
    -------
    dict
        ``"walkable"`` PathPatch, ``"walls"`` LineCollection, and where drawn ``"doors"``
        LineCollection, ``"columns"`` PathCollection, ``"labels"`` list of Text (clipped to the
        axes), ``"north"`` Annotation.

    Notes
    -----
    The limits are the plan's bounds plus 3 %, with equal aspect.
    """
    from matplotlib.collections import LineCollection
    from matplotlib.patches import PathPatch

    if fp is None:
        raise TypeError("plot_floorplan() needs a FloorPlan")
    if ax is None:
        ax = new_axes()
    out: dict[str, Any] = {}
    out["walkable"] = ax.add_patch(PathPatch(_ring_path(fp.walkable), facecolor="#f3f1ea", edgecolor="none", zorder=0))
    out["walls"] = ax.add_collection(LineCollection(fp.walls, colors="#333333", linewidths=1.2, zorder=2))
    if doors and fp.doors:
        seg = np.array([[d.a_xy, d.b_xy] for d in fp.doors])
        out["doors"] = ax.add_collection(LineCollection(seg, colors="#2a9d8f", linewidths=2.5, zorder=3))
    if columns and fp.columns:
        xy = np.array([[c.x_m, c.y_m] for c in fp.columns])
        col = np.where([c.steel for c in fp.columns], "#6c757d", "#c9b79c")
        out["columns"] = ax.scatter(xy[:, 0], xy[:, 1], s=14, c=col, marker="s", zorder=3)
    if rooms and len(fp.rooms) <= 60:
        out["labels"] = [
            ax.text(r.polygon.representative_point().x, r.polygon.representative_point().y, r.name,
                    fontsize=6, ha="center", va="center", color="#777777", zorder=1, clip_on=True)
            for r in fp.rooms if r.kind not in ("column", "obstacle") and r.polygon.area > 4.0
        ]
    x0, y0, x1, y1 = fp.bounds
    pad = 0.03 * max(x1 - x0, y1 - y0, 1.0)
    ax.set_xlim(x0 - pad, x1 + pad)
    ax.set_ylim(y0 - pad, y1 + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if north_arrow:
        # in the axes' top-right corner (points from it), so that it stays in view when a track
        # zooms the axes to a walk; the axes have equal aspect, so screen directions are map ones
        from matplotlib.text import OffsetFrom

        t = math.radians(-fp.map_north_deg)
        corner = OffsetFrom(ax, (0.93, 0.88), unit="points")
        half = 11.0  # points
        out["north"] = ax.annotate("N", xy=(half * math.sin(t), half * math.cos(t)), xycoords=corner,
                                   xytext=(-half * math.sin(t), -half * math.cos(t)), textcoords=corner,
                                   arrowprops={"arrowstyle": "->", "color": "#444444"}, ha="center",
                                   va="center", fontsize=8, zorder=9)
    ax.set_title(title if title is not None else fp.name + (f" — {fp.level}" if fp.level else ""))
    return out


def _finite_xy(*arrays: Any) -> np.ndarray:
    """The finite rows of some (N, 2) arrays (None skipped), stacked, shape (K, 2)."""
    parts = [np.asarray(a, dtype=float).reshape(-1, 2) for a in arrays if a is not None]
    xy = np.concatenate(parts) if parts else np.zeros((0, 2))
    return xy[np.all(np.isfinite(xy), axis=1)]


def walk_view(
    xy: Any, *, margin: float = 0.15, min_margin_m: float = 5.0
) -> tuple[float, float, float, float] | None:
    """The view of a walk: its extent plus a margin on every side, metres.

    The margin is ``max(margin * span, min_margin_m)`` with ``span`` the larger of the walk's
    width and height, the same on both axes.

    Parameters
    ----------
    xy : array_like, shape (N, 2)
        Positions, metres (non-finite rows are ignored).
    margin : float
        Fraction of the larger span added on each side.
    min_margin_m : float
        The least margin, metres (a short walk is shown with some room around it).

    Returns
    -------
    tuple of float or None
        ``(x0, y0, x1, y1)``, or None when no position is finite.

    Examples
    --------
    >>> walk_view([[0.0, 0.0], [100.0, 10.0]])
    (-15.0, -15.0, 115.0, 25.0)
    >>> walk_view([[3.0, 4.0]])
    (-2.0, -1.0, 8.0, 9.0)
    >>> walk_view(np.zeros((0, 2))) is None
    True
    """
    p = _finite_xy(xy)
    if not len(p):
        return None
    (x0, y0), (x1, y1) = p.min(axis=0), p.max(axis=0)
    pad = max(margin * max(x1 - x0, y1 - y0), min_margin_m)
    return (float(x0 - pad), float(y0 - pad), float(x1 + pad), float(y1 + pad))


def plot_track(
    ax: Any,
    fp: FloorPlan | None,
    track_xy: Any,
    truth_xy: Any = None,
    *,
    label: str = "PDR track",
    truth_label: str = "ground truth",
    mark_crossings: bool = True,
    title: str | None = None,
    zoom: bool = True,
) -> dict[str, Any]:
    """Draw a track (and its ground truth) in map metres, on a floor plan when one is given.

    The view is the walk's: the union of the track's and the truth's extent plus a margin
    (:func:`walk_view`: 15 % of the larger span, at least 5 m), with the plan drawn around it;
    the rest of the plan falls off the axes. Every track point is in view, also where the track
    leaves the plan. The aspect is equal (the axes' limits grow to fill the axes' box). Lines
    drawn on ``ax`` afterwards still widen the view (the limits autoscale from the walk's view).

    Parameters
    ----------
    ax : matplotlib Axes or None
        Where to draw; None makes a new figure (constrained layout).
    fp : FloorPlan or None
        The plan, map metres.
    track_xy : array_like, shape (N, 2)
        Estimated positions, metres.
    truth_xy : array_like, shape (M, 2), optional
        Ground-truth positions (e.g. waypoints), metres.
    label, truth_label : str
        Legend entries of the track and the truth.
    mark_crossings : bool
        With a plan, highlight the steps that cross a wall (or leave the walkable area): a pale
        red band under the truth and the track line, one collection, counted in the legend
        (``"wall crossings: 45"``).
    title : str, optional
        Axes title (default: the plan's name and level, or none without a plan).
    zoom : bool
        False shows the whole plan (its bounds, widened to every track and truth point).

    Returns
    -------
    dict
        ``"track"`` Line2D, ``"start"`` Line2D marker, optional ``"truth"`` Line2D,
        ``"crossings"`` LineCollection (one segment per crossing step, below the track line;
        empty, labelled ``"wall crossings: 0"``, when none crosses),
        ``"legend"``, and the floor plan's artists under ``"floorplan"``.

    Examples
    --------
    >>> from shapely.geometry import box
    >>> from pdr.floorplan import FloorPlan
    >>> fp = FloorPlan.from_geometry(box(0, 0, 200, 100), walls=np.array([[[5., 0.], [5., 8.]]]))
    >>> art = plot_track(None, fp, [[1, 1], [4, 1], [6, 1], [6, 3]])
    >>> art["crossings"].get_label()
    'wall crossings: 1'
    >>> art["track"].zorder > art["crossings"].zorder
    True
    """
    from matplotlib.collections import LineCollection

    xy = np.asarray(track_xy, dtype=float).reshape(-1, 2)
    truth = None if truth_xy is None else np.asarray(truth_xy, dtype=float).reshape(-1, 2)
    if ax is None:
        ax = new_axes()
    out: dict[str, Any] = {}
    if fp is not None:
        out["floorplan"] = plot_floorplan(ax, fp, title=title)
    elif title is not None:
        ax.set_title(title)
    if truth is not None:
        (out["truth"],) = ax.plot(truth[:, 0], truth[:, 1], "o-", color=TRUTH_COLOUR, ms=3, lw=1.2,
                                  label=truth_label, zorder=5)
    (out["track"],) = ax.plot(xy[:, 0], xy[:, 1], "-", color=TRACK_COLOUR, lw=1.3, label=label, zorder=6)
    if len(xy):
        (out["start"],) = ax.plot(xy[:1, 0], xy[:1, 1], "k^", ms=6, label="start", zorder=7)
    if fp is not None and mark_crossings and len(xy) > 1:
        c = fp.crossings(xy)
        seg = np.stack([xy[:-1][c], xy[1:][c]], axis=1)
        # over the plan (walls 2, doors 3), under the truth (5) and the track line (6): a halo
        out["crossings"] = ax.add_collection(
            LineCollection(seg, colors="#F0E442", linewidths=4.0, capstyle="round",
                           zorder=4.5, label=f"wall crossings: {int(c.sum())}"),
            autolim=False,
        )
    _set_view(ax, fp, xy, truth, zoom)
    out["legend"] = legend_outside(ax)
    return out


def plot_match(
    ax: Any,
    fp: FloorPlan | None,
    matched_xy: Any,
    dead_reckoned_xy: Any = None,
    truth_xy: Any = None,
    clouds: Any = (),
    *,
    title: str | None = None,
) -> dict[str, Any]:
    """Draw a map-matched track beside the dead-reckoned one, with the particle cloud at a few moments.

    Parameters
    ----------
    ax : matplotlib Axes or None
    fp : FloorPlan or None
    matched_xy : array_like, shape (N, 2)
        The matched track (start first), map metres.
    dead_reckoned_xy : array_like, shape (N, 2), optional
        The same walk dead-reckoned, map metres.
    truth_xy : array_like, shape (M, 2), optional
    clouds : sequence of (step, (K, 2) array)
        Particle clouds (:attr:`pdr.position.mapmatch.MatchReport.clouds`).
    title : str, optional

    Returns
    -------
    dict
        :func:`plot_track`'s artists, plus ``"dead_reckoned"`` (Line2D) and ``"clouds"`` (one
        PathCollection per cloud).

    Examples
    --------
    >>> art = plot_match(None, None, [[0, 0], [1, 1]], [[0, 0], [1, 2]], clouds=[(1, np.zeros((5, 2)))])
    >>> len(art["clouds"]), art["dead_reckoned"].get_label()
    (1, 'dead reckoning')
    """
    if ax is None:
        ax = new_axes()
    out: dict[str, Any] = {}
    if dead_reckoned_xy is not None:
        d = np.asarray(dead_reckoned_xy, dtype=float).reshape(-1, 2)
        (out["dead_reckoned"],) = ax.plot(d[:, 0], d[:, 1], "-", color="#8d99ae", lw=1.0, label="dead reckoning",
                                          zorder=5.5)
    out["clouds"] = []
    for i, (_step, c) in enumerate(clouds):
        c = np.asarray(c, dtype=float).reshape(-1, 2)
        out["clouds"].append(ax.scatter(c[:, 0], c[:, 1], s=2, color="#2a9d8f", alpha=0.35, zorder=4.8,
                                        label="particles (a few moments)" if i == 0 else None))
    out.update(plot_track(ax, fp, matched_xy, truth_xy, label="map matched", title=title))
    return out


def _set_view(ax: Any, fp: FloorPlan | None, xy: np.ndarray, truth: np.ndarray | None, zoom: bool) -> None:
    """Limits of :func:`plot_track`: the walk's view (or the plan's), equal aspect, autoscaled.

    The data limits are replaced by the view, and autoscaling stays on: a line drawn later
    (another run of the same walk) widens the view instead of being cut off.
    """
    view = walk_view(_finite_xy(xy, truth))
    if fp is not None and (not zoom or view is None):
        b = fp.bounds
        pad = 0.03 * max(b[2] - b[0], b[3] - b[1], 1.0)
        plan = (b[0] - pad, b[1] - pad, b[2] + pad, b[3] + pad)
        view = plan if view is None else (min(view[0], plan[0]), min(view[1], plan[1]),
                                          max(view[2], plan[2]), max(view[3], plan[3]))
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if view is None:
        return
    ax.ignore_existing_data_limits = True
    ax.update_datalim([view[:2], view[2:]])
    ax.set_autoscale_on(True)
    ax.autoscale_view()


def plot_error_time(ax: Any, t_s: Any, err_m: Any, *, label: str | None = None, t0_s: float | None = None) -> list[Any]:
    """Position error against time, metres: seconds from ``t0_s`` (the recording's start; default the first point).

    Returns
    -------
    list of Line2D
    """
    t = np.asarray(t_s, dtype=float)
    e = np.asarray(err_m, dtype=float)
    if t.shape != e.shape:
        raise ValueError(f"t_s and err_m must have the same shape, found {t.shape} and {e.shape}")
    if ax is None:
        ax = new_axes((8.0, 3.5))
    n = len(ax.get_lines())
    start = t0_s if t0_s is not None else (t[0] if len(t) else 0.0)
    lines = ax.plot(t - start, e, ".-", lw=1.0, ms=3, label=label, color=PALETTE[n % len(PALETTE)])
    ax.set_xlabel("time since the recording's start (s)" if t0_s is not None else "time since the first scored point (s)")
    ax.set_ylabel("position error (m)")
    ax.grid(True, alpha=0.3)
    if label is not None:
        legend_outside(ax)
    return lines


def plot_error_cdf(ax: Any, err_m: Any | Mapping[str, Any], *, percentiles: tuple[float, ...] = (50, 75, 95)) -> dict[str, Any]:
    """Empirical CDF of position errors, one curve per label.

    Parameters
    ----------
    ax : matplotlib Axes or None
    err_m : array_like or mapping of label -> array_like
        Errors, metres (NaNs dropped).
    percentiles : tuple of float
        Drawn as dotted horizontal guides.

    Returns
    -------
    dict
        label -> Line2D (label ``"error"`` for a bare array).
    """
    series = dict(err_m) if isinstance(err_m, Mapping) else {"error": err_m}
    if ax is None:
        ax = new_axes((6.0, 4.0))
    out: dict[str, Any] = {}
    for name, e in series.items():
        v = np.sort(np.asarray(e, dtype=float).ravel())
        v = v[np.isfinite(v)]
        p = np.arange(1, len(v) + 1) / max(len(v), 1)
        med = float(np.median(v)) if len(v) else math.nan
        (out[name],) = ax.step(v, p, where="post", label=f"{name} (median {med:.2f} m)")
    for q in percentiles:
        ax.axhline(q / 100.0, ls=":", lw=0.8, color="#999999")
    ax.set_xlabel("position error (m)")
    ax.set_ylabel("fraction of points")
    ax.set_ylim(0, 1.02)
    ax.grid(True, alpha=0.3)
    legend_outside(ax)
    return out
