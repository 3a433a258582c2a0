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

The maths is written once, in the compiled heading step (:func:`pdr.heading_step.refine_update`);
the heading provider and its batch replay run it inside their step, :class:`HardIronRefiner` on its
own. Direction bins: 27 sign patterns of the rotation axis (``|u_i| > 0.38``, about 22° from an
axis plane, counts as + or −).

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

__all__ = ["RefineConfig", "HardIronRefiner", "DeviceProfile"]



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


class HardIronRefiner:
    """Incremental gyro hard-iron fit over direction bins with aging (module docstring).

    The maths is the heading step's (:func:`pdr.heading_step.refine_update`, compiled); this object
    is its face: the options, and the state block it reads from (its own, or the provider's).

    Parameters
    ----------
    config : RefineConfig, optional
    prior_hard_iron_ut : (3,) float, optional
        Where to start (a device profile's or a calibration's ``h``): it is in force, and gates
        the windows, until the first solution passes.
    state : (N,) float64 ndarray, optional
        An existing state block to view (the :class:`pdr.HeadingProvider`'s), already reset;
        None: a block of its own, reset here.

    Attributes
    ----------
    hard_iron_ut : (3,) ndarray or None
        The hard iron in force (None: none yet).
    scale : float
        The gyroscope scale ``k`` of the solution in force.
    sigma_ut : (3,) ndarray or None
        1-σ of ``hard_iron_ut`` at its solve.
    solves, accepted, n_rows : int
        Solves run, solutions taken, windows counted.
    """

    def __init__(self, config: RefineConfig | None = None, prior_hard_iron_ut=None, *,  # noqa: ANN001
                 state: np.ndarray | None = None) -> None:
        from pdr import heading_step as step

        self.cfg = c = config or RefineConfig()
        self.prior = None if prior_hard_iron_ut is None else np.asarray(prior_hard_iron_ut, dtype=np.float64).copy()
        self._step = step
        self.params = step.set_refine(np.zeros(step.N_RP), c.window_s, c.max_gap_s, c.age_s, c.bin_cap,
                                      c.solve_every_s, c.min_bins, c.min_turn_deg, c.max_scale_error,
                                      c.max_sigma_ut, c.gate, self.prior)
        self.state = np.zeros(step.N_RF) if state is None else state
        if state is None:
            self.reset()

    def reset(self) -> None:
        """Back to the prior."""
        self._step.refine_reset(self.params, 0, self.state, 0)

    def update(self, t_s: float, m_ut, w_radps) -> bool:  # noqa: ANN001
        """One raw magnetometer sample (µT) with the latest gyroscope rate (rad/s); True when ``h`` changed."""
        mx, my, mz = m_ut
        wx, wy, wz = w_radps
        return bool(self._step.refine_update(self.params, 0, self.state, 0, float(t_s), float(mx), float(my), float(mz),
                                             float(wx), float(wy), float(wz)))

    def _vec(self, at: int, on: int) -> np.ndarray | None:
        return self.state[at:at + 3].copy() if self.state[on] != 0.0 else None

    @property
    def hard_iron_ut(self) -> np.ndarray | None:
        """The hard iron in force, µT (None: none yet)."""
        return self._vec(self._step.RF_H, self._step.RF_H_ON)

    @property
    def sigma_ut(self) -> np.ndarray | None:
        """1-σ of the hard iron at its solve, µT (None: no solution yet)."""
        return self._vec(self._step.RF_SIG, self._step.RF_SIG_ON)

    @property
    def scale(self) -> float:
        """The gyroscope scale ``k`` of the solution in force."""
        return float(self.state[self._step.RF_SCALE])

    @property
    def accepted(self) -> int:
        """Solutions taken."""
        return int(self.state[self._step.RF_ACCEPTED])

    @property
    def solves(self) -> int:
        """Solves run."""
        return int(self.state[self._step.RF_SOLVES])

    @property
    def n_rows(self) -> int:
        """Windows counted (kept by the residual gate)."""
        return int(self.state[self._step.RF_N_ROWS])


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
        """Write the profile atomically: a new temporary file of an unpredictable name, renamed over the old one.

        Raises
        ------
        OutputRefused
            ``path`` is a symbolic link (never written through) or a folder (:func:`pdr.safe_files.write_text`).
        """
        from pdr.safe_files import write_text

        return write_text(path, json.dumps(self.to_dict(), indent=2) + "\n")
