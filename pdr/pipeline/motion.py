"""The pipeline's first stage: the accelerometer on a uniform clock, the tilt, the steps.

:func:`prepare_motion` turns a trace into a :class:`MotionInput`: what every later stage
(calibration, heading, strides) reads, so that none of them reads the raw streams again for it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pdr.errors import TraceError
from pdr.trace import ACC, GYRO

__all__ = ["MotionInput", "prepare_motion"]


@dataclass(frozen=True)
class MotionInput:
    """The accelerometer's clock, the phone's up direction, its steps and calibration motions.

    Attributes
    ----------
    t_s : (N,) float
        The accelerometer resampled to a uniform clock, s (the pipeline's base clock).
    acc_mps2 : (N, 3) float
        Specific force on that clock, device frame, m/s².
    fs_hz : float
    up : (N, 3) float
        Unit "up" in the device frame (the gyro-aided tilt with a gyroscope, else a low-pass).
    gyro_rad_s : (N, 3) float or None
        The gyroscope on the base clock (None without one).
    steps : StepEvents
        Every step detected (before the walk's start and the calibration motions are cut).
    motion_windows_s : list of (float, float)
        Calibration motions (the phone tumbled at > 2 rad/s): no step counts there.
    warnings : list of str
    """

    t_s: np.ndarray
    acc_mps2: np.ndarray
    fs_hz: float
    up: np.ndarray
    gyro_rad_s: np.ndarray | None
    steps: object
    motion_windows_s: list[tuple[float, float]] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)


def prepare_motion(trace, cfg) -> MotionInput:  # noqa: ANN001
    """The motion stage of :func:`pdr.pipeline.run.prepare_track` (``cfg``: a PipelineConfig).

    Raises
    ------
    TraceError
        No accelerometer, one that does not sense gravity, no tilt anywhere, a step detector refusal.
    """
    from pdr.motion.steps import detect_steps
    from pdr.signal import uniform_resample

    where = trace.metadata.path or "trace"
    acc_s = trace[ACC]
    if len(acc_s) < 2:
        raise TraceError(f"{where}: expected accelerometer samples, found {len(acc_s)}")
    t, acc = uniform_resample(acc_s.t_s, acc_s.values, name=f"{where}: accelerometer")
    fs = 1.0 / (t[1] - t[0])
    med_a = float(np.nanmedian(np.linalg.norm(acc, axis=1)))
    if not 2.0 < med_a < 30.0:
        raise TraceError(
            f"{where}: expected an accelerometer sensing gravity (median |a| near 9.8 m/s²), found {med_a:.2f} m/s²"
        )
    g_s = trace[GYRO] if trace.has(GYRO) and len(trace[GYRO]) >= 2 else None
    warnings: list[str] = []
    up = _up_direction(t, acc, fs, g_s, cfg.gravity_cutoff_hz, where, warnings)
    gyro = trace[GYRO].interp(t) if trace.has(GYRO) else None
    try:
        steps = detect_steps(t, acc, cfg.steps, gyro)
    except TraceError as e:
        raise TraceError(f"{where}: {e}") from None
    motion: list[tuple[float, float]] = []
    if g_s is not None:
        from pdr.motion.carry import calibration_motion_windows

        motion = calibration_motion_windows(t, gyro[:, :3], up=up)
        warnings += [f"a calibration motion (the phone tumbled at > 2 rad/s) {m0 - t[0]:.1f}-{m1 - t[0]:.1f} s: "
                     "no steps counted there" for m0, m1 in motion]
    return MotionInput(t_s=t, acc_mps2=acc, fs_hz=fs, up=up, gyro_rad_s=gyro, steps=steps,
                       motion_windows_s=motion, warnings=warnings)


def _up_direction(t: np.ndarray, acc: np.ndarray, fs: float, g_s, cutoff_hz: float, where: str,  # noqa: ANN001
                  warnings: list[str]) -> np.ndarray:
    """Unit up in the device frame on the base clock; samples with no trustworthy tilt take the nearest one's."""
    if g_s is not None:
        # the gyro-aided tilt of the heading provider: right through fast rotation (a calibration
        # motion), where a low-pass of the accelerometer collapses toward zero
        from pdr.motion.attitude import gravity_gyro_aided

        grav = gravity_gyro_aided(t, acc, g_s.t_s, g_s.values[:, :3])
    else:
        from pdr.signal import gravity_lowpass

        grav = gravity_lowpass(acc, fs, min(cutoff_hz, 0.4 * fs))
    gn = np.linalg.norm(grav, axis=1, keepdims=True)
    weak = ~(gn[:, 0] > 0.5)
    if weak.all():
        raise TraceError(
            f"{where}: expected an accelerometer sensing gravity (|a| near 9.8 m/s²), found no sample "
            "to take the tilt from"
        )
    if weak.any():
        # before the tilt starts (zero samples at start-up) or a low-pass collapsed without a
        # gyroscope: the nearest trustworthy gravity stands in, and the user is told where
        ok_i = np.flatnonzero(~weak)
        near = ok_i[np.clip(np.searchsorted(ok_i, np.arange(t.size)), 0, ok_i.size - 1)]
        grav = np.where(weak[:, None], grav[near], grav)
        gn = np.linalg.norm(grav, axis=1, keepdims=True)
        warnings.append(
            f"no trustworthy tilt for {int(weak.sum())} accelerometer samples ({float(t[weak][0] - t[0]):.1f}-"
            f"{float(t[weak][-1] - t[0]):.1f} s): the nearest one's taken"
        )
    return grav / gn
