"""A walker's stride profile and holding offset, fitted from recordings with positional truth."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from pdr.errors import ConfigError, TraceError
from pdr.motion.stride import StrideProfile
from pdr.pipeline.config import PipelineConfig
from pdr.pipeline.run import run_pipeline

__all__ = ["fit_profile_traces"]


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
    from pdr.motion.filters import uniform_resample
    from pdr.motion.steps import detect_steps
    from pdr.motion.stride import fit_profile
    from pdr.position.track import truth_xy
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
