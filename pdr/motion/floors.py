"""Floor changes from a barometer: :func:`detect_floor_changes`, :func:`relative_height_m`.

Height from pressure (the hypsometric equation of an isothermal layer)::

    Δh = (R_d · T / g) · ln(p_ref / p)        R_d = 287.05 J/(kg·K), g = 9.80665 m/s², T = 288.15 K

so ``H = R_d T / g = 8434.6 m`` and near sea level (1013.25 hPa) one hPa is 8.32 m of height,
0.120 hPa per metre (at 900 hPa: 9.37 m/hPa). The temperature is not measured; ±10 K is ±3.5 %
of every height, well inside the whole-floor rounding below. :func:`pressure_hpa_at` is the
inverse (``p = p_ref · exp(−Δh / H)``), used by the simulator.

Method (every step vectorized; defaults in :class:`FloorDetector`):

1. Refuse what cannot be a barometer record (:class:`~pdr.errors.TraceError`): NaN or infinite
   values or times, times not strictly increasing, pressure outside 300–1100 hPa.
2. Height of every sample relative to the first second (``relative_height_m``); a running
   median over ``despike_s`` (1 s) removes spikes from doors and HVAC (shorter than half of it).
3. A box average over ``smooth_s`` (4 s) on a uniform grid of ``grid_hz`` (4 Hz), taken from the
   running integral of the median-filtered height (any sample spacing, gaps bridged linearly):
   phone noise of 0.02–0.05 hPa rms (0.2–0.4 m) at 25 Hz falls to a few cm.
4. Vertical speed = central difference of the smoothed height over ``speed_span_s`` (4 s).
   A change is a run where |speed| > ``v_off_mps`` (0.03 m/s) containing a point where it
   exceeds ``v_on_mps`` (0.08 m/s), one sign throughout; runs of one sign closer than
   ``merge_gap_s`` (8 s: a landing) are joined. Stairs climb at 0.15–0.3 m/s, elevators at
   1–2 m/s; weather and HVAC drift (≤ 1 hPa/h = 0.0023 m/s) stays far below ``v_off_mps``.
5. Its height change = smoothed height at its end − at its start; ``delta_floors =
   round(change / floor_height_m)``. A change under half a floor is dropped (a door's pressure
   step, a sub-floor mezzanine), with a warning when it exceeds a quarter floor; one further
   than ``off_multiple`` (0.25) of a floor from a whole number of floors is kept and flagged
   (``off_multiple``, and a warning): the floor height may be wrong, or the building's floors
   unequal.
6. ``height_m`` per sample is drift-free: the smoothed height's increments inside the detected
   changes only, summed (0 at the start; whatever the pressure does between changes is drift).

Limits: a climb slower than ``v_on_mps`` (a long gentle ramp: 0.08 m/s is 4 m in 50 s) is not
seen; changes of less than half a floor are dropped; the floor height of a building is not
known (``floor_height_m``, default 4.0 m, a typical commercial floor; 3.0 m for homes); a
pressure step of more than half a floor inside 8 s that is not a height change (a pressurised
lobby's door) would be taken for one.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from pdr.errors import TraceError

__all__ = [
    "DRY_AIR_J_PER_KG_K",
    "STANDARD_TEMP_K",
    "SCALE_HEIGHT_M",
    "FloorChanges",
    "FloorDetector",
    "detect_floor_changes",
    "pressure_hpa_at",
    "relative_height_m",
]

#: Specific gas constant of dry air, J/(kg·K).
DRY_AIR_J_PER_KG_K = 287.05
#: Temperature of the layer the hypsometric equation assumes (ISA sea level), K.
STANDARD_TEMP_K = 288.15
#: R_d T / g, m: Δh = SCALE_HEIGHT_M · ln(p_ref / p).
SCALE_HEIGHT_M = DRY_AIR_J_PER_KG_K * STANDARD_TEMP_K / 9.80665
#: Pressures a phone barometer can report indoors on Earth, hPa.
PRESSURE_RANGE_HPA = (300.0, 1100.0)


def _check(t_s: np.ndarray, pressure_hpa: np.ndarray, where: str) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(t_s, dtype=float)
    p = np.asarray(pressure_hpa, dtype=float)
    if p.ndim == 2 and p.shape[1] == 1:
        p = p[:, 0]
    if t.ndim != 1 or p.shape != t.shape:
        raise TraceError(f"{where}: expected times and pressures of the same length (N,), found shapes "
                         f"{t.shape} and {p.shape}")
    for name, a, unit in (("time", t, "s"), ("pressure", p, "hPa")):
        bad = ~np.isfinite(a)
        if bad.any():
            k = int(np.argmax(bad))
            raise TraceError(f"{where}: expected finite {name} values, found {a[k]} {unit} at sample {k} "
                             f"({int(bad.sum())} such samples)")
    if len(t) > 1:
        d = np.diff(t)
        if (d <= 0).any():
            k = int(np.argmax(d <= 0))
            raise TraceError(f"{where}: expected strictly increasing times, found {t[k + 1]:.6f} s after "
                             f"{t[k]:.6f} s at sample {k + 1}")
    lo, hi = PRESSURE_RANGE_HPA
    out = (p < lo) | (p > hi)
    if out.any():
        k = int(np.argmax(out))
        raise TraceError(f"{where}: expected pressure within {lo:g}-{hi:g} hPa, found {p[k]:g} hPa at sample {k} "
                         f"(t = {t[k]:.3f} s; is it in Pa or kPa?)")
    return t, p


def relative_height_m(t_s: np.ndarray, pressure_hpa: np.ndarray, ref_s: float = 1.0) -> np.ndarray:
    """Height of each sample above the first ``ref_s`` seconds' median pressure, m (hypsometric).

    ``h = SCALE_HEIGHT_M · ln(p_ref / p)`` with ``SCALE_HEIGHT_M`` = R_d T / g = 8434.6 m
    (T = 288.15 K): 8.32 m per hPa at 1013.25 hPa, i.e. 0.120 hPa per metre. No drift removal.

    Parameters
    ----------
    t_s : (N,) float
        Times, s, strictly increasing.
    pressure_hpa : (N,) float
        Pressure, hPa.
    ref_s : float
        Length of the reference stretch at the start, s.

    Returns
    -------
    (N,) float
        Height, m (up positive).

    Raises
    ------
    TraceError
        NaN or infinite values, times not strictly increasing, pressure outside 300–1100 hPa.

    Examples
    --------
    >>> float(np.round(relative_height_m(np.array([0.0, 1.5]), np.array([1013.25, 1013.13]))[1], 3))
    0.999
    """
    t, p = _check(t_s, pressure_hpa, "pressure")
    if not len(t):
        return np.zeros(0)
    ref = float(np.median(p[t <= t[0] + ref_s]))
    return SCALE_HEIGHT_M * np.log(ref / p)


def pressure_hpa_at(height_m: np.ndarray, p_ref_hpa: float = 1013.25) -> np.ndarray:
    """Pressure at ``height_m`` above the level of ``p_ref_hpa`` (the inverse of :func:`relative_height_m`), hPa.

    ``p = p_ref · exp(−h / SCALE_HEIGHT_M)``.
    """
    return p_ref_hpa * np.exp(-np.asarray(height_m, dtype=float) / SCALE_HEIGHT_M)


@dataclass(frozen=True)
class FloorDetector:
    """Settings of :func:`detect_floor_changes` (the module docstring says what each does).

    Attributes
    ----------
    floor_height_m : float
        Height of one floor, m (4.0: a commercial building; 3.0 for homes).
    despike_s : float
        Running median window, s.
    smooth_s : float
        Box average, s.
    grid_hz : float
        Rate of the uniform grid the speed is computed on, Hz.
    speed_span_s : float
        Span of the central difference giving the vertical speed, s.
    v_on_mps, v_off_mps : float
        Vertical speeds that start (somewhere in the run) and bound a change, m/s.
    merge_gap_s : float
        Runs of one sign closer than this are one change (a landing), s.
    off_multiple : float
        A change further than this (in floors) from a whole number of floors is flagged.
    min_duration_s : float
        Shortest record that is analysed, s; a shorter one gives no changes and a warning.
    """

    floor_height_m: float = 4.0
    despike_s: float = 1.0
    smooth_s: float = 4.0
    grid_hz: float = 4.0
    speed_span_s: float = 4.0
    v_on_mps: float = 0.08
    v_off_mps: float = 0.03
    merge_gap_s: float = 8.0
    off_multiple: float = 0.25
    min_duration_s: float = 10.0

    def __post_init__(self) -> None:
        for name in ("floor_height_m", "despike_s", "smooth_s", "grid_hz", "speed_span_s", "v_on_mps", "v_off_mps",
                     "min_duration_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise TraceError(f"floor detection: {name}: expected a positive number, found {v!r}")
        if not 0 < self.floor_height_m <= 20:
            raise TraceError(f"floor detection: floor_height_m: expected 0-20 m, found {self.floor_height_m!r}")
        if self.v_off_mps > self.v_on_mps:
            raise TraceError(f"floor detection: v_off_mps {self.v_off_mps} must not exceed v_on_mps {self.v_on_mps}")
        if not (np.isfinite(self.merge_gap_s) and self.merge_gap_s >= 0 and 0 < self.off_multiple < 0.5):
            raise TraceError("floor detection: expected merge_gap_s >= 0 and off_multiple in (0, 0.5)")


@dataclass(frozen=True)
class FloorChanges:
    """Floor changes found in a pressure record (arrays of one entry per change, times on its clock).

    Attributes
    ----------
    t_start_s, t_end_s : (K,) float
        Where each change starts and ends, s.
    t_mid_s : (K,) float
        When its drift-free height is half-way, s: where the floor number switches.
    height_change_m : (K,) float
        Height change, m (up positive).
    delta_floors : (K,) int
        ``round(height_change_m / floor_height_m)``, never 0.
    off_multiple : (K,) bool
        The change is further than ``FloorDetector.off_multiple`` floors from a whole number.
    t_s, height_m : (N,) float
        The input times and the drift-free height at each, m (0 at the start; module docstring).
    floor_height_m : float
        The floor height used, m.
    warnings : tuple of str
        Too few samples, dropped sub-floor changes, flagged changes, a change cut by an end.
    """

    t_start_s: np.ndarray
    t_end_s: np.ndarray
    t_mid_s: np.ndarray
    height_change_m: np.ndarray
    delta_floors: np.ndarray
    off_multiple: np.ndarray
    t_s: np.ndarray
    height_m: np.ndarray
    floor_height_m: float
    warnings: tuple[str, ...] = field(default=())

    def __len__(self) -> int:
        return int(self.t_start_s.size)

    def floor_offset_at(self, t_s: np.ndarray) -> np.ndarray:
        """Floors above (or below, negative) the starting floor at times ``t_s``: changes count from their ``t_mid_s``.

        Returns
        -------
        ndarray of int
        """
        t = np.asarray(t_s, dtype=float)
        if not len(self):
            return np.zeros(t.shape, dtype=int)
        cum = np.r_[0, np.cumsum(self.delta_floors)]
        return cum[np.searchsorted(self.t_mid_s, t, side="right")].astype(int)


def _running_median(x: np.ndarray, n: int) -> np.ndarray:
    from scipy.ndimage import median_filter

    return median_filter(x, size=n, mode="nearest") if n > 1 else x


def _runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start and end (exclusive) indices of the runs of True in ``mask``."""
    d = np.diff(np.r_[0, mask.astype(np.int8), 0])
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1)


