"""A walker's stride profile, holding offset and phone's gyro yaw bias and scale, fitted from recordings with positional truth."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from pdr.errors import ConfigError, TraceError
from pdr.motion.stride import StrideProfile
from pdr.pipeline.config import PipelineConfig
from pdr.pipeline.run import finish_track, prepare_track

__all__ = ["GYRO_BIAS_GRID_DEG_S", "GYRO_BIAS_SEARCH_MAX_DEG_S", "GYRO_SCALE_GRID", "GYRO_SCALE_SEARCH", "fit_profile_traces"]

#: The gyro yaw biases tried (deg/s), then the best refined by half a grid step either side
GYRO_BIAS_GRID_DEG_S = (-0.3, -0.2, -0.1, 0.0, 0.1, 0.2, 0.3)
#: Where the least lies at the grid's edge, the search steps on out while the error falls, to this (deg/s)
GYRO_BIAS_SEARCH_MAX_DEG_S = 1.5
#: The gyro scales tried (the factor on its turn), then as the bias: stepped on out to
#: :data:`GYRO_SCALE_SEARCH` (a phone's calibrated gyroscope is a few % off at most: a wider search
#: fits a handful of walks' noise, 5 walks of MS F1 ran to 1.1), refined by half a step
GYRO_SCALE_GRID = (0.98, 0.99, 1.0, 1.01, 1.02)
GYRO_SCALE_SEARCH = (0.97, 1.03)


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
    scored), with the smoothed filter whatever ``config`` asks (the bias is the phone's); then, under
    that bias, its gyroscope's scale (``gyro_scale``, the factor on its turn) the same way on
    :data:`GYRO_SCALE_GRID`; then the holding offset is fitted again under both. A phone's calibrated gyroscope keeps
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
        # (a bias or scale the configuration states is set aside: the profile's is searched)
        smooth = cfg.with_heading(fusion=dataclasses.replace(cfg.fusion, smooth=True, gyro_bias_deg_s=None,
                                                             gyro_scale=None))
        err0 = _dead_reckoned(runs, smooth, calibration, prof)[1]
        bias, err = _search(runs, smooth, calibration, prof, "gyro_bias_deg_s", GYRO_BIAS_GRID_DEG_S,
                            (-GYRO_BIAS_SEARCH_MAX_DEG_S, GYRO_BIAS_SEARCH_MAX_DEG_S), err0)
        fit["gyro_bias"] = {"filter": "smoothed", "mean_m_without": round(err0, 4), "mean_m": round(err, 4)}
        prof = dataclasses.replace(prof, gyro_bias_deg_s=bias)
        # then the scale of its turn, under that bias
        scale, err_s = _search(runs, smooth, calibration, prof, "gyro_scale", GYRO_SCALE_GRID, GYRO_SCALE_SEARCH, err)
        fit["gyro_scale"] = {"filter": "smoothed", "mean_m_without": round(err, 4), "mean_m": round(err_s, 4)}
        prof = dataclasses.replace(prof, gyro_scale=scale)
        if fit_heading_offset and (bias or scale != 1.0):  # the holding offset again, under them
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


def _search(runs: list, cfg: PipelineConfig, calibration, prof: StrideProfile, name: str,  # noqa: ANN001
            grid: tuple[float, ...], limits: tuple[float, float], err0_m: float) -> tuple[float, float]:
    """The profile field ``name``'s value of least mean position error, and that error.

    Tried on ``grid`` (its middle: as ``prof`` has it, scored ``err0_m``), stepped on past the grid's
    edge within ``limits`` while the error falls, refined by half a step either side. The middle and
    ``err0_m`` when nothing does better (or nothing changes: a heading source without the filter).
    """
    none = grid[len(grid) // 2]
    if not math.isfinite(err0_m):
        return none, err0_m
    errs = {none: err0_m}

    def error(v: float) -> float:
        v = round(v, 4)
        if v not in errs:
            errs[v] = _dead_reckoned(runs, cfg, calibration, dataclasses.replace(prof, **{name: v}))[1]
        return errs[v]

    step = round(grid[1] - grid[0], 4)
    if error(none + step) == err0_m and error(none - step) == err0_m:
        return none, err0_m  # the heading source does not use the filter's gyroscope
    best = min(grid, key=error)
    edge = abs(grid[-1] - none)  # the grid is symmetric about its middle
    while abs(best - none) >= edge - 1e-9:
        # the least at (or past) the grid's edge: a gyroscope the OS calibrates less well, step on out
        nxt = round(best + math.copysign(step, best - none), 4)
        if not limits[0] - 1e-9 <= nxt <= limits[1] + 1e-9 or error(nxt) >= error(best):
            break
        best = nxt
    near = (v for v in (best - step / 2, best, best + step / 2) if limits[0] - 1e-9 <= v <= limits[1] + 1e-9)
    best = round(min(near, key=error), 4)
    return (best, errs[best]) if errs[best] < err0_m else (none, err0_m)
