"""How much of a track's error is its heading's, how much its strides': the steps walked again with the truth's.

A dead-reckoned track is its steps summed: ``p_i = p_0 + Σ L_j (sin ψ_j, cos ψ_j)``
(:func:`pdr.position.track.dead_reckon`). Each step spans ``(t_{i−1}, t_i]`` (``t_{−1}`` the
track's start), and over it the ground truth (its positions interpolated linearly in time, the
evaluation protocol's reading) moves by a displacement ``d_i``. Replacing one factor of every step
by the truth's and keeping the other:

- ``truth heading``: ``ψ_i`` = the direction of ``d_i`` (clockwise from the frame's +y, as the
  track's); the steps' lengths are pdr's. Where the truth did not move over a step (|d_i| < 1 cm:
  a pause, or a step finer than the truth's waypoints), the last direction it moved in (the
  first it moves in, before it has moved);
- ``heading offset removed``: pdr's headings all turned by one angle, the walk's mean heading
  error (the circular mean of ``direction(d_i) − ψ_i``, each step weighted by ``|d_i|``); the
  steps' lengths are pdr's. It is the part of the heading's error that one offset explains (the
  phone held askew, a north off by as much over the walk: what a map matcher's heading offset
  learns); the rest, down to ``truth heading``, is the error that changes along the walk;
- ``truth stride``: ``L_i = |d_i|``; the headings are pdr's;
- ``truth heading + stride``: both, which puts every step's end on the truth: what is left is
  the steps' timing, read by the protocol's interpolation within a step (a step's start is at most
  1 s before its end, :meth:`pdr.position.track.TrackResult.timed_polyline`; the truth moves at
  constant speed between its waypoints): a walk that goes on with no step detected, a turn at a
  waypoint inside a step.

Each variant is scored exactly as the track is (:func:`pdr.pipeline.evaluate.position_errors`),
pooled over every scored truth point. The difference between ``tracked`` and ``truth heading`` is
what a perfect heading would have saved with these strides; and so on. Only a track that is its
steps' sum can be split so: a map-matched track (its positions the particle filter's), or any whose
positions are not its steps summed again from its start, is refused. A trace whose truth has no
positions (step events only) is left out and named.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pdr.errors import ConfigError
from pdr.pipeline.evaluate import error_stats, position_errors

__all__ = ["BUDGET_VARIANTS", "ErrorBudget", "error_budget", "truth_steps", "walk_offset_deg"]

#: the variants, in the order they are reported
BUDGET_VARIANTS = ("tracked", "heading offset removed", "truth heading", "truth stride", "truth heading + stride")
#: a step over which the truth moved less than this keeps the last direction it moved in, m
STILL_M = 0.01


def truth_steps(trace, result, floorplan=None) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN001
    """(heading_deg (M,), stride_m (M,)) of the truth over each of ``result``'s steps (module docstring)."""
    from pdr.position.track import truth_xy

    return _truth_steps(*truth_xy(trace, floorplan)[:2], result)


def _truth_steps(tt: np.ndarray, txy: np.ndarray, result) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN001
    """:func:`truth_steps` on the truth's times ``tt`` and positions ``txy`` (the track's frame)."""
    t = np.r_[result.start_t_s, np.asarray(result.t_s, dtype=np.float64)]
    if tt.size == 1:  # one truth point: the truth never moves
        return np.zeros(len(result)), np.zeros(len(result))
    x, y = np.interp(t, tt, txy[:, 0]), np.interp(t, tt, txy[:, 1])
    dx, dy = np.diff(x), np.diff(y)
    stride = np.hypot(dx, dy)
    moved = stride >= STILL_M
    heading = np.full(dx.shape, np.nan)
    heading[moved] = np.degrees(np.arctan2(dx[moved], dy[moved]))
    if moved.any():  # the last direction moved in; before the first, the first
        idx = np.where(moved, np.arange(moved.size), -1)
        idx = np.maximum.accumulate(idx)
        idx[idx < 0] = int(np.argmax(moved))
        heading = heading[idx]
    else:
        heading = np.zeros(dx.shape)
    return np.mod(heading, 360.0), stride


def walk_offset_deg(heading_deg: np.ndarray, truth_heading_deg: np.ndarray, truth_stride_m: np.ndarray) -> float:
    """The walk's mean heading error, deg in (−180, 180]: circular mean of truth − pdr, weighted by the truth's step lengths (0 if it never moves)."""
    z = np.sum(truth_stride_m * np.exp(1j * np.radians(np.asarray(truth_heading_deg) - np.asarray(heading_deg))))
    return float(np.degrees(np.angle(z))) if abs(z) > 0.0 else 0.0


def _walked(result, heading_deg: np.ndarray, stride_m: np.ndarray):  # noqa: ANN001, ANN202
    """``result`` with its steps' headings and lengths replaced, positions summed again from its start."""
    import dataclasses

    from pdr.position.track import dead_reckon

    x, y = dead_reckon(np.radians(heading_deg), stride_m, result.start_xy_m)
    return dataclasses.replace(result, x_m=x, y_m=y, heading_deg=np.asarray(heading_deg, dtype=np.float64),
                               stride_m=np.asarray(stride_m, dtype=np.float64))


