"""The pipeline's options: one frozen :class:`PipelineConfig` (what ``pdr track`` and friends set).

Kept beside :mod:`pdr.pipeline.run`, which wires the stages from it; every number is
checked where it enters (finite, in range, naming the CLI option).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pdr.errors import ConfigError
from pdr.heading.fusion import FusionConfig
from pdr.motion.steps import StepConfig
from pdr.motion.stride import MODELS
from pdr.position.mapmatch import MatchConfig

__all__ = ["PipelineConfig", "CARRIES", "MAGNETOMETERS"]

CARRIES = ("auto", "hand", "pocket")
MAGNETOMETERS = ("auto", "os", "raw")


@dataclass(frozen=True)
class PipelineConfig:
    """Every option of the pipeline (frozen; ``dataclasses.replace`` to vary one).

    Attributes
    ----------
    heading_source : str
        ``auto`` (default): fusion with a gyroscope and a magnetometer, else
        whichever of the two the trace has; or a name of :data:`pdr.heading.sources.HEADING_SOURCES`
        (``fusion``, ``compass``, ``gyro``, ``os``, or a user's registered source).
    magnetometer : {"auto", "os", "raw"}
    carry : {"auto", "hand", "pocket"}
        How the phone is carried (module :mod:`pdr.motion.carry`).
    swing_threshold_deg : float
        ``carry="auto"``: spread of the gravity direction above which the phone
        is taken to be in a pocket, deg.
    gravity_cutoff_hz : float
        Low-pass corner of the gravity estimate, Hz.
    compass_lowpass_hz : float
        ``heading_source="compass"``: low-pass corner of the heading, Hz.
    stride_model : str
        Model used when no profile is given (population defaults).
    declination : "auto", float or None
        ``auto``: from the World Magnetic Model; a number: that declination in
        degrees (east positive); None: none (heading stays magnetic).
    lat_deg, lon_deg : float or None
        The place, overriding the trace's and the floor plan's.
    map_north_deg : float or None
        Overrides the floor plan's north angle, deg.
    initial_heading_deg : float or None
        ``heading_source="gyro"``: heading of the walking axis at the start, in
        the frame the track is wanted in (reference ``given``).
    heading_offset_deg : float
        Added to every heading (on top of the profile's offset), deg clockwise.
    start_xy_m : (float, float) or None
        Start point in map metres; default the first truth point, else (0, 0).
    calibration_method : str or None
        When no calibration is given: fit one of :data:`pdr.calibration.METHODS` on the data made
        for it in the recording (:func:`pdr.calibration.fit_method`: the 3-D fits on a tumble, the
        paper's 2-D fits on a flat turn, the walk when the recording holds no calibration motion);
        a fit its own checks refuse, or a method whose data the recording lacks ("not
        applicable"), falls back to the OS-calibrated stream with a warning, and
        ``info["calibration"]`` says so. None (default): a calibration motion in the recording is
        fitted (ellipsoid, else auto); a trace whose only magnetometer is raw (no OS calibration,
        no OS bias) gets ``auto`` on the walk, as a raw field is no compass.
    calibration_window_s : (float, float) or None
        A window every method is fitted on, s from the recording's first sample
        (``--calibration-window T0:T1``); None: the data found in the recording.
    field_reference : {"self", "wmm"}
        ``self``: a fit is judged by its own consistency, the World Magnetic Model only warns;
        ``wmm``: the model's strength and dip are a gate (``--field-reference``).
    positioner : str
        A name of :data:`pdr.position.POSITIONERS` (``dead-reckoning``, ``map-match``).
    match : MatchConfig
        The map-matching particle filter's settings (``positioner="map-match"``).
    floor_height_m : float
        Height of one storey, m: a barometric height change is rounded to whole floors of it
        (:func:`pdr.motion.floors.detect_floor_changes`), used with a multi-level plan.
    refine_calibration : bool
        Refine a raw magnetometer's hard iron while walking (:class:`pdr.calibration.online.HardIronRefiner`,
        from the given calibration's ``h``); False: the calibration as given.
    steps : StepConfig
    fusion : FusionConfig
    """

    heading_source: str = "auto"
    magnetometer: str = "auto"
    carry: str = "auto"
    swing_threshold_deg: float = 12.0
    gravity_cutoff_hz: float = 0.5
    compass_lowpass_hz: float = 0.5
    stride_model: str = "weinberg"
    declination: Any = "auto"
    lat_deg: float | None = None
    lon_deg: float | None = None
    map_north_deg: float | None = None
    initial_heading_deg: float | None = None
    heading_offset_deg: float = 0.0
    start_xy_m: tuple[float, float] | None = None
    calibration_method: str | None = None
    calibration_window_s: tuple[float, float] | None = None
    field_reference: str = "self"
    refine_calibration: bool = True
    positioner: str = "dead-reckoning"
    match: MatchConfig = field(default_factory=MatchConfig)
    floor_height_m: float = 4.0
    steps: StepConfig = field(default_factory=StepConfig)
    fusion: FusionConfig = field(default_factory=FusionConfig)

    def __post_init__(self) -> None:
        from pdr.heading.sources import HEADING_SOURCES as registry

        for name, allowed in (
            ("heading_source", ("auto", *registry)),
            ("carry", CARRIES),
            ("magnetometer", MAGNETOMETERS),
            ("stride_model", tuple(MODELS)),
        ):
            v = getattr(self, name)
            if v not in allowed:
                raise ConfigError(f"pipeline.{name}: expected one of {', '.join(allowed)}, found {v!r}")
        if self.field_reference not in ("self", "wmm"):
            raise ConfigError(f"pipeline.field_reference: expected self or wmm, found {self.field_reference!r}")
        w = self.calibration_window_s
        if w is not None:
            ok = (isinstance(w, (tuple, list)) and len(w) == 2
                  and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in w))
            if not ok or not (0.0 <= w[0] < w[1]):
                raise ConfigError(f"--calibration-window: expected T0:T1 seconds from the first sample with "
                                  f"0 <= T0 < T1, found {w!r}")
        d = self.declination
        if not (d is None or d == "auto" or (isinstance(d, (int, float)) and math.isfinite(d))):
            raise ConfigError(
                f"pipeline.declination: expected 'auto', a number of degrees or None, found {d!r}"
            )
        if (self.lat_deg is None) != (self.lon_deg is None):
            raise ConfigError("pipeline: lat_deg and lon_deg go together")
        # numbers (the CLI option that sets each is named in the message)
        for name, opt, lo, hi, optional in (
            ("initial_heading_deg", "--initial-heading", -360.0, 360.0, True),
            ("lat_deg", "--place (latitude)", -90.0, 90.0, True),
            ("lon_deg", "--place (longitude)", -180.0, 360.0, True),
            ("map_north_deg", "map_north_deg", -360.0, 360.0, True),
            ("heading_offset_deg", "heading_offset_deg", -360.0, 360.0, False),
            ("declination", "--declination", -180.0, 180.0, True),
            ("swing_threshold_deg", "swing_threshold_deg", 0.0, 180.0, False),
            ("floor_height_m", "--floor-height", 2.0, 20.0, False),
        ):
            v = getattr(self, name)
            if v is None and optional or (name == "declination" and v == "auto"):
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
                raise ConfigError(f"pipeline.{name} ({opt}): expected a number, found {v!r}")
            if not (math.isfinite(float(v)) and lo <= float(v) <= hi):
                raise ConfigError(f"pipeline.{name} ({opt}): expected a finite number in {lo:g}..{hi:g}, found {v}")
        for name in ("gravity_cutoff_hz", "compass_lowpass_hz"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not (
                math.isfinite(float(v)) and 0.0 < float(v) <= 10.0
            ):
                raise ConfigError(f"pipeline.{name}: expected a finite number in (0, 10] Hz, found {v!r}")
        if self.start_xy_m is not None:
            s = tuple(float(v) for v in self.start_xy_m)
            if len(s) != 2 or not all(math.isfinite(v) for v in s):
                raise ConfigError(
                    f"pipeline.start_xy_m: expected two finite metres, found {self.start_xy_m!r}"
                )
            object.__setattr__(self, "start_xy_m", s)

    def replace(self, **changes: Any) -> PipelineConfig:
        """A copy with some options changed."""
        return dataclasses.replace(self, **changes)
