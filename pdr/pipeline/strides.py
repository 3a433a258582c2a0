"""The pipeline's step stage: the steps that count, their strides, headings and floors (a positioner's input)."""

from __future__ import annotations

import math

import numpy as np

from pdr.pipeline.config import PipelineConfig
from pdr.pipeline.floors import floor_inputs, height_changes

__all__ = ["carry_offsets_rad", "step_input"]


def carry_offsets_rad(motion, hd, info: dict) -> np.ndarray:  # noqa: ANN001
    """Per step, the angle from the tracked axis to the walking direction, rad (zero for a phone held in front).

    A pocket carry: :func:`pdr.motion.carry.step_offsets_rad` (its global offset in
    ``info["pocket_offset_deg"]``); a hand carry with a heading: a warning in ``info`` when the
    motion runs against the walking axis (:func:`pdr.pipeline.heading.walking_axis_reversed`).
    """
    steps = motion.steps
    if hd.carry == "pocket" and len(steps):
        from pdr.motion.carry import pocket_offsets_rad, step_offsets_rad

        idx, off = pocket_offsets_rad(motion.acc_mps2, motion.up, np.asarray(hd.axis_device), motion.fs_hz)
        step_off, glob = step_offsets_rad(steps.t_s, steps.run_id, motion.t_s[idx], off)
        info["pocket_offset_deg"] = round(math.degrees(glob), 2)
        return step_off
    if hd.carry == "hand" and len(steps) >= 16 and hd.reference != "none":
        from pdr.pipeline.heading import walking_axis_reversed

        reversed_ = walking_axis_reversed(motion.acc_mps2, motion.up, motion.fs_hz)
        if reversed_ is not None:
            info.setdefault("warnings", []).append(reversed_)
    return np.zeros(len(steps))


def step_input(trace, motion, hd, prof, step_off_rad: np.ndarray, start, cfg: PipelineConfig,  # noqa: ANN001, PLR0913
               floorplan, venue, info: dict):  # noqa: ANN001, ANN201
    """The positioner's :class:`pdr.position.StepInput`: the steps after the start and outside calibration motions.

    Each step's stride (:func:`pdr.motion.stride.stride_lengths`, stairs from the barometer), its
    heading (``hd`` at the step's middle, the profile's holding offset and ``step_off_rad`` added),
    its heading σ, and on a venue of several levels the floor changes (:func:`pdr.pipeline.floors.floor_inputs`).
    """
    from pdr.motion.stride import stairs_strides_m, stride_lengths
    from pdr.position import StepInput

    steps = motion.steps
    keep = steps.t_s > start.t_s
    for m0, m1 in motion.motion_windows_s:
        keep &= ~((steps.t_s >= m0 - 1.0) & (steps.t_s <= m1 + 1.0))
    st = steps.subset(keep)
    lengths = stride_lengths(st, prof)
    changes = height_changes(trace, cfg, st.t_s, info)
    if changes is not None:
        lengths, on_stairs = stairs_strides_m(st.t_s, lengths, changes.t_start_s, changes.t_end_s,
                                              changes.height_change_m)
        if on_stairs.any():
            info["stairs_steps"] = int(on_stairs.sum())
    mid = st.t_s - 0.5 * st.period_s
    h = hd.heading_rad + math.radians(prof.heading_offset_deg)
    hs = np.interp(mid, hd.t_s, h) + step_off_rad[keep]
    sig = None if hd.accuracy_deg is None else np.interp(mid, hd.t_s, hd.accuracy_deg)
    floors = floor_inputs(trace, changes, venue, floorplan, st.t_s, start.t_s, info)
    return StepInput(
        t_s=st.t_s, heading_rad=hs, stride_m=lengths, start_xy_m=start.xy_m, start_t_s=start.t_s,
        heading_sigma_deg=sig, floorplan=floorplan if floors is None else floors.floorplan,
        venue=venue if floors is not None else None,
        start_level=floors.start_level if floors else 0,
        level_change=floors.level_change if floors else None,
        changing=floors.changing if floors else None, stride_fitted=bool(prof.fit), start_known=start.known,
        heading_t_s=mid)