@dataclass(frozen=True)
class ErrorBudget:
    """Pooled error statistics of each variant (:data:`BUDGET_VARIANTS`), and per trace.

    Attributes
    ----------
    pooled : dict variant -> :func:`pdr.pipeline.evaluate.error_stats` over every scored point
    traces : tuple of (name, dict variant -> stats, and ``heading_offset_deg``: the walk's mean heading error)
    skipped : tuple of str, the traces left out (their truth has no positions)
    errors_m : dict variant -> (K,) every scored point's error, m (for a CDF; not in :meth:`to_dict`)
    """

    pooled: dict
    traces: tuple
    skipped: tuple = ()
    errors_m: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """JSON-ready: ``{"pooled": {variant: stats}, "traces": [{"name": ..., variant: stats}], "skipped": [...]}``."""
        return {"pooled": self.pooled, "traces": [{"name": n, **v} for n, v in self.traces],
                "skipped": list(self.skipped)}

    def table(self) -> str:
        """The pooled statistics, a line per variant."""
        lines = ["error budget (the steps walked again with the truth's heading, stride or both, or with the "
                 "walk's mean heading error removed; every scored point pooled):",
                 f"{'':24s} {'mean':>6s} {'P75':>6s} {'P95':>6s}"]
        for v in BUDGET_VARIANTS:
            st = self.pooled[v]
            lines.append(f"{v:24s} " + " ".join(_f(st.get(k)) for k in ("mean_m", "p75_m", "p95_m")))
        if self.skipped:
            lines.append(f"({len(self.skipped)} trace{'s' if len(self.skipped) > 1 else ''} left out: no positions "
                         "in the truth to split against)")
        return "\n".join(lines)


def _f(v) -> str:  # noqa: ANN001
    return f"{'-':>6s}" if v is None or not math.isfinite(v) else f"{v:6.2f}"


#: a track is its steps' sum when summing them again lands within this of its positions, m
SUM_TOLERANCE_M = 1e-6


def _is_steps_sum(res) -> bool:  # noqa: ANN001
    """Whether the track's positions are its steps summed from its start (dead reckoning)."""
    from pdr.position.track import dead_reckon

    if len(res) == 0:
        return True
    x, y = dead_reckon(np.radians(np.asarray(res.heading_deg, dtype=np.float64)), res.stride_m, res.start_xy_m)
    d = np.hypot(x - np.asarray(res.x_m), y - np.asarray(res.y_m))
    return bool(np.all(d <= SUM_TOLERANCE_M))


def error_budget(traces, results, floorplans=None, names=None) -> ErrorBudget:  # noqa: ANN001
    """The variants of every track (module docstring), scored by the evaluation protocol.

    A trace whose truth has no positions (step events only) has nothing to split: it is left out
    and named in :attr:`ErrorBudget.skipped`.

    Raises
    ------
    ConfigError
        A track is not its steps' sum (a map-matched one, or a positioner's that moves them): its
        error cannot be split so.
    """
    from pdr.position.track import truth_xy

    traces, results = list(traces), list(results)
    fps = list(floorplans) if floorplans is not None else [None] * len(traces)
    nms = list(names) if names is not None else [None] * len(traces)
    errs: dict[str, list[np.ndarray]] = {v: [] for v in BUDGET_VARIANTS}
    rows, skipped = [], []
    for tr, res, fp, nm in zip(traces, results, fps, nms, strict=True):
        name = nm or tr.metadata.path or "trace"
        truth = tr.truth
        if truth is None or len(truth) == 0 or not (truth.has_xy or truth.has_latlon):
            skipped.append(name)
            continue
        if getattr(res, "positioner_report", None) is not None or not _is_steps_sum(res):
            raise ConfigError(f"{name}: the error budget splits a dead-reckoned track (its steps summed from its "
                              "start); this one's positions are not (map-matched: leave out --match)")
        h, s = np.asarray(res.heading_deg, dtype=np.float64), np.asarray(res.stride_m, dtype=np.float64)
        truth = truth_xy(tr, fp)[:2]  # read once: every variant is scored against it
        th, ts = _truth_steps(*truth, res)
        row = {}
        off = walk_offset_deg(h, th, ts)
        row["heading_offset_deg"] = off
        for v, (hv, sv) in zip(BUDGET_VARIANTS, ((h, s), (h + off, s), (th, s), (h, ts), (th, ts)), strict=True):
            e = position_errors(tr, res if v == "tracked" else _walked(res, hv, sv), fp, name, truth=truth)[2]
            errs[v].append(e)
            row[v] = error_stats(e)
        rows.append((name, row))
    pooled_e = {v: np.concatenate(errs[v]) if errs[v] else np.zeros(0) for v in BUDGET_VARIANTS}
    pooled = {v: error_stats(e) for v, e in pooled_e.items()}
    return ErrorBudget(pooled=pooled, traces=tuple(rows), skipped=tuple(skipped), errors_m=pooled_e)
