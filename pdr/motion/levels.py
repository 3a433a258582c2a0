"""The barometer's height changes and the building's floor height, for the motion stage.

:func:`height_changes` (the barometer's, :func:`pdr.motion.floors.detect_floor_changes`, with the
recording's warnings; the floor height given, or estimated from the recording's own changes by
:func:`estimate_floor_height_m`) is what :func:`pdr.motion.prepare.prepare_motion` hands on in its
``MotionInput``; the position stage applies the changes to the steps it keeps
(:mod:`pdr.position.levels`: the floor per step, the level on a venue, the strides on stairs).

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

import numpy as np

from pdr.errors import TraceError

__all__ = ["FLOOR_HEIGHT_RANGE_M", "estimate_floor_height_m", "height_changes"]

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
