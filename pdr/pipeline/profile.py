"""A walker's stride profile, holding offset and phone's gyro yaw bias, fitted from recordings with positional truth."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from pdr.errors import ConfigError, TraceError
from pdr.motion.stride import StrideProfile
from pdr.pipeline.config import PipelineConfig
from pdr.pipeline.run import finish_track, prepare_track

__all__ = ["GYRO_BIAS_GRID_DEG_S", "GYRO_BIAS_SEARCH_MAX_DEG_S", "fit_profile_traces"]

#: The gyro yaw biases tried (deg/s), then the best refined by half a grid step either side
GYRO_BIAS_GRID_DEG_S = (-0.3, -0.2, -0.1, 0.0, 0.1, 0.2, 0.3)
#: Where the least lies at the grid's edge, the search steps on out while the error falls, to this (deg/s)
GYRO_BIAS_SEARCH_MAX_DEG_S = 1.5


def fit_profile_traces(
    traces,
    config: PipelineConfig | None = None,
    model: str = "weinberg",
    floorplans=None,
    calibration=None,
    fit_heading_offset: bool = True,
    fit_gyro_bias: bool = True,
) -> StrideProfile:
    """Fit a walker's stride profile (holding offset, gyro yaw bias) from traces with positional truth.

    The stride parameters come from :func:`pdr.motion.stride.fit_profile` (steps
    between truth points vs the straight distance). With
    ``fit_heading_offset`` the walks are then dead-reckoned with that profile
    and the profile's ``heading_offset_deg`` is the length-weighted circular
    mean, over all truth segments, of the angle from the track's displacement
    to the truth's displacement.

    With ``fit_gyro_bias`` too, the phone's gyro yaw bias (``gyro_bias_deg_s``: where the heading
    filter's bias state starts, :attr:`pdr.heading.fusion.FusionConfig.gyro_bias_deg_s`) is the
    value of :data:`GYRO_BIAS_GRID_DEG_S` (stepping on out to :data:`GYRO_BIAS_SEARCH_MAX_DEG_S` while
    the error falls, where the least is at its edge), refined by half a step either side, under which the
    walks' dead-reckoned positions have the least mean error against their truth (the start not
    scored), with the smoothed filter whatever ``config`` asks (the bias is the phone's); then the
    holding offset is fitted again under it. A phone's calibrated gyroscope keeps
    a residual bias of a tenth of a degree a second or so, which the compass alone corrects only
    slowly indoors: 6° a minute. A heading source that does not use the filter (the compass, the
    phone's rotation vector) gives the same tracks under every value, and the bias stays 0.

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
    if not fit_heading_offset and not fit_gyro_bias:
        return prof
    fit = dict(prof.fit)
    runs = [(tr, fp, tt, txy, {}) for tr, fp, (_, tt, txy) in zip(traces, fps, walks, strict=True)]
    if fit_heading_offset:
        off, _ = _dead_reckoned(runs, cfg, calibration, prof)
        prof = dataclasses.replace(prof, heading_offset_deg=round(off, 3))
        fit["heading_offset_fitted"] = True
    if fit_gyro_bias:
        # the phone's bias, not the filter's: searched with the smoother, which sees it best
        # (a bias the configuration states is set aside: the profile's is searched)
        smooth = cfg.with_heading(fusion=dataclasses.replace(cfg.fusion, smooth=True, gyro_bias_deg_s=None))
        err0 = _dead_reckoned(runs, smooth, calibration, prof)[1]
        bias, err = _gyro_bias_deg_s(runs, smooth, calibration, prof, err0)
        fit["gyro_bias"] = {"filter": "smoothed", "mean_m_without": round(err0, 4), "mean_m": round(err, 4)}
        if bias:
            prof = dataclasses.replace(prof, gyro_bias_deg_s=bias)
            if fit_heading_offset:  # the holding offset again, under the bias
                off, _ = _dead_reckoned(runs, cfg, calibration, prof)
                prof = dataclasses.replace(prof, heading_offset_deg=round(off, 3))
    return dataclasses.replace(prof, fit=fit)


def _dead_reckoned(runs: list, cfg: PipelineConfig, calibration, prof: StrideProfile) -> tuple[float, float]:  # noqa: ANN001
    """The walks dead-reckoned with ``prof``: (holding offset still to apply deg, mean position error m).

    The offset: the length-weighted circular mean over the truth segments of the clockwise angle
    from the track's displacement to the truth's. The error: over every truth point but the first.
    Each walk's calibration data and motion stage are made once (kept in its ``memo``): the fits
    change only the heading's options and the profile's heading fields, which they do not read.
    """
    from pdr.calibration.data import find_calibration_data
    from pdr.motion.prepare import prepare_motion

    num, e_sum, e_n = 0.0 + 0.0j, 0.0, 0
    for tr, fp, tt, txy, memo in runs:
        if not memo:
            memo.update(data=None if calibration is not None else find_calibration_data(tr, cfg.calibration_window_s),
                        motion=prepare_motion(tr, cfg, prof))
        res = finish_track(prepare_track(tr, cfg, fp, calibration, prof, calibration_data=memo["data"],
                                         motion=memo["motion"]))
        if len(res) == 0:
            continue
        est = res.position_at(tt)
        e = np.hypot(*(est[1:] - txy[1:]).T)
        e_sum, e_n = e_sum + float(np.sum(e)), e_n + e.size
        de = np.diff(est, axis=0)
        dt_ = np.diff(txy, axis=0)
        le = np.hypot(*de.T)
        lt = np.hypot(*dt_.T)
        ok = (le > 0.5) & (lt > 0.5)
        # clockwise angle from estimate to truth direction
        ang = np.arctan2(dt_[ok, 0], dt_[ok, 1]) - np.arctan2(de[ok, 0], de[ok, 1])
        num += np.sum(lt[ok] * np.exp(1j * ang))
    off = prof.heading_offset_deg + (math.degrees(float(np.angle(num))) if abs(num) > 0 else 0.0)
    return off, (e_sum / e_n if e_n else float("nan"))


def _gyro_bias_deg_s(runs: list, cfg: PipelineConfig, calibration, prof: StrideProfile,  # noqa: ANN001
                     err0_m: float) -> tuple[float, float]:
    """The grid's bias (refined) of least mean position error, and that error; (0, ``err0_m``) when it changes nothing."""
    if not math.isfinite(err0_m):
        return 0.0, err0_m
    errs = {0.0: err0_m}

    def error(b: float) -> float:
        b = round(b, 4)
        if b not in errs:
            errs[b] = _dead_reckoned(runs, cfg, calibration, dataclasses.replace(prof, gyro_bias_deg_s=b))[1]
        return errs[b]

    step = round(GYRO_BIAS_GRID_DEG_S[1] - GYRO_BIAS_GRID_DEG_S[0], 4)
    if error(step) == err0_m and error(-step) == err0_m:
        return 0.0, err0_m  # the heading source does not use the filter's bias
    best = min(GYRO_BIAS_GRID_DEG_S, key=error)
    edge = max(abs(b) for b in GYRO_BIAS_GRID_DEG_S)
    while abs(best) >= edge - 1e-9 and abs(best) + step <= GYRO_BIAS_SEARCH_MAX_DEG_S + 1e-9:
        # the least at the grid's edge: a larger bias (a gyroscope the OS calibrates less well), step on out
        nxt = round(best + math.copysign(step, best), 4)
        if error(nxt) >= error(best):
            break
        best, edge = nxt, abs(nxt)
    best = round(min((best - step / 2, best, best + step / 2), key=error), 4)
    return (best, errs[best]) if errs[best] < err0_m else (0.0, err0_m)
