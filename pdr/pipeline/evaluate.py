"""Errors of dead-reckoned tracks against ground truth (DESIGN.md evaluation protocol).

- The track starts at the first ground-truth point; that point is not scored.
- The estimate at each later truth time is the track interpolated linearly in
  time; the error is the horizontal distance, metres.
- mean / median / P75 / P95 pool every scored point of every trace; a row per
  trace beside them. ATE = ``sqrt(mean e²)`` with no alignment.
- Drift = error at the last truth point / length of the truth polyline (%).
- RTE over 60 s: RMS over truth points i with ``t_i + 60 s ≤ t_last`` of
  ``|(p̂(t_i+60) − p̂(t_i)) − (p(t_i+60) − p(t_i))|``, truth interpolated
  linearly in time; only where the truth spans 60 s.
- IPIN score = P75 of ``e + 15 m × |floor error|`` (the track's floor per step where it has one,
  else the start floor).
- Step count error (%) where the truth has step events; heading error where
  it has dense walking-heading truth (simulated walks), on the track's north,
  against the truth at the middle of each step (at most 0.4 s before it).
- A wall crossing = a step whose segment crosses a wall or leaves the
  walkable area (:meth:`pdr.floorplan.FloorPlan.crossings`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["TraceMetrics", "Evaluation", "evaluate", "evaluate_one", "error_stats", "position_errors"]

RTE_WINDOW_S = 60.0
IPIN_FLOOR_PENALTY_M = 15.0


def error_stats(e: np.ndarray) -> dict[str, float | int | None]:
    """count, mean, median, p75, p95, max and ATE (RMS) of errors, metres.

    Non-finite errors are never dropped: they are counted in ``n`` and
    ``n_nonfinite``, and the statistics are then None (as when ``e`` is empty).
    """
    e = np.asarray(e, dtype=np.float64).ravel()
    bad = int(np.count_nonzero(~np.isfinite(e)))
    if e.size == 0 or bad:
        return {
            "n": int(e.size),
            "n_nonfinite": bad,
            "mean_m": None,
            "median_m": None,
            "p75_m": None,
            "p95_m": None,
            "max_m": None,
            "ate_m": None,
        }
    return {
        "n": int(e.size),
        "n_nonfinite": 0,
        "mean_m": float(e.mean()),
        "median_m": float(np.median(e)),
        "p75_m": float(np.percentile(e, 75)),
        "p95_m": float(np.percentile(e, 95)),
        "max_m": float(e.max()),
        "ate_m": float(np.sqrt(np.mean(e * e))),
    }


@dataclass(frozen=True)
class TraceMetrics:
    """Metrics of one trace.

    Attributes
    ----------
    name : str
    t_s : (K,) float, the scored truth times
    err_m : (K,) float, position errors at those times
    stats : dict, :func:`error_stats` of ``err_m``
    extra : dict, drift_pct, rte60_m, ipin_m, steps, heading, walls...
    track_xy : (M, 2) float, the track polyline (start first)
    truth_xy : (K+1, 2) float or None, truth positions (start first)
    """

    name: str
    t_s: np.ndarray
    err_m: np.ndarray
    stats: dict
    extra: dict = field(default_factory=dict)
    track_xy: np.ndarray | None = None
    truth_xy: np.ndarray | None = None

    def to_dict(self) -> dict:
        """JSON-ready row."""
        return {"name": self.name, **self.stats, **self.extra}


@dataclass(frozen=True)
class Evaluation:
    """Per-trace rows and pooled totals."""

    rows: tuple[TraceMetrics, ...]
    pooled: dict

    def to_dict(self) -> dict:
        """JSON-ready: ``{"traces": [...], "pooled": {...}}``."""
        return {"traces": [r.to_dict() for r in self.rows], "pooled": self.pooled}

    def table(self) -> str:
        """A plain-text table: one row per trace and the pooled totals."""
        cols = [
            ("trace", 28, lambda d: str(d["name"])[-28:]),
            ("pts", 4, lambda d: _i(d.get("n"))),
            ("mean", 6, lambda d: _f(d.get("mean_m"))),
            ("med", 6, lambda d: _f(d.get("median_m"))),
            ("P75", 6, lambda d: _f(d.get("p75_m"))),
            ("P95", 6, lambda d: _f(d.get("p95_m"))),
            ("ATE", 6, lambda d: _f(d.get("ate_m"))),
            ("RTE60", 6, lambda d: _f(d.get("rte60_m"))),
            ("drift%", 6, lambda d: _f(d.get("drift_pct"), 1)),
            ("IPIN", 6, lambda d: _f(d.get("ipin_m"))),
            ("steps", 6, lambda d: _i(d.get("steps"))),
            ("stepErr%", 8, lambda d: _f(d.get("step_count_error_pct"), 1)),
            ("hdgRMS", 6, lambda d: _f(d.get("heading_rms_deg"), 1)),
            ("walls", 5, lambda d: _i(d.get("wall_crossings"))),
        ]
        head = " ".join(f"{c[0]:>{c[1]}}" if i else f"{c[0]:<{c[1]}}" for i, c in enumerate(cols))
        lines = [head, "-" * len(head)]
        for r in self.rows:
            d = r.to_dict()
            lines.append(
                " ".join(f"{c[2](d):>{c[1]}}" if i else f"{c[2](d):<{c[1]}}" for i, c in enumerate(cols))
            )
        lines.append("-" * len(head))
        p = dict(self.pooled)
        p["name"] = f"pooled ({p.get('traces', 0)} traces)"
        lines.append(
            " ".join(f"{c[2](p):>{c[1]}}" if i else f"{c[2](p):<{c[1]}}" for i, c in enumerate(cols))
        )
        return "\n".join(lines)


def _f(v, nd: int = 2) -> str:
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.{nd}f}"


def _i(v) -> str:
    return "-" if v is None else str(int(v))


def _interp_xy(t: np.ndarray, tt: np.ndarray, xy: np.ndarray) -> np.ndarray:
    return np.column_stack([np.interp(t, tt, xy[:, 0]), np.interp(t, tt, xy[:, 1])])


def _check_finite(name: str, err: np.ndarray, est: np.ndarray, txy: np.ndarray) -> None:
    """Refuse non-finite errors (never score a subset silently).

    Raises
    ------
    TraceError
        The ground truth holds non-finite positions (bad input).
    RuntimeError
        The track holds non-finite positions (a bug: inputs are validated upstream).
    """
    bad = ~np.isfinite(err)
    if not bad.any():
        return
    from pdr.errors import TraceError

    n_truth = int(np.count_nonzero(~np.isfinite(txy).all(axis=1)))
    if n_truth:
        raise TraceError(
            f"{name}: ground truth: expected finite positions, found {n_truth} of {txy.shape[0]} non-finite"
        )
    n_est = int(np.count_nonzero(~np.isfinite(est).all(axis=1)))
    raise RuntimeError(
        f"{name}: the track has {n_est} non-finite positions at {int(bad.sum())} of {err.size} truth times"
    )


def _floor_errors(truth, result, t_s: np.ndarray) -> np.ndarray:
    """|floor error| at the scored truth points ``t_s`` (truth.t_s[1:]), in floors; 0 where unknown.

    The track's floor at a time is that of its last step before it (the first step's before the
    first); a track without floors keeps the truth's start floor.
    """
    fl = truth.floor
    if fl is None:
        return np.zeros(len(t_s))
    true_fl = fl[1:len(t_s) + 1]
    if getattr(result, "floor", None) is not None and len(result):
        k = np.clip(np.searchsorted(np.asarray(result.t_s), t_s, side="right") - 1, 0, len(result) - 1)
        est = np.asarray(result.floor, dtype=float)[k]
    else:
        est = np.full(len(t_s), fl[0])
    e = np.abs(true_fl - est)
    return np.where(np.isfinite(e), e, 0.0)


def position_errors(trace, result, floorplan=None, name: str | None = None,
                    truth: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The protocol's position errors: (truth times (K+1,), truth positions (K+1, 2), errors (K,) m at the later ones).

    The track starts at the first truth point, which is not scored; the estimate at each later
    truth time is the track interpolated in time (:meth:`pdr.position.track.TrackResult.position_at`).
    ``truth``: the trace's (times, positions) from :func:`pdr.position.track.truth_xy` when the caller
    has them already (several tracks of one trace), else read here.
    Raises :class:`pdr.errors.TraceError` where the truth has no positions or non-finite ones.
    """
    from pdr.position.track import truth_xy

    nm = name or trace.metadata.path or "trace"
    tt, txy = truth if truth is not None else truth_xy(trace, floorplan)[:2]
    est = result.position_at(tt[1:])
    err = np.hypot(*(est - txy[1:]).T) if tt.size > 1 else np.zeros(0)
    _check_finite(nm, err, est, txy)
    return tt, txy, err


