"""The calibration data in a recording, and which of it each method is fitted on.

Each method is fitted on the motion made for it (DESIGN.md, "Calibration data and acceptance"):

- a **tumble** (the figure-eight of competition logfiles and of the seed paper's procedure: the
  phone waved and turned over at > 2 rad/s, standing, for seconds; found by
  :func:`pdr.motion.carry.calibration_motion_windows`) covers the sphere of directions: the 3-D fits
  (``sphere``, ``ellipsoid``, ``gyro-hard-iron``) are fitted there;
- a **flat turn** (at least a full circle about the vertical, ``MIN_FLAT_TURN_DEG``, with the phone
  held level (``MAX_LEVEL_TILT_DEG`` from flat, screen up or down), standing: the paper's turn in
  place) is what the paper's 2-D methods (``paper-hard-iron``, ``paper-hv``, ``paper-sensor``) and
  ``conic2d`` are made for;
- **the walk's corners**: without any calibration motion, a walk held level whose corners together
  sweep the heading circle (gyroscope alone, ``MIN_CORNER_COVERAGE`` of it) is a flat turn spread
  over the walk; the 2-D fits are fitted on it, labelled so;
- **the walk**: when the recording holds no calibration motion at all, every method is fitted on the
  whole walk, labelled "fitted on the walk";
- a window the user names (``--calibration-window T0:T1``) is used by every method.

A method whose data the recording does not hold is **not applicable** (a 3-D fit beside a flat turn
only; a 2-D fit beside a tumble only), with the reason; it is never replaced by another method's
numbers. ``none`` (the raw stream) and ``os`` (the phone's own bias) need no calibration motion.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "CalibrationWindow",
    "CalibrationData",
    "NotApplicable",
    "METHODS_3D",
    "METHODS_2D",
    "MIN_FLAT_TURN_DEG",
    "MAX_LEVEL_TILT_DEG",
    "find_calibration_data",
    "flat_turn_windows",
    "window_for_method",
]

#: Fits that need directions over the sphere (a tumble).
METHODS_3D = ("sphere", "ellipsoid", "gyro-hard-iron")
#: Fits of the horizontal field that need a level turn (the paper's methods, conic2d).
METHODS_2D = ("paper-hard-iron", "paper-hv", "paper-sensor", "conic2d")
#: Least turning about the vertical of a flat turn, degrees (a full circle, 8 % short allowed: a
#: hand stops a little early; the 2-D fits' own coverage gate is 60 % of the circle).
MIN_FLAT_TURN_DEG = 330.0
#: Largest angle between the device z axis and the vertical for the phone to count as level, degrees
#: (a phone held in front of the walker is pitched 20-35°; a turn about the vertical at a steady tilt
#: still draws one circle of the horizontal field).
MAX_LEVEL_TILT_DEG = 40.0
#: Least turning rate about the vertical inside a flat turn, rad/s (about 11°/s).
MIN_TURN_RATE_RADPS = 0.2
#: Standing: largest running standard deviation of |a| over 2 s, m/s² (walking: 1.5–3).
MAX_STANDING_ACC_STD_MPS2 = 1.0
#: Least fraction of the heading circle the walk's corners must sweep for a 2-D fit across them.
MIN_CORNER_COVERAGE = 0.6
#: Least fraction of the walk held level for a 2-D fit across its corners.
MIN_LEVEL_FRACTION = 0.8


@dataclass(frozen=True)
class CalibrationWindow:
    """A stretch of a recording a calibration is fitted on.

    Attributes
    ----------
    kind : str
        ``tumble``, ``flat-turn``, ``walk-corners``, ``walk`` or ``window`` (named by the user).
    t0_s, t1_s : float
        Start and end, s, on the recording's own clock.
    start_s : float
        The recording's first sample, s (for the label: times from the start).
    turned_deg : float or None
        Turning about the vertical in the window (flat turns, corners), degrees.
    source : str or None
        The recording it is in, when that is a separate calibration recording.
    """

    kind: str
    t0_s: float
    t1_s: float
    start_s: float = 0.0
    turned_deg: float | None = None
    source: str | None = None

    @property
    def label(self) -> str:
        """``"tumble 3.1-27.7 s"``, ``"fitted on the walk"``...: how reports name it."""
        a, b = self.t0_s - self.start_s, self.t1_s - self.start_s
        span = f"{a:.1f}-{b:.1f} s"
        turned = "" if self.turned_deg is None else f", {self.turned_deg:.0f}° turned"
        text = {
            "tumble": f"tumble / figure-eight {span}",
            "flat-turn": f"flat turn {span}{turned}",
            "walk-corners": f"fitted across the walk's corners ({span}{turned})",
            "walk": f"fitted on the walk ({span})",
            "window": f"window {span} (named)",
        }.get(self.kind, f"{self.kind} {span}")
        return text if self.source is None else f"{text} of {self.source}"

    def to_dict(self) -> dict:
        """JSON-ready: kind, label, start and end (s from the recording's start)."""
        return {"kind": self.kind, "label": self.label, "t0_s": round(self.t0_s - self.start_s, 3),
                "t1_s": round(self.t1_s - self.start_s, 3),
                "turned_deg": None if self.turned_deg is None else round(self.turned_deg, 1),
                "source": self.source}


@dataclass(frozen=True)
class NotApplicable:
    """A method whose calibration data the recording does not hold, and why."""

    method: str
    reason: str


@dataclass(frozen=True)
class CalibrationData:
    """What calibration data a recording holds (:func:`find_calibration_data`).

    Attributes
    ----------
    tumbles : tuple of CalibrationWindow
        Tumbles / figure-eights, in time order.
    flat_turns : tuple of CalibrationWindow
        Flat turns in place, in time order.
    corners : CalibrationWindow or None
        The walk as a flat turn across its corners (only when it holds no calibration motion).
    walk : CalibrationWindow
        The whole recording.
    named : CalibrationWindow or None
        A window the user named.
    """

    tumbles: tuple[CalibrationWindow, ...]
    flat_turns: tuple[CalibrationWindow, ...]
    corners: CalibrationWindow | None
    walk: CalibrationWindow
    named: CalibrationWindow | None = None

    @property
    def tumble(self) -> CalibrationWindow | None:
        """The longest tumble, or None."""
        return max(self.tumbles, key=lambda w: w.t1_s - w.t0_s) if self.tumbles else None

    @property
    def flat_turn(self) -> CalibrationWindow | None:
        """The flat turn that turned most, or None."""
        return max(self.flat_turns, key=lambda w: w.turned_deg or 0.0) if self.flat_turns else None

    @property
    def has_motion(self) -> bool:
        """A tumble or a flat turn is in the recording."""
        return bool(self.tumbles or self.flat_turns)

    def describe(self) -> str:
        """One line: what was found."""
        parts = [w.label for w in self.tumbles] + [w.label for w in self.flat_turns]
        if self.named is not None:
            parts.insert(0, self.named.label)
        if not parts:
            parts = ["no calibration motion" + (" (the walk's corners sweep the circle)" if self.corners else "")]
        return "; ".join(parts)

    def to_dict(self) -> dict:
        """JSON-ready."""
        return {"tumbles": [w.to_dict() for w in self.tumbles],
                "flat_turns": [w.to_dict() for w in self.flat_turns],
                "corners": None if self.corners is None else self.corners.to_dict(),
                "named": None if self.named is None else self.named.to_dict()}


def _segments(mask: np.ndarray) -> list[tuple[int, int]]:
    """[i0, i1) runs of True."""
    e = np.flatnonzero(np.diff(np.r_[0, mask.astype(np.int8), 0]))
    return list(zip(e[0::2].tolist(), e[1::2].tolist(), strict=True))


def flat_turn_windows(
    t_s: np.ndarray, gyro_radps: np.ndarray, up: np.ndarray, acc_norm_mps2: np.ndarray,
    min_turn_deg: float = MIN_FLAT_TURN_DEG, max_tilt_deg: float = MAX_LEVEL_TILT_DEG,
    min_rate_radps: float = MIN_TURN_RATE_RADPS, max_acc_std_mps2: float = MAX_STANDING_ACC_STD_MPS2,
    merge_gap_s: float = 1.5,
) -> list[tuple[float, float, float]]:
    """Stretches where the phone, held level and standing, turned at least ``min_turn_deg`` about the vertical.

    Parameters
    ----------
    t_s : (N,) s, increasing.
    gyro_radps : (N, 3) rad/s, device frame.
    up : (N, 3) the up direction in the device frame (any length): a gyro-aided tilt.
    acc_norm_mps2 : (N,) |specific force|, m/s² (for standing: its running σ over 2 s).
    min_turn_deg, max_tilt_deg, min_rate_radps, max_acc_std_mps2, merge_gap_s : float

    Returns
    -------
    list of (t_start_s, t_end_s, turned_deg), turned_deg the absolute turning about the vertical.

    Examples
    --------
    >>> t = np.arange(0, 20, 0.01)
    >>> w = np.zeros((t.size, 3)); w[200:1600, 2] = 0.5          # 700 s·mrad/s: 401° about z
    >>> up = np.tile([0.0, 0.0, 1.0], (t.size, 1))
    >>> [(round(a), round(b), round(c)) for a, b, c in flat_turn_windows(t, w, up, np.full(t.size, 9.81))]
    [(2, 16, 401)]
    """
    from pdr.motion.attitude import gyro_heading_rate
    from pdr.motion.filters import centered_mean

    t = np.asarray(t_s, dtype=np.float64)
    if t.size < 10:
        return []
    dt = float(np.median(np.diff(t)))
    if not dt > 0:
        return []
    u = np.asarray(up, dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        uz = np.abs(u[:, 2]) / np.linalg.norm(u, axis=1)
    level = uz > np.cos(np.radians(max_tilt_deg))
    rate = gyro_heading_rate(np.asarray(gyro_radps, dtype=np.float64), u)
    rate = np.where(np.isfinite(rate), rate, 0.0)
    rs = centered_mean(rate, round(1.0 / dt))
    a = np.where(np.isfinite(acc_norm_mps2), acc_norm_mps2, 9.81)
    k = round(2.0 / dt)
    sd = np.sqrt(np.maximum(centered_mean(a * a, k) - centered_mean(a, k) ** 2, 0.0))
    still = sd < max_acc_std_mps2
    out = []
    for sign in (1.0, -1.0):
        mask = level & still & (sign * rs > min_rate_radps)
        segs = _segments(mask)
        merged: list[list[int]] = []
        for i0, i1 in segs:
            if merged and t[i0] - t[merged[-1][1] - 1] <= merge_gap_s:
                merged[-1][1] = i1
            else:
                merged.append([i0, i1])
        for i0, i1 in merged:
            if i1 - i0 < 2:
                continue
            turned = abs(float(np.sum(0.5 * (rate[i0 + 1:i1] + rate[i0:i1 - 1]) * np.diff(t[i0:i1]))))
            if np.degrees(turned) >= min_turn_deg:
                out.append((float(t[i0]), float(t[i1 - 1]), float(np.degrees(turned))))
    return sorted(out)


def find_calibration_data(trace, named_s: tuple[float, float] | None = None) -> CalibrationData:  # noqa: ANN001
    """Tumbles, flat turns, the walk's corners in a :class:`~pdr.trace.Trace` (module docstring).

    Parameters
    ----------
    trace : Trace
    named_s : (t0, t1) or None
        A window the user names, s from the recording's first sample (``--calibration-window``).

    Returns
    -------
    CalibrationData

    Raises
    ------
    pdr.errors.TraceError
        A named window outside the recording or shorter than 1 s.
    """
    from pdr.errors import TraceError
    from pdr.trace import ACC, GYRO, GYRO_UNCAL, MAG, MAG_UNCAL

    where = trace.metadata.path or "trace"
    mname = MAG_UNCAL if trace.has(MAG_UNCAL) else (MAG if trace.has(MAG) else None)
    ref = trace[mname] if mname is not None and len(trace[mname]) else (trace[ACC] if trace.has(ACC) else None)
    if ref is None or len(ref) < 2:
        raise TraceError(f"{where}: expected magnetometer samples to calibrate, found none")
    start = float(trace.t_start_s)
    t_first, t_last = float(ref.t_s[0]), float(ref.t_s[-1])
    walk = CalibrationWindow("walk", t_first, t_last, start)
    named = None
    if named_s is not None:
        a, b = float(named_s[0]) + start, float(named_s[1]) + start
        a, b = max(a, t_first), min(b, t_last)
        if not b - a >= 1.0:
            raise TraceError(
                f"{where}: --calibration-window {named_s[0]:g}:{named_s[1]:g}: expected at least 1 s of the "
                f"recording's {t_first - start:.1f}-{t_last - start:.1f} s (from its first sample), found "
                f"{max(b - a, 0.0):.1f} s")
        named = CalibrationWindow("window", a, b, start)
    gname = GYRO if trace.has(GYRO) else (GYRO_UNCAL if trace.has(GYRO_UNCAL) else None)
    if gname is None or not trace.has(ACC) or len(trace[gname]) < 10 or len(trace[ACC]) < 10:
        return CalibrationData((), (), None, walk, named)
    from pdr.calibration.quality import circle_coverage
    from pdr.motion.attitude import gravity_gyro_aided, heading_sweep_rad
    from pdr.motion.carry import calibration_motion_windows

    a_s, g_s = trace[ACC], trace[gname]
    ta, acc = a_s.t_s, np.asarray(a_s.values[:, :3], dtype=np.float64)
    tg, w = g_s.t_s, np.asarray(g_s.values[:, :3], dtype=np.float64)
    okw = np.isfinite(w).all(axis=1)
    oka = np.isfinite(acc).all(axis=1)
    if okw.sum() < 10 or oka.sum() < 10:
        return CalibrationData((), (), None, walk, named)
    ta, acc, tg, w = ta[oka], acc[oka], tg[okw], w[okw]
    grav = gravity_gyro_aided(ta, acc, tg, w)
    keep = (ta >= tg[0]) & (ta <= tg[-1])
    if keep.sum() < 10:
        return CalibrationData((), (), None, walk, named)
    t = ta[keep]
    wi = np.column_stack([np.interp(t, tg, w[:, j]) for j in range(3)])
    up = grav[keep]
    tumbles = tuple(CalibrationWindow("tumble", a, b, start)
                    for a, b in calibration_motion_windows(t, wi, up=up))
    flats = []
    for a, b, turned in flat_turn_windows(t, wi, up, np.linalg.norm(acc[keep], axis=1)):
        if any(a <= tb.t1_s and b >= tb.t0_s for tb in tumbles):
            continue  # inside a tumble: not a level turn
        flats.append(CalibrationWindow("flat-turn", a, b, start, turned_deg=turned))
    corners = None
    if not tumbles and not flats:
        with np.errstate(invalid="ignore", divide="ignore"):
            uz = np.abs(up[:, 2]) / np.linalg.norm(up, axis=1)
        level = uz > np.cos(np.radians(MAX_LEVEL_TILT_DEG))
        if level.mean() >= MIN_LEVEL_FRACTION:
            sweep = heading_sweep_rad(wi, up, t)
            cov = circle_coverage(sweep[level])
            if cov >= MIN_CORNER_COVERAGE:
                rate = np.abs(np.diff(sweep))
                corners = CalibrationWindow("walk-corners", t_first, t_last, start,
                                            turned_deg=float(np.degrees(rate[level[1:]].sum())))
    return CalibrationData(tumbles, tuple(flats), corners, walk, named)


def window_for_method(method: str, data: CalibrationData) -> CalibrationWindow | NotApplicable | None:
    """The window ``method`` is fitted on in a recording holding ``data``, or why it is not applicable.

    None for ``none`` (no fit) and ``os`` (the phone's own estimate over the whole recording).

    Examples
    --------
    >>> walk = CalibrationWindow("walk", 0.0, 60.0)
    >>> tumble = CalibrationWindow("tumble", 2.0, 25.0)
    >>> data = CalibrationData((tumble,), (), None, walk)
    >>> window_for_method("ellipsoid", data).kind
    'tumble'
    >>> window_for_method("paper-hv", data).reason.split(":")[0]
    'no flat turn in this recording'
    >>> window_for_method("paper-hv", CalibrationData((), (), None, walk)).label
    'fitted on the walk (0.0-60.0 s)'
    """
    if method in ("none", "os"):
        return None
    if data.named is not None:
        return data.named
    tumble, flat = data.tumble, data.flat_turn
    if method in METHODS_3D:
        if tumble is not None:
            return tumble
        if flat is not None:
            return NotApplicable(method, f"no tumble / figure-eight in this recording: its calibration motion "
                                         f"({flat.label}) turns about the vertical only, which a 3-D fit cannot "
                                         "use (the 2-D methods are fitted there)")
        return data.walk
    if method in METHODS_2D:
        if flat is not None:
            return flat
        if tumble is not None:
            return NotApplicable(method, f"no flat turn in this recording: its calibration motion ({tumble.label}) "
                                         "is a 3-D tumble, which a 2-D fit cannot use (turn a full circle with "
                                         "the phone held level, or name a window)")
        return data.corners if data.corners is not None else data.walk
    # auto: the best data the recording holds
    return tumble or flat or data.walk
