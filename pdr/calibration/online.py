r"""Calibration refinement while walking: the gyro hard-iron fit made incremental, and device profiles.

:class:`HardIronRefiner` is :func:`pdr.calibration.fit_gyro_hard_iron`'s model
(``Δm = −k ∫ω × m dt + (∫ω dt) × c``, ``h = c / k``; see :mod:`pdr.calibration.gyro`) fed one
raw magnetometer sample at a time. The samples are cut into windows of ``window_s`` on a fixed
grid; each window gives three equations in ``x = (k, c)``, whose normal equations go into one of
13 **direction bins**, as NXP's magnetic calibration keeps its measurements per direction. The
direction binned is the window's rotation axis (``∫ω dt`` quantised per axis to −, 0, +, a sign
flip folded): a turn about an axis reveals the components of ``h`` across it, so balancing the
rotation axes is what makes all of ``h`` observable (the field's direction would not do: before
``h`` is known a large hard iron puts every sample in one bin).

- **aging**: a bin's sums are multiplied by ``exp(−Δt / age_s)`` when it gets a new window, so an
  old stretch (another building, a phone case put on) fades;
- **balance**: each bin counts at most ``bin_cap`` windows' worth, so an hour of walking north does
  not outvote the few windows seen facing south;
- **robustness**: a window whose residual under the current solution exceeds ``gate`` robust σ is
  left out (a field gradient walked through, a door frame);
- every ``solve_every_s`` the bins are solved together; the solution is taken when it passes the
  same gates as the batch fit (at least ``min_bins`` bins, ``min_turn_deg`` of turning in the kept
  windows, ``|k − 1| ≤ max_scale_error``, 1-σ of ``h`` ≤ ``max_sigma_ut`` on every axis).

The gains depend on the samples and on the solution in force, which changes only at the solves:
:func:`refine_replay` runs the same loop over a recording, window by window, with the windows'
rows built vectorized, and gives the same ``h`` after every sample.

:class:`DeviceProfile` keeps a phone's calibration across its recordings (``--device-profile``):
read before a stream or a track, its hard iron is the refiner's starting point; written after it
with what the walk refined.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pdr.errors import ConfigError

__all__ = ["RefineConfig", "HardIronRefiner", "refine_replay", "DeviceProfile"]

_N_BINS = 27  # 3 × 3 × 3 sign patterns (the all-zero one never occurs for a unit vector)
_BIN_EDGE = 0.38  # |u_i| above this counts as + or −: about 22° from the axis plane


@dataclass(frozen=True)
class RefineConfig:
    """Options of :class:`HardIronRefiner`.

    Attributes
    ----------
    window_s : float
        Window of the integrated equations, s.
    max_gap_s : float
        A magnetometer interval longer than this voids its window, s.
    age_s : float
        Time constant of a bin's aging, s.
    bin_cap : float
        Most windows a bin counts for in a solve.
    solve_every_s : float
        Time between solves, s.
    min_bins : int
        Fewest direction bins with data for a solution.
    min_turn_deg : float
        Least turning (Σ |∫ω dt| over the kept windows, after aging) for a solution, deg.
    max_scale_error : float
        Largest ``|k − 1|`` accepted.
    max_sigma_ut : float
        Largest 1-σ of ``h`` on any axis accepted, µT.
    gate : float
        Residual gate, in robust σ of the recent residuals.
    """

    window_s: float = 0.2
    max_gap_s: float = 0.5
    age_s: float = 300.0
    bin_cap: float = 40.0
    solve_every_s: float = 1.0
    min_bins: int = 3
    min_turn_deg: float = 360.0
    max_scale_error: float = 0.2
    max_sigma_ut: float = 2.0
    gate: float = 4.0

    def __post_init__(self) -> None:
        for name in ("window_s", "max_gap_s", "age_s", "bin_cap", "solve_every_s", "min_turn_deg",
                     "max_scale_error", "max_sigma_ut", "gate"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f"refine.{name}: expected a finite number > 0, found {v!r}")


def _skew_rows(w: np.ndarray) -> np.ndarray:
    """(…, 3, 3) matrices ``[w]×`` (so that ``[w]× c = w × c``)."""
    z = np.zeros(w.shape[:-1])
    return np.stack([np.stack([z, -w[..., 2], w[..., 1]], -1),
                     np.stack([w[..., 2], z, -w[..., 0]], -1),
                     np.stack([-w[..., 1], w[..., 0], z], -1)], -2)


def _bin_of(u: np.ndarray) -> int:
    """Bin of a unit rotation axis: per-axis sign pattern, ``u`` and ``−u`` folded together."""
    q = [(1 if v > _BIN_EDGE else (-1 if v < -_BIN_EDGE else 0)) for v in u]
    for v in q:  # fold: the first non-zero component positive
        if v != 0:
            if v < 0:
                q = [-x for x in q]
            break
    return (q[0] + 1) * 9 + (q[1] + 1) * 3 + (q[2] + 1)


class HardIronRefiner:
    """Incremental gyro hard-iron fit over direction bins with aging (module docstring).

    Parameters
    ----------
    config : RefineConfig, optional
    prior_hard_iron_ut : (3,) float, optional
        Where to start (a device profile's or a calibration's ``h``): it is in force, and gates
        the windows, until the first solution passes.

    Attributes
    ----------
    hard_iron_ut : (3,) ndarray or None
        The hard iron in force (None: none yet).
    scale : float
        The gyroscope scale ``k`` of the solution in force.
    sigma_ut : (3,) ndarray or None
        1-σ of ``hard_iron_ut`` at its solve.
    solves, accepted : int
        Solves run, solutions taken.
    """

    def __init__(self, config: RefineConfig | None = None, prior_hard_iron_ut=None) -> None:  # noqa: ANN001
        self.cfg = config or RefineConfig()
        self.prior = None if prior_hard_iron_ut is None else np.asarray(prior_hard_iron_ut, dtype=np.float64).copy()
        self.reset()

    def reset(self) -> None:
        """Back to the prior."""
        self.nn = np.zeros((_N_BINS, 4, 4))
        self.rr = np.zeros((_N_BINS, 4))
        self.yy = np.zeros(_N_BINS)
        self.cnt = np.zeros(_N_BINS)
        self.turn = np.zeros(_N_BINS)
        self.t_bin = np.full(_N_BINS, -np.inf)
        self.hard_iron_ut = None if self.prior is None else self.prior.copy()
        self.x = None if self.prior is None else np.r_[1.0, self.prior]
        self.scale = 1.0
        self.sigma_ut = None
        self.s2 = None  # robust residual scale (EMA of squared residuals of kept windows)
        self.n_rows = 0
        self.solves = self.accepted = 0
        self.t_solve = None
        # window accumulation (plain floats): ∫ω × m dt, ∫ω dt of the open window
        self.t_prev = None
        self.origin = None
        self.win = None
        self.acc6 = [0.0] * 6
        self.m_start = self.m_last = None
        self.void = False
        self._prev = None

    # --- samples ----------------------------------------------------------------------------
    def update(self, t_s: float, m_ut, w_radps) -> bool:  # noqa: ANN001
        """One raw magnetometer sample (µT) with the latest gyroscope rate (rad/s); True when ``h`` changed.

        Plain floats per sample (the trapezoids of ``ω × m`` and ``ω``); numpy only when a window closes.
        """
        mx, my, mz = m_ut
        wx, wy, wz = w_radps
        if (mx + my + mz + wx + wy + wz) * 0.0 != 0.0:
            return False  # a NaN or infinite sample is left out (a NaN would poison its bin for good)
        cx, cy, cz = wy * mz - wz * my, wz * mx - wx * mz, wx * my - wy * mx  # ω × m
        changed = False
        if self.t_prev is None:
            self.origin, self.win = t_s, 0
            self.m_start = (mx, my, mz)
            self.acc6 = [0.0] * 6
        else:
            win = int(math.floor((t_s - self.origin) / self.cfg.window_s))
            if win != self.win:
                changed = self._close(t_s, self.m_last)
                self.win, self.m_start = win, self.m_last
                self.acc6 = [0.0] * 6
                self.void = False
            dt = t_s - self.t_prev
            if dt > self.cfg.max_gap_s:
                self.void = True
            h = 0.5 * dt
            p = self._prev
            a6 = self.acc6
            a6[0] += (p[0] + cx) * h
            a6[1] += (p[1] + cy) * h
            a6[2] += (p[2] + cz) * h
            a6[3] += (p[3] + wx) * h
            a6[4] += (p[4] + wy) * h
            a6[5] += (p[5] + wz) * h
        self.t_prev, self.m_last = t_s, (mx, my, mz)
        self._prev = (cx, cy, cz, wx, wy, wz)
        return changed

    def _close(self, t_s: float, m_end: np.ndarray) -> bool:
        """A window ends (at the sample before ``t_s``): its row goes into a bin; maybe a solve."""
        if not self.void:
            f = np.array(self.acc6[:3])
            wd = np.array(self.acc6[3:])
            a = np.concatenate([-f[:, None], _skew_rows(wd)], axis=1)  # (3, 4)
            y = np.array(m_end) - np.array(self.m_start)
            self._add_row(self.t_prev, a, y, wd, float(np.linalg.norm(wd)))
        return self._maybe_solve(self.t_prev)

    def _add_row(self, t: float, a: np.ndarray, y: np.ndarray, wd: np.ndarray, turn: float) -> None:
        cfg = self.cfg
        self.wd_last = wd
        if self.x is not None:
            r2 = float(np.sum((y - a @ self.x) ** 2))
            if self.s2 is not None and self.n_rows >= 30 and r2 > cfg.gate**2 * self.s2:
                return  # gated out
            self.s2 = r2 if self.s2 is None else self.s2 + 0.02 * (min(r2, 9.0 * self.s2) - self.s2)
        self.n_rows += 1
        if not turn > 0:
            return  # no turning: the window says nothing about h
        b = _bin_of(self.wd_last / turn)
        lam = math.exp(-(t - self.t_bin[b]) / cfg.age_s) if np.isfinite(self.t_bin[b]) else 0.0
        self.nn[b] = lam * self.nn[b] + a.T @ a
        self.rr[b] = lam * self.rr[b] + a.T @ y
        self.yy[b] = lam * self.yy[b] + float(y @ y)
        self.cnt[b] = lam * self.cnt[b] + 1.0
        self.turn[b] = lam * self.turn[b] + turn
        self.t_bin[b] = t

    def _maybe_solve(self, t: float) -> bool:
        cfg = self.cfg
        if self.t_solve is not None and t - self.t_solve < cfg.solve_every_s:
            return False
        self.t_solve = t
        used = self.cnt > 0.5
        if int(used.sum()) < cfg.min_bins:
            return False
        self.solves += 1
        wgt = np.where(used, np.minimum(1.0, cfg.bin_cap / np.maximum(self.cnt, 1e-12)), 0.0)
        n = np.einsum("b,bij->ij", wgt, self.nn)
        r = wgt @ self.rr
        if math.degrees(float(wgt @ self.turn)) < cfg.min_turn_deg:
            return False
        try:
            x = np.linalg.solve(n, r)
            inv = np.linalg.inv(n)
        except np.linalg.LinAlgError:
            return False
        rows = float(wgt @ self.cnt)
        ss = float(wgt @ self.yy - 2.0 * x @ r + x @ n @ x)
        sigma2 = max(ss, 0.0) / max(3.0 * rows - 4.0, 1.0)
        k = float(x[0])
        if not (math.isfinite(k) and abs(k - 1.0) <= cfg.max_scale_error):
            return False
        c = x[1:]
        jac = np.zeros((3, 4))
        jac[:, 0] = -c / k**2
        jac[:, 1:] = np.eye(3) / k
        sig = np.sqrt(np.clip(np.diag(jac @ (sigma2 * inv) @ jac.T), 0.0, None))
        if not float(sig.max()) <= cfg.max_sigma_ut:
            return False
        self.x = x
        self.hard_iron_ut = c / k
        self.scale, self.sigma_ut = k, sig
        self.accepted += 1
        return True


def refine_replay(t_s: np.ndarray, mag_ut: np.ndarray, gyro_radps: np.ndarray,
                  refiner: HardIronRefiner) -> tuple[np.ndarray, np.ndarray]:
    """:class:`HardIronRefiner` over a recording: the hard iron in force after every sample.

    Parameters
    ----------
    t_s : (N,) float, s, non-decreasing — the raw magnetometer's times.
    mag_ut : (N, 3) float, µT — raw field.
    gyro_radps : (N, 3) float — the latest gyroscope rate at each magnetometer sample.
    refiner : HardIronRefiner
        Fresh (its prior is used); left in the state after the last sample.

    Returns
    -------
    h_ut : (N, 3) float
        Hard iron in force after each sample (NaN where none yet).
    changed : (N,) bool
        Samples at which a new solution was taken.
    """
    t_all = np.asarray(t_s, dtype=np.float64)
    m_all = np.asarray(mag_ut, dtype=np.float64)
    w_all = np.asarray(gyro_radps, dtype=np.float64)
    fin = np.isfinite(m_all).all(axis=1) & np.isfinite(w_all).all(axis=1)
    if not fin.all():  # left out, as HardIronRefiner.update leaves them; they keep the h before them
        h_f, ch_f = refine_replay(t_all[fin], m_all[fin], w_all[fin], refiner)
        h_out = np.full((t_all.size, 3), np.nan)
        idx = np.flatnonzero(fin)
        h_out[idx] = h_f
        last = np.maximum.accumulate(np.where(fin, np.arange(t_all.size), -1))
        has = last >= 0
        h_out[has] = h_out[last[has]]
        changed = np.zeros(t_all.size, dtype=bool)
        changed[idx] = ch_f
        return h_out, changed
    t, m, w = t_all, m_all, w_all
    n = t.size
    h_out = np.full((n, 3), np.nan)
    changed = np.zeros(n, dtype=bool)
    if n == 0:
        return h_out, changed
    cfg = refiner.cfg
    wm = np.cross(w, m)
    dt = np.diff(t)
    # interval j (sample j−1 → j) contributions, cumulated
    cf = np.vstack([np.zeros((1, 3)), np.cumsum(0.5 * (wm[1:] + wm[:-1]) * dt[:, None], axis=0)])
    cw = np.vstack([np.zeros((1, 3)), np.cumsum(0.5 * (w[1:] + w[:-1]) * dt[:, None], axis=0)])
    gap = np.r_[0, np.cumsum(dt > cfg.max_gap_s)]
    win = np.floor((t - t[0]) / cfg.window_s).astype(np.int64)
    # the sample that closes each window: the first sample of the next window; the window's last
    # sample is the one before it; its first is the previous window's last (or sample 0)
    closers = np.flatnonzero(np.diff(win) != 0) + 1
    ends = closers - 1
    starts = np.r_[0, ends[:-1]]
    f = cf[ends] - cf[starts]
    wd = cw[ends] - cw[starts]
    void = gap[ends] != gap[starts]
    y = m[ends] - m[starts]
    a = np.concatenate([-f[:, :, None], _skew_rows(wd)], axis=2)
    turn = np.linalg.norm(wd, axis=1)
    h_cur = refiner.hard_iron_ut
    last = 0
    for i, c in enumerate(closers.tolist()):
        if h_cur is not None:
            h_out[last:c] = h_cur
        last = c
        if not void[i]:
            refiner._add_row(float(t[ends[i]]), a[i], y[i], wd[i], float(turn[i]))
        if refiner._maybe_solve(float(t[ends[i]])):
            changed[c] = True
            h_cur = refiner.hard_iron_ut
    if h_cur is not None:
        h_out[last:] = h_cur
    # leave the refiner as the streaming one would be after the last sample
    refiner.t_prev, refiner.m_last = float(t[-1]), tuple(float(v) for v in m[-1])
    refiner.origin, refiner.win = float(t[0]), int(win[-1])
    s0 = int(ends[-1]) if ends.size else 0
    refiner.m_start = tuple(float(v) for v in m[s0])
    refiner.acc6 = [float(v) for v in np.r_[cf[-1] - cf[s0], cw[-1] - cw[s0]]]
    refiner.void = bool(gap[-1] != gap[s0])
    refiner._prev = tuple(float(v) for v in np.r_[wm[-1], w[-1]])
    return h_out, changed


@dataclass(frozen=True)
class DeviceProfile:
    """A phone's magnetometer calibration kept across its recordings (JSON file).

    Attributes
    ----------
    device : str or None
        The phone (e.g. a recording's ``Brand Model``), for the user's eyes.
    hard_iron_ut : (3,) tuple of float or None
        The hard iron as last refined (None: a new profile).
    soft_iron : (3, 3) tuple or None
        A soft iron to keep (from a full calibration), or None (identity).
    scale : float
        The gyroscope scale of the last solution.
    sigma_ut : (3,) tuple or None
        1-σ of the hard iron at its last solve.
    recordings : int
        How many recordings have updated it.
    updated_utc : str or None
        ISO time of the last update.
    """

    device: str | None = None
    hard_iron_ut: tuple[float, float, float] | None = None
    soft_iron: tuple | None = None
    scale: float = 1.0
    sigma_ut: tuple[float, float, float] | None = None
    recordings: int = 0
    updated_utc: str | None = None
    extra: dict = field(default_factory=dict)

    FORMAT = "pdr-device-profile"

    @classmethod
    def load(cls, path: str | Path) -> DeviceProfile:
        """Read a profile; a missing file is a new, empty profile.

        Raises
        ------
        ConfigError
            Not a profile (not JSON, another format, values outside physical ranges).
        """
        p = Path(path)
        if not p.exists():
            return cls()
        from pdr.calibration.model import check_soft_iron, read_json_file

        d, where = read_json_file(p, "device profile")
        if not isinstance(d, dict) or d.get("format") != cls.FORMAT:
            found = d.get("format") if isinstance(d, dict) else type(d).__name__
            raise ConfigError(f"{where}: expected 'format': '{cls.FORMAT}', found {str(found)[:60]!r}")

        def vec(name: str, n: int, lim: float) -> tuple | None:
            v = d.get(name)
            if v is None:
                return None
            try:
                a = np.asarray(v, dtype=np.float64).reshape(-1)
            except (TypeError, ValueError):
                raise ConfigError(f"{where}: {name}: expected {n} numbers, found {str(v)[:60]!r}") from None
            if a.size != n or not np.all(np.isfinite(a)) or np.abs(a).max() > lim:
                raise ConfigError(f"{where}: {name}: expected {n} finite numbers within ±{lim:g}, found {str(v)[:60]!r}")
            return tuple(float(x) for x in a)

        h = vec("hard_iron_ut", 3, 2000.0)
        s = vec("soft_iron", 9, 10.0)
        if s is not None:
            check_soft_iron(np.reshape(s, (3, 3)), where, "soft_iron")
        sig = vec("sigma_ut", 3, 2000.0)
        scale = d.get("scale", 1.0)
        rec = d.get("recordings", 0)
        if isinstance(scale, bool) or not (isinstance(scale, (int, float)) and 0.5 <= float(scale) <= 2.0):
            raise ConfigError(f"{where}: scale: expected a number in 0.5..2, found {str(scale)[:60]!r}")
        if isinstance(rec, bool) or not (isinstance(rec, int) and 0 <= rec <= 10**9):
            raise ConfigError(f"{where}: recordings: expected a count, found {str(rec)[:60]!r}")
        return cls(device=d.get("device") if isinstance(d.get("device"), str) else None, hard_iron_ut=h,
                   soft_iron=None if s is None else tuple(tuple(s[i * 3:(i + 1) * 3]) for i in range(3)),
                   scale=float(scale), sigma_ut=sig, recordings=rec,
                   updated_utc=d.get("updated_utc") if isinstance(d.get("updated_utc"), str) else None)

    def calibration(self):  # noqa: ANN201
        """The profile as a :class:`~pdr.calibration.MagCalibration` (None: nothing known yet)."""
        from pdr.calibration.model import MagCalibration

        if self.hard_iron_ut is None:
            return None
        s = np.eye(3) if self.soft_iron is None else np.asarray(self.soft_iron)
        return MagCalibration(method="device-profile", hard_iron_ut=np.asarray(self.hard_iron_ut), soft_iron=s)

    def updated(self, refiner: HardIronRefiner, device: str | None = None) -> DeviceProfile:
        """The profile after a recording: the refiner's solution if it has one, else unchanged but counted."""
        now = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
        if refiner.accepted == 0:
            return DeviceProfile(device=device or self.device, hard_iron_ut=self.hard_iron_ut,
                                 soft_iron=self.soft_iron, scale=self.scale, sigma_ut=self.sigma_ut,
                                 recordings=self.recordings + 1, updated_utc=self.updated_utc)
        return DeviceProfile(device=device or self.device,
                             hard_iron_ut=tuple(float(v) for v in refiner.hard_iron_ut), soft_iron=self.soft_iron,
                             scale=float(refiner.scale), sigma_ut=tuple(float(v) for v in refiner.sigma_ut),
                             recordings=self.recordings + 1, updated_utc=now)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return {"format": self.FORMAT, "version": 1, "device": self.device,
                "hard_iron_ut": None if self.hard_iron_ut is None else list(self.hard_iron_ut),
                "soft_iron": None if self.soft_iron is None else [list(r) for r in self.soft_iron],
                "scale": self.scale, "sigma_ut": None if self.sigma_ut is None else list(self.sigma_ut),
                "recordings": self.recordings, "updated_utc": self.updated_utc}

    def save(self, path: str | Path) -> Path:
        """Write the profile (atomically: a temporary file renamed over the old one)."""
        p = Path(path)
        tmp = p.with_name(p.name + ".tmp")
        tmp.write_text(json.dumps(self.to_dict(), indent=2) + "\n", encoding="utf-8")
        tmp.replace(p)
        return p