def evaluate_one(trace, result, floorplan=None, name: str | None = None) -> TraceMetrics:
    """Metrics of one track against its trace's truth (positions, steps, heading, walls)."""
    from pdr.frames import angle_diff_deg

    nm = name or trace.metadata.path or "trace"
    extra: dict = {"steps": len(result)}
    tr = trace.truth
    t_sc = np.zeros(0)
    err = np.zeros(0)
    txy_all = None
    if tr is not None and len(tr) >= 1 and (tr.has_xy or tr.has_latlon):
        tt, txy, err = position_errors(trace, result, floorplan, nm)
        txy_all = txy
        t_sc = tt[1:]
        if t_sc.size:
            length = float(np.sum(np.hypot(*np.diff(txy, axis=0).T)))
            extra["truth_length_m"] = length
            extra["drift_pct"] = 100.0 * float(err[-1]) / length if length > 0 else None
            if tt[-1] - tt[0] >= RTE_WINDOW_S:
                t1 = tt[tt + RTE_WINDOW_S <= tt[-1]]
                t2 = t1 + RTE_WINDOW_S
                d_est = result.position_at(t2) - result.position_at(t1)
                d_tru = _interp_xy(t2, tt, txy) - _interp_xy(t1, tt, txy)
                extra["rte60_m"] = float(np.sqrt(np.mean(np.sum((d_est - d_tru) ** 2, axis=1))))
            else:
                extra["rte60_m"] = None
            floor_err = _floor_errors(tr, result, t_sc)
            extra["ipin_m"] = float(np.percentile(err + IPIN_FLOOR_PENALTY_M * floor_err, 75))
            if tr.floor is not None and getattr(result, "floor", None) is not None:
                extra["floor_right_pct"] = 100.0 * float(np.mean(floor_err == 0))
    if tr is not None and "step_t_s" in tr.events:
        n_true = int(tr.events["step_t_s"].shape[0])
        extra["steps_true"] = n_true
        extra["step_count_error_pct"] = 100.0 * (len(result) - n_true) / n_true if n_true else None
    if tr is not None and "walk_heading_true_deg" in tr.series and len(result) and len(tr) > 1:
        ref = result.heading_reference
        if ref in ("true", "grid"):
            truth_h = tr.series["walk_heading_true_deg"]
            if ref == "grid":
                truth_h = truth_h - float(getattr(result, "map_north_deg", None) or 0.0)
            rad = np.unwrap(np.radians(truth_h))
            # the truth at the middle of each step (the track's heading is the step's direction)
            if result.heading_t_s is not None:  # when the pipeline took each step's heading
                mid = np.asarray(result.heading_t_s)
            else:
                ts = np.asarray(result.t_s)
                gap = np.diff(ts, prepend=ts[0] - (ts[1] - ts[0] if ts.size > 1 else 0.5))
                mid = ts - np.minimum(0.5 * gap, 0.4)
            th = np.degrees(np.interp(mid, tr.t_s, rad))
            d = np.asarray(angle_diff_deg(result.heading_deg, th))
            extra["heading_mean_deg"] = float(np.mean(d))
            extra["heading_rms_deg"] = float(np.sqrt(np.mean(d * d)))
            extra["heading_median_abs_deg"] = float(np.median(np.abs(d)))
            extra["heading_p95_deg"] = float(np.percentile(np.abs(d), 95))
            extra["heading_max_deg"] = float(np.max(np.abs(d)))
    _, xy_poly = result.polyline()
    report = getattr(result, "positioner_report", None)
    if getattr(result, "floor", None) is not None and hasattr(report, "crossings"):
        # a walk over several levels: the positioner tested each step against its own level
        extra["wall_crossings"] = int(report.crossings)
        extra["wall_crossing_pct"] = 100.0 * report.crossings / max(len(result), 1)
    elif floorplan is not None and xy_poly.shape[0] >= 2:
        cr = np.asarray(floorplan.crossings(xy_poly), dtype=bool)
        extra["wall_crossings"] = int(cr.sum())
        extra["wall_crossing_pct"] = 100.0 * float(cr.mean())
    return TraceMetrics(
        name=nm, t_s=t_sc, err_m=err, stats=error_stats(err), extra=extra, track_xy=xy_poly, truth_xy=txy_all
    )


