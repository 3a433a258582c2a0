"""Calibration inputs from a :class:`~pdr.trace.Trace`, and the whole fit in one call.

The raw (uncalibrated) magnetometer is used when the trace has it
(``MAG_UNCAL``: Android ``TYPE_MAGNETIC_FIELD_UNCALIBRATED``), else the OS-
calibrated one (``MAG``, which then only gets a residual correction); gravity
on the magnetometer's times is the gyro-aided tilt (:func:`pdr.attitude.gravity_gyro_aided`)
when there is a gyroscope, else the accelerometer low-passed. The expected field is the World Magnetic Model at the trace's
place and date (or a place given by the caller); without a place the fit is
judged on the field's own consistency.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pdr.calibration.fit import fit_calibration
from pdr.calibration.model import MagCalibration
from pdr.calibration.quality import ExpectedField, Tolerances
from pdr.errors import CalibrationError, TraceError
from pdr.trace import ACC, GRAVITY, GYRO, GYRO_UNCAL, MAG, MAG_UNCAL, Trace

__all__ = ["CalibrationInputs", "calibration_inputs", "expected_field_for", "calibrate_trace"]


@dataclass(frozen=True)
class CalibrationInputs:
    """Samples a calibration is fitted to, on the magnetometer's clock.

    Attributes
    ----------
    t_s : (N,) s (source clock)
    mag_ut : (N, 3) µT
    gravity_mps2 : (N, 3) low-passed specific force, or None without an accelerometer
    os_bias_ut : (N, 3) the OS's hard-iron estimate, or None
    source : str — the stream used (``magnetometer_uncalibrated`` or ``magnetometer``)
    turn_coverage : float or None — heading circle swept by the gyroscope alone (0–1)
    gyro_radps : (N, 3) rad/s interpolated onto ``t_s``, or None without a gyroscope
    """

    t_s: np.ndarray
    mag_ut: np.ndarray
    gravity_mps2: np.ndarray | None
    os_bias_ut: np.ndarray | None
    source: str
    turn_coverage: float | None = None
    gyro_radps: np.ndarray | None = None


def calibration_inputs(trace: Trace, use_uncalibrated: bool = True, gravity_cutoff_hz: float = 1.0,
                       window_s: tuple[float, float] | None = None) -> CalibrationInputs:
    """Magnetometer, gravity and OS bias of a trace on the magnetometer's time base.

    ``window_s`` = (t0, t1) on the trace's clock keeps the magnetometer samples of that stretch
    only, with gravity still tracked over the whole trace (a tilt filter started inside a
    calibration motion would need seconds to settle).

    Raises
    ------
    TraceError
        The trace has no magnetometer.
    """
    from pdr.signal import gravity_lowpass

    name = MAG_UNCAL if use_uncalibrated and trace.has(MAG_UNCAL) else MAG
    ms = trace[name]
    if window_s is not None:
        ms = ms.slice(float(window_s[0]), float(window_s[1]))
        if len(ms) < 2:
            raise TraceError(f"{trace.metadata.path or 'trace'}: expected magnetometer samples in "
                             f"{window_s[0]:g}..{window_s[1]:g} s, found {len(ms)}")
    t = ms.t_s
    grav = None
    acc_name = ACC if trace.has(ACC) else (GRAVITY if trace.has(GRAVITY) else None)
    if acc_name is not None and len(trace[acc_name]) >= 2:
        a = trace[acc_name]
        keep = (t >= a.t_s[0]) & (t <= a.t_s[-1])
        if keep.sum() >= 2:
            ms = ms.slice(float(t[keep][0]), float(t[keep][-1]))
            t = ms.t_s
            acc = a.interp(t)
            rate = ms.rate_hz
            if acc_name == ACC and trace.has(GYRO) and len(trace[GYRO]) >= 2:
                # the gyro-aided tilt: right through a calibration motion, where a low-pass of the
                # accelerometer is tilted (and the dip judged with it wrong by tens of degrees)
                from pdr.attitude import gravity_gyro_aided

                gs = trace[GYRO]
                g_acc = gravity_gyro_aided(a.t_s, a.values[:, :3], gs.t_s, gs.values[:, :3])
                grav = np.column_stack([np.interp(t, a.t_s, g_acc[:, j]) for j in range(3)])
            elif acc_name == ACC and np.isfinite(rate) and len(t) >= 16 and gravity_cutoff_hz < rate / 2:
                grav = gravity_lowpass(acc, rate, gravity_cutoff_hz)
            else:
                grav = acc
    sweep = None
    if grav is not None and trace.has(GYRO) and len(trace[GYRO]) >= 2:
        from pdr.attitude import heading_sweep_rad
        from pdr.calibration.quality import circle_coverage

        sweep = circle_coverage(heading_sweep_rad(trace[GYRO].interp(t), grav, t))
    gyro = None
    gname = GYRO if trace.has(GYRO) else (GYRO_UNCAL if trace.has(GYRO_UNCAL) else None)
    if gname is not None and len(trace[gname]) >= 2 and trace[gname].values.shape[1] >= 3:
        from pdr.calibration.gyro import gyro_on_mag_times

        gs = trace[gname]
        gyro = gyro_on_mag_times(t, gs.t_s, gs.values[:, :3])
    return CalibrationInputs(t_s=np.asarray(t), mag_ut=np.asarray(ms.values[:, :3]), gravity_mps2=grav,
                             os_bias_ut=None if ms.bias is None else np.asarray(ms.bias), source=name,
                             turn_coverage=sweep, gyro_radps=gyro)


def expected_field_for(trace: Trace, lat_deg: float | None = None, lon_deg: float | None = None) -> ExpectedField | None:
    """The WMM field at the trace's place and start date (``lat_deg``/``lon_deg`` override the place).

    None when the place or the date is unknown.
    """
    from pdr.geomag import earth_field

    md = trace.metadata
    lat = lat_deg if lat_deg is not None else md.lat_deg
    lon = lon_deg if lon_deg is not None else md.lon_deg
    if lat is None or lon is None or md.start_utc is None:
        return None
    try:
        f = earth_field(lat, lon, md.start_utc, alt_m=md.alt_m or 0.0, allow_outside=True)
    except TraceError as e:
        src = "--lat/--lon" if lat_deg is not None else "trace metadata"
        raise TraceError(f"{md.path or 'trace'}: place from the {src}: {e}") from None
    return ExpectedField.from_earth_field(f)


def calibrate_trace(
    trace: Trace,
    method: str = "auto",
    tolerances: Tolerances | None = None,
    expected: ExpectedField | None = None,
    lat_deg: float | None = None,
    lon_deg: float | None = None,
    use_uncalibrated: bool = True,
    gravity_cutoff_hz: float = 1.0,
    where: str | None = None,
    window_s: tuple[float, float] | None = None,
) -> tuple[MagCalibration, CalibrationInputs]:
    """Fit a calibration to a whole trace, or to its stretch ``window_s`` = (t0, t1) (trace clock).

    Raises
    ------
    CalibrationError
        From :func:`fit_calibration`, prefixed with ``where`` (default the trace's path).
    """
    inp = calibration_inputs(trace, use_uncalibrated, gravity_cutoff_hz, window_s)
    exp = expected if expected is not None else expected_field_for(trace, lat_deg, lon_deg)
    try:
        cal = fit_calibration(inp.mag_ut, inp.gravity_mps2, method=method, expected=exp, tolerances=tolerances,
                              os_bias_ut=inp.os_bias_ut, turn_coverage=inp.turn_coverage,
                              gyro_radps=inp.gyro_radps, t_s=inp.t_s)
    except CalibrationError as e:
        raise CalibrationError(f"{where or trace.metadata.path or 'trace'}: {e}") from None
    return cal, inp
