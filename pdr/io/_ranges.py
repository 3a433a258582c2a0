"""Plausible ranges of a trace's times, values, truth and metadata (:func:`check_ranges`; re-exported by :mod:`pdr.io._validate`)."""

from __future__ import annotations

import dataclasses
import datetime as _dt
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from pdr.io._stream import Report, subset_stream
from pdr.trace import (
    MAG,
    MAG_UNCAL,
    GroundTruth,
    SensorStream,
    TraceMetadata,
)

__all__ = ["MAX_TIME_S", "MAX_TRUTH_XY_M", "MAX_VALUE", "START_YEARS", "check_ranges"]


#: Largest plausible |timestamp|, s (Unix seconds of the year 2286; a relative clock is far below).
MAX_TIME_S = 1e10

#: Largest plausible |sensor value| in pdr's units (m/s², rad/s, hPa, deg, ...); the magnetometer is
#: judged by its own glitch test (:func:`magnetometer_glitches`).
MAX_VALUE = 1e9

#: Largest plausible |truth x / y|, m (10,000 km from the origin).
MAX_TRUTH_XY_M = 1e7

#: Plausible years of a recording's start (first and last).
START_YEARS = (1970, 2100)

#: Plausible place of a recording: field -> (low, high).
_PLACE_RANGES = {"lat_deg": (-90.0, 90.0), "lon_deg": (-180.0, 180.0), "alt_m": (-12_000.0, 100_000.0)}


def _rows_beyond(v: np.ndarray, limit: float) -> np.ndarray:
    """Which rows of ``v`` hold a value beyond ±``limit`` (one pass when none does, the usual case)."""
    big = np.abs(v) > limit
    return big.any(axis=1) if big.any() else np.zeros(v.shape[0], dtype=bool)


def _fmt_found(v: Any) -> str:
    r = repr(v)
    return r if len(r) <= 40 else r[:37] + "..."


def check_ranges(
    sensors: Mapping[str, SensorStream],
    metadata: TraceMetadata,
    truth: GroundTruth | None,
    rep: Report,
) -> tuple[dict[str, SensorStream], TraceMetadata, GroundTruth | None]:
    """Refuse or drop values outside physical ranges, naming the field.

    - a stream with a time beyond ±``MAX_TIME_S`` is refused (no clock reads so);
    - samples (other than the magnetometer's) with a value beyond ±``MAX_VALUE`` are dropped, with a warning;
    - metadata ``lat_deg`` / ``lon_deg`` / ``alt_m`` that are not numbers in -90..90 / -180..180 /
      -12..100 km, and a ``start_utc`` outside the years ``START_YEARS``, are left unknown, with a warning;
    - truth points with ``x_m`` / ``y_m`` beyond ±``MAX_TRUTH_XY_M`` or ``lat_deg`` / ``lon_deg`` outside
      their ranges (or infinite) are dropped, with a warning (all of them: no truth).

    Raises
    ------
    TraceError
        A stream's times beyond ±``MAX_TIME_S``.
    """
    out: dict[str, SensorStream] = {}
    for name, st in sensors.items():
        tmax = float(np.max(np.abs(st.t_s))) if len(st) else 0.0
        if tmax > MAX_TIME_S:
            raise rep.error(f"{name}: expected times within ±{MAX_TIME_S:g} s (Unix seconds to the year 2286), "
                            f"found {tmax:.6g} s")
        if name not in (MAG, MAG_UNCAL) and len(st):
            with np.errstate(invalid="ignore"):
                bad = _rows_beyond(st.values, MAX_VALUE)
                if st.bias is not None:
                    bad |= _rows_beyond(st.bias, MAX_VALUE)
            if bad.any():
                nb = int(bad.sum())
                rep.warn(f"{name}: dropped {nb} sample{'s' * (nb != 1)} with a value beyond ±{MAX_VALUE:g} "
                         f"(not a physical reading)")
                st = subset_stream(st, ~bad)
                if len(st) == 0:
                    continue
        out[name] = st
    if not out:
        raise rep.error("expected sensor samples, found none within physical ranges")
    fix: dict[str, Any] = {}
    for f, (lo, hi) in _PLACE_RANGES.items():
        v = getattr(metadata, f)
        if v is None:
            continue
        ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and lo <= v <= hi
        if not ok:
            rep.warn(f"metadata {f}: expected a number from {lo:g} to {hi:g}, found {_fmt_found(v)}; left unknown")
            fix[f] = None
    if "lat_deg" in fix or "lon_deg" in fix:  # a place is both or neither
        fix["lat_deg"] = fix["lon_deg"] = None
    st_utc = metadata.start_utc
    if st_utc is not None and not (isinstance(st_utc, _dt.datetime) and START_YEARS[0] <= st_utc.year <= START_YEARS[1]):
        rep.warn(f"metadata start_utc: expected a date in the years {START_YEARS[0]}-{START_YEARS[1]}, "
                 f"found {_fmt_found(st_utc.isoformat() if isinstance(st_utc, _dt.datetime) else st_utc)}; left unknown")
        fix["start_utc"] = None
    if fix:
        metadata = dataclasses.replace(metadata, **fix)
    if truth is not None and len(truth.t_s):
        keep = np.ones(truth.t_s.shape[0], dtype=bool)
        limits = {"x_m": (-MAX_TRUTH_XY_M, MAX_TRUTH_XY_M), "y_m": (-MAX_TRUTH_XY_M, MAX_TRUTH_XY_M),
                  "lat_deg": _PLACE_RANGES["lat_deg"], "lon_deg": _PLACE_RANGES["lon_deg"]}
        for f, (lo, hi) in limits.items():
            v = getattr(truth, f)
            if v is None:
                continue
            with np.errstate(invalid="ignore"):
                bad = (v < lo) | (v > hi)  # NaN (no fix at this point) is left as it is
            if bad.any():
                nb = int(bad.sum())
                i = int(np.argmax(bad))
                rep.warn(f"truth {f}: expected values from {lo:g} to {hi:g}, found {float(v[i]):.6g} (at t={truth.t_s[i]:.3f} s); "
                         f"dropped {nb} truth point{'s' * (nb != 1)}")
                keep &= ~bad
        if not keep.all():
            if keep.any():
                truth = dataclasses.replace(
                    truth,
                    t_s=truth.t_s[keep],
                    **{f: getattr(truth, f)[keep] for f in ("x_m", "y_m", "lat_deg", "lon_deg", "floor")
                       if getattr(truth, f) is not None},
                    series={k: v[keep] for k, v in truth.series.items()},
                )
            else:
                rep.warn("truth: no point left within physical ranges; the trace has no truth")
                truth = None
    return out, metadata, truth