def evaluate(traces, results, floorplans=None, names=None) -> Evaluation:
    """Metrics of several tracks: a row per trace and pooled totals.

    Parameters
    ----------
    traces : sequence of Trace
    results : sequence of TrackResult (same order)
    floorplans : sequence of FloorPlan or None (or None)
    names : sequence of str, optional

    Returns
    -------
    Evaluation
    """
    traces = list(traces)
    results = list(results)
    fps = list(floorplans) if floorplans is not None else [None] * len(traces)
    nms = list(names) if names is not None else [None] * len(traces)
    rows = tuple(
        evaluate_one(tr, res, fp, nm) for tr, res, fp, nm in zip(traces, results, fps, nms, strict=True)
    )
    all_e = np.concatenate([r.err_m for r in rows]) if rows else np.zeros(0)
    pooled: dict = {"traces": len(rows), **error_stats(all_e)}
    ipin = []
    for r, tr, res in zip(rows, traces, results, strict=True):
        if r.err_m.size:
            fe = _floor_errors(tr.truth, res, r.t_s) if tr.truth is not None else np.zeros(r.err_m.size)
            ipin.append(r.err_m + IPIN_FLOOR_PENALTY_M * fe)
    pooled["ipin_m"] = float(np.percentile(np.concatenate(ipin), 75)) if ipin else None
    drifts = [r.extra["drift_pct"] for r in rows if r.extra.get("drift_pct") is not None]
    pooled["drift_pct"] = float(np.mean(drifts)) if drifts else None
    rtes = [r.extra["rte60_m"] for r in rows if r.extra.get("rte60_m") is not None]
    pooled["rte60_m"] = float(np.mean(rtes)) if rtes else None
    pooled["steps"] = int(sum(r.extra.get("steps", 0) for r in rows))
    se = [r.extra["step_count_error_pct"] for r in rows if r.extra.get("step_count_error_pct") is not None]
    if se:
        a = np.abs(np.asarray(se))
        pooled["step_count_error_pct"] = float(np.median(a))
        pooled["step_count_error_abs_median_pct"] = float(np.median(a))
        pooled["step_count_error_abs_max_pct"] = float(a.max())
    hr = [r for r in rows if "heading_rms_deg" in r.extra]
    if hr:
        pooled["heading_rms_deg"] = float(np.sqrt(np.mean([r.extra["heading_rms_deg"] ** 2 for r in hr])))
        pooled["heading_mean_deg"] = float(np.mean([r.extra["heading_mean_deg"] for r in hr]))
    wc = [r.extra["wall_crossings"] for r in rows if "wall_crossings" in r.extra]
    if wc:
        pooled["wall_crossings"] = int(sum(wc))
    return Evaluation(rows=rows, pooled=pooled)
