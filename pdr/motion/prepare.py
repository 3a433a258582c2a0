"""The motion stage: the accelerometer on a uniform clock, the tilt, the steps, their strides, the carry, the climbs.

:func:`prepare_motion` turns a trace into a :class:`MotionInput`: what every later stage of the
pipeline (heading, position) reads, so that none of them reads the raw streams again for it, nor
imports this stage's models (the position stage gets each step's stride and the barometer's
height changes as data). How the phone is carried is decided here (:func:`pdr.motion.carry.detect_carry`), with
the tracked device axis, the per-step angle to the walking direction (a pocket) and the check
that a phone held in front points where the walker goes (:func:`walking_axis_reversed`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pdr.errors import TraceError
from pdr.trace import ACC, GYRO

__all__ = ["MotionInput", "prepare_motion", "carry_and_axis", "walking_axis_reversed"]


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
    carry : str
        ``hand`` or ``pocket`` (``cfg.carry``, or detected).
    axis_device : (3,) float or None
        The fixed device axis a pocket carry tracks (:func:`pdr.motion.carry.reference_axis`);
        None for the walking direction of a phone held in front.
    step_offsets_rad : (S,) float
        Per step (of ``steps``), the angle from the tracked axis to the walking direction
        (zero in the hand).
    pocket_offset_deg : float or None
        A pocket carry's global offset (:func:`pdr.motion.carry.step_offsets_rad`).
    axis_reversed : str or None
        A hand carry whose motion runs against the walking axis: the warning
        (:func:`walking_axis_reversed`); shown only when there is a heading.
    warnings : list of str
    stride_m : (S,) float or None
        Per step (of ``steps``), the stride model's length (:func:`pdr.motion.stride.stride_lengths`
        with the profile given), m.
    floor_changes : FloorChanges or None
        The barometer's height changes (:func:`pdr.motion.levels.height_changes`; None without a
        barometer, without steps, or refused).
    floor_notes : dict
        What those changes add to the track's ``info`` (``floor_height``, ``warnings``,
        ``floor_changes``, in that order): the position stage adds it when it keeps steps.
    """

    t_s: np.ndarray
    acc_mps2: np.ndarray
    fs_hz: float
    up: np.ndarray
    gyro_rad_s: np.ndarray | None
    steps: object
    motion_windows_s: list[tuple[float, float]] = field(default_factory=list)
    carry: str = "hand"
    axis_device: tuple[float, float, float] | None = None
    step_offsets_rad: np.ndarray | None = None
    pocket_offset_deg: float | None = None
    axis_reversed: str | None = None
    warnings: list[str] = field(default_factory=list)
    stride_m: np.ndarray | None = None
    floor_changes: object = None
    floor_notes: dict = field(default_factory=dict)


#: The rate of the analyses that need a few hertz (the carry, the walking line, the calibration
#: motions), Hz: block means of the base clock (:func:`pdr.motion.filters.block_mean`).
ANALYSIS_RATE_HZ = 25.0


