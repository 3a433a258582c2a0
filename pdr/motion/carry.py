"""Carry mode and walking direction: phone in the hand, or in a pocket / bag.

Walking direction (DESIGN.md conventions)
-----------------------------------------
- Phone held in front (``carry="hand"``): :func:`pdr.frames.walking_axis_device`,
  device +y up to 60° pitch whatever the roll, the back camera (−z) upright,
  a C¹ blend in between (docs/conventions.md).
- Phone in a trouser pocket or a bag (``carry="pocket"``): the walking
  direction comes from the acceleration. Over each window the horizontal
  acceleration (device frame, gravity removed) has its largest variance along
  the walking line (principal component); the forward sense is the one whose
  acceleration correlates positively with the rate of change of the vertical
  acceleration (inverted pendulum: the body speeds up while it falls onto the
  heel strike, so forward acceleration leads the vertical peak by a quarter
  step). The angle from a reference device axis (:func:`reference_axis`) to
  that direction is taken per walking run (circular median), and added to
  the fused heading of the reference axis, so the turns still come from the
  gyroscope (:func:`pocket_offsets_rad`, :func:`step_offsets_rad`).
- ``carry="auto"`` (:func:`detect_carry`): pocket when the gravity direction
  in the device frame swings by more than a threshold (:func:`swing_deg`,
  standard deviation, degrees) during walking, hand otherwise.
"""

from __future__ import annotations

import numpy as np

from pdr.frames import azimuth_of_device_axis_rad
from pdr.motion.filters import zero_phase_filter

__all__ = [
    "axis_heading_rad",
    "reference_axis",
    "swing_deg",
    "detect_carry",
    "pocket_offsets_rad",
    "step_offsets_rad",
    "calibration_motion_windows",
]

#: Tilt-compensated azimuth of a device axis (the one implementation, in :mod:`pdr.frames`).
axis_heading_rad = azimuth_of_device_axis_rad


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / n


def reference_axis(up: np.ndarray) -> np.ndarray:
    """A device axis that stays well away from vertical, shape (3,).

    The basis axis least aligned with the mean up, made horizontal
    (perpendicular to the mean up).
    """
    mu = _unit(np.nanmean(np.asarray(up, dtype=np.float64), axis=0))
    e = np.eye(3)[int(np.argmin(np.abs(mu)))]
    ax = e - (e @ mu) * mu
    return ax / np.linalg.norm(ax)


def swing_deg(up: np.ndarray, fs_hz: float, window_s: float = 2.0) -> float:
    """Median over windows of the angular spread (deg) of the raw up direction (a swinging thigh: large).

    Parameters
    ----------
    up : (N, 3) unit vectors (from the raw, un-filtered accelerometer).
    fs_hz : float
    window_s : float
    """
    u = np.asarray(up, dtype=np.float64)
    w = max(int(window_s * fs_hz), 4)
    k = u.shape[0] // w
    if k < 1:
        return 0.0
    blocks = u[: k * w].reshape(k, w, 3)
    mean = _unit(blocks.mean(axis=1))
    cosang = np.clip(np.einsum("kwj,kj->kw", blocks, mean), -1.0, 1.0)
    spread = np.degrees(np.sqrt(np.mean(np.arccos(cosang) ** 2, axis=1)))
    return float(np.median(spread))


def detect_carry(acc_mps2: np.ndarray, fs_hz: float, threshold_deg: float) -> str:
    """Carry mode from the raw accelerometer: ``"pocket"`` when gravity swings, else ``"hand"``.

    ``"pocket"`` when :func:`swing_deg` of the raw (un-filtered) up direction
    ``acc / |acc|`` exceeds ``threshold_deg`` (a thigh swings the phone by
    tens of degrees each stride; a hand held in front by a few), ``"hand"``
    otherwise.

    Parameters
    ----------
    acc_mps2 : (N, 3) float
        Specific force, m/s², device frame, on a uniform time base.
    fs_hz : float
        Sample rate, Hz.
    threshold_deg : float
        Swing above which the phone is in a pocket, degrees
        (``PipelineConfig.swing_threshold_deg``, 12 by default).

    Returns
    -------
    str
        ``"hand"`` or ``"pocket"``.

    Examples
    --------
    >>> t = np.arange(0, 10, 0.01)
    >>> flat = np.c_[0 * t, 0 * t, 9.81 + np.sin(2 * np.pi * 2 * t)]
    >>> detect_carry(flat, 100.0, 12.0)
    'hand'
    >>> a = np.radians(30) * np.sin(2 * np.pi * 1 * t)
    >>> detect_carry(9.81 * np.c_[np.sin(a), 0 * t, np.cos(a)], 100.0, 12.0)
    'pocket'
    """
    a = np.asarray(acc_mps2, dtype=np.float64)
    return "pocket" if swing_deg(_unit(a), fs_hz) > threshold_deg else "hand"


