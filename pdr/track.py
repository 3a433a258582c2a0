"""Dead reckoning: the walking direction of each step and the positions it leads to.

Walking direction (DESIGN.md conventions)
-----------------------------------------
- Phone held in front (``carry="hand"``): the device axis ``(+y) + (−z)``:
  +y when the phone lies flat, the back camera (−z) when it is upright,
  continuous for every pitch in between (:data:`WALK_AXIS`).
- Phone in a trouser pocket or a bag (``carry="pocket"``): the walking
  direction comes from the acceleration. Over each window the horizontal
  acceleration (device frame, gravity removed) has its largest variance along
  the walking line (principal component); the forward sense is the one whose
  acceleration correlates positively with the rate of change of the vertical
  acceleration (inverted pendulum: the body speeds up while it falls onto the
  heel strike, so forward acceleration leads the vertical peak by a quarter
  step). The angle from a reference device axis to that direction is taken
  per walking run (circular median), and added to the fused heading of the
  reference axis, so the turns still come from the gyroscope.
- ``carry="auto"``: pocket when the gravity direction in the device frame
  swings by more than ``swing_deg`` (standard deviation) during walking, hand
  otherwise.

Positions
---------
``p_i = p_0 + Σ_{j ≤ i} L_j (sin ψ_j, cos ψ_j)`` with ψ the map heading
(clockwise from the map's +y axis) and L the stride, in map metres. The
heading of a step is the fused heading at the middle of the step.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pdr.errors import TraceError
from pdr.frames import WALK_AXIS_FLAT, WALK_AXIS_UPRIGHT, azimuth_of_device_axis_rad

__all__ = [
    "WALK_AXIS",
    "TrackResult",
    "axis_heading_rad",
    "reference_axis",
    "swing_deg",
    "pocket_offsets_rad",
    "step_offsets_rad",
    "dead_reckon",
    "truth_xy",
    "local_xy_from_latlon",
]

#: Walking axis of a phone held in front, device frame (flat: +y, upright: −z).
WALK_AXIS = (WALK_AXIS_FLAT + WALK_AXIS_UPRIGHT) / np.sqrt(2.0)
#: Tilt-compensated azimuth of a device axis (the one implementation, in :mod:`pdr.frames`).
axis_heading_rad = azimuth_of_device_axis_rad


MAX_STEP_DURATION_S = 1.0  # a step takes at most this long; longer gaps are pauses


@dataclass(frozen=True)
class TrackResult:
    """A dead-reckoned track.

    Attributes
    ----------
    t_s : (M,) float
        Step times, s, on the clock of the trace's ground truth (the trace's
        own clock when it has no truth).
    x_m, y_m : (M,) float
        Position after each step, map metres (or local metres east/north).
    heading_deg : (M,) float
        Walking direction of each step, degrees in [0, 360), clockwise from the
        north named by ``heading_reference``.
    stride_m : (M,) float
        Length of each step, m.
    heading_reference : str
        ``grid`` (the map's +y), ``true``, ``magnetic``, ``relative``
        (gyroscope only, no north), ``given`` (gyroscope from a given initial
        heading) or ``none`` (accelerometer only: no direction).
    start_t_s : float
        Time of the start point, s.
    start_xy_m : (float, float)
        The start point, map metres.
    carry : str
        ``hand`` or ``pocket``.
    frame : str
        ``map`` (floor plan / truth metres) or ``local`` (east/north metres
        about the first lat/lon truth point, or about the start).
    info : dict
        What the pipeline used: declination, map north, accepted compass
        fraction, profile...
    heading_t_s : (M,) float or None
        When each step's heading was taken (mid-step), s, same clock as ``t_s``;
        heading truth is read at these times.
    """

    t_s: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    heading_deg: np.ndarray
    stride_m: np.ndarray
    heading_reference: str
    start_t_s: float
    start_xy_m: tuple[float, float]
    carry: str = "hand"
    frame: str = "map"
    info: dict = field(default_factory=dict)
    heading_t_s: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.t_s.shape[0])

    def polyline(self) -> tuple[np.ndarray, np.ndarray]:
        """Times (K,) and positions (K, 2) with the start point first (what evaluation interpolates)."""
        t = np.r_[self.start_t_s, self.t_s]
        xy = np.column_stack([np.r_[self.start_xy_m[0], self.x_m], np.r_[self.start_xy_m[1], self.y_m]])
        return t, xy

    def timed_polyline(self, max_step_s: float = MAX_STEP_DURATION_S) -> tuple[np.ndarray, np.ndarray]:
        """Times and positions of the walker, with each step's start as well as its end.

        A step that ends at ``t_i`` began at ``t_i − min(t_i − t_{i−1}, max_step_s)``
        at the previous position: the walker stands still before a walk, at a
        stop and during a turn in place, instead of gliding from the last
        step to the next one over the pause.
        """
        t, xy = self.polyline()
        if t.size < 2:
            return t, xy
        begin = t[1:] - np.minimum(np.diff(t), max_step_s)
        pause = begin > t[:-1]
        tt = np.concatenate([t, begin[pause]])
        pp = np.concatenate([xy, xy[:-1][pause]])
        order = np.argsort(tt, kind="stable")
        return tt[order], pp[order]

    def position_at(self, t_s: np.ndarray) -> np.ndarray:
        """Positions (K, 2) at times ``t_s``, linear within each step (:meth:`timed_polyline`),
        held before the start, during pauses and after the end."""
        t, xy = self.timed_polyline()
        q = np.asarray(t_s, dtype=np.float64)
        return np.column_stack([np.interp(q, t, xy[:, 0]), np.interp(q, t, xy[:, 1])])

    def to_dict(self) -> dict:
        """The JSON contract of ``pdr track --output json`` (DESIGN.md)."""
        steps = [
            {"t_s": float(t), "x_m": float(x), "y_m": float(y), "heading_deg": float(h), "stride_m": float(s)}
            for t, x, y, h, s in zip(
                self.t_s, self.x_m, self.y_m, self.heading_deg, self.stride_m, strict=True
            )
        ]
        return {
            "heading_reference": self.heading_reference,
            "frame": self.frame,
            "carry": self.carry,
            "start": {"t_s": float(self.start_t_s), "x_m": self.start_xy_m[0], "y_m": self.start_xy_m[1]},
            "n_steps": len(self),
            "distance_m": float(np.sum(self.stride_m)),
            "steps": steps,
            "info": self.info,
        }


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / n


def reference_axis(up: np.ndarray) -> np.ndarray:
    """A device axis that stays well away from vertical: the basis axis least aligned with the mean up,
    made horizontal (perpendicular to the mean up). Shape (3,)."""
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
    from pdr.signal import zero_phase_filter

    a = np.asarray(acc_mps2, dtype=np.float64)
    u = np.asarray(up, dtype=np.float64)
    n = a.shape[0]
    hi = min(4.0, 0.45 * fs_hz)
    av = np.einsum("ij,ij->i", a, u)
    ah = a - av[:, None] * u
    # around the step frequency: the leg's swing at the stride frequency (half of it) is not
    # phase-locked to the vertical bounce and would confuse the forward sense
    ah = zero_phase_filter(ah, fs_hz, band_hz[0], min(band_hz[1], hi))
    av = zero_phase_filter(av, fs_hz, band_hz[0], min(band_hz[1], hi))
    dav = np.gradient(av) * fs_hz
    w = max(int(window_s * fs_hz), 8)
    k = n // w
    idx = np.arange(k) * w + w // 2
    off = np.full(k, np.nan)
    for i in range(k):
        sl = slice(i * w, (i + 1) * w)
        h = ah[sl]
        c = h.T @ h / w
        vals, vecs = np.linalg.eigh(c)
        d = vecs[:, -1]
        if vals[-1] < 1e-3 or vals[-1] < 1.5 * vals[-2]:
            continue
        if np.dot(h @ d, dav[sl]) < 0:
            d = -d
        um = _unit(u[sl].mean(axis=0))
        r = ref_axis - (ref_axis @ um) * um
        # clockwise (azimuth) angle from r to d about up: −atan2(up·(r×d), r·d)
        off[i] = -np.arctan2(um @ np.cross(r, d), r @ d)
    return idx, off


def _axial_offset(off: np.ndarray) -> float:
    """One walking offset from window offsets: the axis by the doubled-angle mean (a window whose
    forward sense flipped still counts for the line), the sense by majority of the windows."""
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
    """Walking offset of each step: the walk's one offset (the phone sits still in the pocket), or,
    for a walking run with at least ``min_windows`` windows of its own, that run's (re-pocketed).

    Parameters
    ----------
    step_t_s, run_id : (M,) step times and run ids (:class:`pdr.steps.StepEvents`).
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


def dead_reckon(
    heading_rad: np.ndarray, stride_m: np.ndarray, start_xy_m: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """Positions after each step: ``p_i = p_0 + Σ_{j≤i} L_j (sin ψ_j, cos ψ_j)``.

    Parameters
    ----------
    heading_rad : (M,) clockwise from the frame's +y axis, radians.
    stride_m : (M,) m.
    start_xy_m : (x, y), m.

    Returns
    -------
    x_m, y_m : (M,) arrays.

    Examples
    --------
    >>> x, y = dead_reckon(np.radians([90.0, 0.0]), np.r_[1.0, 2.0], (0.0, 0.0))
    >>> np.round(x, 6).tolist(), np.round(y, 6).tolist()
    ([1.0, 1.0], [0.0, 2.0])
    """
    h = np.asarray(heading_rad, dtype=np.float64)
    s = np.asarray(stride_m, dtype=np.float64)
    return start_xy_m[0] + np.cumsum(s * np.sin(h)), start_xy_m[1] + np.cumsum(s * np.cos(h))


def local_xy_from_latlon(
    lat_deg: np.ndarray, lon_deg: np.ndarray, lat0_deg: float, lon0_deg: float
) -> tuple[np.ndarray, np.ndarray]:
    """East/north metres about (lat0, lon0) on a local tangent plane: :meth:`pdr.floorplan.MapFrame.local`."""
    from pdr.floorplan.frame import MapFrame

    return MapFrame.local(lat0_deg, lon0_deg).lonlat_to_xy(lon_deg, lat_deg)


def truth_xy(trace, floorplan=None) -> tuple[np.ndarray, np.ndarray, str, tuple[float, float] | None]:
    """The trace's positional truth in the frame the track uses.

    Map metres when the truth has them; lat/lon truth goes into the floor
    plan's metres when the plan is georeferenced, else into local metres about
    the first truth point.

    Returns
    -------
    t_s : (K,) float
    xy_m : (K, 2) float
    frame : ``map`` or ``local``
    origin_latlon : (lat, lon) of the local frame, or None

    Raises
    ------
    TraceError
        The trace has no positional truth.
    """
    tr = trace.truth
    where = trace.metadata.path or "trace"
    if tr is None or len(tr) == 0 or not (tr.has_xy or tr.has_latlon):
        raise TraceError(f"{where}: expected ground-truth positions, found none")
    if tr.has_xy:
        return tr.t_s, np.column_stack([tr.x_m, tr.y_m]), "map", None
    if floorplan is not None and getattr(floorplan, "georeferenced", False):
        x, y = floorplan.lonlat_to_xy(tr.lon_deg, tr.lat_deg)
        return tr.t_s, np.column_stack([x, y]), "map", None
    lat0, lon0 = float(tr.lat_deg[0]), float(tr.lon_deg[0])
    x, y = local_xy_from_latlon(tr.lat_deg, tr.lon_deg, lat0, lon0)
    return tr.t_s, np.column_stack([x, y]), "local", (lat0, lon0)
