"""Ground truth of a recorded walk: :class:`GroundTruth` (re-exported by :mod:`pdr.trace`)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from pdr.errors import TraceError
from pdr.sensor_stream import readonly_array

__all__ = ["GroundTruth"]


@dataclass(frozen=True)
class GroundTruth:
    """Timed ground truth of a walk.

    Attributes
    ----------
    t_s : (N,) float, s, on the trace's clock.
    x_m, y_m : (N,) float or None
        Position in the map frame, metres (x right, y up on the drawing).
    lat_deg, lon_deg : (N,) float or None
        Position in WGS84 degrees (IPIN POSI lines).
    floor : (N,) float or None
        Floor number where known.
    series : mapping of name -> (N,) float
        Dense extra truth sampled at ``t_s`` (simulated walks), named with
        units: ``heading_true_deg``, ``heading_magnetic_deg``,
        ``walk_heading_true_deg``, ``qw``, ``qx``, ``qy``, ``qz`` (device to
        ENU, scalar first)...
    events : mapping of name -> (M,) float
        Event truth of any length: ``step_t_s``, ``stride_m``...
    """

    t_s: np.ndarray
    x_m: np.ndarray | None = None
    y_m: np.ndarray | None = None
    lat_deg: np.ndarray | None = None
    lon_deg: np.ndarray | None = None
    floor: np.ndarray | None = None
    series: Mapping[str, np.ndarray] = field(default_factory=dict)
    events: Mapping[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        t = readonly_array(self.t_s, ndim=1, name="truth.t_s")
        object.__setattr__(self, "t_s", t)
        n = t.shape[0]
        for name in ("x_m", "y_m", "lat_deg", "lon_deg", "floor"):
            v = getattr(self, name)
            if v is not None:
                a = readonly_array(v, ndim=1, name=f"truth.{name}")
                if a.shape[0] != n:
                    raise TraceError(f"truth.{name}: expected {n} values, found {a.shape[0]}")
                object.__setattr__(self, name, a)
        if (self.x_m is None) != (self.y_m is None):
            raise TraceError("truth: x_m and y_m must be given together")
        if (self.lat_deg is None) != (self.lon_deg is None):
            raise TraceError("truth: lat_deg and lon_deg must be given together")
        ser = {}
        for k, v in dict(self.series).items():
            a = readonly_array(v, ndim=1, name=f"truth.{k}")
            if a.shape[0] != n:
                raise TraceError(f"truth.{k}: expected {n} values, found {a.shape[0]}")
            ser[k] = a
        object.__setattr__(self, "series", MappingProxyType(ser))
        ev = {k: readonly_array(v, ndim=1, name=f"truth.{k}") for k, v in dict(self.events).items()}
        object.__setattr__(self, "events", MappingProxyType(ev))

    def __len__(self) -> int:
        return int(self.t_s.shape[0])

    @property
    def has_xy(self) -> bool:
        """True when positions are in map metres."""
        return self.x_m is not None

    @property
    def has_latlon(self) -> bool:
        """True when positions are in WGS84 degrees."""
        return self.lat_deg is not None

    def slice(self, t0_s: float, t1_s: float) -> GroundTruth:
        """Truth with ``t0_s <= t_s <= t1_s``; events kept where they are times in that span."""
        m = (self.t_s >= t0_s) & (self.t_s <= t1_s)

        def sel(a: np.ndarray | None) -> np.ndarray | None:
            return None if a is None else a[m]

        events = dict(self.events)
        if "step_t_s" in events:
            em = (events["step_t_s"] >= t0_s) & (events["step_t_s"] <= t1_s)
            for k, v in list(events.items()):
                if v.shape == events["step_t_s"].shape:
                    events[k] = v[em]
        return GroundTruth(
            t_s=self.t_s[m],
            x_m=sel(self.x_m),
            y_m=sel(self.y_m),
            lat_deg=sel(self.lat_deg),
            lon_deg=sel(self.lon_deg),
            floor=sel(self.floor),
            series={k: v[m] for k, v in self.series.items()},
            events=events,
        )
