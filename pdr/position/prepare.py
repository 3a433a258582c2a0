"""The position stage's input: where the walk starts, and each step's stride, heading and floor.

:func:`position_input` (what the pipeline, :func:`pdr.pipeline.run.prepare_track`, calls after the
heading stage): :func:`resolve_start` (a :class:`StartPoint`), then the positioner's
:class:`pdr.position.StepInput`: the steps that count, their strides and the barometer's height
changes as the motion stage found them, their headings as the heading stage made them, and the
stairs, the floor per step and, on a venue of several levels, the level per step
(:mod:`pdr.position.levels`). It reads the earlier stages' results, never their modules.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pdr.errors import ConfigError
from pdr.position.levels import floor_inputs, floors_per_step, stairs_strides_m, start_floor
from pdr.position.track import truth_xy

__all__ = ["StartPoint", "position_input", "resolve_start"]


@dataclass(frozen=True)
class StartPoint:
    """The walk's start.

    Attributes
    ----------
    t_s : float
        The start time: the truth's first point, else the base clock's first sample, s.
    xy_m : (float, float)
        The start point: ``--start``, else the truth's first point, else (0, 0), m.
    frame : str
        ``map`` (a floor plan's), ``local`` (metres about the truth's first lat/lon, or the start) or
        the truth's own frame.
    known : bool
        False with a floor plan and neither truth nor ``--start`` (a positioner may search for it).
    local_origin_latlon : (lat, lon) or None
        The origin of a ``local`` frame taken from truth in degrees.
    """

    t_s: float
    xy_m: tuple[float, float]
    frame: str
    known: bool
    local_origin_latlon: tuple[float, float] | None = None


def resolve_start(trace, cfg, floorplan, t0_s: float, info: dict) -> StartPoint:  # noqa: ANN001
    """The start of ``trace``; a start outside the plan is warned in ``info``.

    ``t0_s``: the base clock's first sample; ``cfg``: a PipelineConfig (its ``start_xy_m``).

    Raises
    ------
    ConfigError
        ``cfg.start_xy_m`` outside the floor plan's walkable area.
    """
    frame, origin, t0, start, known = "local", None, float(t0_s), (0.0, 0.0), True
    if trace.truth is not None and len(trace.truth) and (trace.truth.has_xy or trace.truth.has_latlon):
        tt, txy, frame, org = truth_xy(trace, floorplan)
        t0 = float(tt[0])
        start = (float(txy[0, 0]), float(txy[0, 1]))
        if org is not None:
            info["local_origin_latlon"] = list(org)
            origin = (float(org[0]), float(org[1]))
    elif floorplan is not None:
        frame, known = "map", False
    if cfg.start_xy_m is not None:
        known, start = True, cfg.start_xy_m
        if floorplan is not None:
            frame = "map"
            if not bool(floorplan.contains_xy(start[0], start[1])):
                b = floorplan.bounds
                raise ConfigError(
                    f"start {start[0]:g},{start[1]:g}: expected a point in the walkable area of "
                    f"{floorplan.source or floorplan.name or 'the floor plan'} (bounds x {b[0]:.1f}..{b[2]:.1f}, "
                    f"y {b[1]:.1f}..{b[3]:.1f} m), found it outside"
                )
    elif floorplan is not None and frame == "map" and known and not bool(floorplan.contains_xy(start[0], start[1])):
        info.setdefault("warnings", []).append(
            f"the start point {start[0]:.2f},{start[1]:.2f} lies outside the walkable area"
        )
    return StartPoint(t_s=t0, xy_m=(float(start[0]), float(start[1])), frame=frame, known=known,
                      local_origin_latlon=origin)


def position_input(trace, motion, hd, prof, cfg, floorplan, venue, info: dict):  # noqa: ANN001, ANN201, PLR0913
    """The position stage's input: ``(StartPoint, StepInput)``, the steps after the start and outside calibration motions.

    The start first (:func:`resolve_start`), then the positioner's :class:`pdr.position.StepInput`.

    ``motion``: the motion stage's :class:`pdr.motion.prepare.MotionInput`; ``hd``: the heading
    stage's :class:`pdr.heading.estimate.HeadingResult`; ``prof``: the stride profile; ``cfg``: a
    PipelineConfig. Each step's stride (the motion stage's ``stride_m``, on stairs
    :func:`pdr.position.levels.stairs_strides_m`), its heading (``hd`` at the step's middle, the
    profile's holding offset and, in a pocket, the motion stage's angle to the walking direction
    added), its heading σ, and on a venue of several levels the floor changes
    (:func:`pdr.position.levels.floor_inputs`). The carry's and the barometer's notes go to ``info``.
    """
    from pdr.position import StepInput

    start = resolve_start(trace, cfg, floorplan, float(motion.t_s[0]), info)
    steps = motion.steps
    step_off_rad = np.zeros(len(steps))
    if hd.carry == "pocket" and motion.step_offsets_rad is not None:
        step_off_rad = motion.step_offsets_rad
        if motion.pocket_offset_deg is not None:
            info["pocket_offset_deg"] = motion.pocket_offset_deg
    elif hd.carry == "hand" and hd.reference != "none" and motion.axis_reversed is not None:
        info.setdefault("warnings", []).append(motion.axis_reversed)
    keep = steps.t_s > start.t_s
    for m0, m1 in motion.motion_windows_s:
        keep &= ~((steps.t_s >= m0 - 1.0) & (steps.t_s <= m1 + 1.0))
    st = steps.subset(keep)
    lengths = motion.stride_m[keep]
    changes = None
    if len(st.t_s):
        changes = motion.floor_changes
        _add_notes(info, motion.floor_notes)
    if changes is not None:
        lengths, on_stairs = stairs_strides_m(st.t_s, lengths, changes.t_start_s, changes.t_end_s,
                                              changes.height_change_m)
        if on_stairs.any():
            info["stairs_steps"] = int(on_stairs.sum())
    mid = st.t_s - 0.5 * st.period_s
    h = hd.heading_rad + math.radians(prof.heading_offset_deg)
    hs = np.interp(mid, hd.t_s, h) + step_off_rad[keep]
    dev_sig = walk_sig = None
    if hd.accuracy_deg is not None:
        dev_sig = np.interp(mid, hd.t_s, hd.accuracy_deg)
        # the walking direction: the device heading's σ and the spread of how the phone is held (180: unknown)
        walk_sig = np.where(dev_sig >= 180.0, 180.0, np.hypot(dev_sig, cfg.walking_sigma_deg))
    floors = floor_inputs(trace, changes, venue, floorplan, st.t_s, start.t_s, info)
    per_step = None if changes is None else floors_per_step(changes, st.t_s, start_floor(trace, venue, floors))
    return start, StepInput(
        t_s=st.t_s, heading_rad=hs, stride_m=lengths, start_xy_m=start.xy_m, start_t_s=start.t_s,
        heading_sigma_deg=walk_sig, device_sigma_deg=dev_sig, floorplan=floorplan if floors is None else floors.floorplan,
        venue=venue if floors is not None else None,
        start_level=floors.start_level if floors else 0,
        level_change=floors.level_change if floors else None,
        changing=floors.changing if floors else None, stride_fitted=bool(prof.fit), start_known=start.known,
        heading_t_s=mid, floor=per_step)


def _add_notes(info: dict, notes: dict) -> None:
    """``notes`` into ``info`` in their order, the warnings after those ``info`` holds."""
    for key, value in notes.items():
        if key == "warnings":
            info.setdefault("warnings", []).extend(value)
        else:
            info[key] = value
