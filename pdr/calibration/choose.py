"""The calibration stage of the pipeline: which magnetometer calibration a trace gets when none is given."""

from __future__ import annotations

from typing import Any

from pdr.errors import ConfigError

__all__ = ["choose_calibration"]


def choose_calibration(trace, cfg, data=None) -> tuple[Any, dict | None, list[str]]:  # noqa: ANN001
    """The calibration the pipeline applies to a trace when none is given: (calibration or None, info, warnings).

    ``cfg.calibration_method`` named: that method fitted on the data made for it
    (:func:`pdr.calibration.fit_method`); accepted → used; refused, not applicable or failed → None
    (the OS-calibrated stream; the commands warn of it from ``info``). Not named: a calibration motion in the recording (tumble, else
    flat turn) is fitted (ellipsoid then auto on a tumble, auto on a flat turn) when the trace has
    the raw magnetometer; a trace whose only magnetometer is raw gets ``auto`` (on the walk when
    nothing else exists). ``info`` is ``info["calibration"]``: method, status, used, window, reason.

    Parameters
    ----------
    trace : Trace
    cfg : PipelineConfig
    data : CalibrationData or None
        :func:`pdr.calibration.data.find_calibration_data` of the trace (found here when None).
    """
    from pdr.trace import MAG, MAG_UNCAL

    method = cfg.calibration_method
    if method is not None:
        from pdr.calibration.fit import METHODS

        if method not in METHODS:
            raise ConfigError(f"pipeline.calibration_method: expected one of {', '.join(METHODS)}, found {method!r}")
    if cfg.heading_source == "gyro" or not (trace.has(MAG) or trace.has(MAG_UNCAL)):
        return None, None, []
    raw_only = trace.has(MAG_UNCAL) and trace[MAG_UNCAL].bias is None and not trace.has(MAG) and cfg.magnetometer == "auto"
    if method is None and (not trace.has(MAG_UNCAL) or cfg.magnetometer == "os"):
        return None, None, []
    # only a recording with a raw magnetometer (or a method named) loads the fits
    from pdr.calibration.data import find_calibration_data
    from pdr.calibration.from_trace import fit_method
    from pdr.calibration.quality import Tolerances

    if data is None:
        data = find_calibration_data(trace, cfg.calibration_window_s)
    if method is not None:
        tries: tuple[str, ...] = (method,)
    elif data.has_motion or data.named is not None or raw_only:
        tries = ("ellipsoid", "auto") if data.tumble is not None and data.named is None else ("auto",)
    else:
        return None, None, []
    tol = Tolerances(field_reference=cfg.field_reference)
    res = None
    for m in tries:
        res = fit_method(trace, m, data, tol, lat_deg=cfg.lat_deg, lon_deg=cfg.lon_deg)
        if res.status == "accepted":
            break
    info = res.to_dict()
    where = "" if res.window is None else f" ({res.label})"
    warnings: list[str] = []
    cal = res.usable  # refused, not applicable, failed: None (the commands warn of the fallback from info)
    if cal is not None and method is None:
        warnings.append(f"calibration fitted{where}: {cal.method}, h = ("
                        + ", ".join(f"{v:.1f}" for v in cal.hard_iron_ut) + ") µT")
    if cal is not None and cal.quality is not None:
        warnings += [f"calibration {cal.method}: {w}" for w in cal.quality.warnings]
    return cal, info, warnings
