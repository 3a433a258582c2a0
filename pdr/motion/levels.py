"""The walk's floor per step: the barometer's height changes, the building's floor height, the levels.

:func:`height_changes` (the barometer's, :func:`pdr.motion.floors.detect_floor_changes`, with the
recording's warnings; the floor height given, or estimated from the recording's own changes by
:func:`estimate_floor_height_m`), :func:`floors_per_step` (the floor of every step, from the start
floor) and, on a venue of several levels, :func:`floor_inputs` (the start level and the floors
climbed at each step: a :class:`FloorInputs`), for the position stage
(:func:`pdr.position.prepare.position_input`).

The floor height from the changes: every change is a whole number of floors of one height H, so
H is the largest value in the usual range of storeys (:data:`FLOOR_HEIGHT_RANGE_M`, 2.6–4.6 m)
whose rounding leaves an RMS residual within ``max(0.35 m, 0.1 H)``, refined by least squares
with the floor counts it gives. A change of 5.7 m is then
two floors of ~2.9 m (not one of 4 m, nor one of 5.7 m: no storey is that high); a building of
4 m floors keeps 4 m. Ambiguous by nature: changes whose floor counts share a factor (all even,
all multiples of 3: a climb of 8 m in a building of 2.67 m floors) read as fewer floors of a
larger height; one change of a single floor settles it. Changes
that no height explains (a 1.5-m ramp beside a 4-m floor change) leave the default of 4 m, with
a warning.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pdr.errors import TraceError

__all__ = ["FloorInputs", "FLOOR_HEIGHT_RANGE_M", "estimate_floor_height_m", "height_changes", "floors_per_step",
           "floor_inputs"]

#: The storey heights a floor-height estimate may take, m (homes ~2.7, offices and malls 3.5–4.5).
FLOOR_HEIGHT_RANGE_M = (2.6, 4.6)
#: The floor height used when none is given and the changes give none, m.
DEFAULT_FLOOR_HEIGHT_M = 4.0


def estimate_floor_height_m(height_changes_m, lo_m: float = FLOOR_HEIGHT_RANGE_M[0],  # noqa: ANN001
                            hi_m: float = FLOOR_HEIGHT_RANGE_M[1]) -> float | None:
    """The floor height that makes every height change a whole number of floors (module docstring), m, or None.

    Examples
    --------
    >>> estimate_floor_height_m([-5.7, 5.7])          # two floors down and up again, ~2.9 m each
    2.85
    >>> estimate_floor_height_m([4.1, -3.9, 8.0])     # one, one, two floors of ~4 m
    4.0
    >>> estimate_floor_height_m([]) is None
    True
    """
    h = np.abs(np.asarray(height_changes_m, dtype=np.float64).ravel())
    h = h[np.isfinite(h) & (h >= 0.5 * lo_m)]
    if not h.size:
        return None
    cand = np.round(np.arange(hi_m, lo_m - 1e-9, -0.01), 2)  # largest first
    n = np.maximum(np.rint(h[None, :] / cand[:, None]), 1.0)
    rms = np.sqrt(np.mean((h[None, :] - n * cand[:, None]) ** 2, axis=1))
    ok = rms <= np.maximum(0.35, 0.1 * cand)
    if not ok.any():
        return None
    k = n[int(np.argmax(ok))]  # the floors of each change at the largest height that explains them all
    return round(float(np.clip(np.sum(k * h) / np.sum(k * k), lo_m, hi_m)), 2)  # least squares with those counts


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
    """The barometer's height changes (:func:`pdr.motion.floors.detect_floor_changes`), or None without one.

    ``cfg.floor_height_m`` (a PipelineConfig's): the floor height, m; None: estimated from the
    recording's own changes (:func:`estimate_floor_height_m`; ``info["floor_height"]`` says which).
    Listed in ``info["floor_changes"]``; a barometer the detector refuses is a warning, not a failure.
    """
    from pdr.trace import PRESSURE

    if not trace.has(PRESSURE) or not len(step_t_s):
        return None
    from pdr.motion.floors import detect_floor_changes

    p = trace[PRESSURE]
    where = f"{trace.metadata.path or 'trace'}: pressure"
    height = cfg.floor_height_m
    try:
        if height is None:
            seen = detect_floor_changes(p.t_s, p.values[:, 0], floor_height_m=FLOOR_HEIGHT_RANGE_M[0], where=where)
            height = estimate_floor_height_m(seen.height_change_m)
            if height is None:
                height = DEFAULT_FLOOR_HEIGHT_M
                if len(seen.height_change_m):
                    info.setdefault("warnings", []).append(
                        "no one floor height makes the barometer's height changes ("
                        + ", ".join(f"{v:+.1f}" for v in seen.height_change_m)
                        + f" m) whole floors: {height:g} m taken; give --floor-height")
                info["floor_height"] = {"m": height, "source": "default"}
            else:
                info["floor_height"] = {"m": height, "source": f"estimated from {len(seen.height_change_m)} "
                                        "height changes"}
        else:
            info["floor_height"] = {"m": float(height), "source": "given"}
        fc = detect_floor_changes(p.t_s, p.values[:, 0], floor_height_m=height, where=where)
    except TraceError as e:
        info.setdefault("warnings", []).append(f"barometer ignored: {e}")
        info.pop("floor_height", None)
        return None
    info.setdefault("warnings", []).extend(fc.warnings)
    if len(fc.t_start_s):
        info["floor_changes"] = [
            {"t_start_s": float(a), "t_end_s": float(b), "height_change_m": round(float(h), 2), "floors": int(d)}
            for a, b, h, d in zip(fc.t_start_s, fc.t_end_s, fc.height_change_m, fc.delta_floors, strict=True)
        ]
    return fc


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