def pocket_offsets_rad(
    acc_mps2: np.ndarray,
    up: np.ndarray,
    ref_axis: np.ndarray,
    fs_hz: float,
    window_s: float = 2.0,
    band_hz: tuple[float, float] = (1.3, 4.0),
) -> tuple[np.ndarray, np.ndarray]:
    """Angle from a reference device axis to the walking direction, per window (pocket/bag carry).

    Parameters
    ----------
    acc_mps2 : (N, 3) raw specific force, device frame, on a uniform base.
    up : (N, 3) unit up (low-passed gravity) on the same base.
    ref_axis : (3,) the reference device axis whose heading the filter tracks.
    fs_hz : float
    window_s : float
    band_hz : (float, float)
        Band of the accelerations used, Hz (around the step frequency).

    Returns
    -------
    t_index : (K,) int, the centre sample of each window
    offset_rad : (K,) float, clockwise angle from the reference axis's
        horizontal projection to the walking direction (NaN where the window
        holds no clear walking line).
    """
    a = np.asarray(acc_mps2, dtype=np.float64)
    u = np.asarray(up, dtype=np.float64)
    n = a.shape[0]
    hi = min(4.0, 0.45 * fs_hz)
    av = np.einsum("ij,ij->i", a, u)
    # around the step frequency: the leg's swing at the stride frequency (half of it) is not
    # phase-locked to the vertical bounce and would confuse the forward sense (one filter over the
    # horizontal and the vertical acceleration)
    hv = zero_phase_filter(np.column_stack([a - av[:, None] * u, av]), fs_hz, band_hz[0], min(band_hz[1], hi))
    ah, av = hv[:, :3], hv[:, 3]
    dav = np.gradient(av) * fs_hz
    w = max(int(window_s * fs_hz), 8)
    k = n // w
    idx = np.arange(k) * w + w // 2
    off = np.full(k, np.nan)
    if k == 0:
        return idx, off
    # every window at once: the horizontal accelerations' principal axis, its forward sense, the
    # angle from the reference axis about the window's mean up
    h = ah[: k * w].reshape(k, w, 3)
    ht = h.transpose(0, 2, 1)
    c = (ht @ h) / w
    vals, vecs = np.linalg.eigh(c)
    d = vecs[:, :, -1]
    ok = ~((vals[:, -1] < 1e-3) | (vals[:, -1] < 1.5 * vals[:, -2]))
    back = np.einsum("ki,ki->k", (ht @ dav[: k * w].reshape(k, w, 1))[:, :, 0], d) < 0
    d = np.where(back[:, None], -d, d)
    um = u[: k * w].reshape(k, w, 3).mean(axis=1)
    um = _unit(um)
    r = ref_axis[None, :] - (um @ ref_axis)[:, None] * um
    # clockwise (azimuth) angle from r to d about up: −atan2(up·(r×d), r·d)
    cr = np.cross(r, d)
    off[ok] = -np.arctan2(np.einsum("ki,ki->k", um, cr), np.einsum("ki,ki->k", r, d))[ok]
    return idx, off


def _axial_offset(off: np.ndarray) -> float:
    """One walking offset from window offsets.

    The axis by the doubled-angle mean (a window whose forward sense flipped
    still counts for the line), the sense by majority of the windows.
    """
    axis = 0.5 * float(np.angle(np.mean(np.exp(2j * off))))
    fwd = np.cos(off - axis) >= 0
    return axis if fwd.sum() >= (~fwd).sum() else float(np.angle(np.exp(1j * (axis + np.pi))))


