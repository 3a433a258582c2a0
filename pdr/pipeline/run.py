"""The one place that wires the stages, from one frozen :class:`PipelineConfig`.

``trace → calibration → motion (tilt, steps, strides, carry, climbs) → heading (compass,
fusion, reference) → position (start, steps, floors) → track``; the CLI (``pdr track``, ``pdr evaluate``,
``pdr profile``) and the demo call :func:`run_pipeline`.

Heading sources (``PipelineConfig.heading_source``):

- ``auto`` (default): ``fusion`` when the trace has both sensors, else the one it has
  (neither: heading reference ``none``, only the steps and strides mean something);
- ``fusion``: gyroscope + compass Kalman filter with field
  disturbance rejection and RTS smoothing (:mod:`pdr.heading.fusion`);
- ``compass``: the tilt-compensated compass alone, low-passed;
- ``gyro``: the gyroscope alone from ``initial_heading_deg`` (reference
  ``relative`` when that is not given).

Magnetometer (``PipelineConfig.magnetometer``): ``auto`` uses the given
:class:`~pdr.calibration.MagCalibration` on the raw stream when there is one,
else the OS-calibrated stream, else the raw stream minus the OS's bias;
``os`` and ``raw`` force those.

North: magnetic + declination (World Magnetic Model at the place and date:
the config's place, else the trace's, else the floor plan's georeference)
= true; minus the floor plan's ``map_north_deg`` = the map's grid. Without a
place or date the heading stays magnetic.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from typing import Any

import numpy as np

from pdr.calibration.choose import choose_calibration
from pdr.errors import ConfigError
from pdr.heading.estimate import HeadingResult, estimate_heading, resolve_place
from pdr.heading.fusion import with_phone_gyro
from pdr.motion.prepare import prepare_motion
from pdr.motion.stride import StrideProfile
from pdr.pipeline.config import PipelineConfig
from pdr.pipeline.place import named_plan, recorded_map_north_deg, resolve_map
from pdr.position.prepare import position_input
from pdr.position.track import TrackResult

__all__ = [
    "PipelineConfig",
    "TrackResult",
    "HeadingResult",
    "PreparedTrack",
    "run_pipeline",
    "prepare_track",
    "finish_track",
    "estimate_heading",
    "choose_calibration",
    "resolve_place",
    "resolve_map",
]

def run_pipeline(
    trace, config: PipelineConfig | None = None, floorplan=None, calibration=None, profile=None, venue=None
) -> TrackResult:
    """Track a trace: :func:`prepare_track` (heading, steps, strides, start) then :func:`finish_track`.

    Parameters
    ----------
    trace : Trace
        Needs an accelerometer; a gyroscope and/or magnetometer per the heading source.
    config : PipelineConfig, optional
    floorplan : FloorPlan, optional
        Gives the map frame (north angle, place) and checks the start point.
    calibration : MagCalibration, optional
        Applied to the raw magnetometer (``magnetometer="auto"``).
    profile : StrideProfile, optional
        Default: the population default of ``config.stride_model``.
    venue : Venue, optional
        Every level of a multi-level plan (floors, map matching).

    Returns
    -------
    TrackResult

    Raises
    ------
    TraceError
        Missing streams, too short a trace.
    ConfigError
        A start point outside the floor plan's walkable area.
    """
    return finish_track(prepare_track(trace, config, floorplan, calibration, profile, venue))


@dataclasses.dataclass(frozen=True)
class PreparedTrack:
    """Everything of a track but its positions: what :func:`finish_track` hands a positioner.

    One preparation serves several positioners, or several constant heading changes (a study's
    declination on / off, an injected bias): :func:`finish_track` takes both.

    Attributes
    ----------
    steps : StepInput
        The positioner's input (times, headings, strides, start, plan, floors).
    config : PipelineConfig
    heading : HeadingResult
    info : dict
        For display (copied into each result).
    frame : str
    local_origin_latlon : (lat, lon) or None
    """

    steps: Any
    config: PipelineConfig
    heading: HeadingResult
    info: dict
    frame: str
    local_origin_latlon: tuple[float, float] | None = None


def finish_track(prepared: PreparedTrack, positioner=None, heading_offset_deg: float = 0.0,
                 heading_noise_deg: float = 0.0, seed: int = 0) -> TrackResult:
    """Position the prepared steps: a :class:`TrackResult`.

    Parameters
    ----------
    prepared : PreparedTrack
    positioner : Positioner or str, optional
        Default: ``prepared.config.positioner`` (configured from the config).
    heading_offset_deg : float
        Added to every step's heading (clockwise): a constant bias to inject, or a declination
        to take back.
    heading_noise_deg : float
        1-σ of a white noise added to each step's heading (seeded by ``seed``), deg.
    seed : int

    Returns
    -------
    TrackResult
    """
    from pdr.frames import wrap_360_deg
    from pdr.position import POSITIONERS

    cfg = prepared.config
    st = prepared.steps
    if positioner is None or isinstance(positioner, str):
        name = positioner or cfg.positioner
        if name not in POSITIONERS:
            raise ConfigError(f"positioner: expected one of {', '.join(POSITIONERS)}, found {name!r}")
        positioner = POSITIONERS[name]
        if hasattr(positioner, "configure"):
            positioner = positioner.configure(cfg)
    hs = np.asarray(st.heading_rad, dtype=np.float64)
    if heading_offset_deg or heading_noise_deg:
        hs = hs + math.radians(heading_offset_deg)
        if heading_noise_deg:
            hs = hs + np.radians(heading_noise_deg) * np.random.default_rng(seed).standard_normal(len(hs))
        st = dataclasses.replace(st, heading_rad=hs)
    pos = positioner.position(st)
    info = copy.deepcopy(prepared.info)
    start = st.start_xy_m if pos.start_xy_m is None else pos.start_xy_m
    if pos.info.get("warnings"):
        info.setdefault("warnings", []).extend(pos.info["warnings"])
    if "match" in pos.info:
        info["match"] = pos.info["match"]
    hd = prepared.heading
    mid = st.heading_t_s
    return TrackResult(
        t_s=st.t_s,
        x_m=pos.x_m,
        y_m=pos.y_m,
        heading_deg=np.asarray(wrap_360_deg(np.degrees(hs))),
        stride_m=st.stride_m,
        heading_reference=hd.reference,
        start_t_s=st.start_t_s,
        start_xy_m=(float(start[0]), float(start[1])),
        carry=hd.carry,
        frame=prepared.frame,
        info=info,
        heading_t_s=mid,
        refiner=hd.refiner,
        position_sigma_m=pos.sigma_m,
        map_north_deg=hd.map_north_deg,
        local_origin_latlon=prepared.local_origin_latlon,
        floor=pos.floor if pos.floor is not None else st.floor,
        positioner_report=pos.report,
        heading_sigma_deg=st.heading_sigma_deg,
        disturbed=None if hd.disturbed is None or not len(hd.t_s) else
        np.interp(mid, hd.t_s, np.asarray(hd.disturbed, dtype=float)) > 0.5,
    )


def prepare_track(
    trace, config: PipelineConfig | None = None, floorplan=None, calibration=None, profile=None, venue=None,
    calibration_data=None, motion=None,
) -> PreparedTrack:
    """The pipeline up to the positioner: calibration, motion, heading, start, steps (one stage each).

    Each stage is the entry of its own folder, with its own typed result:
    :func:`pdr.calibration.choose.choose_calibration` (when no calibration is given),
    :func:`pdr.motion.prepare.prepare_motion` (base clock, tilt, steps, strides, carry, height
    changes: a ``MotionInput``),
    :func:`pdr.heading.estimate.estimate_heading` (a :class:`HeadingResult`),
    :func:`pdr.position.prepare.position_input` (the start, a ``StartPoint``, and the strides,
    headings and floors per step, a ``StepInput``).

    Parameters
    ----------
    trace, config, floorplan, calibration, profile, venue
        As :func:`run_pipeline`.
    calibration_data : CalibrationData or None
        The trace's calibration data (:func:`pdr.calibration.data.find_calibration_data`), found
        here when needed and None (the study finds it once per trace).
    motion : MotionInput or None
        :func:`pdr.motion.prepare.prepare_motion` of this trace, config and profile's strides, when
        already made (a profile fit trying heading options reuses it: the motion stage reads no
        heading option); None: made here.

    Returns
    -------
    PreparedTrack

    Raises
    ------
    TraceError
        Missing streams, too short a trace.
    ConfigError
        A start point outside the floor plan's walkable area, an unknown positioner.
    """
    from pdr.position import POSITIONERS

    cfg = config or PipelineConfig()
    if cfg.positioner not in POSITIONERS:
        raise ConfigError(f"positioner: expected one of {', '.join(POSITIONERS)}, found {cfg.positioner!r}")
    north_note = []
    if floorplan is None and cfg.map_north_deg is None and (mn := recorded_map_north_deg(trace)) is not None:
        # a simulated walk without its plan: its truth is in the plan's metres, so the heading goes
        # into the grid it was made in, and the user is told
        cfg = cfg.replace(map_north_deg=mn)
        plan = named_plan(trace)
        named = (f"; its plan {plan} was not given (a path inside a recording is never opened): give --map to "
                 "draw or match on it") if plan else ""
        north_note.append(f"no floor plan: the heading is in the map north the recording was made in ({mn:g}°, "
                          f"from its metadata){named}")
    # the calibration reads the recording's own streams and calibration data, not the motion stage's
    # result: it comes first, so that the stages run down the floors they stand on (calibration
    # above motion) and the heading, above both, takes both
    cal_info, cal_warnings = None, []
    if calibration is None:
        calibration, cal_info, cal_warnings = choose_calibration(trace, cfg, calibration_data)
    prof = profile or StrideProfile.default(cfg.stride_model)
    fusion = with_phone_gyro(cfg.fusion, prof.gyro_bias_deg_s, prof.gyro_scale)  # the walker's phone's gyro, learnt
    if fusion is not cfg.fusion:
        cfg = cfg.with_heading(fusion=fusion)
    motion = motion if motion is not None else prepare_motion(trace, cfg, prof)
    warnings = list(motion.warnings) + north_note + cal_warnings
    hd = estimate_heading(trace, motion, cfg, floorplan, calibration)
    info = _track_info(hd, warnings, cal_info, prof)
    start, steps_in = position_input(trace, motion, hd, prof, cfg, floorplan, venue, info)
    return PreparedTrack(steps=steps_in, config=cfg, heading=hd, info=info, frame=start.frame,
                         local_origin_latlon=start.local_origin_latlon)


def _track_info(hd: HeadingResult, warnings: list[str], cal_info: dict | None, prof: StrideProfile) -> dict:
    """The track's ``info`` so far: the heading's, the stages' warnings first, the calibration, the profile."""
    info = dict(hd.info)
    if warnings:
        info["warnings"] = warnings + list(info.get("warnings", []))
    if cal_info is not None:
        info["calibration"] = cal_info
    info["profile"] = {"model": prof.model, "params": dict(prof.params), "heading_offset_deg": prof.heading_offset_deg,
                       "gyro_bias_deg_s": prof.gyro_bias_deg_s, "gyro_scale": prof.gyro_scale}
    return info
