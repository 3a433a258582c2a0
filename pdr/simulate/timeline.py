"""The walker's timeline: intervals that are either steps or standing (with a yaw ramp), and a step's profile.

Part of the walker of :mod:`pdr.simulate.motion` (route -> path -> timeline -> motion), which re-exports
these names.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pdr.simulate.config import SimConfig
from pdr.simulate.path import PathPieces, leg_pieces, turn_rad

__all__ = ["SINGLE", "STAND", "START", "STEP", "STOP", "Timeline", "ar1", "build_timeline", "step_profile"]

STAND, STEP, START, STOP, SINGLE = 0, 1, 2, 3, 4


def ar1(rng: np.random.Generator, n: int, rho: float = 0.6) -> np.ndarray:
    """``n`` values of a unit-variance AR(1) process with coefficient ``rho`` (step-to-step variation)."""
    from scipy.signal import lfilter

    e = rng.standard_normal(n) * np.sqrt(1.0 - rho * rho)
    x = lfilter([1.0], [1.0, -rho], e)
    return x


@dataclass(frozen=True)
class Timeline:
    """The walk as intervals, each a step or a stand (with a yaw ramp), one entry per interval."""

    t0: np.ndarray  # interval start, s
    dur: np.ndarray  # duration, s
    kind: np.ndarray  # STAND, STEP, START, STOP, SINGLE
    g0: np.ndarray  # path distance at start, m
    length: np.ndarray  # distance walked in the interval (stride), m
    yaw0: np.ndarray  # standing: yaw at start (map azimuth, rad)
    yaw1: np.ndarray  # standing: yaw at end
    nstep: np.ndarray  # global step count at interval start (phase of the leg/arm swing)
    path: PathPieces
    osc: float
    calib: tuple[float, float] | None = None  # the calibration motion's (start, end), s
    rise: np.ndarray | None = None  # height gained in each interval (stairs), m; None = a level walk

    @property
    def z0(self) -> np.ndarray:
        """Height at each interval's start above the walk's start, m (zeros for a level walk)."""
        if self.rise is None:
            return np.zeros(len(self.t0))
        return np.r_[0.0, np.cumsum(self.rise)[:-1]]

    @property
    def end_s(self) -> float:
        """End of the last interval, s."""
        return float(self.t0[-1] + self.dur[-1])


def build_timeline(
    route: np.ndarray, cfg: SimConfig, rng: np.random.Generator, max_cut_m: np.ndarray | None = None
) -> Timeline:
    """Steps and standing intervals walking ``route`` (map metres); ``max_cut_m`` per route vertex (m)."""
    cuts = np.full(len(route), 0.4) if max_cut_m is None else np.asarray(max_cut_m, dtype=float)
    d = np.diff(route, axis=0)
    az = np.arctan2(d[:, 0], d[:, 1])
    turn = np.degrees(np.abs(turn_rad(np.diff(az))))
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
        p, a_first, a_last = leg_pieces(route[i0 : i1 + 1], yaw, cfg.turn_radius_m, cuts[i0 : i1 + 1])
        legs.append((p, a_first, a_last, stop_at[i1]))
        yaw = a_last
    first_yaw = legs[0][1]
    rows.append((1.0, STAND, 0.0, first_yaw, first_yaw))
    calib = None
    if cfg.calibration_motion_s > 0:
        calib = (1.0, 1.0 + float(cfg.calibration_motion_s))
        rows.append((float(cfg.calibration_motion_s), STAND, 0.0, first_yaw, first_yaw))
        rows.append((2.0, STAND, 0.0, first_yaw, first_yaw))
    if cfg.turn_in_place > 0:
        ya = first_yaw - 2.0 * np.pi * cfg.turn_in_place
        rows[-1] = (rows[-1][0], STAND, 0.0, ya, ya)
        if calib is not None:
            rows[-2] = (rows[-2][0], STAND, 0.0, ya, ya)
            rows[-3] = (1.0, STAND, 0.0, ya, ya)
        rows.append((360.0 * cfg.turn_in_place / cfg.turn_rate_dps, STAND, 0.0, ya, first_yaw))
        rows.append((1.0, STAND, 0.0, first_yaw, first_yaw))
    for j, (p, _first, a_last, stops_here) in enumerate(legs):
        pieces.extend(p)
        length = float(sum(q[0] for q in p))
        n = max(1, int(round(length / cfg.stride_m)))
        s = cfg.stride_m * (1.0 + cfg.stride_cv * ar1(rng, n))
        s = np.maximum(s, 0.2 * cfg.stride_m)
        s *= length / s.sum()
        f = cfg.step_hz * (1.0 + cfg.step_hz_cv * ar1(rng, n))
        kinds = np.full(n, STEP)
        if n == 1:
            kinds[0] = SINGLE
        else:
            kinds[0], kinds[-1] = START, STOP
        rows.extend((1.0 / fk, int(kk), float(sk), 0.0, 0.0) for fk, kk, sk in zip(f, kinds, s, strict=True))
        if j + 1 < len(legs):
            nxt = legs[j + 1][1]
            turn_s = abs(nxt - a_last) / np.radians(120.0)
            dur = (cfg.stop_s if stops_here else 0.4) + 0.8 * turn_s + 0.3
            rows.append((dur, STAND, 0.0, a_last, nxt))
    rows.append((1.0, STAND, 0.0, legs[-1][2], legs[-1][2]))

    dur = np.array([r[0] for r in rows])
    kind = np.array([r[1] for r in rows], dtype=np.int64)
    length = np.array([r[2] for r in rows])
    pl = np.array([q[0] for q in pieces])
    path = PathPieces(
        g0=np.r_[0.0, np.cumsum(pl)[:-1]], length=pl, x0=np.array([q[1] for q in pieces]),
        y0=np.array([q[2] for q in pieces]), a0=np.array([q[3] for q in pieces]), k=np.array([q[4] for q in pieces]),
    )  # fmt: skip
    return Timeline(
        t0=np.r_[0.0, np.cumsum(dur)[:-1]], dur=dur, kind=kind, g0=np.r_[0.0, np.cumsum(length)[:-1]], length=length,
        yaw0=np.array([r[3] for r in rows]), yaw1=np.array([r[4] for r in rows]),
        nstep=np.r_[0, np.cumsum(kind != STAND)[:-1]].astype(float), path=path, osc=cfg.forward_osc,
        calib=calib,
    )  # fmt: skip


def step_profile(kind: np.ndarray, u: np.ndarray, a: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fraction of the stride walked at phase u, and its first and second derivative in u.

    Ordinary step ``h = u + a sin(2πu)/2π``; start from rest ``h = (3 − c) u² + (c − 2) u³`` with
    ``c = 1 + a`` (the ordinary step's speed at heel strike); stop = its mirror; a single step
    ``u − sin(2πu)/2π``; standing 0.
    """
    c = 1.0 + a
    tw = 2.0 * np.pi * u
    sw = np.sin(tw)
    h = u + a * sw / (2 * np.pi)
    h1 = 1.0 + a * np.cos(tw)
    h2 = -2 * np.pi * a * sw
    for kk in (START, STOP, SINGLE):
        m = np.nonzero(kind == kk)[0]
        if not m.size:
            continue
        x = u[m]
        if kk == SINGLE:
            h[m], h1[m], h2[m] = x - sw[m] / (2 * np.pi), 1.0 - np.cos(tw[m]), 2 * np.pi * sw[m]
            continue
        v = x if kk == START else 1.0 - x
        g, g1, g2 = (
            (3 - c) * v**2 + (c - 2) * v**3,
            2 * (3 - c) * v + 3 * (c - 2) * v**2,
            2 * (3 - c) + 6 * (c - 2) * v,
        )
        h[m], h1[m], h2[m] = (g, g1, g2) if kk == START else (1.0 - g, g1, -g2)
    stand = np.nonzero(kind == STAND)[0]
    h[stand] = h1[stand] = h2[stand] = 0.0
    return h, h1, h2
