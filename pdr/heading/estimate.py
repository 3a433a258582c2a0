"""The heading stage of the pipeline: the configured heading source on the motion stage's clock and tilt.

:func:`estimate_heading` picks the source (:data:`pdr.heading.sources.HEADING_SOURCES`), finds the
place and date of the magnetic model (:func:`resolve_place`) and returns a :class:`HeadingResult`
of the tracked axis (the carry and axis come from the motion stage, :mod:`pdr.motion.prepare`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from pdr.errors import ConfigError, TraceError
from pdr.trace import GYRO, MAG, MAG_UNCAL

__all__ = ["HeadingResult", "estimate_heading", "resolve_place"]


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


def estimate_heading(trace, motion, config, floorplan=None, calibration=None) -> HeadingResult:  # noqa: ANN001
    """Heading of the walking direction (or of the pocket's reference axis) from the configured source.

    The source comes from :data:`pdr.heading.sources.HEADING_SOURCES` (``auto``: fusion with a gyroscope
    and a magnetometer, else whichever of the two the trace has). Returns the heading in the map's
    grid when a floor plan (or ``map_north_deg``) is given, else true (place and date known), else
    magnetic; ``relative`` for a gyro-only heading without ``initial_heading_deg``.

    Parameters
    ----------
    trace : Trace
    motion : MotionInput
        The motion stage's result (:func:`pdr.motion.prepare.prepare_motion`): the base clock, the
        tilt, the carry and the tracked axis.
    config : PipelineConfig
    floorplan : FloorPlan or None
        Its north (the heading becomes ``grid``) and georeference (the place).
    calibration : MagCalibration or None
    """
    from pdr.heading.sources import HEADING_SOURCES, HeadingContext, check_magnetometer_mode

    where = trace.metadata.path or "trace"
    t, up, fs = motion.t_s, motion.up, motion.fs_hz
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
    carry, axis = motion.carry, motion.axis_device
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


def resolve_place(trace, config, floorplan=None) -> tuple[float, float] | None:  # noqa: ANN001
    """The (lat, lon) the magnetic model is evaluated at: config (a PipelineConfig), else trace metadata, else floor plan."""
    if config.lat_deg is not None:
        return float(config.lat_deg), float(config.lon_deg)
    md = trace.metadata
    if md.has_place:
        return float(md.lat_deg), float(md.lon_deg)
    if floorplan is not None and getattr(floorplan, "georeferenced", False):
        return float(floorplan.origin_lat_deg), float(floorplan.origin_lon_deg)
    return None