def detect_floor_changes(
    t_s: np.ndarray,
    pressure_hpa: np.ndarray,
    floor_height_m: float = 4.0,
    detector: FloorDetector | None = None,
    where: str = "pressure",
) -> FloorChanges:
    """Floor changes (stairs, escalators, elevators) in a barometer record.

    Parameters
    ----------
    t_s : (N,) float
        Sample times, s, strictly increasing (any spacing; 1–50 Hz is usual).
    pressure_hpa : (N,) or (N, 1) float
        Pressure, hPa (``pdr.trace.PRESSURE`` stream values).
    floor_height_m : float
        Height of one floor, m (default 4.0, a commercial building; 3.0 for homes); it replaces
        ``detector.floor_height_m``.
    detector : FloorDetector, optional
        The other settings (module docstring); default ``FloorDetector()``.
    where : str
        What the record is, for messages (e.g. ``"walk.txt: PRES"``).

    Returns
    -------
    FloorChanges

    Raises
    ------
    TraceError
        NaN or infinite values or times, times not strictly increasing, pressure outside
        300–1100 hPa (the message names the sample and the value).
    """
    det = replace(detector or FloorDetector(), floor_height_m=floor_height_m)
    fh = float(det.floor_height_m)
    t, p = _check(t_s, pressure_hpa, where)
    n = len(t)
    warns: list[str] = []
    empty = np.zeros(0)

    def result(ts, te, tm, dh, df, off, h) -> FloorChanges:
        return FloorChanges(np.asarray(ts, float), np.asarray(te, float), np.asarray(tm, float),
                            np.asarray(dh, float), np.asarray(df, dtype=int), np.asarray(off, dtype=bool),
                            t, h, fh, tuple(warns))

    span = float(t[-1] - t[0]) if n > 1 else 0.0
    if n < 5 or span < det.min_duration_s:
        warns.append(f"{where}: {n} samples over {span:.1f} s: expected at least 5 samples over "
                     f"{det.min_duration_s:g} s to detect floor changes; none reported")
        return result(empty, empty, empty, empty, empty, empty, np.zeros(n))
    h_raw = relative_height_m(t, p)
    dt = float(np.median(np.diff(t)))
    k = int(round(det.despike_s / dt)) | 1
    h_med = _running_median(h_raw, max(k, 3))
    # box average on a uniform grid from the running (trapezoid) integral of the height
    cum = np.r_[0.0, np.cumsum(0.5 * (h_med[1:] + h_med[:-1]) * np.diff(t))]
    g = np.arange(t[0], t[-1] + 1e-9, 1.0 / det.grid_hz)
    half = det.smooth_s / 2.0
    a, b = np.clip(g - half, t[0], t[-1]), np.clip(g + half, t[0], t[-1])
    w = b - a
    hs = np.where(w > 0, (np.interp(b, t, cum) - np.interp(a, t, cum)) / np.where(w > 0, w, 1.0),
                  np.interp(g, t, h_med))
    m = max(1, int(round(det.speed_span_s * det.grid_hz / 2.0)))
    hp = np.r_[np.full(m, hs[0]), hs, np.full(m, hs[-1])]
    v = (hp[2 * m:] - hp[:-2 * m]) / (2 * m / det.grid_hz)
    segs: list[list[int]] = []  # [i0, i1 (exclusive), sign]
    for sign in (1.0, -1.0):
        s0, s1 = _runs(sign * v > det.v_off_mps)
        strong = sign * v > det.v_on_mps
        cs = np.r_[0, np.cumsum(strong)]
        keep = cs[s1] - cs[s0] > 0
        segs += [[int(i), int(j), int(sign)] for i, j in zip(s0[keep], s1[keep], strict=True)]
    segs.sort()
    merged: list[list[int]] = []
    gap = det.merge_gap_s * det.grid_hz
    for s in segs:
        if merged and merged[-1][2] == s[2] and s[0] - merged[-1][1] <= gap:
            merged[-1][1] = s[1]
        else:
            merged.append(list(s))
    inc = np.zeros(len(g))
    ts, te, tm, dh, df, off = [], [], [], [], [], []
    for i0, i1, _sign in merged:
        j1 = min(i1, len(g) - 1)
        change = float(hs[j1] - hs[i0])
        floors = int(np.round(change / fh))
        if floors == 0:
            if abs(change) > 0.25 * fh:
                warns.append(f"{where}: a height change of {change:+.2f} m at {g[i0] - t[0]:.1f}-{g[j1] - t[0]:.1f} s "
                             f"is under half a floor ({fh:g} m): ignored")
            continue
        frac = abs(change / fh - floors)
        if frac > det.off_multiple:
            warns.append(f"{where}: the change of {change:+.2f} m at {g[i0] - t[0]:.1f}-{g[j1] - t[0]:.1f} s is "
                         f"{change / fh:.2f} floors of {fh:g} m, far from a whole number: taken as {floors:+d} "
                         f"(is the floor height right?)")
        if i0 == 0 or i1 >= len(g):
            warns.append(f"{where}: a floor change at {g[i0] - t[0]:.1f}-{g[j1] - t[0]:.1f} s runs into the end "
                         f"of the record; its height may be cut short")
        d = np.diff(hs[i0:j1 + 1])
        inc[i0 + 1:j1 + 1] = d
        mid = i0 + 1 + int(np.searchsorted(np.maximum.accumulate(np.cumsum(d) * np.sign(change)), abs(change) / 2.0))
        ts.append(g[i0])
        te.append(g[j1])
        tm.append(g[min(mid, j1)])
        dh.append(change)
        df.append(floors)
        off.append(frac > det.off_multiple)
    height = np.interp(t, g, np.cumsum(inc))
    return result(ts, te, tm, dh, df, off, height)
