"""The pipeline's options: one frozen :class:`PipelineConfig` (what ``pdr track`` and friends set).

One tree: the heading step's own options are the :class:`~pdr.heading.provider.ProviderConfig` in
``PipelineConfig.heading`` (the same class :class:`~pdr.heading.HeadingProvider` takes), and what
belongs to a recording (its date, place, declination, map north, tracked axis) is filled in per
trace by the heading stage (:func:`pdr.heading.sources.provider_config_for`). Kept beside
:mod:`pdr.pipeline.run`, which wires the stages from it; every number is checked where it enters
(finite, in range, naming the CLI option).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pdr.calibration.online import RefineConfig
from pdr.errors import ConfigError
from pdr.heading.fusion import FusionConfig
from pdr.heading.provider import ProviderConfig
from pdr.motion.steps import StepConfig
from pdr.motion.stride import MODELS
from pdr.position.mapmatch import MatchConfig

__all__ = ["PipelineConfig", "CARRIES", "MAGNETOMETERS"]

CARRIES = ("auto", "hand", "pocket")
MAGNETOMETERS = ("auto", "os", "raw")
# a ProviderConfig's options that belong to a recording: the pipeline sets them per trace from its
# own options (declination, map_north_deg, heading_offset_deg, magnetometer, carry)
_PER_RECORDING = ("when_utc", "declination_deg", "map_north_deg", "heading_offset_deg", "apply_declination",
                  "axis_device", "magnetometer")


def pipeline_heading_config() -> ProviderConfig:
    """The heading step's options as the pipeline runs them by default: the causal filter then the RTS pass."""
    return ProviderConfig(fusion=FusionConfig())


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
    walking_sigma_deg : float
        The spread of the walking direction about the device heading plus the holding offset (how
        the phone is held, the sway of a walk), deg: each step's ``heading_sigma_deg`` is
        ``hypot(accuracy_deg, walking_sigma_deg)``. 13.5° puts 68 % of the MS walks' waypoint-segment
        direction errors within ±1σ, chosen leave-one-floor-out (13.5 on four folds, 13.75 on one;
        held-out coverage 66–72 % per floor, ``bench/bench_heading_peers.py --tune-accuracy``).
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
    floor_height_m : float or None
        Height of one storey, m: a barometric height change is rounded to whole floors of it
        (:func:`pdr.motion.floors.detect_floor_changes`); the floor per step and the levels of a
        multi-level plan follow. None (default, ``--floor-height auto``): estimated from the
        recording's own changes (:func:`pdr.motion.levels.estimate_floor_height_m`), 4 m when
        they give none.
    steps : StepConfig
    heading : ProviderConfig
        The heading step's options (tilt, gyro bias, the online hard-iron refinement ``refine``,
        the filter ``fusion`` with its RTS pass ``fusion.smooth``); its per-recording options
        (date, declination, map north, offset, axis, magnetometer) stay at their defaults: the
        pipeline's own options above set them. ``with_heading(**changes)`` varies one.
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
    walking_sigma_deg: float = 13.5
    start_xy_m: tuple[float, float] | None = None
    calibration_method: str | None = None
    calibration_window_s: tuple[float, float] | None = None
    field_reference: str = "self"
    positioner: str = "dead-reckoning"
    match: MatchConfig = field(default_factory=MatchConfig)
    floor_height_m: float | None = None
    steps: StepConfig = field(default_factory=StepConfig)
    heading: ProviderConfig = field(default_factory=pipeline_heading_config)

    @property
    def fusion(self) -> FusionConfig:
        """The heading filter's options (``heading.fusion``)."""
        return self.heading.fusion

    @property
    def refine_calibration(self) -> bool:
        """Whether a raw magnetometer's hard iron is refined while walking (``heading.refine`` is set)."""
        return self.heading.refine is not None

    def __post_init__(self) -> None:
        if not isinstance(self.heading, ProviderConfig):
            raise ConfigError(f"pipeline.heading: expected a ProviderConfig, found {type(self.heading).__name__}")
        default = ProviderConfig()
        for name in _PER_RECORDING:
            if getattr(self.heading, name) != getattr(default, name):
                raise ConfigError(
                    f"pipeline.heading.{name}: set per recording by the pipeline (from declination, map_north_deg, "
                    f"heading_offset_deg, magnetometer, carry and the trace), expected the default "
                    f"{getattr(default, name)!r}, found {getattr(self.heading, name)!r}"
                )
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
        if not (isinstance(self.walking_sigma_deg, (int, float)) and 0.0 <= self.walking_sigma_deg <= 90.0):
            raise ConfigError(f"pipeline.walking_sigma_deg: expected 0 to 90 deg, found {self.walking_sigma_deg!r}")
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
            ("floor_height_m", "--floor-height", 2.0, 20.0, True),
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
        return dataclasses.replace(self, **_fold_heading_options(changes, self.heading))

    def with_heading(self, **changes: Any) -> PipelineConfig:
        """A copy with some of the heading step's options changed (``dataclasses.replace`` of ``heading``)."""
        return dataclasses.replace(self, heading=dataclasses.replace(self.heading, **changes))


def _fold_heading_options(kw: dict, heading: ProviderConfig | None) -> dict:
    """``fusion=`` / ``refine_calibration=`` (the options before the one tree) folded into ``heading=``, warned."""
    old = [k for k in ("fusion", "refine_calibration") if k in kw]
    if not old:
        return kw
    warnings.warn(f"PipelineConfig({', '.join(k + '=' for k in old)}...) is deprecated: the heading step's options "
                  "are PipelineConfig.heading (a ProviderConfig); use with_heading(fusion=..., refine=...)",
                  DeprecationWarning, stacklevel=3)
    kw = dict(kw)
    h = kw.pop("heading", None) or heading or pipeline_heading_config()
    if "fusion" in kw:
        h = dataclasses.replace(h, fusion=kw.pop("fusion"))
    if "refine_calibration" in kw:
        h = dataclasses.replace(h, refine=RefineConfig() if kw.pop("refine_calibration") else None)
    kw["heading"] = h
    return kw


_dataclass_init = PipelineConfig.__init__


def _init(self: PipelineConfig, *args: Any, **kw: Any) -> None:
    _dataclass_init(self, *args, **_fold_heading_options(kw, None))


_init.__doc__ = _dataclass_init.__doc__
PipelineConfig.__init__ = _init  # type: ignore[method-assign]  # the deprecated keywords, for one release
