"""The one place that wires the stages, from one frozen :class:`PipelineConfig`.

``trace → attitude (gravity) → calibration → compass → fusion → reference →
steps → stride → track``; the CLI (``pdr track``, ``pdr evaluate``,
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
from dataclasses import dataclass
from typing import Any

import numpy as np

from pdr.errors import ConfigError, TraceError
from pdr.motion.stride import StrideProfile
from pdr.pipeline.config import PipelineConfig
from pdr.position.track import TrackResult
from pdr.trace import GYRO, MAG, MAG_UNCAL

__all__ = [
    "PipelineConfig",
    "TrackResult",
    "HeadingResult",
    "run_pipeline",
    "estimate_heading",
    "resolve_place",
    "resolve_map",
    "fit_profile_traces",
]

@dataclass(frozen=True)
class HeadingResult:
    """Heading of the tracked axis, from the chosen :class:`pdr.heading.sources.HeadingSource`.

    Attributes
    ----------
    t_s : (N,) float
        The source's times, s (the gyroscope's for ``fusion``, the pipeline's base otherwise).
    heading_rad : (N,) float
        Clockwise from the north named by ``reference``, unwrapped; the config's
        ``heading_offset_deg`` included.
    reference : str
        ``grid``, ``true``, ``magnetic``, ``relative``, ``given`` or ``none``.
    carry : str
        ``hand`` or ``pocket`` (or ``unknown`` without a heading).
    source : str
        The heading source used.
    axis_device : (3,) float or None
        The fixed device axis tracked (pocket), None for the walking direction of a phone held in front.
    accuracy_deg : (N,) float or None
        1-σ of the heading where the source gives one (fusion).
    disturbed : (N,) bool or None
    refiner : HardIronRefiner or None
        The online hard-iron refinement of a raw magnetometer, after the walk (fusion).
    map_north_deg : float or None
        The map north subtracted (the heading is then ``grid``).
    info : dict
        For display only (JSON ``info``); never read back.
    """

    t_s: np.ndarray
    heading_rad: np.ndarray
    reference: str
    carry: str
    source: str = "none"
    axis_device: tuple[float, float, float] | None = None
    accuracy_deg: np.ndarray | None = None
    disturbed: np.ndarray | None = None
    refiner: Any = None
    map_north_deg: float | None = None
    info: dict = dataclasses.field(default_factory=dict)


def resolve_map(trace, trace_path=None) -> tuple[str | None, str | None]:
    """The floor plan a trace brings along: ``(map path, level)`` or ``(None, None)``.

    A Microsoft trace: its floor's ``geojson_map.json`` beside the path folder
    (:func:`pdr.floorplan.find_microsoft_map`); a simulated walk: the shipped
    plan it records (``metadata.extra["map_file"]``, in :func:`pdr.resources.maps_dir`),
    on its level. Used by ``pdr track/evaluate/profile`` and ``pdr demo`` alike.
    """
    md = trace.metadata
    if md.source_format == "microsoft":
        from pdr.floorplan import find_microsoft_map

        found = find_microsoft_map(trace_path if trace_path is not None else md.path)
        return (str(found), None) if found else (None, None)
    name = md.extra.get("map_file")
    if name and isinstance(name, str):
        from pathlib import Path

        from pdr.resources import maps_dir

        # a trace may name only a shipped plan, by its name inside the maps folder: never an
        # absolute path, '..', a device or the folder itself (a file is untrusted; any other plan
        # comes from --map)
        root = maps_dir().resolve()
        try:
            cand = (root / name).resolve()
            inside = (not Path(name).is_absolute() and ".." not in Path(name).parts and cand != root
                      and cand.is_relative_to(root))
        except (OSError, ValueError):
            inside = False
        if inside and (cand.is_file() or (cand.is_dir() and cand.suffix == ".imdf")):
            level = md.extra.get("level_id") if isinstance(md.extra.get("level_id"), str) else None
            return str(cand), level or md.floor_name or None
    return None, None


def resolve_place(trace, config: PipelineConfig, floorplan=None) -> tuple[float, float] | None:
    """The (lat, lon) the magnetic model is evaluated at: config, else trace metadata, else floor plan."""
    if config.lat_deg is not None:
        return float(config.lat_deg), float(config.lon_deg)
    md = trace.metadata
    if md.has_place:
        return float(md.lat_deg), float(md.lon_deg)
    if floorplan is not None and getattr(floorplan, "georeferenced", False):
        return float(floorplan.origin_lat_deg), float(floorplan.origin_lon_deg)
    return None


def estimate_heading(
    trace,
    t: np.ndarray,
    acc: np.ndarray,
    up: np.ndarray,
    config: PipelineConfig,
    floorplan=None,
    calibration=None,
) -> HeadingResult:
    """Heading of the walking direction (or of the pocket's reference axis) from the configured source.

    The source comes from :data:`pdr.heading.sources.HEADING_SOURCES` (``auto``: fusion with a gyroscope
    and a magnetometer, else whichever of the two the trace has). Returns the heading in the map's
    grid when a floor plan (or ``map_north_deg``) is given, else true (place and date known), else
    magnetic; ``relative`` for a gyro-only heading without ``initial_heading_deg``.
    """
    from pdr.heading.sources import HEADING_SOURCES, HeadingContext, check_magnetometer_mode
    from pdr.motion.carry import detect_carry, reference_axis

    where = trace.metadata.path or "trace"
    fs = 1.0 / (t[1] - t[0])
    info: dict = {}
    warnings: list[str] = []
    name = config.heading_source
    if name != "gyro":
        check_magnetometer_mode(trace, config, where)
    if name == "auto":
        has_mag, has_gyro = trace.has(MAG) or trace.has(MAG_UNCAL), trace.has(GYRO)
        if not (has_mag or has_gyro):
            # accelerometer only (a step-counter recording): steps and strides, no direction
            info["heading_source"] = "none"
            info["warnings"] = ["no gyroscope or magnetometer: the heading is unknown (0), only steps and strides count"]
            return HeadingResult(t_s=t, heading_rad=np.zeros(t.size), reference="none", carry="unknown", info=info)
        # the first of the built-in choices whose streams (HeadingSource.needs) the trace has
        def has(stream: str) -> bool:
            return has_mag if stream == MAG else trace.has(stream)

        name = next(n for n in ("fusion", "compass", "gyro") if all(has(x) for x in HEADING_SOURCES[n].needs))
    if name not in HEADING_SOURCES:
        raise ConfigError(f"heading source: expected one of auto, {', '.join(HEADING_SOURCES)}, found {name!r}")
    info["heading_source"] = name
    carry = config.carry
    if carry == "auto":
        carry = detect_carry(acc, fs, config.swing_threshold_deg)
    axis = None if carry == "hand" else tuple(float(v) for v in reference_axis(up))
    info["axis_device"] = "walking direction (pdr.frames.walking_axis_device)" if axis is None else [
        round(v, 4) for v in axis]
    # place, date -> declination and the expected field
    place = resolve_place(trace, config, floorplan)
    when = trace.metadata.start_utc
    if place is not None and when is not None:
        from pdr.geomag import earth_field

        try:
            earth_field(place[0], place[1], when, allow_outside=True)
        except TraceError as e:
            src = (
                "--place" if config.lat_deg is not None
                else "trace metadata" if trace.metadata.has_place
                else "floor plan origin"
            )
            raise TraceError(f"{where}: place from the {src}: {e}") from None
    ctx = HeadingContext(
        trace=trace, t_s=t, up=up, fs_hz=fs, config=config, calibration=calibration, floorplan=floorplan,
        place=place if when is not None else None, when_utc=when, axis_device=axis, where=where,
    )
    ht = HEADING_SOURCES[name].heading(ctx)
    info["magnetometer"] = ht.magnetometer
    info["place"] = list(place) if place else None
    info["declination_deg"] = ht.declination_deg
    if ht.map_north_deg is not None:
        info["map_north_deg"] = ht.map_north_deg
    if ht.accepted_fraction is not None:
        info["accepted_fraction"] = round(ht.accepted_fraction, 3)
        if ht.accepted_fraction < 0.05:
            warnings.append(
                "the compass was refused almost everywhere (field strength or dip far from the expected): "
                "the heading's north is unreliable; calibrate the magnetometer"
            )
    info.update(ht.info)
    if ht.reference == "grid" and ht.declination_deg is None and name != "gyro":
        # no declination (no place or date, or --declination none): magnetic north stands in for
        # true north; the map's own north angle still applies, and the user is told.
        warnings.append(
            "no declination (no place/date known, or --declination none): magnetic north taken as "
            "true north, so the map heading is off by the local declination; give --place LAT,LON "
            "or --declination DEG"
        )
    if warnings:
        info["warnings"] = warnings
    h = ht.heading_rad + math.radians(config.heading_offset_deg)
    return HeadingResult(
        t_s=ht.t_s, heading_rad=h, reference=ht.reference, carry=carry, source=name, axis_device=axis,
        accuracy_deg=ht.accuracy_deg, disturbed=ht.disturbed, refiner=ht.refiner, map_north_deg=ht.map_north_deg,
        info=info,
    )


def _walking_axis_reversed(acc: np.ndarray, up: np.ndarray, fs: float) -> str | None:
    """A warning when the walking axis of a phone held in front points against the motion.

    The acceleration tells the walking line and its forward sense (the pocket carry's estimate,
    :func:`pdr.motion.carry.pocket_offsets_rad`, taken here with the hand's walking axis as the reference):
    when most windows with a clear walking line put the motion more than 135° from the axis, the
    track would run backwards (a phone held facing away, a carry detected wrong, an axis sign).
    """
    from pdr.frames import walking_axis_device
    from pdr.motion.carry import pocket_offsets_rad

    mean_up = np.nanmean(up, axis=0)
    axis = walking_axis_device(mean_up / np.linalg.norm(mean_up))
    if not np.all(np.isfinite(axis)):
        return None
    _, off = pocket_offsets_rad(acc, up, axis, fs)
    good = off[np.isfinite(off)]
    if good.size < 8:
        return None
    back = float(np.mean(np.abs(np.angle(np.exp(1j * good))) > np.radians(135.0)))
    if back < 0.6:
        return None
    return (f"the walking axis and the motion disagree: in {back * 100:.0f} % of {good.size} windows the "
            "acceleration says the walker moves opposite to where the phone points (a phone held facing "
            "away, or not in the hand?): the track may run backwards; check --carry")


def choose_calibration(trace, cfg: PipelineConfig, data=None) -> tuple[Any, dict | None, list[str]]:  # noqa: ANN001
    """The calibration the pipeline applies to a trace when none is given: (calibration or None, info, warnings).

    ``cfg.calibration_method`` named: that method fitted on the data made for it
    (:func:`pdr.calibration.fit_method`); accepted → used; refused, not applicable or failed → None
    (the OS-calibrated stream; the commands warn of it from ``info``). Not named: a calibration motion in the recording (tumble, else
    flat turn) is fitted (ellipsoid then auto on a tumble, auto on a flat turn) when the trace has
    the raw magnetometer; a trace whose only magnetometer is raw gets ``auto`` (on the walk when
    nothing else exists). ``info`` is ``info["calibration"]``: method, status, used, window, reason.

    Parameters
    ----------
    trace : Trace
    cfg : PipelineConfig
    data : CalibrationData or None
        :func:`pdr.calibration.data.find_calibration_data` of the trace (found here when None).
    """
    from pdr.calibration import METHODS
    from pdr.calibration.data import find_calibration_data
    from pdr.calibration.from_trace import fit_method
    from pdr.calibration.quality import Tolerances
    from pdr.trace import MAG, MAG_UNCAL

    method = cfg.calibration_method
    if method is not None and method not in METHODS:
        raise ConfigError(f"pipeline.calibration_method: expected one of {', '.join(METHODS)}, found {method!r}")
    if cfg.heading_source == "gyro" or not (trace.has(MAG) or trace.has(MAG_UNCAL)):
        return None, None, []
    raw_only = trace.has(MAG_UNCAL) and trace[MAG_UNCAL].bias is None and not trace.has(MAG) and cfg.magnetometer == "auto"
    if method is None and (not trace.has(MAG_UNCAL) or cfg.magnetometer == "os"):
        return None, None, []
    if data is None:
        data = find_calibration_data(trace, cfg.calibration_window_s)
    if method is not None:
        tries: tuple[str, ...] = (method,)
    elif data.has_motion or data.named is not None or raw_only:
        tries = ("ellipsoid", "auto") if data.tumble is not None and data.named is None else ("auto",)
    else:
        return None, None, []
    tol = Tolerances(field_reference=cfg.field_reference)
    res = None
    for m in tries:
        res = fit_method(trace, m, data, tol, lat_deg=cfg.lat_deg, lon_deg=cfg.lon_deg)
        if res.status == "accepted":
            break
    info = res.to_dict()
    where = "" if res.window is None else f" ({res.label})"
    warnings: list[str] = []
    cal = res.usable  # refused, not applicable, failed: None (the commands warn of the fallback from info)
    if cal is not None and method is None:
        warnings.append(f"calibration fitted{where}: {cal.method}, h = ("
                        + ", ".join(f"{v:.1f}" for v in cal.hard_iron_ut) + ") µT")
    if cal is not None and cal.quality is not None:
        warnings += [f"calibration {cal.method}: {w}" for w in cal.quality.warnings]
    return cal, info, warnings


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
        floor=pos.floor,
        positioner_report=pos.report,
        heading_sigma_deg=st.heading_sigma_deg,
        disturbed=None if hd.disturbed is None or not len(hd.t_s) else
        np.interp(mid, hd.t_s, np.asarray(hd.disturbed, dtype=float)) > 0.5,
    )


def prepare_track(
    trace, config: PipelineConfig | None = None, floorplan=None, calibration=None, profile=None, venue=None,
    calibration_data=None,
) -> PreparedTrack:
    """The pipeline up to the positioner: heading, steps, strides, start point, floors.

    Parameters
    ----------
    trace, config, floorplan, calibration, profile, venue
        As :func:`run_pipeline`.
    calibration_data : CalibrationData or None
        The trace's calibration data (:func:`pdr.calibration.data.find_calibration_data`), found
        here when needed and None (the study finds it once per trace).

    Returns
    -------
    PreparedTrack

    Raises
    ------
    TraceError
        Missing streams, too short a trace.
    ConfigError
        A start point outside the floor plan's walkable area.
    """
    from pdr.motion.carry import pocket_offsets_rad, step_offsets_rad
    from pdr.motion.steps import detect_steps
    from pdr.motion.stride import stride_lengths
    from pdr.position.track import truth_xy
    from pdr.signal import gravity_lowpass, uniform_resample
    from pdr.trace import ACC, GYRO

    cfg = config or PipelineConfig()
    where = trace.metadata.path or "trace"
    acc_s = trace[ACC]
    if len(acc_s) < 2:
        raise TraceError(f"{where}: expected accelerometer samples, found {len(acc_s)}")
    t, acc = uniform_resample(acc_s.t_s, acc_s.values, name=f"{where}: accelerometer")
    fs = 1.0 / (t[1] - t[0])
    warnings: list[str] = []
    g_s = trace[GYRO] if trace.has(GYRO) and len(trace[GYRO]) >= 2 else None
    med_a = float(np.nanmedian(np.linalg.norm(acc, axis=1)))
    if not 2.0 < med_a < 30.0:
        raise TraceError(
            f"{where}: expected an accelerometer sensing gravity (median |a| near 9.8 m/s²), found {med_a:.2f} m/s²"
        )
    if g_s is not None:
        # the gyro-aided tilt of the heading provider: right through fast rotation (a calibration
        # motion), where a low-pass of the accelerometer collapses toward zero
        from pdr.motion.attitude import gravity_gyro_aided

        grav = gravity_gyro_aided(t, acc, g_s.t_s, g_s.values[:, :3])
    else:
        grav = gravity_lowpass(acc, fs, min(cfg.gravity_cutoff_hz, 0.4 * fs))
    gn = np.linalg.norm(grav, axis=1, keepdims=True)
    weak = ~(gn[:, 0] > 0.5)
    if weak.all():
        raise TraceError(
            f"{where}: expected an accelerometer sensing gravity (|a| near 9.8 m/s²), found no sample "
            "to take the tilt from"
        )
    if weak.any():
        # before the tilt starts (zero samples at start-up) or a low-pass collapsed without a
        # gyroscope: the nearest trustworthy gravity stands in, and the user is told where
        ok_i = np.flatnonzero(~weak)
        near = ok_i[np.clip(np.searchsorted(ok_i, np.arange(t.size)), 0, ok_i.size - 1)]
        grav = np.where(weak[:, None], grav[near], grav)
        gn = np.linalg.norm(grav, axis=1, keepdims=True)
        warnings.append(
            f"no trustworthy tilt for {int(weak.sum())} accelerometer samples ({float(t[weak][0] - t[0]):.1f}-"
            f"{float(t[weak][-1] - t[0]):.1f} s): the nearest one's taken"
        )
    up = grav / gn
    gyro = trace[GYRO].interp(t) if trace.has(GYRO) else None
    try:
        steps = detect_steps(t, acc, cfg.steps, gyro)
    except TraceError as e:
        raise TraceError(f"{where}: {e}") from None
    motion: list[tuple[float, float]] = []
    if g_s is not None:
        from pdr.motion.carry import calibration_motion_windows

        motion = calibration_motion_windows(t, gyro[:, :3], up=up)
        for m0, m1 in motion:
            warnings.append(
                f"a calibration motion (the phone tumbled at > 2 rad/s) {m0 - t[0]:.1f}-{m1 - t[0]:.1f} s: "
                "no steps counted there"
            )
    prof = profile or StrideProfile.default(cfg.stride_model)
    cal_info = None
    if calibration is None:
        calibration, cal_info, more = choose_calibration(trace, cfg, calibration_data)
        warnings += more
    hd = estimate_heading(trace, t, acc, up, cfg, floorplan, calibration)
    h = hd.heading_rad + math.radians(prof.heading_offset_deg)
    info = dict(hd.info)
    if warnings:
        info["warnings"] = warnings + list(info.get("warnings", []))
    if cal_info is not None:
        info["calibration"] = cal_info
    info["profile"] = {
        "model": prof.model,
        "params": dict(prof.params),
        "heading_offset_deg": prof.heading_offset_deg,
    }
    if hd.carry == "pocket" and len(steps):
        idx, off = pocket_offsets_rad(acc, up, np.asarray(hd.axis_device), fs)
        step_off, glob = step_offsets_rad(steps.t_s, steps.run_id, t[idx], off)
        info["pocket_offset_deg"] = round(math.degrees(glob), 2)
    else:
        step_off = np.zeros(len(steps))
        if hd.carry == "hand" and len(steps) >= 16 and hd.reference not in ("none",):
            reversed_ = _walking_axis_reversed(acc, up, fs)
            if reversed_ is not None:
                info.setdefault("warnings", []).append(reversed_)
    # start point and clock
    frame = "local"
    local_origin = None
    t0 = float(t[0])
    start = (0.0, 0.0)
    start_known = True
    if trace.truth is not None and len(trace.truth) and (trace.truth.has_xy or trace.truth.has_latlon):
        tt, txy, frame, origin = truth_xy(trace, floorplan)
        t0 = float(tt[0])
        start = (float(txy[0, 0]), float(txy[0, 1]))
        if origin is not None:
            info["local_origin_latlon"] = list(origin)
            local_origin = (float(origin[0]), float(origin[1]))
    elif floorplan is not None:
        frame = "map"
        start_known = False
    if cfg.start_xy_m is not None:
        start_known = True
        start = cfg.start_xy_m
        if floorplan is not None:
            frame = "map"
            if not bool(floorplan.contains_xy(start[0], start[1])):
                b = floorplan.bounds
                raise ConfigError(
                    f"start {start[0]:g},{start[1]:g}: expected a point in the walkable area of "
                    f"{floorplan.source or floorplan.name or 'the floor plan'} (bounds x {b[0]:.1f}..{b[2]:.1f}, "
                    f"y {b[1]:.1f}..{b[3]:.1f} m), found it outside"
                )
    elif floorplan is not None and frame == "map" and start_known and not bool(
            floorplan.contains_xy(start[0], start[1])):
        info.setdefault("warnings", []).append(
            f"the start point {start[0]:.2f},{start[1]:.2f} lies outside the walkable area"
        )
    keep = steps.t_s > t0
    for m0, m1 in motion:
        keep &= ~((steps.t_s >= m0 - 1.0) & (steps.t_s <= m1 + 1.0))
    st = steps.subset(keep)
    lengths = stride_lengths(st, prof)
    changes = _height_changes(trace, cfg, st.t_s, info)
    if changes is not None:
        from pdr.motion.stride import stairs_strides_m

        lengths, on_stairs = stairs_strides_m(st.t_s, lengths, changes.t_start_s, changes.t_end_s,
                                              changes.height_change_m)
        if on_stairs.any():
            info["stairs_steps"] = int(on_stairs.sum())
    mid = st.t_s - 0.5 * st.period_s
    hs = np.interp(mid, hd.t_s, h) + step_off[keep]
    from pdr.position import POSITIONERS, StepInput

    if cfg.positioner not in POSITIONERS:
        raise ConfigError(f"positioner: expected one of {', '.join(POSITIONERS)}, found {cfg.positioner!r}")
    sig = None if hd.accuracy_deg is None else np.interp(mid, hd.t_s, hd.accuracy_deg)
    floors = _floor_inputs(trace, changes, venue, floorplan, st.t_s, t0, info)
    if floors is not None and floors["floorplan"] is not floorplan:
        floorplan = floors["floorplan"]
    steps_in = StepInput(
        t_s=st.t_s, heading_rad=hs, stride_m=lengths, start_xy_m=(float(start[0]), float(start[1])),
        start_t_s=t0, heading_sigma_deg=sig, floorplan=floorplan,
        venue=venue if floors is not None else None,
        start_level=floors["start_level"] if floors else 0,
        level_change=floors["level_change"] if floors else None,
        changing=floors["changing"] if floors else None, stride_fitted=bool(prof.fit), start_known=start_known,
        heading_t_s=mid)
    return PreparedTrack(steps=steps_in, config=cfg, heading=hd, info=info, frame=frame,
                         local_origin_latlon=local_origin)


def _height_changes(trace, cfg: PipelineConfig, step_t_s: np.ndarray, info: dict):
    """The barometer's height changes (:func:`pdr.motion.floors.detect_floor_changes`), or None without one.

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


def _floor_inputs(trace, changes, venue, floorplan, step_t_s: np.ndarray, t0: float, info: dict) -> dict | None:
    """The start level and the floor changes per step, for a venue of several levels.

    The start level: the truth's floor at its first point where it names a level of the venue,
    else the given plan's level, else the level of ordinal 0 (else the lowest). A barometric
    change (``changes``, :func:`_height_changes`) applies at the first step at or after its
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
    return {"start_level": start, "floorplan": venue.levels[start], "level_change": change, "changing": changing}


def fit_profile_traces(
    traces,
    config: PipelineConfig | None = None,
    model: str = "weinberg",
    floorplans=None,
    calibration=None,
    fit_heading_offset: bool = True,
) -> StrideProfile:
    """Fit a walker's stride profile (and holding offset) from traces with positional truth.

    The stride parameters come from :func:`pdr.motion.stride.fit_profile` (steps
    between truth points vs the straight distance). With
    ``fit_heading_offset`` the walks are then dead-reckoned with that profile
    and the profile's ``heading_offset_deg`` is the length-weighted circular
    mean, over all truth segments, of the angle from the track's displacement
    to the truth's displacement.

    Raises
    ------
    TraceError
        A trace without positional truth.
    ConfigError
        Nothing to fit.
    """
    from pdr.motion.steps import detect_steps
    from pdr.motion.stride import fit_profile
    from pdr.position.track import truth_xy
    from pdr.signal import uniform_resample
    from pdr.trace import ACC, GYRO

    cfg = config or PipelineConfig()
    traces = list(traces)
    fps = list(floorplans) if floorplans is not None else [None] * len(traces)
    walks = []
    for tr, fp in zip(traces, fps, strict=True):
        tt, txy, _, _ = truth_xy(tr, fp)
        acc_s = tr[ACC]
        t, acc = uniform_resample(acc_s.t_s, acc_s.values, name=f"{tr.metadata.path or 'trace'}: accelerometer")
        gyro = tr[GYRO].interp(t) if tr.has(GYRO) else None
        try:
            walks.append((detect_steps(t, acc, cfg.steps, gyro), tt, txy))
        except TraceError as e:
            raise TraceError(f"{tr.metadata.path or 'trace'}: {e}") from None
    try:
        prof = fit_profile(walks, model)
    except ConfigError as e:
        names = ", ".join(str(tr.metadata.path or "trace") for tr in traces) or "no traces"
        msg = str(e)
        if msg.startswith("stride profile"):
            msg = msg.replace("found none", "found none (no steps detected, or no truth point after a step)")
        raise ConfigError(f"{names}: {msg}") from None
    if not fit_heading_offset:
        return prof
    num = 0.0 + 0.0j
    for tr, fp, (_, tt, txy) in zip(traces, fps, walks, strict=True):
        res = run_pipeline(tr, cfg, fp, calibration, prof)
        if len(res) == 0:
            continue
        est = res.position_at(tt)
        de = np.diff(est, axis=0)
        dt_ = np.diff(txy, axis=0)
        le = np.hypot(*de.T)
        lt = np.hypot(*dt_.T)
        ok = (le > 0.5) & (lt > 0.5)
        # clockwise angle from estimate to truth direction
        ang = np.arctan2(dt_[ok, 0], dt_[ok, 1]) - np.arctan2(de[ok, 0], de[ok, 1])
        num += np.sum(lt[ok] * np.exp(1j * ang))
    off = math.degrees(float(np.angle(num))) if abs(num) > 0 else 0.0
    fit = dict(prof.fit)
    fit["heading_offset_fitted"] = True
    return dataclasses.replace(prof, heading_offset_deg=round(off, 3), fit=fit)

