"""A walking simulator with dense ground truth: :func:`simulate_walk`.

A route on a floor plan (given points, or a random walk through the walkable
area that never crosses a wall) is walked with a gait model, the phone is
carried in the hand, a trouser pocket or a swinging hand, and its sensors are
sampled with the errors of a phone. Every quantity is an analytic function
of time, evaluated vectorized at each sensor's jittered sample times.

Conventions (DESIGN.md): Android device frame (x right of the screen, y top,
z out of the screen); accelerometer = specific force (flat, screen up:
+9.81 m/s² on z); gyroscope rad/s about the device axes; world ENU; truth
quaternions device -> ENU, scalar first; map frame metres with
``map heading = true heading − map_north_deg``.

Model
-----
- Path: the route's polyline with corners rounded by circular arcs (radius
  ``turn_radius_m``); corners sharper than ``pivot_deg``, pauses and the
  optional turn in place are walked as standing intervals in which the body
  turns (smooth-step yaw). Distance along the path in step k (duration
  T_k, stride s_k, u = (t − t_k)/T_k in [0, 1)) is
  ``D_k + s_k (u + a sin(2πu)/(2π))``: fastest at heel strike, slowest at
  mid-stance (inverted pendulum); the first and last step of each walk
  start from / end at rest.
- Vertical bounce ``z = A ((1 − cos 2πu) + q (1 − cos 4πu)) / 2`` (lowest at
  heel strike = the step event, where the vertical acceleration peaks),
  lateral sway at half the step frequency. Step frequency and stride vary
  from step to step (AR(1), coefficient of variation ``step_hz_cv``,
  ``stride_cv``).
- Attitude = ``Rz(−yaw) Rx(pitch) Ry(roll)`` (scipy ``"ZXY"`` intrinsic)
  from body frame (x right, y forward, z up) angles: hand = chosen pitch and
  roll plus smooth random sway; pocket = device y up the thigh (pitch 90°)
  swinging with the leg; swing = device x up, y forward, swinging with the
  arm. The gyroscope truth is the analytic body rate of those angles.
- Magnetometer: WMM field at the place and date (:func:`pdr.geomag.earth_field`)
  + point dipoles (steel columns of the plan and ``anomalies`` random ones
  on its walls; field ∝ 1/r³) + the phone's soft and hard iron,
  ``m_raw = W b_device + h + noise``; the recovering calibration is
  ``S = W⁻¹`` with ``m = S (m_raw − h)`` (DESIGN.md's model). The
  OS-calibrated stream subtracts a piecewise-constant, converging estimate
  of ``h`` (``MAG_UNCAL.bias``).
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from pdr.errors import ConfigError
from pdr.trace import ACC, GYRO, MAG, MAG_UNCAL, GroundTruth, SensorStream, Trace, TraceMetadata

if TYPE_CHECKING:
    from pdr.floorplan import FloorPlan

__all__ = ["SimConfig", "simulate_walk", "CARRIES", "GRAVITY_MPS2", "MU0_4PI"]

CARRIES = ("hand", "pocket", "swing")
#: Standard gravity, m/s².
GRAVITY_MPS2 = 9.80665
#: µ0 / 4π in µT·m³/(A·m²): a dipole of m A·m² gives 0.1·m/r³ µT broadside.
MU0_4PI = 0.1
_DEFAULT_PLACE = (37.5665, 126.9780)  # Seoul (the seed paper's site), used when the plan has no place


@dataclass(frozen=True)
class SimConfig:
    """Every option of the simulator (units in the names; defaults = a phone held in front).

    Attributes
    ----------
    seed : int
        Seed of every random choice; the same seed gives the same trace, bit for bit.
    route : tuple of (x, y) or None
        Map-metre waypoints; None = a random walk of about ``duration_s`` on the plan.
    duration_s : float
        Approximate walking time of a random route, s.
    carry : {"hand", "pocket", "swing"}
    rate_hz : float
        Nominal sample rate of every sensor, 25–200 Hz.
    truth_rate_hz : float or None
        Rate of the dense truth; default ``rate_hz``.
    jitter_s : float
        Standard deviation of timestamp jitter, s (clipped to ±0.4 sample).
    turn_in_place : float
        Full turns in place before walking (the seed paper's calibration, 1–2), 0 = none.
    turn_rate_dps : float
        Mean yaw rate of turning in place, deg/s.
    stops, stop_s : int, float
        Pauses at route vertices and their length, s.
    step_hz, step_hz_cv, stride_m, stride_cv : float
        Mean step frequency (Hz), stride (m) and their step-to-step coefficients of variation.
    forward_osc : float
        Relative forward speed oscillation within a step (a above).
    bounce_m : float
        Vertical bounce amplitude A, m (hand; pocket and swing use 1.5×).
    impact_mps2, impact_deg : float
        Heel-strike jolt: peak vertical specific force (m/s²) and attitude amplitude (deg) of a
        damped 12 Hz oscillation starting at each heel strike (pocket: 2×).
    tremor_deg : float
        Hand tremor: amplitude of each of three 7–12 Hz attitude oscillations per axis, deg (hand).
    pitch_deg, roll_deg : float
        Hand carry attitude (pitch: top edge raised, 90 = upright; roll: right edge lowered).
    sway_deg : float
        Hand sway scale, deg (slow random wander of yaw, pitch and roll, and a step-synchronous part).
    turn_radius_m, pivot_deg : float
        Corner rounding radius, m; corners sharper than pivot_deg are turned standing.
    lat_deg, lon_deg : float or None
        Place for the magnetic model; default the plan's origin, else Seoul.
    start_utc : str
        ISO start time (UTC) of the walk; selects the WMM epoch.
    hard_iron_ut : (3,) or None
        Phone hard iron h, µT; None = drawn from the seed (±60 µT per axis).
    soft_iron : (3, 3) or None
        Distortion W (``m_raw = W b + h``); None = drawn near identity (±6 %).
    anomalies : int
        Extra random steel-column dipoles placed on the plan's walls (besides its steel columns).
    anomaly_moment_am2 : float
        Mean dipole moment, A·m².
    acc_noise_mps2, acc_bias_mps2, acc_scale : float
        Accelerometer white noise std, bias std per axis, scale error std.
    gyro_noise_radps, gyro_bias_radps, gyro_drift_radps, gyro_scale : float
        Gyroscope white noise std, bias std, bias random walk (rad/s per √s), scale error std.
    mag_noise_ut : float
        Magnetometer white noise std, µT.
    os_calibration : bool
        Emit the OS-calibrated MAG stream and the OS bias estimate on MAG_UNCAL.
    round_output : bool
        Round like a sensor's output register, finer than a phone's resolution: times to 1 µs,
        acceleration to 0.001 m/s², rates to 0.0001 rad/s, field to 0.01 µT (short files).
    """

    seed: int = 0
    route: tuple[tuple[float, float], ...] | None = None
    duration_s: float = 120.0
    carry: str = "hand"
    rate_hz: float = 100.0
    truth_rate_hz: float | None = None
    jitter_s: float = 0.0005
    turn_in_place: float = 0.0
    turn_rate_dps: float = 45.0
    stops: int = 1
    stop_s: float = 3.0
    step_hz: float = 1.8
    step_hz_cv: float = 0.04
    stride_m: float = 0.70
    stride_cv: float = 0.05
    forward_osc: float = 0.12
    bounce_m: float = 0.045
    impact_mps2: float = 7.0
    tremor_deg: float = 0.05
    impact_deg: float = 1.5
    pitch_deg: float = 30.0
    roll_deg: float = 0.0
    sway_deg: float = 3.0
    turn_radius_m: float = 0.5
    pivot_deg: float = 100.0
    lat_deg: float | None = None
    lon_deg: float | None = None
    start_utc: str = "2026-03-02T09:00:00+00:00"
    hard_iron_ut: tuple[float, float, float] | None = None
    soft_iron: tuple[tuple[float, float, float], ...] | None = None
    anomalies: int = 0
    anomaly_moment_am2: float = 60.0
    acc_noise_mps2: float = 0.03
    acc_bias_mps2: float = 0.05
    acc_scale: float = 0.005
    gyro_noise_radps: float = 0.003
    gyro_bias_radps: float = 0.005
    gyro_drift_radps: float = 2e-4
    gyro_scale: float = 0.01
    mag_noise_ut: float = 0.4
    os_calibration: bool = True
    round_output: bool = True

    def __post_init__(self) -> None:
        def bad(name: str, expected: str) -> ConfigError:
            return ConfigError(
                f"simulate: --{name.replace('_', '-')}: expected {expected}, found {getattr(self, name)!r}"
            )

        if self.carry not in CARRIES:
            raise bad("carry", "one of " + ", ".join(CARRIES))
        if not (25.0 <= self.rate_hz <= 200.0):
            raise bad("rate_hz", "a rate between 25 and 200 Hz")
        if self.truth_rate_hz is not None and not (1.0 <= self.truth_rate_hz <= 200.0):
            raise bad("truth_rate_hz", "a rate between 1 and 200 Hz")
        if not (np.isfinite(self.duration_s) and 5.0 <= self.duration_s <= 86400.0):
            raise bad("duration_s", "a duration between 5 s and 24 h")
        if not (0.0 <= self.turn_in_place <= 5.0):
            raise bad("turn_in_place", "0 to 5 full turns")
        if not (0.8 <= self.step_hz <= 3.0) or not (0.2 <= self.stride_m <= 1.5):
            raise ConfigError(
                f"simulate: expected a step frequency in 0.8–3 Hz and a stride in 0.2–1.5 m, "
                f"found {self.step_hz} Hz, {self.stride_m} m"
            )
        if self.stops < 0 or self.stop_s < 0 or self.anomalies < 0:
            raise ConfigError("simulate: stops, stop_s and anomalies must be >= 0")
        if self.hard_iron_ut is not None and np.shape(self.hard_iron_ut) != (3,):
            raise bad("hard_iron_ut", "three values X,Y,Z in µT")
        if self.soft_iron is not None:
            w = np.asarray(self.soft_iron, dtype=float)
            if w.shape != (3, 3) or abs(np.linalg.det(w)) < 1e-6:
                raise bad("soft_iron", "an invertible 3×3 matrix")
        if self.route is not None and len(self.route) < 2:
            raise bad("route", "at least two points x,y;x,y")
        for name in (
            "jitter_s",
            "acc_noise_mps2",
            "acc_bias_mps2",
            "gyro_noise_radps",
            "mag_noise_ut",
            "sway_deg",
        ):
            if not (getattr(self, name) >= 0):
                raise bad(name, "a value >= 0")
        try:
            when = _dt.datetime.fromisoformat(self.start_utc)
        except (TypeError, ValueError):
            raise bad("start_utc", "an ISO date-time such as 2026-03-02T09:00:00+00:00") from None
        if when.tzinfo is None:
            raise bad("start_utc", "a date-time with a UTC offset (+00:00)")

    @classmethod
    def ideal(cls, **kwargs: Any) -> SimConfig:
        """No sensor errors, jitter, iron, sway, tremor or jolt of the attitude (for exact checks); kwargs override."""
        zero = dict(
            jitter_s=0.0, acc_noise_mps2=0.0, acc_bias_mps2=0.0, acc_scale=0.0, gyro_noise_radps=0.0,
            gyro_bias_radps=0.0, gyro_drift_radps=0.0, gyro_scale=0.0, mag_noise_ut=0.0,
            round_output=False, hard_iron_ut=(0.0, 0.0, 0.0), soft_iron=((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
            sway_deg=0.0, tremor_deg=0.0, impact_deg=0.0, anomalies=0,
        )  # fmt: skip
        zero.update(kwargs)
        return cls(**zero)

    def to_json(self) -> str:
        """The configuration as a JSON object (stored in the trace's metadata)."""
        return json.dumps(dataclasses.asdict(self), sort_keys=True)


# ----------------------------------------------------------------------------------------------
# route -> path of straight pieces and circular arcs


def _random_route(fp: FloorPlan, length_m: float, rng: np.random.Generator, clearance_m: float) -> np.ndarray:
    """A wall-respecting polyline of at least ``length_m`` through random points of the plan, cut to length."""
    from pdr.errors import FloorPlanError

    pts = list(fp.random_route(rng, n_legs=1, clearance_m=clearance_m))
    total = float(np.hypot(*np.diff(np.asarray(pts), axis=0).T).sum())
    fails = 0
    while total < length_m:
        try:
            leg = fp.route_between(
                pts[-1], fp.random_walkable_point(rng, clearance_m=clearance_m), clearance_m
            )
        except FloorPlanError:  # a point in a part of the plan not connected to the walk
            fails += 1
            if fails > 200:
                raise
            continue
        pts.extend(leg[1:])
        total += float(np.hypot(*np.diff(leg, axis=0).T).sum())
    xy = _dedupe(np.asarray(pts))
    seg = np.hypot(*np.diff(xy, axis=0).T)
    cum = np.r_[0.0, np.cumsum(seg)]
    n = int(np.searchsorted(cum, length_m))
    if n < len(xy):
        f = (length_m - cum[n - 1]) / seg[n - 1]
        xy = np.vstack([xy[:n], xy[n - 1] + f * (xy[n] - xy[n - 1])])
    return _dedupe(xy)


def _dedupe(xy: np.ndarray, tol_m: float = 1e-6) -> np.ndarray:
    keep = np.r_[True, np.hypot(*np.diff(xy, axis=0).T) > tol_m]
    return xy[keep]


@dataclass(frozen=True)
class _Path:
    """Pieces of constant curvature: start distance g0 (m), length, start point, start azimuth, curvature."""

    g0: np.ndarray
    length: np.ndarray
    x0: np.ndarray
    y0: np.ndarray
    a0: np.ndarray  # map azimuth at piece start, rad, clockwise from map +y, unwrapped
    k: np.ndarray  # d(azimuth)/ds, rad/m (positive = turning right)

    def at(self, g: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Position (x, y), azimuth and curvature at path distances g."""
        i = np.clip(np.searchsorted(self.g0, g, side="right") - 1, 0, len(self.g0) - 1)
        s = np.clip(g - self.g0[i], 0.0, self.length[i])
        a0, k = self.a0[i], self.k[i]
        a = a0 + k * s
        curved = k != 0.0
        ks = np.where(curved, k, 1.0)
        dx = np.where(curved, (np.cos(a0) - np.cos(a)) / ks, s * np.sin(a0))
        dy = np.where(curved, (np.sin(a) - np.sin(a0)) / ks, s * np.cos(a0))
        return self.x0[i] + dx, self.y0[i] + dy, a, k


def _leg_pieces(xy: np.ndarray, yaw_in: float, radius_m: float) -> tuple[list[tuple], float, float]:
    """Pieces (length, x0, y0, a0, k) of one leg with rounded corners; returns pieces, first, last azimuth."""
    d = np.diff(xy, axis=0)
    seg = np.hypot(d[:, 0], d[:, 1])
    az = np.arctan2(d[:, 0], d[:, 1])
    az = (
        yaw_in
        + np.angle(np.exp(1j * (az[0] - yaw_in)))
        + np.r_[0.0, np.cumsum(np.angle(np.exp(1j * np.diff(az))))]
    )
    turn = np.diff(az)
    w = np.zeros(len(xy))  # tangent length at each vertex
    rho = np.zeros(len(xy))
    for j, dlt in enumerate(turn, start=1):
        if abs(dlt) < 1e-9:
            continue
        t = np.tan(abs(dlt) / 2.0)
        w[j] = min(radius_m * t, 0.5 * seg[j - 1], 0.5 * seg[j])
        rho[j] = w[j] / t
    pieces = []
    for j in range(len(seg)):
        u = d[j] / seg[j]
        p0 = xy[j] + w[j] * u
        straight = seg[j] - w[j] - w[j + 1]
        pieces.append((straight, p0[0], p0[1], az[j], 0.0))
        if j + 1 < len(seg) and w[j + 1] > 0:
            p1 = xy[j + 1] - w[j + 1] * u
            dlt = turn[j]
            pieces.append((rho[j + 1] * abs(dlt), p1[0], p1[1], az[j], np.sign(dlt) / rho[j + 1]))
    return pieces, float(az[0]), float(az[-1])


# ----------------------------------------------------------------------------------------------
# timeline: intervals that are either steps or standing (with a yaw ramp)

_STAND, _STEP, _START, _STOP, _SINGLE = 0, 1, 2, 3, 4
_C_START = 1.0  # overwritten per config: velocity at the end of a start step = (1 + a) * mean


def _ar1(rng: np.random.Generator, n: int, rho: float = 0.6) -> np.ndarray:
    from scipy.signal import lfilter

    e = rng.standard_normal(n) * np.sqrt(1.0 - rho * rho)
    x = lfilter([1.0], [1.0, -rho], e)
    return x


@dataclass(frozen=True)
class _Timeline:
    t0: np.ndarray  # interval start, s
    dur: np.ndarray  # duration, s
    kind: np.ndarray  # _STAND, _STEP, _START, _STOP, _SINGLE
    g0: np.ndarray  # path distance at start, m
    length: np.ndarray  # distance walked in the interval (stride), m
    yaw0: np.ndarray  # standing: yaw at start (map azimuth, rad)
    yaw1: np.ndarray  # standing: yaw at end
    nstep: np.ndarray  # global step count at interval start (phase of the leg/arm swing)
    path: _Path
    osc: float

    @property
    def end_s(self) -> float:
        return float(self.t0[-1] + self.dur[-1])


def _timeline(route: np.ndarray, cfg: SimConfig, rng: np.random.Generator) -> _Timeline:
    d = np.diff(route, axis=0)
    az = np.arctan2(d[:, 0], d[:, 1])
    turn = np.degrees(np.abs(np.angle(np.exp(1j * np.diff(az)))))
    pause = np.zeros(len(route), dtype=bool)
    pause[1:-1] = turn > cfg.pivot_deg
    inner = np.arange(1, len(route) - 1)
    stop_at = np.zeros(len(route), dtype=bool)
    if cfg.stops and len(inner):
        stop_at[rng.choice(inner, size=min(cfg.stops, len(inner)), replace=False)] = True
    cut = np.nonzero(pause | stop_at)[0]
    bounds = np.r_[0, cut, len(route) - 1]

    rows: list[tuple] = []  # (dur, kind, length, yaw0, yaw1)
    pieces: list[tuple] = []
    yaw = float(az[0])
    legs = []
    for i0, i1 in zip(bounds[:-1], bounds[1:], strict=True):
        p, a_first, a_last = _leg_pieces(route[i0 : i1 + 1], yaw, cfg.turn_radius_m)
        legs.append((p, a_first, a_last, stop_at[i1]))
        yaw = a_last
    first_yaw = legs[0][1]
    rows.append((1.0, _STAND, 0.0, first_yaw, first_yaw))
    if cfg.turn_in_place > 0:
        ya = first_yaw - 2.0 * np.pi * cfg.turn_in_place
        rows[0] = (1.0, _STAND, 0.0, ya, ya)
        rows.append((360.0 * cfg.turn_in_place / cfg.turn_rate_dps, _STAND, 0.0, ya, first_yaw))
        rows.append((1.0, _STAND, 0.0, first_yaw, first_yaw))
    for j, (p, _first, a_last, stops_here) in enumerate(legs):
        pieces.extend(p)
        length = float(sum(q[0] for q in p))
        n = max(1, int(round(length / cfg.stride_m)))
        s = cfg.stride_m * (1.0 + cfg.stride_cv * _ar1(rng, n))
        s = np.maximum(s, 0.2 * cfg.stride_m)
        s *= length / s.sum()
        f = cfg.step_hz * (1.0 + cfg.step_hz_cv * _ar1(rng, n))
        kinds = np.full(n, _STEP)
        if n == 1:
            kinds[0] = _SINGLE
        else:
            kinds[0], kinds[-1] = _START, _STOP
        rows.extend((1.0 / fk, int(kk), float(sk), 0.0, 0.0) for fk, kk, sk in zip(f, kinds, s, strict=True))
        if j + 1 < len(legs):
            nxt = legs[j + 1][1]
            turn_s = abs(nxt - a_last) / np.radians(120.0)
            dur = (cfg.stop_s if stops_here else 0.4) + 0.8 * turn_s + 0.3
            rows.append((dur, _STAND, 0.0, a_last, nxt))
    rows.append((1.0, _STAND, 0.0, legs[-1][2], legs[-1][2]))

    dur = np.array([r[0] for r in rows])
    kind = np.array([r[1] for r in rows], dtype=np.int64)
    length = np.array([r[2] for r in rows])
    pl = np.array([q[0] for q in pieces])
    path = _Path(
        g0=np.r_[0.0, np.cumsum(pl)[:-1]], length=pl, x0=np.array([q[1] for q in pieces]),
        y0=np.array([q[2] for q in pieces]), a0=np.array([q[3] for q in pieces]), k=np.array([q[4] for q in pieces]),
    )  # fmt: skip
    return _Timeline(
        t0=np.r_[0.0, np.cumsum(dur)[:-1]], dur=dur, kind=kind, g0=np.r_[0.0, np.cumsum(length)[:-1]], length=length,
        yaw0=np.array([r[3] for r in rows]), yaw1=np.array([r[4] for r in rows]),
        nstep=np.r_[0, np.cumsum(kind != _STAND)[:-1]].astype(float), path=path, osc=cfg.forward_osc,
    )  # fmt: skip


def _profile(kind: np.ndarray, u: np.ndarray, a: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fraction of the stride walked at phase u, and its first and second derivative in u."""
    c = 1.0 + a
    tw = 2.0 * np.pi * u
    h = u + a * np.sin(tw) / (2 * np.pi)
    h1 = 1.0 + a * np.cos(tw)
    h2 = -2 * np.pi * a * np.sin(tw)
    # start from rest: h = (3 − c) u² + (c − 2) u³ ; stop = mirror ; single = u − sin(2πu)/2π
    v = 1.0 - u
    hs, hs1, hs2 = (
        (3 - c) * u**2 + (c - 2) * u**3,
        2 * (3 - c) * u + 3 * (c - 2) * u**2,
        2 * (3 - c) + 6 * (c - 2) * u,
    )
    he, he1, he2 = (
        1 - ((3 - c) * v**2 + (c - 2) * v**3),
        2 * (3 - c) * v + 3 * (c - 2) * v**2,
        -(2 * (3 - c) + 6 * (c - 2) * v),
    )
    h0, h01, h02 = u - np.sin(tw) / (2 * np.pi), 1.0 - np.cos(tw), 2 * np.pi * np.sin(tw)
    for kk, (x, x1, x2) in ((_START, (hs, hs1, hs2)), (_STOP, (he, he1, he2)), (_SINGLE, (h0, h01, h02))):
        m = kind == kk
        h, h1, h2 = np.where(m, x, h), np.where(m, x1, h1), np.where(m, x2, h2)
    stand = kind == _STAND
    return np.where(stand, 0.0, h), np.where(stand, 0.0, h1), np.where(stand, 0.0, h2)


# ----------------------------------------------------------------------------------------------
# motion and attitude as functions of time


@dataclass(frozen=True)
class _Carry:
    """Per-walk random choices of the carry: sway splines and constant offsets (radians)."""

    sway: Any  # CubicSpline of (yaw, pitch, roll) wander, rad, or None
    yaw_off: float
    pitch_off: float
    roll_off: float
    swing_amp: float  # leg (pocket) or arm (swing) swing amplitude, rad
    sync: float  # step-synchronous hand sway amplitude, rad
    tremor: np.ndarray | None = None  # (3 axes, 3 components, [amp rad, freq Hz, phase rad])


def _make_carry(cfg: SimConfig, end_s: float, rng: np.random.Generator) -> _Carry:
    from scipy.interpolate import CubicSpline

    sway = None
    if cfg.carry == "hand" and cfg.sway_deg > 0:
        tk = np.arange(-1.0, end_s + 2.0, 0.7)
        vals = rng.standard_normal((len(tk), 3)) * np.radians(cfg.sway_deg) * np.array([1.0, 0.7, 0.5])
        sway = CubicSpline(tk, vals, axis=0)
    if cfg.carry == "hand":
        tremor = None
        if cfg.tremor_deg > 0:
            amp = np.radians(cfg.tremor_deg) * rng.uniform(0.5, 1.5, (3, 3))
            tremor = np.stack(
                [amp, rng.uniform(7.0, 12.0, (3, 3)), rng.uniform(0, 2 * np.pi, (3, 3))], axis=-1
            )
        pitch, roll = np.radians(cfg.pitch_deg), np.radians(cfg.roll_deg)
        return _Carry(sway, 0.0, pitch, roll, 0.0, np.radians(0.3 * cfg.sway_deg), tremor)
    if cfg.carry == "pocket":
        off = rng.normal(0.0, np.radians([8.0, 4.0, 8.0]))
        return _Carry(None, off[0], np.pi / 2 + off[1], off[2], np.radians(32.0) * cfg.stride_m / 0.7, 0.0)
    off = rng.normal(0.0, np.radians([5.0, 3.0, 5.0]))
    return _Carry(None, off[0], off[1], -np.pi / 2 + off[2], np.radians(30.0) * cfg.stride_m / 0.7, 0.0)


@dataclass(frozen=True)
class _State:
    x: np.ndarray  # map metres
    y: np.ndarray
    walk_az: np.ndarray  # walking direction / body facing, true azimuth, rad (unwrapped)
    R: np.ndarray  # (N, 3, 3) device -> ENU (R @ v_device = v_enu)
    quat: np.ndarray  # (N, 4) the same rotation, scalar first (w, x, y, z), w >= 0
    omega: np.ndarray  # (N, 3) body rate in the device frame, rad/s
    f_enu: np.ndarray  # (N, 3) specific force in ENU, m/s²


def _state(tl: _Timeline, carry: _Carry, cfg: SimConfig, map_north_rad: float, t: np.ndarray) -> _State:
    n_int = len(tl.t0)
    i = np.clip(np.searchsorted(tl.t0, t, side="right") - 1, 0, n_int - 1)
    T = tl.dur[i]
    u = np.clip((t - tl.t0[i]) / T, 0.0, 1.0)
    kind = tl.kind[i]
    stand = kind == _STAND
    h, h1, h2 = _profile(kind, u, tl.osc)
    L = tl.length[i]
    g = tl.g0[i] + L * h
    gd = L * h1 / T
    gdd = L * h2 / T**2
    x, y, az, k = tl.path.at(g)
    sm, sm1 = u * u * (3 - 2 * u), 6 * u * (1 - u)
    dyaw = tl.yaw1[i] - tl.yaw0[i]
    yaw = np.where(stand, tl.yaw0[i] + dyaw * sm, az) + map_north_rad
    yaw_rate = np.where(stand, dyaw * sm1 / T, k * gd)

    amp = np.select([kind == _STEP, stand], [1.0, 0.0], 0.5)
    w = np.pi / T  # half-step angular frequency
    ph = np.pi * (tl.nstep[i] + u)
    s_half, c_half = np.sin(ph), np.cos(ph)
    c1, c2 = np.cos(2 * np.pi * u), np.cos(4 * np.pi * u)
    q = 0.15
    bounce = cfg.bounce_m * (1.0 if cfg.carry == "hand" else 1.5)
    z_dd = amp * bounce / 2 * ((2 * w) ** 2 * c1 + q * (4 * w) ** 2 * c2)
    lat_dd = -amp * 0.02 * w**2 * s_half
    # heel-strike jolt: damped oscillation from the start of each step, C e^(−τ/τ0) sin(Ωτ)
    tau = u * T
    om, tau0 = 2 * np.pi * 12.0, 0.03
    env = np.where(stand, 0.0, np.exp(-tau / tau0)) * np.where(kind == _START, 0.5, 1.0)
    js, jc = np.sin(om * tau), np.cos(om * tau)
    jolt = cfg.impact_mps2 * (2.0 if cfg.carry == "pocket" else 1.0)
    z_dd = z_dd - jolt / (2 * om / tau0) * env * ((1 / tau0**2 - om**2) * js - (2 * om / tau0) * jc)
    jb = np.radians(cfg.impact_deg) * (2.0 if cfg.carry == "pocket" else 1.0) * env
    par = np.where(np.mod(tl.nstep[i], 2.0) < 0.5, 1.0, -1.0)  # left / right foot

    # Euler angles of Rz(a) Rx(b) Ry(c) and their rates
    a = -(yaw + carry.yaw_off)
    a1 = -yaw_rate
    b = np.full_like(t, carry.pitch_off)
    c = np.full_like(t, carry.roll_off)
    b1 = np.zeros_like(t)
    c1r = np.zeros_like(t)
    fwd_rel = np.zeros_like(t)
    up_rel = np.zeros_like(t)
    if carry.sway is not None:
        sv, sd = carry.sway(t), carry.sway(t, 1)
        a, a1 = a - sv[:, 0], a1 - sd[:, 0]
        b, b1 = b + sv[:, 1], b1 + sd[:, 1]
        c, c1r = c + sv[:, 2], c1r + sd[:, 2]
    if carry.sync:
        s2 = np.sin(2 * np.pi * u)
        b = b + amp * carry.sync * s2
        b1 = b1 + amp * carry.sync * 2 * w * np.cos(2 * np.pi * u)
        c = c + amp * 1.3 * carry.sync * s_half
        c1r = c1r + amp * 1.3 * carry.sync * w * c_half
    if carry.swing_amp:
        sign, r = (1.0, 0.3) if cfg.carry == "pocket" else (-1.0, 0.6)
        th = sign * amp * carry.swing_amp * s_half
        th1 = sign * amp * carry.swing_amp * w * c_half
        th2 = -(w**2) * th
        b, b1 = b + th, b1 + th1
        fwd_rel = r * (th2 * np.cos(th) - th1**2 * np.sin(th))
        up_rel = r * (th2 * np.sin(th) + th1**2 * np.cos(th))
    b, b1 = b + jb * js, b1 + jb * (om * jc - js / tau0)
    if carry.tremor is not None:
        tr = carry.tremor
        arg = 2 * np.pi * tr[None, :, :, 1] * t[:, None, None] + tr[None, :, :, 2]  # (N, 3, 3)
        ang = (tr[None, :, :, 0] * np.sin(arg)).sum(axis=2)
        rate = (tr[None, :, :, 0] * 2 * np.pi * tr[None, :, :, 1] * np.cos(arg)).sum(axis=2)
        a, a1 = a + ang[:, 0], a1 + rate[:, 0]
        b, b1 = b + ang[:, 1], b1 + rate[:, 1]
        c, c1r = c + ang[:, 2], c1r + rate[:, 2]
    c, c1r = c + 0.5 * par * jb * js, c1r + 0.5 * par * jb * (om * jc - js / tau0)
    R, quat = _zxy(a, b, c)
    cb, sb, cc, sc = np.cos(b), np.sin(b), np.cos(c), np.sin(c)
    omega = np.column_stack([b1 * cc - a1 * cb * sc, c1r + a1 * sb, b1 * sc + a1 * cb * cc])

    sy, cy = np.sin(yaw), np.cos(yaw)
    fwd = np.column_stack([sy, cy, np.zeros_like(t)])
    right = np.column_stack([cy, -sy, np.zeros_like(t)])
    a_f = gdd + fwd_rel
    a_r = gd**2 * k * (~stand) + lat_dd
    f_enu = a_f[:, None] * fwd + a_r[:, None] * right
    f_enu[:, 2] += GRAVITY_MPS2 + z_dd + up_rel
    return _State(x=x, y=y, walk_az=yaw, R=R, quat=quat, omega=omega, f_enu=f_enu)


def _zxy(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``Rz(a) Rx(b) Ry(c)`` (scipy ``from_euler("ZXY", ...)``) as (N, 3, 3) matrices and w-first quaternions."""
    ca, sa, cb, sb, cc, sc = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(c), np.sin(c)
    R = np.empty((len(a), 3, 3))
    R[:, 0, 0], R[:, 0, 1], R[:, 0, 2] = ca * cc - sa * sb * sc, -sa * cb, ca * sc + sa * sb * cc
    R[:, 1, 0], R[:, 1, 1], R[:, 1, 2] = sa * cc + ca * sb * sc, ca * cb, sa * sc - ca * sb * cc
    R[:, 2, 0], R[:, 2, 1], R[:, 2, 2] = -cb * sc, sb, cb * cc
    # q = qz(a) qx(b) qy(c), each (cos θ/2, sin θ/2 · axis)
    wa, za = np.cos(a / 2), np.sin(a / 2)
    wb, xb = np.cos(b / 2), np.sin(b / 2)
    wc, yc = np.cos(c / 2), np.sin(c / 2)
    w1, x1, y1, z1 = wa * wb, wa * xb, za * xb, za * wb  # qz qx
    q = np.column_stack([w1 * wc - y1 * yc, x1 * wc - z1 * yc, w1 * yc + y1 * wc, z1 * wc + x1 * yc])
    q *= np.where(q[:, :1] < 0, -1.0, 1.0)
    return R, q


def _to_device(R: np.ndarray, v_enu: np.ndarray) -> np.ndarray:
    """ENU vectors (N, 3) in the device frame: R^T v."""
    return np.einsum("nji,nj->ni", R, v_enu)


# ----------------------------------------------------------------------------------------------
# magnetic environment


def _dipoles(
    fp: FloorPlan | None, cfg: SimConfig, field_enu: np.ndarray, mn: float, rng: np.random.Generator
):
    """Dipole positions (map metres, (D, 2)) and moments (ENU, (D, 3), A·m²)."""
    xy = []
    if fp is not None:
        xy = [(c.x_m, c.y_m) for c in fp.columns if c.steel]
        if cfg.anomalies and len(fp.walls):
            seg = fp.walls
            ln = np.hypot(*(seg[:, 1] - seg[:, 0]).T)
            pick = rng.choice(len(seg), size=cfg.anomalies, p=ln / ln.sum())
            f = rng.uniform(0.0, 1.0, cfg.anomalies)[:, None]
            xy += list(map(tuple, seg[pick, 0] + f * (seg[pick, 1] - seg[pick, 0])))
    elif cfg.anomalies and cfg.route is not None:
        r = np.asarray(cfg.route, dtype=float)
        base = r[rng.integers(0, len(r), cfg.anomalies)]
        ang = rng.uniform(0, 2 * np.pi, cfg.anomalies)
        xy = list(map(tuple, base + 1.5 * np.column_stack([np.cos(ang), np.sin(ang)])))
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    n = len(xy)
    bhat = field_enu / np.linalg.norm(field_enu)
    m = cfg.anomaly_moment_am2 * (rng.uniform(0.5, 1.5, n)[:, None] * bhat + rng.normal(0.0, 0.5, (n, 3)))
    return xy, m


def _map_to_enu(dx: np.ndarray, dy: np.ndarray, mn: float) -> tuple[np.ndarray, np.ndarray]:
    """Map-frame displacement -> (east, north): map +y has true azimuth mn (rad)."""
    return dx * np.cos(mn) + dy * np.sin(mn), -dx * np.sin(mn) + dy * np.cos(mn)


def _field_enu(
    x: np.ndarray, y: np.ndarray, z_m: float, earth: np.ndarray, dip_xy, dip_m, mn: float
) -> np.ndarray:
    """Earth field + dipoles at map points, ENU µT, (N, 3)."""
    b = np.tile(earth, (len(x), 1))
    soft = 0.5  # m: column radius, keeps the field finite beside it
    for (px, py), m in zip(dip_xy, dip_m, strict=True):
        e, n = _map_to_enu(x - px, y - py, mn)
        near = e * e + n * n < 400.0  # beyond 20 m a dipole adds < 0.01 µT
        if not near.any():
            continue
        r = np.column_stack([e[near], n[near], np.full(int(near.sum()), z_m - 1.0)])
        r2 = (r * r).sum(axis=1) + soft * soft
        rhat = r / np.sqrt(r2)[:, None]
        b[near] += MU0_4PI * (3.0 * (rhat @ m)[:, None] * rhat - m) / r2[:, None] ** 1.5
    return b


# ----------------------------------------------------------------------------------------------
# the simulator


def _sample_times(n: int, rate_hz: float, jitter_s: float, rng: np.random.Generator) -> np.ndarray:
    # always draw, so that a noiseless and a noisy config with the same seed share every other draw
    j = np.clip(rng.normal(0.0, 1.0, n) * jitter_s, -0.4 / rate_hz, 0.4 / rate_hz)
    return np.arange(n) / rate_hz + j


def _os_bias(t: np.ndarray, h: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The OS's hard-iron estimate: piecewise constant, converging on h at each update."""
    end = float(t[-1]) if len(t) else 0.0
    upd = [rng.uniform(3.0, 10.0)]
    while upd[-1] < end:
        upd.append(upd[-1] + rng.uniform(15.0, 45.0))
    err = [rng.normal(0.0, 20.0, 3)]
    for _ in upd:
        err.append(0.25 * err[-1] + rng.normal(0.0, 1.0, 3))
    est = h + np.asarray(err)
    return est[np.searchsorted(np.asarray(upd), t, side="right")]


def simulate_walk(
    floorplan: FloorPlan | None, config: SimConfig | None = None, *, map_file: str | None = None
) -> Trace:
    """Simulate a walk on a floor plan: sensor streams and dense ground truth.

    Parameters
    ----------
    floorplan : FloorPlan or None
        The plan walked on (map metres, ``map_north_deg``, steel columns); None = open
        space (then ``config.route`` is required and ``map_north_deg`` is 0).
    config : SimConfig, optional
        Every option; default ``SimConfig()`` (a random two-minute walk, phone in the hand).
    map_file : str, optional
        The plan's file, recorded as ``metadata.extra["map_file"]`` (relative to
        :func:`pdr.resources.maps_dir` when it lies there) so that tools find the map again.

    Returns
    -------
    Trace
        Streams ``accelerometer`` (m/s², specific force), ``gyroscope`` (rad/s),
        ``magnetometer_uncalibrated`` (µT, raw; ``bias`` = the OS estimate when
        ``os_calibration``) and ``magnetometer`` (µT, raw − OS bias) on jittered clocks
        starting at 0 s; truth on a uniform grid: ``x_m, y_m`` (map metres), series
        ``heading_true_deg`` / ``heading_magnetic_deg`` (device heading: azimuth of device
        +y), ``walk_heading_true_deg`` (walking direction; the body's facing while standing),
        ``qw, qx, qy, qz`` (device -> ENU), events ``step_t_s`` (heel strike ending each
        step) and ``stride_m`` (distance of that step). ``metadata.extra`` holds the true
        hard iron ``hard_iron_ut``, the recovering ``soft_iron`` S, the field and the config.

    Raises
    ------
    ConfigError
        A route point outside the walkable area or a route leg crossing a wall.

    Examples
    --------
    >>> tr = simulate_walk(None, SimConfig(route=((0, 0), (20, 0)), rate_hz=50, seed=1))
    >>> sorted(tr.sensors)
    ['accelerometer', 'gyroscope', 'magnetometer', 'magnetometer_uncalibrated']
    >>> int(tr.truth.events["step_t_s"].size)
    29
    """
    from pdr.geomag import earth_field

    cfg = config or SimConfig()
    ss = np.random.SeedSequence(cfg.seed)
    r_route, r_gait, r_carry, r_mag, r_acc, r_gyro, r_magn, r_os = (
        np.random.default_rng(s) for s in ss.spawn(8)
    )
    mn_deg = float(floorplan.map_north_deg) if floorplan is not None else 0.0
    mn = np.radians(mn_deg)
    if cfg.route is not None:
        route = _dedupe(np.asarray(cfg.route, dtype=float))
        if len(route) < 2:
            raise ConfigError("simulate: --route: expected at least two distinct points")
        if floorplan is not None:
            where = floorplan.source or floorplan.name or "map"
            inside = floorplan.contains_xy(route[:, 0], route[:, 1])
            if not inside.all():
                p = route[np.argmin(inside)]
                raise ConfigError(f"{where}: route point ({p[0]:g}, {p[1]:g}) m is outside the walkable area")
            hit = floorplan.crossings(route)
            if hit.any():
                j = int(np.argmax(hit))
                raise ConfigError(
                    f"{where}: route leg {j} ({route[j][0]:g}, {route[j][1]:g}) -> "
                    f"({route[j + 1][0]:g}, {route[j + 1][1]:g}) m crosses a wall"
                )
    else:
        if floorplan is None:
            raise ConfigError("simulate: expected a floor plan or a --route, found neither")
        speed = cfg.step_hz * cfg.stride_m
        walk_s = max(
            cfg.duration_s - cfg.stops * cfg.stop_s - 360.0 * cfg.turn_in_place / cfg.turn_rate_dps - 2.0, 3.0
        )
        route = _random_route(
            floorplan, 0.92 * walk_s * speed, r_route, clearance_m=max(0.5, cfg.turn_radius_m)
        )

    tl = _timeline(route, cfg, r_gait)
    end = tl.end_s
    carry = _make_carry(cfg, end, r_carry)
    lat, lon = cfg.lat_deg, cfg.lon_deg
    if lat is None or lon is None:
        if floorplan is not None and floorplan.georeferenced:
            lat, lon = floorplan.origin_lat_deg, floorplan.origin_lon_deg
        else:
            lat, lon = _DEFAULT_PLACE
    start = _dt.datetime.fromisoformat(cfg.start_utc).astimezone(_dt.timezone.utc)
    ef = earth_field(float(lat), float(lon), start)
    earth = ef.enu_ut
    dip_xy, dip_m = _dipoles(floorplan, cfg, earth, mn, r_mag)
    h = (
        np.asarray(cfg.hard_iron_ut, dtype=float)
        if cfg.hard_iron_ut is not None
        else r_mag.uniform(-60, 60, 3)
    )
    if cfg.soft_iron is not None:
        W = np.asarray(cfg.soft_iron, dtype=float)
    else:
        A = r_mag.normal(0.0, 0.03, (3, 3))
        W = np.eye(3) + (A + A.T) / 2 + np.diag(r_mag.uniform(-0.06, 0.06, 3))
    z_phone = {"hand": 1.2, "pocket": 0.85, "swing": 0.8}[cfg.carry]

    n = int(np.floor(end * cfg.rate_hz))
    sensors: dict[str, SensorStream] = {}

    def rnd(v: np.ndarray, decimals: int) -> np.ndarray:
        return np.round(v, decimals) if cfg.round_output else v

    # accelerometer: specific force, scale, bias, noise
    t = rnd(_sample_times(n, cfg.rate_hz, cfg.jitter_s, r_acc), 6)
    st = _state(tl, carry, cfg, mn, t)
    f = _to_device(st.R, st.f_enu)
    acc_scale = r_acc.standard_normal(3) * cfg.acc_scale
    acc_bias = r_acc.standard_normal(3) * cfg.acc_bias_mps2
    acc = f * (1.0 + acc_scale) + acc_bias
    sensors[ACC] = SensorStream(ACC, t, rnd(acc + r_acc.standard_normal((n, 3)) * cfg.acc_noise_mps2, 3))
    # gyroscope: scale, bias + random-walk drift, noise
    t = rnd(_sample_times(n, cfg.rate_hz, cfg.jitter_s, r_gyro), 6)
    st = _state(tl, carry, cfg, mn, t)
    gyro_scale = r_gyro.standard_normal(3) * cfg.gyro_scale
    gyro_bias = r_gyro.standard_normal(3) * cfg.gyro_bias_radps
    drift = np.cumsum(r_gyro.standard_normal((n, 3)), axis=0) * (cfg.gyro_drift_radps / np.sqrt(cfg.rate_hz))
    gyro = st.omega * (1.0 + gyro_scale) + gyro_bias + drift
    sensors[GYRO] = SensorStream(
        GYRO, t, rnd(gyro + r_gyro.standard_normal((n, 3)) * cfg.gyro_noise_radps, 4)
    )
    # magnetometer: (earth + dipoles) in the device frame, soft and hard iron, noise
    t = rnd(_sample_times(n, cfg.rate_hz, cfg.jitter_s, r_magn), 6)
    st = _state(tl, carry, cfg, mn, t)
    b_dev = _to_device(st.R, _field_enu(st.x, st.y, z_phone, earth, dip_xy, dip_m, mn))
    raw = b_dev @ W.T + h + r_magn.standard_normal((n, 3)) * cfg.mag_noise_ut
    if cfg.os_calibration:
        raw, bias = rnd(raw, 2), rnd(_os_bias(t, h, r_os), 2)
        sensors[MAG_UNCAL] = SensorStream(MAG_UNCAL, t, raw, bias=bias)
        sensors[MAG] = SensorStream(MAG, t, rnd(raw - bias, 2))
    else:
        sensors[MAG_UNCAL] = SensorStream(MAG_UNCAL, t, rnd(raw, 2))

    truth = _truth(tl, carry, cfg, mn, end, ef.declination_deg)
    meta = TraceMetadata(
        source_format="simulated", device=f"pdr.simulate ({cfg.carry})", start_utc=start, lat_deg=float(lat),
        lon_deg=float(lon), alt_m=0.0, site=floorplan.name if floorplan is not None else "",
        floor_name=(floorplan.level or "") if floorplan is not None else "",
        extra={
            "simulator_config": cfg.to_json(), "seed": cfg.seed, "carry": cfg.carry, "map_north_deg": mn_deg,
            "hard_iron_ut": [round(float(v), 12) for v in h], "soft_iron": np.linalg.inv(W).tolist(),
            "soft_iron_distortion": W.tolist(), "declination_deg": ef.declination_deg,
            "inclination_deg": ef.inclination_deg, "field_ut": ef.total_ut, "field_model": ef.model,
            "anomalies_xy_m": dip_xy.tolist(), "route_xy_m": route.tolist(),
            "distance_m": float(tl.length.sum()),
            "map_file": _map_name(map_file if map_file is not None else (floorplan.source if floorplan else "")),
            "acc_bias_mps2": acc_bias.tolist(),
            "acc_scale": acc_scale.tolist(),
            "gyro_bias_radps": gyro_bias.tolist(),
            "gyro_scale": gyro_scale.tolist(),
        },
    )  # fmt: skip
    return Trace(sensors=sensors, metadata=meta, truth=truth)


def _truth(
    tl: _Timeline, carry: _Carry, cfg: SimConfig, mn: float, end: float, decl_deg: float
) -> GroundTruth:
    rate = cfg.truth_rate_hz or cfg.rate_hz
    t = np.arange(int(np.floor(end * rate))) / rate
    st = _state(tl, carry, cfg, mn, t)
    heading = np.mod(np.degrees(np.arctan2(st.R[:, 0, 1], st.R[:, 1, 1])), 360.0)  # azimuth of device +y
    q = st.quat
    steps = tl.kind != _STAND
    return GroundTruth(
        t_s=t, x_m=st.x, y_m=st.y,
        series={
            "heading_true_deg": heading, "heading_magnetic_deg": np.mod(heading - decl_deg, 360.0),
            "walk_heading_true_deg": np.mod(np.degrees(st.walk_az), 360.0),
            "qw": q[:, 0], "qx": q[:, 1], "qy": q[:, 2], "qz": q[:, 3],
        },
        events={"step_t_s": (tl.t0 + tl.dur)[steps], "stride_m": tl.length[steps]},
    )  # fmt: skip


def _map_name(path: str) -> str:
    """A plan's path relative to the shipped maps folder when it lies there, else as given."""
    from pathlib import Path

    from pdr.resources import maps_dir

    if not path:
        return ""
    try:
        return Path(path).resolve().relative_to(maps_dir().resolve()).as_posix()
    except (ValueError, OSError):
        return str(path)
