"""A live session's steps and track: the motion stage's detector over a tail window, committed steps positioned.

:class:`LiveTrack` holds the last ``step_window_s`` of the accelerometer and gyroscope and the last
``heading_keep_s`` of the provider's estimates (:class:`Ring`: memory bounded by those windows),
runs :func:`pdr.motion.steps.detect_steps_uniform` every ``detect_every_s`` on the batch's base
clock, commits the steps far enough from the window's edges (and, with dead reckoning, takes them
again where a later detection, still seeing them, says otherwise: :meth:`LiveTrack._revise`), and
positions them: dead reckoning
(:func:`pdr.position.track.dead_reckon`), or on a plan one step of the map matcher's
:class:`~pdr.position.particles.ParticleRun` each (:mod:`pdr.serve.session` says why and how far
this equals ``pdr track``).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

__all__ = ["Ring", "LiveTrack"]


class Ring:
    """Rows of a float table appended in time order, the oldest dropped by time (memory bounded).

    Column 0 is the time, s. Amortised O(1) per row: the table grows by doubling and is compacted
    when the rows dropped fill half of it.
    """

    def __init__(self, columns: int, capacity: int = 1024) -> None:
        self._a = np.empty((capacity, columns))
        self._lo = self._hi = 0

    def __len__(self) -> int:
        return self._hi - self._lo

    def extend(self, rows: np.ndarray) -> None:
        """Append (n, columns) rows."""
        n = len(rows)
        if self._hi + n > len(self._a):
            keep = self._a[self._lo:self._hi]
            new = np.empty((max(len(self._a), 2 * (len(keep) + n)), self._a.shape[1]))
            new[:len(keep)] = keep
            self._a, self._lo, self._hi = new, 0, len(keep)
        self._a[self._hi:self._hi + n] = rows
        self._hi += n

    def drop_before(self, t_s: float) -> None:
        """Forget the rows older than ``t_s``."""
        v = self._a[self._lo:self._hi, 0]
        self._lo += int(np.searchsorted(v, t_s, side="left"))

    @property
    def rows(self) -> np.ndarray:
        """The rows held, a view."""
        return self._a[self._lo:self._hi]


class LiveTrack:
    """One session's steps and track (module docstring).

    Parameters
    ----------
    steps_config : StepConfig
    profile : StrideProfile
    start_xy_m : (float, float)
    limits : SessionLimits
    plan, match, start_known
        As :class:`pdr.serve.session.Session`.
    note : callable
        Takes a warning for the session's state.
    """

    def __init__(self, steps_config: Any, profile: Any, start_xy_m: tuple[float, float], limits: Any,
                 plan: Any = None, match: Any = None, start_known: bool = True, note: Any = None) -> None:
        self.steps_config, self.profile, self.limits = steps_config, profile, limits
        self.start_xy_m = start_xy_m
        if plan is not None and match is not None:
            # the live run steps one row again and again (_matched), so the re-seed's dead-reckoning anchors
            # (ParticleRun.dr_anchors: the whole walk's moves, known up front) are not there: it re-seeds
            # around the best particle only
            match = dataclasses.replace(match, reseed_dr_share=0.0)
        self.plan, self.match, self.start_known = plan, match if plan is not None else None, start_known
        self.note = note or (lambda text: None)
        self._heading = Ring(3)  # t_s, walking direction (rad, unwrapped), accuracy_deg
        self._h_last: float | None = None
        self._acc = Ring(4)
        self._gyro = Ring(4)
        self._acc_t0: float | None = None
        self.fs_hz: float | None = None
        self._detected_at = -math.inf
        self._step_t: list[float] = []
        self.track: list[tuple[float, float]] = [start_xy_m]
        self.step_headings_rad: list[float] = []
        self.step_strides_m: list[float] = []
        self.provisional: list[tuple[float, float]] = []
        self._run: Any = None  # the live particle filter, made at the first step
        self.revision = 0  # how many times committed steps were taken again (:meth:`_revise`)
        self.revisions: list[tuple[int, int]] = []  # (revision, first track index it changed), the last 64

    def add_samples(self, acc: np.ndarray, gyro: np.ndarray) -> None:
        """Accepted accelerometer and gyroscope rows ``(t_s, x, y, z)``, in time order; then detect when due."""
        if len(acc):
            self._acc.extend(acc)
        if len(gyro):
            self._gyro.extend(gyro)
        if self._acc_t0 is None and len(self._acc):
            self._acc_t0 = float(self._acc.rows[0, 0])
        self.detect()

    @property
    def step_times_s(self) -> list[float]:
        """The committed steps' times, s on the phone's clock (unix seconds)."""
        return list(self._step_t)

    @property
    def steps(self) -> int:
        """Committed and provisional steps."""
        return len(self._step_t) + len(self.provisional)

    def here(self) -> tuple[float, float]:
        """The walker now: the last provisional step, else the track's end."""
        return self.provisional[-1] if self.provisional else self.track[-1]

    def add_estimates(self, ests: list) -> None:
        """The provider's estimates: the newest shown, each kept for the steps' middles (unwrapped)."""
        if not ests:
            return
        rows = np.array([(e.t_s, e.heading_deg, e.accuracy_deg) for e in ests], dtype=np.float64)
        h = np.radians(rows[:, 1])
        prev = h[0] if self._h_last is None else self._h_last
        d = np.diff(np.r_[prev, h])
        unwrapped = prev + np.cumsum((d + math.pi) % (2 * math.pi) - math.pi)
        self._h_last = float(unwrapped[-1])
        rows[:, 1] = unwrapped
        self._heading.extend(rows)
        self._heading.drop_before(rows[-1, 0] - self.limits.heading_keep_s)

    def detect(self, final: bool = False) -> None:
        """Run the step detector over the tail window when due; commit the steps far enough from its edges."""
        from pdr.signal import robust_rate_hz

        lim = self.limits
        if self._acc_t0 is None or len(self._acc) < 2:
            return
        t_end = float(self._acc.rows[-1, 0])
        if self.fs_hz is None:
            if t_end - self._acc_t0 < lim.rate_after_s and not final:
                return
            self.fs_hz = float(robust_rate_hz(self._acc.rows[:, 0]))
        if not final and t_end - self._detected_at < lim.detect_every_s:
            return
        self._detected_at = t_end
        ev, win_start = self._steps_in_window(t_end)
        self._acc.drop_before(t_end - lim.step_window_s - 1.0)
        self._gyro.drop_before(t_end - lim.step_window_s - 1.0)
        if ev is None:
            return
        if self.match is None and self._step_t:
            self._revise(ev, win_start)
        last = self._step_t[-1] if self._step_t else -math.inf
        t = ev.t_s
        new = t > last + 1e-9
        settled = new if final else new & (t <= t_end - lim.step_margin_s)
        if not final and win_start > self._acc_t0:
            settled &= t >= win_start + lim.step_left_margin_s
        if settled.any():
            self._commit(ev.subset(settled))
        after = max(last, float(t[settled].max()) if settled.any() else last)
        self._provisional_from(ev.subset(t > after + 1e-9))

    def _steps_in_window(self, t_end: float) -> tuple[Any, float]:
        """The motion stage's detector over the last ``step_window_s`` on the base clock ``t0 + k / fs``."""
        from pdr.errors import TraceError
        from pdr.motion.attitude import gravity_gyro_aided
        from pdr.motion.steps import detect_steps_uniform

        fs, t0 = self.fs_hz, self._acc_t0
        win_start = max(t0, t_end - self.limits.step_window_s)
        k0 = math.ceil((win_start - t0) * fs - 1e-6)
        k1 = math.floor((t_end - t0) * fs + 1e-6)
        if k1 - k0 < 2:
            return None, win_start
        tu = t0 + np.arange(k0, k1 + 1) / fs
        a = self._acc.rows
        au = np.column_stack([np.interp(tu, a[:, 0], a[:, j]) for j in (1, 2, 3)])
        gu = up = None
        g = self._gyro.rows
        if len(g) >= 2:
            gu = np.column_stack([np.interp(tu, g[:, 0], g[:, j]) for j in (1, 2, 3)])
            grav = gravity_gyro_aided(tu, au, g[:, 0].copy(), g[:, 1:].copy())
            n = np.linalg.norm(grav, axis=1, keepdims=True)
            up = grav / np.where(n > 0.5, n, np.nan)
            if not np.isfinite(up).all():
                up = None
        try:
            return detect_steps_uniform(tu, au, fs, self.steps_config, gu, up), float(tu[0])
        except TraceError:  # under two seconds, a rate below 15 Hz
            return None, win_start

    def _step_positions(self, ev: Any, start: tuple[float, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                                          np.ndarray]:
        """Headings, strides and dead-reckoned positions of steps ``ev`` from ``start``."""
        from pdr.motion.stride import GAIT_START_STEPS, stride_lengths
        from pdr.position.track import dead_reckon

        h = self._heading.rows
        mid = ev.t_s - 0.5 * ev.period_s
        if len(h):
            hs = np.interp(mid, h[:, 0], h[:, 1]) + math.radians(self.profile.heading_offset_deg)
        else:
            hs = np.zeros(len(ev))
        strides = stride_lengths(ev, self.profile, self._step_t[-GAIT_START_STEPS:])  # a bout's first steps
        x, y = dead_reckon(hs, strides, start)
        return hs, strides, x, y

    def _matched(self, ev: Any, hs: np.ndarray, strides: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The particle filter stepped over the new steps: its weighted mean after each."""
        from pdr.position import StepInput
        from pdr.position.mapmatch import heading_noise_rad, setup_run

        h = self._heading.rows
        mid = ev.t_s - 0.5 * ev.period_s
        acc = np.interp(mid, h[:, 0], h[:, 2]) if len(h) else np.full(len(ev), 180.0)
        steps = StepInput(t_s=ev.t_s, heading_rad=hs, stride_m=strides, start_xy_m=self.start_xy_m,
                          start_t_s=float(self._acc_t0), floorplan=self.plan, device_sigma_deg=acc,
                          start_known=self.start_known)
        if self._run is None:
            two = StepInput(t_s=np.zeros(2), heading_rad=np.zeros(2), stride_m=np.zeros(2),
                            start_xy_m=self.start_xy_m, start_t_s=0.0, floorplan=self.plan,
                            start_known=self.start_known)
            self._run = setup_run(two, self.match)  # two rows: step 0 is every step (1 lets it resample)
            warning = self._run.start(self.start_xy_m, 0, self.start_known)
            if warning:
                self.note(warning)
        run, sig = self._run, heading_noise_rad(steps, self.match)
        xs, ys = np.empty(len(ev)), np.empty(len(ev))
        for i in range(len(ev)):
            run.psi[0], run.stride_m[0], run.sig_psi[0] = hs[i], strides[i], sig[i]
            run.step(0)
            w = run.w / run.w.sum()
            xs[i], ys[i] = float(w @ run.cloud.x), float(w @ run.cloud.y)
        return xs, ys

    def _revise(self, ev: Any, win_start: float) -> None:
        """Committed steps the window now detects otherwise (dead reckoning only): re-committed from the first that differs.

        The detector keeps or drops a walking run's first step by the run's median step
        (:class:`pdr.motion.steps.StepConfig` ``first_step_min_ratio``): as the run goes on its
        median moves, and the window's answer with it. While the step is in the window
        (``step_left_margin_s`` after its start) the track follows the detector: the steps from
        there on are taken again from this detection and the track's points from there revised
        (:attr:`revisions`). The particle filter cannot step back: with it, committed steps stand.
        """
        lo = win_start + self.limits.step_left_margin_s if win_start > self._acc_t0 else -math.inf
        st = np.asarray(self._step_t)
        hi = st[-1] + 1e-9
        zone = np.flatnonzero(st > lo)
        old = st[zone]
        seen = ev.t_s[(ev.t_s > lo) & (ev.t_s <= hi)]
        n = min(len(old), len(seen))
        differ = np.flatnonzero(np.abs(old[:n] - seen[:n]) > 1e-9)
        if not len(differ) and len(old) == len(seen):
            return
        j = int(differ[0]) if len(differ) else n
        i = int(zone[0]) + j if len(zone) else len(st)
        t_from = min(old[j] if j < len(old) else math.inf, seen[j] if j < len(seen) else math.inf)
        del self._step_t[i:], self.step_headings_rad[i:], self.step_strides_m[i:], self.track[i + 1:]
        self._commit(ev.subset((ev.t_s >= t_from - 1e-9) & (ev.t_s <= hi)))
        self.revision += 1
        self.revisions.append((self.revision, i + 1))
        del self.revisions[:-64]

    def revised_since(self, revision: int) -> int | None:
        """The first track index revised after ``revision`` (None: none; 0 when those revisions are forgotten)."""
        if revision >= self.revision:
            return None
        later = [k for r, k in self.revisions if r > revision]
        return min(later) if len(later) == self.revision - revision else 0

    def _commit(self, ev: Any) -> None:
        hs, strides, x, y = self._step_positions(ev, self.track[-1])
        if self.match is not None:
            x, y = self._matched(ev, hs, strides)
        self._step_t.extend(ev.t_s.tolist())
        self.step_headings_rad.extend(hs.tolist())
        self.step_strides_m.extend(strides.tolist())
        self.track.extend(zip(x.tolist(), y.tolist(), strict=True))

    def _provisional_from(self, ev: Any) -> None:
        if not len(ev):
            self.provisional = []
            return
        _, _, x, y = self._step_positions(ev, self.track[-1])
        self.provisional = list(zip(x.tolist(), y.tolist(), strict=True))
