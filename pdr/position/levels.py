"""What the barometer's height changes do to the walk's steps: their level on a venue, their strides on stairs.

The motion stage finds the height changes (:func:`pdr.motion.levels.height_changes`, a
:class:`pdr.motion.floors.FloorChanges`); the position stage, which chooses the steps that count
(after the start, outside the calibration motions), applies them to those steps:
:func:`stairs_strides_m` shares a climb's horizontal run among its steps, :func:`floors_per_step`
gives every step its floor from the :func:`start_floor`, and on a venue of several levels
:func:`floor_inputs` gives the start level and the floors climbed at each step (a
:class:`FloorInputs`, for map matching).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["FloorInputs", "STAIRS_RUN_PER_RISE", "floor_inputs", "floors_per_step", "stairs_strides_m", "start_floor"]


@dataclass(frozen=True)
class FloorInputs:
    """The walk's levels on a venue: where it starts and the floor changes per step.

    Attributes
    ----------
    start_level : int
        Index of the start level in ``venue.levels``.
    floorplan : FloorPlan
        That level's plan.
    level_change : (M,) int
        Floors climbed at each step (+ up).
    changing : (M,) bool
        The step lies inside a barometric change (on stairs, a ramp or a lift).
    """

    start_level: int
    floorplan: object
    level_change: np.ndarray
    changing: np.ndarray


def floors_per_step(changes, step_t_s: np.ndarray, start_floor: float = 0.0) -> np.ndarray:  # noqa: ANN001
    """The floor of every step: ``start_floor`` plus the floors of each change whose middle lies before it.

    As :func:`floor_inputs` applies a change (at the first step at or after its middle); ``changes``
    a :class:`pdr.motion.floors.FloorChanges` (None: every step on ``start_floor``).
    """
    t = np.asarray(step_t_s, dtype=np.float64)
    out = np.full(t.size, float(start_floor))
    if changes is None or not t.size:
        return out
    for c, d in zip(changes.t_mid_s, changes.delta_floors, strict=True):
        i = min(int(np.searchsorted(t, c)), t.size - 1)
        out[i:] += float(d)
    return out


def floor_inputs(trace, changes, venue, floorplan, step_t_s: np.ndarray, t0: float, info: dict) -> FloorInputs | None:
    """The start level and the floor changes per step, for a venue of several levels.

    The start level: the truth's floor at its first point where it names a level of the venue,
    else the given plan's level, else the level of ordinal 0 (else the lowest). A barometric
    change (``changes``, :func:`pdr.motion.levels.height_changes`) applies at the first step at or after its
    middle (half the height climbed: the floor a person is nearer).
    Without a barometer the walk stays on its start level, with a warning.
    """
    if venue is None or len(venue.levels) < 2:
        return None
    from pdr.errors import FloorPlanError

    start = None
    tr = trace.truth
    if tr is not None and tr.floor is not None and len(tr.floor) and np.isfinite(tr.floor[0]):
        try:
            start = venue.index(float(tr.floor[0]))
        except FloorPlanError:
            info.setdefault("warnings", []).append(
                f"the truth's first floor {float(tr.floor[0]):g} is no level of the plan (ordinals "
                f"{', '.join(f'{o:g}' for o in venue.ordinals)}): the walk starts on the given level")
    if start is None and floorplan is not None and floorplan.level in venue.names:
        start = venue.names.index(floorplan.level)
    if start is None:
        start = venue.ordinals.index(0.0) if 0.0 in venue.ordinals else 0
    m = len(step_t_s)
    change = np.zeros(m, dtype=np.int64)
    changing = np.zeros(m, dtype=bool)
    if changes is None:
        info.setdefault("warnings", []).append(
            "multi-level plan but no usable barometer in the trace: the walk stays on its start level")
    elif m:
        for a, c, b, d in zip(changes.t_start_s, changes.t_mid_s, changes.t_end_s, changes.delta_floors,
                              strict=True):
            if d == 0 or b <= t0:
                continue
            changing |= (step_t_s >= a) & (step_t_s <= b)
            change[min(int(np.searchsorted(step_t_s, c)), m - 1)] += int(d)
    return FloorInputs(start_level=start, floorplan=venue.levels[start], level_change=change, changing=changing)


def start_floor(trace, venue, floors) -> float:  # noqa: ANN001
    """The floor the walk starts on: the start level's ordinal on a venue, else the truth's first floor, else 0."""
    if floors is not None:
        return float(venue.ordinals[floors.start_level])
    tr = trace.truth
    if tr is not None and tr.floor is not None and len(tr.floor) and np.isfinite(tr.floor[0]):
        return float(tr.floor[0])
    return 0.0


#: Horizontal run over vertical rise of a flight of stairs: a 0.30 m tread over a 0.17 m riser.
STAIRS_RUN_PER_RISE = 1.75


def stairs_strides_m(step_t_s: np.ndarray, stride_m: np.ndarray, t_start_s: np.ndarray, t_end_s: np.ndarray,
                     height_change_m: np.ndarray, run_per_rise: float = STAIRS_RUN_PER_RISE,
                     min_steps: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Strides on stairs: each step of a climb covers ``run_per_rise × rise per step`` horizontally.

    A walking stride model gives 0.6–0.8 m on stairs, where a step covers one tread (about
    0.3 m). For every height change (from the barometer, :mod:`pdr.motion.floors`) with at least
    ``min_steps`` steps inside it (an elevator ride has none; it is left alone), the steps inside
    get ``L = run_per_rise · |Δh| / n`` (n = steps inside), clipped to 0.15–0.6 m and never
    longer than the model's stride.

    Parameters
    ----------
    step_t_s, stride_m : (M,) float
        Step times, s, and the model's strides, m.
    t_start_s, t_end_s, height_change_m : (K,) float
        The height changes: start, end (s) and change (m).
    run_per_rise : float
    min_steps : int

    Returns
    -------
    stride_m : (M,) float
        The strides with the stair steps replaced.
    on_stairs : (M,) bool

    Examples
    --------
    >>> L, on = stairs_strides_m(np.arange(1.0, 31.0), np.full(30, 0.7), np.r_[5.0], np.r_[24.9], np.r_[4.0])
    >>> int(on.sum()), round(float(L[10]), 3), float(L[0])
    (20, 0.35, 0.7)
    """
    t = np.asarray(step_t_s, dtype=np.float64)
    out = np.array(stride_m, dtype=np.float64, copy=True)
    on = np.zeros(len(t), dtype=bool)
    for a, b, dh in zip(np.asarray(t_start_s, float), np.asarray(t_end_s, float), np.asarray(height_change_m, float),
                        strict=True):
        inside = (t >= a) & (t <= b)
        n = int(inside.sum())
        if n < min_steps or not math.isfinite(dh):
            continue
        run = float(np.clip(run_per_rise * abs(dh) / n, 0.15, 0.6))
        out[inside] = np.minimum(out[inside], run)
        on |= inside
    return out, on
