"""What a :class:`~pdr.heading.provider.HeadingProvider` is given, made ready: its calibration, its plan, its north.

:func:`calibration_arg` (a calibration, a CAL.json or a calibration recording), :func:`floorplan_arg`
(a plan or a plan's path), :func:`resolve_reference` (declination, map north, the expected field
at the place and date), :func:`expected_field` (a 3-D fit's own field before the model's), and
:func:`check_sample_arguments` (which argument of ``update`` / ``push`` is not a real number).
"""

from __future__ import annotations

import datetime as _dt
import math
import os

import numpy as np

from pdr.errors import ConfigError, PdrInputError
from pdr.heading.reference import HeadingReference

__all__ = ["calibration_arg", "floorplan_arg", "resolve_reference", "expected_field", "check_sample_arguments",
           "show_value", "REAL_TYPES"]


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


def show_value(v) -> str:  # noqa: ANN001
    """A value as a message shows it: its repr, cut at 60 characters."""
    r = repr(v)
    return r if len(r) <= 60 else r[:57] + "..."


#: The number types ``update`` takes at once (any other real number goes through :func:`check_sample_arguments`)
REAL_TYPES = frozenset({float, int, np.float64, np.float32, np.int64, np.int32})  # not bool, not str


def _real(v) -> bool:  # noqa: ANN001
    """A real number: int, float or a numpy number, never a bool or a string."""
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


def check_sample_arguments(t_s, samples: dict) -> None:  # noqa: ANN001
    """Raise :class:`PdrInputError` naming the first bad argument of an ``update`` / ``push``.

    ``t_s`` must be a real number (not a bool or a string), each sample three of them; returns when
    all are (the error lies elsewhere).
    """
    if not _real(t_s):
        raise PdrInputError(f"t_s: expected a time in seconds (a real number), found {type(t_s).__name__} {show_value(t_s)}")
    for name, v in samples.items():
        if v is None:
            continue
        try:
            vals = list(v) if not isinstance(v, (str, bytes, dict)) else None
        except TypeError:
            vals = None
        if vals is None or len(vals) != 3 or not all(_real(x) for x in vals):
            raise PdrInputError(f"{name}: expected three real numbers (x, y, z), found {type(v).__name__} {show_value(v)}")
