"""Calibration inputs from a :class:`~pdr.trace.Trace`, and the whole fit in one call.

The raw (uncalibrated) magnetometer is used when the trace has it
(``MAG_UNCAL``: Android ``TYPE_MAGNETIC_FIELD_UNCALIBRATED``), else the OS-
calibrated one (``MAG``, which then only gets a residual correction); gravity
on the magnetometer's times is the gyro-aided tilt (:func:`pdr.motion.attitude.gravity_gyro_aided`)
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

__all__ = ["CalibrationInputs", "CalibrationResult", "calibration_inputs", "expected_field_for", "calibrate_trace",
           "fit_method", "os_bias_ut", "STATUSES"]

#: What became of a method on a recording.
STATUSES = ("accepted", "refused", "not-applicable", "failed")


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
    from pdr.motion.filters import gravity_lowpass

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
                from pdr.motion.attitude import gravity_gyro_aided

                gs = trace[GYRO]
                g_acc = gravity_gyro_aided(a.t_s, a.values[:, :3], gs.t_s, gs.values[:, :3])
                grav = np.column_stack([np.interp(t, a.t_s, g_acc[:, j]) for j in range(3)])
            elif acc_name == ACC and np.isfinite(rate) and len(t) >= 16 and gravity_cutoff_hz < rate / 2:
                grav = gravity_lowpass(acc, rate, gravity_cutoff_hz)
            else:
                grav = acc
    sweep = None
    if grav is not None and trace.has(GYRO) and len(trace[GYRO]) >= 2:
        from pdr.calibration.quality import circle_coverage
        from pdr.motion.attitude import heading_sweep_rad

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


def os_bias_ut(trace: Trace) -> np.ndarray | None:
    """The phone's own hard-iron estimate (median of the finite ``MAG_UNCAL.bias`` rows), µT, or None."""
    if not trace.has(MAG_UNCAL) or trace[MAG_UNCAL].bias is None:
        return None
    b = np.asarray(trace[MAG_UNCAL].bias, dtype=np.float64).reshape(-1, 3)
    b = b[np.isfinite(b).all(axis=1)]
    return np.median(b, axis=0) if len(b) else None


def os_field_for(trace: Trace, inp: CalibrationInputs) -> ExpectedField | None:
    """The field the phone's own calibration reads over the window (``MAG``: median strength and dip).

    A local reference measured in the building (the seed paper judged its fits by what an
    undisturbed place of its own building read), used before the World Magnetic Model to fix the
    centre of a sphere through a turn in place; like the model, a warning, not a gate. None without
    an OS-calibrated stream beside the raw one, or with fewer than 10 samples in the window.
    """
    from pdr.frames import dip_angle_deg

    if inp.source != MAG_UNCAL or not trace.has(MAG):
        return None
    ms = trace[MAG].slice(float(inp.t_s[0]), float(inp.t_s[-1]))
    if len(ms) < 10:
        return None
    m = np.asarray(ms.values[:, :3], dtype=np.float64)
    ok = np.isfinite(m).all(axis=1)
    if ok.sum() < 10:
        return None
    total = float(np.median(np.linalg.norm(m[ok], axis=1)))
    if not 1.0 < total < 1000.0:
        return None
    dip = None
    if inp.gravity_mps2 is not None:
        g = np.column_stack([np.interp(ms.t_s, inp.t_s, inp.gravity_mps2[:, j]) for j in range(3)])
        d = dip_angle_deg(m[ok], g[ok])
        d = d[np.isfinite(d)]
        dip = float(np.median(d)) if d.size and -90.0 <= float(np.median(d)) <= 90.0 else None
    return ExpectedField(total_ut=total, dip_deg=dip, source="os")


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
    exp = expected
    if exp is None and tolerances is not None and tolerances.field_reference == "wmm":
        exp = expected_field_for(trace, lat_deg, lon_deg)
    if exp is None:
        exp = os_field_for(trace, inp) or expected_field_for(trace, lat_deg, lon_deg)
    try:
        cal = fit_calibration(inp.mag_ut, inp.gravity_mps2, method=method, expected=exp, tolerances=tolerances,
                              os_bias_ut=inp.os_bias_ut, turn_coverage=inp.turn_coverage,
                              gyro_radps=inp.gyro_radps, t_s=inp.t_s)
    except CalibrationError as e:
        raise CalibrationError(f"{where or trace.metadata.path or 'trace'}: {e}") from None
    return cal, inp


