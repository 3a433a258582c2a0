"""The pipeline's heading stage: the configured heading source on the motion stage's clock and tilt.

:func:`estimate_heading` picks the source (:data:`pdr.heading.sources.HEADING_SOURCES`), the carry
and the tracked axis, the place and date of the magnetic model, and returns a :class:`HeadingResult`;
:func:`walking_axis_reversed` warns when the motion runs against the tracked axis.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from pdr.errors import ConfigError, TraceError
from pdr.pipeline.config import PipelineConfig
from pdr.pipeline.place import resolve_place
from pdr.trace import GYRO, MAG, MAG_UNCAL

__all__ = ["HeadingResult", "estimate_heading", "walking_axis_reversed"]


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


def walking_axis_reversed(acc: np.ndarray, up: np.ndarray, fs: float) -> str | None:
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
