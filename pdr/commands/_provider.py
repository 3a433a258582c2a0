"""The heading provider the options of ``pdr stream`` and ``pdr serve`` ask for, checked and loaded once.

:func:`provider_recipe` reads the options (``--lat/--lon``, ``--date``, ``--calibration``,
``--map``/``--level``, ``--device-profile``, ``--reorder-window-s``) into a
:class:`ProviderRecipe`; :meth:`ProviderRecipe.make` builds a fresh provider from it (``pdr serve``:
one a phone).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import math
import re
from dataclasses import dataclass
from typing import Any, TextIO

from pdr.commands._common import say
from pdr.errors import ConfigError

__all__ = ["ProviderRecipe", "provider_recipe"]


def _when_utc(text: str | None) -> _dt.datetime | None:
    if text is None:
        return None
    try:
        if not re.fullmatch(r"\d{4}-\d{2}-\d{2}", text):
            raise ValueError
        d = _dt.date.fromisoformat(text)
    except ValueError:
        raise ConfigError(f"--date: expected a date YYYY-MM-DD, found {text!r}") from None
    return _dt.datetime(d.year, d.month, d.day, tzinfo=_dt.timezone.utc)


def _place(args: argparse.Namespace) -> tuple[float, float] | None:
    lat, lon = args.lat, args.lon
    if lat is None and lon is None:
        return None
    if lat is None or lon is None:
        given, missing = ("--lat", "--lon") if lon is None else ("--lon", "--lat")
        raise ConfigError(f"{given}: expected {missing} with it, found {given} alone")
    if not (math.isfinite(lat) and -90.0 <= lat <= 90.0):
        raise ConfigError(f"--lat: expected degrees in -90..90, found {lat:g}")
    if not (math.isfinite(lon) and -180.0 <= lon <= 180.0):
        raise ConfigError(f"--lon: expected degrees in -180..180, found {lon:g}")
    return lat, lon


@dataclass(frozen=True)
class ProviderRecipe:
    """What the options ask of a heading provider, checked once; :meth:`make` builds one (``pdr serve``: one a phone).

    Attributes
    ----------
    config : ProviderConfig
    place : (lat_deg, lon_deg) or None
    calibration : MagCalibration or None
    floorplan : FloorPlan or None
    """

    config: Any
    place: tuple[float, float] | None
    calibration: Any
    floorplan: Any

    def with_profile(self, profile: Any, holding_offset: bool = False) -> ProviderRecipe:
        """The recipe with a walker's stride profile (None: unchanged).

        The profile's phone gyro yaw bias becomes the filter's prior and its gyro scale the turn's factor
        (:func:`pdr.heading.fusion.with_phone_gyro`,
        as ``pdr track --profile``); with ``holding_offset``, its holding offset is added to every heading.
        """
        from dataclasses import replace

        from pdr.heading.fusion import with_phone_gyro

        if profile is None:
            return self
        cfg = self.config
        fusion = with_phone_gyro(cfg.fusion, profile.gyro_bias_deg_s, profile.gyro_scale)
        offset = cfg.heading_offset_deg + profile.heading_offset_deg if holding_offset else cfg.heading_offset_deg
        if fusion is cfg.fusion and offset == cfg.heading_offset_deg:
            return self
        return replace(self, config=replace(cfg, fusion=fusion, heading_offset_deg=offset))

    def make(self, when_utc: _dt.datetime | None = None) -> Any:
        """A fresh :class:`~pdr.heading.provider.HeadingProvider`; ``when_utc``: the model's date when ``--date`` gave none."""
        from dataclasses import replace

        from pdr.heading.provider import HeadingProvider

        cfg = self.config
        if when_utc is not None and cfg.when_utc is None:
            cfg = replace(cfg, when_utc=when_utc)
        return HeadingProvider(cfg, place=self.place, calibration=self.calibration, floorplan=self.floorplan)


def provider_recipe(args: argparse.Namespace, err: TextIO, command: str = "pdr stream") -> ProviderRecipe:
    """The provider the options of ``pdr stream`` ask for, checked and loaded once.

    The options: ``--lat/--lon``, ``--date``, ``--calibration``, ``--map``/``--level``,
    ``--device-profile``, ``--reorder-window-s``; ``command`` names the command in its warnings.

    Raises
    ------
    ConfigError, OSError
        A bad option or an unreadable file (the command exits 2).
    """
    from pdr.heading.provider import ProviderConfig

    w = args.reorder_window_s
    if not (math.isfinite(w) and 0.0 <= w <= 5.0):
        raise ConfigError(f"--reorder-window-s: expected seconds in 0..5, found {w:g}")
    if args.level is not None and args.map is None:
        raise ConfigError(f"--level {args.level}: expected --map with it, found no --map")
    place = _place(args)
    when = _when_utc(args.date)
    cal = fp = None
    if args.calibration:
        from pdr.calibration import MagCalibration

        cal = MagCalibration.load(args.calibration)
        if not cal.accepted:
            why = "; ".join(getattr(cal.quality, "reasons", ()) or ()) or "refused by its quality checks"
            say(f"warning: {args.calibration}: the calibration did not pass its quality checks ({why}); "
                  "applied as given", err)
    if args.map:
        from pdr.floorplan import load_floorplan

        fp = load_floorplan(args.map, level=args.level)
        if place is None and fp.georeferenced:
            place = (float(fp.origin_lat_deg), float(fp.origin_lon_deg))
    if when is not None:
        if place is None:
            say(f"warning: {command}: --date {args.date}: no place (--lat/--lon or a georeferenced --map), "
                  "so no magnetic model is used and the date has no effect", err)
        else:
            from pdr.errors import TraceError
            from pdr.geomag import earth_field

            try:
                earth_field(place[0], place[1], when)
            except TraceError as e:
                say(f"warning: {command}: --date {args.date}: {e}; the nearest model is extrapolated", err)
    if getattr(args, "device_profile", None) and cal is None:
        from pdr.calibration.online import DeviceProfile

        cal = DeviceProfile.load(args.device_profile).calibration()
    return ProviderRecipe(ProviderConfig(reorder_window_s=w, when_utc=when), place, cal, fp)