@dataclass(frozen=True)
class CalibrationResult:
    """A method fitted on the data made for it in a recording (:func:`fit_method`).

    Attributes
    ----------
    method : str
        The method asked for.
    status : str
        ``accepted`` (its own consistency checks pass), ``refused`` (a check fails: ``calibration``
        is still the fit, "as fitted"), ``not-applicable`` (the recording holds no data for it) or
        ``failed`` (the data could not be fitted at all: too few samples, constant field...).
    calibration : MagCalibration or None
        The fit, with its quality (also when refused); None when not applicable or failed.
    window : CalibrationWindow or None
        Where it was fitted (None for ``none``, and ``os`` over the whole recording).
    reason : str or None
        Why it was refused, not applicable, or failed (accepted: a note, e.g. that "none" and "os"
        are the same input on a recording whose only magnetometer is OS-calibrated).
    inputs : CalibrationInputs or None
        The samples of the window (for plots).
    """

    method: str
    status: str
    calibration: MagCalibration | None = None
    window: object | None = None
    reason: str | None = None
    inputs: CalibrationInputs | None = None

    @property
    def usable(self) -> MagCalibration | None:
        """The calibration a user gets: the fit when accepted, else None (the caller falls back)."""
        return self.calibration if self.status == "accepted" else None

    @property
    def label(self) -> str:
        """Where it was fitted, in words (``"tumble / figure-eight 3.1-27.7 s"``), or ``""``."""
        return "" if self.window is None else self.window.label

    def to_dict(self) -> dict:
        """JSON-ready summary (no arrays): method, status, window, reason, hard iron, warnings."""
        cal, q = self.calibration, None if self.calibration is None else self.calibration.quality
        return {
            "method": self.method, "status": self.status, "used": self.status == "accepted",
            "note": self.reason if self.status == "accepted" else None,
            "fitted": None if cal is None else cal.method,
            "window": None if self.window is None else self.window.to_dict(),
            "window_s": None if self.window is None else [round(self.window.t0_s - self.window.start_s, 2),
                                                         round(self.window.t1_s - self.window.start_s, 2)],
            "reason": None if self.status == "accepted" else self.reason,
            "hard_iron_ut": None if cal is None else [round(float(v), 3) for v in cal.hard_iron_ut],
            "field_ut": None if q is None or not np.isfinite(q.field_ut) else round(float(q.field_ut), 2),
            "dip_deg": None if q is None or q.dip_deg is None else round(float(q.dip_deg), 2),
            "warnings": [] if q is None else list(q.warnings),
        }


def fit_method(
    trace: Trace,
    method: str,
    data=None,  # noqa: ANN001 - CalibrationData
    tolerances: Tolerances | None = None,
    expected: ExpectedField | None = None,
    lat_deg: float | None = None,
    lon_deg: float | None = None,
    use_uncalibrated: bool = True,
    where: str | None = None,
    gravity_cutoff_hz: float = 1.0,
) -> CalibrationResult:
    """Fit ``method`` on the data made for it in ``trace`` and judge it by its own consistency.

    The window comes from :func:`pdr.calibration.data.window_for_method` (a tumble for the 3-D
    fits, a flat turn for the 2-D ones, the walk when the recording holds no calibration motion, a
    window the user named); a method whose data are not in the recording is ``not-applicable``.
    The fit is made with ``Tolerances.report_only`` so that a refused fit is still returned ("as
    fitted"); ``usable`` is what a user gets.

    Parameters
    ----------
    trace : Trace
    method : one of :data:`pdr.calibration.METHODS`
    data : CalibrationData or None
        From :func:`pdr.calibration.data.find_calibration_data` (found here when None).
    tolerances, expected, lat_deg, lon_deg, use_uncalibrated, gravity_cutoff_hz
        As :func:`calibrate_trace`.
    where : str or None
        Prefix of the reasons (default the trace's path).

    Returns
    -------
    CalibrationResult
    """
    import dataclasses

    from pdr.calibration.data import NotApplicable, find_calibration_data, window_for_method

    tol = dataclasses.replace(tolerances or Tolerances(), report_only=True)
    if method in ("none", "os") and not trace.has(MAG_UNCAL) and trace.has(MAG):
        # the only magnetometer is the OS-calibrated one: "none" (as recorded) and "os" are that stream
        return CalibrationResult(method, "accepted", None, None,
                                 "the recording's only magnetometer is OS-calibrated: 'none' and 'os' are the same input")
    data = data if data is not None else find_calibration_data(trace)
    win = window_for_method(method, data)
    if isinstance(win, NotApplicable):
        return CalibrationResult(method, "not-applicable", reason=win.reason)
    span = None if win is None or win.kind == "walk" else (win.t0_s, win.t1_s)
    fit = method
    if method == "auto" and win is not None and win.kind == "flat-turn":
        fit = "conic2d"  # a turn about one axis: the horizontal field's ellipse (h along the axis is not seen)
    try:
        cal, inp = calibrate_trace(trace, fit, tol, expected, lat_deg, lon_deg, use_uncalibrated,
                                   gravity_cutoff_hz, where=where, window_s=span)
    except (CalibrationError, TraceError) as e:
        return CalibrationResult(method, "failed", window=win, reason=str(e))
    q = cal.quality
    if q is not None and not q.accepted:
        return CalibrationResult(method, "refused", cal, win, "; ".join(q.reasons), inp)
    return CalibrationResult(method, "accepted", cal, win, None, inp)