def step_offsets_rad(
    step_t_s: np.ndarray,
    run_id: np.ndarray,
    win_t_s: np.ndarray,
    win_off_rad: np.ndarray,
    near_s: float = 2.0,
    min_windows: int = 8,
) -> tuple[np.ndarray, float]:
    """Walking offset of each step, pocket carry.

    The walk's one offset (the phone sits still in the pocket), or, for a
    walking run with at least ``min_windows`` windows of its own, that run's
    (re-pocketed).

    Parameters
    ----------
    step_t_s, run_id : (M,) step times and run ids (:class:`pdr.motion.steps.StepEvents`).
    win_t_s, win_off_rad : (K,) window centre times and offsets (:func:`pocket_offsets_rad`).
    near_s : float, a window belongs to the run of the step nearest to it within this time.
    min_windows : int, fewest windows for a run to get its own offset (short runs flip easily).

    Returns
    -------
    step_off : (M,) radians
    global_off : float, radians (over every valid window)
    """
    good = np.isfinite(win_off_rad)
    m = step_t_s.shape[0]
    if not good.any() or m == 0:
        return np.zeros(m), 0.0
    glob = _axial_offset(win_off_rad[good])
    out = np.full(m, glob)
    k = np.clip(np.searchsorted(step_t_s, win_t_s), 0, m - 1)
    k2 = np.clip(k - 1, 0, m - 1)
    k = np.where(np.abs(step_t_s[k2] - win_t_s) < np.abs(step_t_s[k] - win_t_s), k2, k)
    run_of_win = np.where(np.abs(step_t_s[k] - win_t_s) < near_s, run_id[k], -1)
    for r in np.unique(run_id):
        sel = good & (run_of_win == r)
        if sel.sum() >= min_windows:
            out[run_id == r] = _axial_offset(win_off_rad[sel])
    return out, glob


def calibration_motion_windows(
    t_s: np.ndarray, gyro_radps: np.ndarray, up: np.ndarray | None = None, min_rate_radps: float = 2.0,
    min_duration_s: float = 5.0, smooth_s: float = 1.0, sweep_s: float = 4.0, max_resultant: float = 0.7,
) -> list[tuple[float, float]]:
    """Stretches of a calibration motion: the phone waved and turned over, not walked.

    A figure-eight wave (the seed paper's procedure, how competition logfiles begin) turns the
    phone at several rad/s for tens of seconds and sweeps its up direction round much of the
    sphere; walking with a phone in the hand stays well under 2 rad/s, and a pocket or a swinging
    arm, as fast, keeps the up direction within a few tens of degrees of its mean. A window is
    where the body rate's RMS over ``smooth_s`` exceeds ``min_rate_radps`` and (with ``up``) the
    mean resultant length of the up direction over ``sweep_s`` is below ``max_resultant`` (the
    up direction is not one direction: what makes a low-pass of the accelerometer collapse), for
    at least ``min_duration_s``.

    Parameters
    ----------
    t_s : (N,) float, s, increasing.
    gyro_radps : (N, 3) float, rad/s.
    up : (N, 3) float or None
        Up direction (any length) in the device frame on ``t_s``: a gyro-aided tilt
        (:func:`pdr.motion.attitude.gravity_gyro_aided`). Without it the rate alone decides.
    min_rate_radps, min_duration_s, smooth_s, sweep_s, max_resultant : float

    Returns
    -------
    list of (t_start_s, t_end_s)
    """
    from pdr.motion.filters import centered_mean

    t = np.asarray(t_s, dtype=np.float64)
    w = np.asarray(gyro_radps, dtype=np.float64)
    if t.size < 3:
        return []
    dt = float(np.median(np.diff(t)))

    def running_mean(x: np.ndarray, span_s: float) -> np.ndarray:
        return centered_mean(x, max(int(round(span_s / dt)), 1) if dt > 0 else 1)

    w2 = np.where(np.isfinite(w).all(axis=1), np.einsum("ij,ij->i", w, w), 0.0)
    fast = np.sqrt(running_mean(w2, smooth_s)) > min_rate_radps
    if not fast.any():
        return []  # never turned fast enough (most walks): the up direction need not be looked at
    if up is not None:
        u = np.asarray(up, dtype=np.float64)
        with np.errstate(invalid="ignore", divide="ignore"):
            u = u / np.linalg.norm(u, axis=1, keepdims=True)
        u = np.where(np.isfinite(u), u, 0.0)
        fast &= np.linalg.norm(running_mean(u, sweep_s), axis=1) < max_resultant
    edges = np.flatnonzero(np.diff(np.r_[0, fast.astype(np.int8), 0]))
    out = []
    for i0, i1 in zip(edges[0::2], edges[1::2], strict=True):
        t0, t1 = float(t[i0]), float(t[i1 - 1])
        if t1 - t0 >= min_duration_s:
            out.append((t0, t1))
    return out
