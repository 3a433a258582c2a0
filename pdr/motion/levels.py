"""The walk's level per step: the barometer's height changes applied to a venue of several levels.

:func:`height_changes` (the barometer's, :func:`pdr.motion.floors.detect_floor_changes`, with the
recording's warnings) and :func:`floor_inputs` (the start level and the floors climbed at each
step: a :class:`FloorInputs`), for the position stage (:func:`pdr.position.prepare.position_input`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pdr.errors import TraceError

__all__ = ["FloorInputs", "height_changes", "floor_inputs"]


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


def height_changes(trace, cfg, step_t_s: np.ndarray, info: dict):
    """The barometer's height changes (:func:`pdr.motion.floors.detect_floor_changes`, ``cfg.floor_height_m``), or None without one.

    Listed in ``info["floor_changes"]``; a barometer the detector refuses is a warning, not a failure.
    """
    from pdr.trace import PRESSURE

    if not trace.has(PRESSURE) or not len(step_t_s):
        return None
    from pdr.motion.floors import detect_floor_changes

    p = trace[PRESSURE]
    try:
        fc = detect_floor_changes(p.t_s, p.values[:, 0], floor_height_m=cfg.floor_height_m,
                                  where=f"{trace.metadata.path or 'trace'}: pressure")
    except TraceError as e:
        info.setdefault("warnings", []).append(f"barometer ignored: {e}")
        return None
    info.setdefault("warnings", []).extend(fc.warnings)
    if len(fc.t_start_s):
        info["floor_changes"] = [
            {"t_start_s": float(a), "t_end_s": float(b), "height_change_m": round(float(h), 2), "floors": int(d)}
            for a, b, h, d in zip(fc.t_start_s, fc.t_end_s, fc.height_change_m, fc.delta_floors, strict=True)
        ]
    return fc


def floor_inputs(trace, changes, venue, floorplan, step_t_s: np.ndarray, t0: float, info: dict) -> FloorInputs | None:
    """The start level and the floor changes per step, for a venue of several levels.

    The start level: the truth's floor at its first point where it names a level of the venue,
    else the given plan's level, else the level of ordinal 0 (else the lowest). A barometric
    change (``changes``, :func:`height_changes`) applies at the first step at or after its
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