def prepare_motion(trace, cfg, profile=None) -> MotionInput:  # noqa: ANN001
    """The motion stage of :func:`pdr.pipeline.run.prepare_track`.

    ``cfg``: a PipelineConfig (its ``gravity_cutoff_hz``, ``steps``, ``carry``, ``swing_threshold_deg``,
    ``stride_model``, ``floor_height_m``); ``profile``: the :class:`pdr.motion.stride.StrideProfile`
    (default: the population default of ``cfg.stride_model``).
    The steps and the tilt run on the base clock; the carry, the walking line (a pocket's offsets,
    the hand's reversed-axis check) and the calibration motions on block means of it at about
    :data:`ANALYSIS_RATE_HZ` (they need a few hertz).

    Raises
    ------
    TraceError
        No accelerometer, one that does not sense gravity, no tilt anywhere, a step detector refusal.
    """
    from pdr.motion.carry import calibration_motion_windows, pocket_offsets_rad, step_offsets_rad
    from pdr.motion.filters import block_mean, uniform_resample
    from pdr.motion.levels import height_changes
    from pdr.motion.steps import detect_steps_uniform
    from pdr.motion.stride import StrideProfile, stride_lengths

    where = trace.metadata.path or "trace"
    acc_s = trace[ACC]
    if len(acc_s) < 2:
        raise TraceError(f"{where}: expected accelerometer samples, found {len(acc_s)}")
    t, acc = uniform_resample(acc_s.t_s, acc_s.values, name=f"{where}: accelerometer")
    fs = 1.0 / (t[1] - t[0])
    a_norm = np.sqrt(np.einsum("ij,ij->i", acc, acc))
    med_a = float(np.nanmedian(a_norm))
    if not 2.0 < med_a < 30.0:
        raise TraceError(
            f"{where}: expected an accelerometer sensing gravity (median |a| near 9.8 m/s²), found {med_a:.2f} m/s²"
        )
    g_s = trace[GYRO] if trace.has(GYRO) and len(trace[GYRO]) >= 2 else None
    warnings: list[str] = []
    up = _up_direction(t, acc, fs, g_s, cfg.gravity_cutoff_hz, where, warnings)
    gyro = _on_clock(trace[GYRO], t) if trace.has(GYRO) else None
    try:
        steps = detect_steps_uniform(t, acc, fs, cfg.steps, gyro, up)
    except TraceError as e:
        raise TraceError(f"{where}: {e}") from None
    # the analyses of a few hertz, on block means of the base clock
    q = max(1, int(fs // ANALYSIS_RATE_HZ))
    acc_q, up_q = block_mean(acc, q), block_mean(up, q)
    gyro_q = None if g_s is None else block_mean(gyro[:, :3], q)
    t_q = t[0] + (np.arange(len(acc_q)) * q + 0.5 * (q - 1)) / fs  # the blocks' middles
    carry, axis = carry_and_axis(acc_q, up_q, fs / q, cfg.carry, cfg.swing_threshold_deg)
    motion: list[tuple[float, float]] = []
    if gyro_q is not None:
        motion = calibration_motion_windows(t_q, gyro_q, up=up_q)
        warnings += [f"a calibration motion (the phone tumbled at > 2 rad/s) {m0 - t[0]:.1f}-{m1 - t[0]:.1f} s: "
                     "no steps counted there" for m0, m1 in motion]
    step_off, pocket_deg, reversed_ = np.zeros(len(steps)), None, None
    if carry == "pocket" and len(steps):
        idx, off = pocket_offsets_rad(acc_q, up_q, np.asarray(axis), fs / q)
        step_off, glob = step_offsets_rad(steps.t_s, steps.run_id, t_q[idx], off)
        pocket_deg = round(math.degrees(glob), 2)
    elif carry == "hand" and len(steps) >= 16:
        reversed_ = walking_axis_reversed(acc_q, up_q, fs / q)
    stride_m = stride_lengths(steps, profile or StrideProfile.default(cfg.stride_model))
    floor_notes: dict = {}
    changes = height_changes(trace, cfg, steps.t_s, floor_notes)
    return MotionInput(t_s=t, acc_mps2=acc, fs_hz=fs, up=up, gyro_rad_s=gyro, steps=steps,
                       motion_windows_s=motion, carry=carry, axis_device=axis, step_offsets_rad=step_off,
                       pocket_offset_deg=pocket_deg, axis_reversed=reversed_, warnings=warnings,
                       stride_m=stride_m, floor_changes=changes, floor_notes=floor_notes)


def _on_clock(stream, t: np.ndarray) -> np.ndarray:  # noqa: ANN001
    """A stream's values on the base clock ``t``: the very samples when it already is on it, else interpolated."""
    if stream.t_s.shape == t.shape and np.array_equal(stream.t_s, t):
        return np.asarray(stream.values, dtype=np.float64)
    return stream.interp(t)


def carry_and_axis(acc: np.ndarray, up: np.ndarray, fs_hz: float, carry: str,
                   swing_threshold_deg: float) -> tuple[str, tuple[float, float, float] | None]:
    """The carry (``carry``, or detected for ``auto``) and the device axis it tracks (None: the walking direction)."""
    from pdr.motion.carry import detect_carry, reference_axis

    if carry == "auto":
        carry = detect_carry(acc, fs_hz, swing_threshold_deg)
    return carry, None if carry == "hand" else tuple(float(v) for v in reference_axis(up))


def _up_direction(t: np.ndarray, acc: np.ndarray, fs: float, g_s, cutoff_hz: float, where: str,  # noqa: ANN001
                  warnings: list[str]) -> np.ndarray:
    """Unit up in the device frame on the base clock; samples with no trustworthy tilt take the nearest one's."""
    if g_s is not None:
        # the gyro-aided tilt of the heading provider: right through fast rotation (a calibration
        # motion), where a low-pass of the accelerometer collapses toward zero
        from pdr.motion.attitude import gravity_gyro_aided

        grav = gravity_gyro_aided(t, acc, g_s.t_s, g_s.values[:, :3])
    else:
        from pdr.motion.filters import gravity_lowpass

        grav = gravity_lowpass(acc, fs, min(cutoff_hz, 0.4 * fs))
    gn = np.sqrt(np.einsum("ij,ij->i", grav, grav))[:, None]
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


def walking_axis_reversed(acc: np.ndarray, up: np.ndarray, fs: float) -> str | None:
    """A warning when the walking axis of a phone held in front points against the motion.

    The acceleration tells the walking line and its forward sense (the pocket carry's estimate,
    :func:`pdr.motion.carry.pocket_offsets_rad`, taken here with the hand's walking axis as the reference):
    when most windows with a clear walking line put the motion more than 135° from the axis, the
    track would run backwards (a phone held facing away, a carry detected wrong, an axis sign).
    """
    from pdr.frames import walking_axis_device
    from pdr.motion.carry import pocket_offsets_rad

    mean_up = np.nanmean(up, axis=0)
    axis = walking_axis_device(mean_up / np.linalg.norm(mean_up))
    if not np.all(np.isfinite(axis)):
        return None
    _, off = pocket_offsets_rad(acc, up, axis, fs)
    good = off[np.isfinite(off)]
    if good.size < 8:
        return None
    back = float(np.mean(np.abs(np.angle(np.exp(1j * good))) > np.radians(135.0)))
    if back < 0.6:
        return None
    return (f"the walking axis and the motion disagree: in {back * 100:.0f} % of {good.size} windows the "
            "acceleration says the walker moves opposite to where the phone points (a phone held facing "
            "away, or not in the hand?): the track may run backwards; check --carry")
