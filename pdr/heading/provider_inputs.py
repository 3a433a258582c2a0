"""What a :class:`~pdr.heading.provider.HeadingProvider` is given, made ready: its calibration, its plan, its north.

:func:`calibration_arg` (a calibration, a CAL.json or a calibration recording), :func:`floorplan_arg`
(a plan or a plan's path), :func:`resolve_reference` (declination, map north, the expected field
at the place and date) and :func:`expected_field` (a 3-D fit's own field before the model's).
"""

from __future__ import annotations

import datetime as _dt
import math
import os

from pdr.errors import ConfigError
from pdr.heading.reference import HeadingReference

__all__ = ["calibration_arg", "floorplan_arg", "resolve_reference", "expected_field"]


def resolve_reference(cfg, place, floorplan):  # noqa: ANN001, ANN202
    """(HeadingReference, reference label, expected total µT or None, expected dip deg or None); ``cfg`` a ProviderConfig."""
    field_b = field_d = None
    decl = cfg.declination_deg
    source = "user" if decl is not None else "none"
    if place is None and floorplan is not None and getattr(floorplan, "georeferenced", False):
        place = (float(floorplan.origin_lat_deg), float(floorplan.origin_lon_deg))
    if place is not None:
        from pdr.geomag import earth_field

        when = cfg.when_utc or _dt.datetime.now(_dt.timezone.utc)
        ef = earth_field(float(place[0]), float(place[1]), when, allow_outside=True)
        field_b, field_d = ef.total_ut, ef.inclination_deg
        if decl is None and cfg.apply_declination:
            decl, source = ef.declination_deg, ef.model
    mn = cfg.map_north_deg
    if mn is None and floorplan is not None:
        mn = float(floorplan.map_north_deg)
    ref = HeadingReference(declination_deg=0.0 if decl is None else float(decl), map_north_deg=mn, source=source)
    label = "grid" if mn is not None else ("true" if decl is not None else "magnetic")
    return ref, label, field_b, field_d


def calibration_arg(calibration):  # noqa: ANN001, ANN202
    """A :class:`MagCalibration`, a CAL.json path, or a calibration recording (fitted as ``auto`` on its own data)."""
    if calibration is None or not isinstance(calibration, (str, os.PathLike)):
        return calibration
    from pathlib import Path

    from pdr.calibration import MagCalibration

    path = Path(calibration)
    if path.suffix.lower() == ".json":
        return MagCalibration.load(path)
    from pdr.calibration import fit_method
    from pdr.io import read_trace

    res = fit_method(read_trace(path), "auto", where=str(path))
    if res.status != "accepted" or res.calibration is None:
        raise ConfigError(f"calibration {path}: expected a recording with a calibration motion whose fit passes "
                          f"its checks, found {res.status}: {res.reason}")
    return res.calibration


def floorplan_arg(floorplan):  # noqa: ANN001, ANN202
    """A FloorPlan as given, or the plan at a path (:func:`pdr.floorplan.load_floorplan`); None stays None."""
    if floorplan is None or hasattr(floorplan, "map_north_deg"):
        return floorplan
    if isinstance(floorplan, (str, os.PathLike)):
        from pdr.floorplan import load_floorplan

        return load_floorplan(floorplan)
    raise ConfigError(f"floorplan: expected a FloorPlan or the path of a plan, found {type(floorplan).__name__}")


def expected_field(calibration, model_b):  # noqa: ANN001, ANN202
    """The calibration's own fitted field (3-D methods) where it is known, else the model's."""
    if calibration is not None and calibration.azimuth_input == "tilt" and math.isfinite(calibration.field_ut) and (
        calibration.method not in ("none", "os")
    ):
        return float(calibration.field_ut), "calibration"
    return model_b, "wmm" if model_b is not None else "running"
