"""Stride (step) length models and the per-user stride profile.

Every model maps the features of a step (:class:`pdr.motion.steps.StepEvents`) to a
length in metres, and each is linear in its parameters, so a profile is fitted
by linear least squares:

- ``constant``:  ``L = c``
- ``weinberg``:  ``L = K · (a_max − a_min)^(1/4)`` (``p2p_mps2``)
- ``kim``:       ``L = K · (mean |a|)^(1/3)`` (``mean_abs_mps2``)
- ``frequency``: ``L = a · f + b`` with the step frequency ``f = 1/period`` (Hz)

Lengths are clipped to ``[min_m, max_m]`` (default 0.25–1.4 m), then the first step of a
recording (of a live session) counts :data:`GAIT_START_SCALE` (0) of its length: gait
initiation (:func:`gait_start_factor`, which can also start a bout after each pause). On the
110 MS site1 walks, without it the steps up to the first waypoint add up to 16 % more than the
distance walked (median over the walks, 1 % less on the later segments): the detector's first
step is the push-off from standing.

A :class:`StrideProfile` holds one model and its parameters for one walker,
saved as JSON (``pdr profile TRACE... --out PROFILE.json``). It is fitted from
walks with positional truth: the steps between consecutive truth points must
add up to the straight distance between them (:func:`fit_profile`).

References
----------
Weinberg, H. (2002). Using the ADXL202 in pedometer and personal navigation
applications. Analog Devices AN-602.
Kim, J. W., Jang, H. J., Hwang, D.-H., Park, C. (2004). A step, stride and
heading determination for the pedestrian navigation system. J. GPS 3(1-2).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pdr.errors import ConfigError
from pdr.motion.stride_limits import (  # the profile's limits and checks; the public names re-exported here
    DEFAULT_PARAMS,
    GYRO_BIAS_MAX_DEG_S,
    MAX_STEP_M,
    MODELS,
    PROFILE_VERSION,
    STEP_RATE_RANGE_HZ,
    STRIDE_RANGE_M,
    TYPICAL_REGRESSOR,
    check_fit,
    check_gyro_bias,
    check_gyro_scale,
    check_physical,
    check_profile_fields,
    short_text,
)

__all__ = [
    "MODELS", "DEFAULT_PARAMS", "GAIT_PAUSE_S", "GYRO_BIAS_MAX_DEG_S", "GAIT_START_SCALE", "GAIT_START_STEPS", "StrideProfile",
    "stride_lengths", "design_matrix", "fit_profile", "gait_start_factor",
    "MAX_STEP_M", "PROFILE_VERSION", "STEP_RATE_RANGE_HZ", "STRIDE_RANGE_M", "TYPICAL_REGRESSOR",
]


def design_matrix(
    model: str, period_s: np.ndarray, p2p_mps2: np.ndarray, mean_abs_mps2: np.ndarray
) -> np.ndarray:
    """Per-step regressors of a model, shape (M, P): ``L = X @ params``.

    Raises
    ------
    ConfigError
        Unknown model.
    """
    n = np.asarray(period_s).shape[0]
    if model == "constant":
        return np.ones((n, 1))
    if model == "weinberg":
        return np.maximum(np.asarray(p2p_mps2), 0.0)[:, None] ** 0.25
    if model == "kim":
        return np.maximum(np.asarray(mean_abs_mps2), 0.0)[:, None] ** (1.0 / 3.0)
    if model == "frequency":
        return np.column_stack([1.0 / np.asarray(period_s), np.ones(n)])
    raise ConfigError(f"stride model: expected one of {', '.join(MODELS)}, found {model!r}")


#: Gait initiation: the first GAIT_START_STEPS steps of a bout count GAIT_START_SCALE of their length.
#: ``bench/probe_gait_start.py`` scores 0–4 steps × 0, 0.25, 0.5, 0.7 on MS site1, each with the profile
#: fitted on the other floors. The surface is flat (12 of 17 candidates at 3.98–4.04 m mean of the floors'
#: P75, against 4.16 without); leave-one-floor-out the folds choose 2 × 0, 4 × 0.5, 2 × 0, 3 × 0.7, 2 × 0
#: and score 4.05 m held out. The default is the one-step rule (4.03 m; no floor worse by more than
#: 0.01 m), which changes the fewest steps: the first detected step is the push-off from standing.
#: A pause starts no new bout by default (inf): only the recording's (a live session's) first step. A new
#: bout after every pause of 1.5 s (the MS walks have 259, at the surveyor's waypoints) scores the same
#: (4.029 against 4.034), but costs the simulated walks, whose restarts are full steps.
GAIT_START_STEPS = 1
GAIT_START_SCALE = 0.0
GAIT_PAUSE_S = math.inf


def gait_start_factor(t_s: np.ndarray, before_t_s=()) -> np.ndarray:  # noqa: ANN001
    """Per step, :data:`GAIT_START_SCALE` for the first :data:`GAIT_START_STEPS` steps of each bout, else 1.

    ``t_s`` (M,) step times, s, non-decreasing; ``before_t_s``: the times of the steps just before
    them (a live track's committed steps; at least the last ``GAIT_START_STEPS``), so that a bout
    that began before ``t_s`` is counted on. Nothing before: the first step starts a bout.

    >>> gait_start_factor(np.r_[1.0, 1.5, 2.0, 2.5, 6.0, 6.5, 7.0]).tolist()
    [0.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
    >>> gait_start_factor(np.r_[1.5, 2.0, 9.0], before_t_s=[1.0]).tolist()
    [1.0, 1.0, 1.0]
    """
    t = np.asarray(t_s, dtype=np.float64)
    hist = np.asarray(before_t_s, dtype=np.float64)[-GAIT_START_STEPS:]
    allt = np.r_[hist, t]
    if not allt.size:
        return np.ones(0)
    starts = np.r_[True, np.diff(allt) > GAIT_PAUSE_S]
    idx = np.arange(allt.size)
    in_bout = idx - np.maximum.accumulate(np.where(starts, idx, 0))  # steps since the bout began
    return np.where(in_bout < GAIT_START_STEPS, GAIT_START_SCALE, 1.0)[hist.size:]



@dataclass(frozen=True)
class StrideProfile:
    """One walker's stride model.

    Attributes
    ----------
    model : str
        One of :data:`MODELS`.
    params : dict
        The model's parameters by name (see :data:`MODELS`).
    min_m, max_m : float
        Clip range of a single step length, m.
    heading_offset_deg : float
        Angle from the device's walking axis to the actual walking direction,
        clockwise, degrees (how the walker holds the phone); 0 by default.
    gyro_bias_deg_s : float
        The yaw bias of the walker's phone's gyroscope (of the heading rate: the heading turns by
        the gyroscope's turn less this), deg/s; 0 by default. Learnt from walks with truth
        (:func:`pdr.pipeline.profile.fit_profile_traces`); the heading filter starts its bias
        state there (:attr:`pdr.heading.fusion.FusionConfig.gyro_bias_deg_s`), and the compass
        still moves it.
    gyro_scale : float
        The factor on the walker's phone's gyroscope turn (its scale error: 1.01 where it reads 1 %
        short); 1 by default. Learnt from walks with truth as the bias is
        (:attr:`pdr.heading.fusion.FusionConfig.gyro_scale`).
    fit : dict
        What the fit saw (walks, segments, residual RMS in metres).
    """

    model: str = "weinberg"
    params: dict = field(default_factory=lambda: dict(DEFAULT_PARAMS["weinberg"]))
    min_m: float = 0.25
    max_m: float = 1.4
    heading_offset_deg: float = 0.0
    fit: dict = field(default_factory=dict)
    gyro_bias_deg_s: float = 0.0
    gyro_scale: float = 1.0

    def __post_init__(self) -> None:
        check_profile_fields(self.model, self.params, self.min_m, self.max_m, self.heading_offset_deg, "stride profile")
        object.__setattr__(self, "gyro_bias_deg_s", check_gyro_bias(self.gyro_bias_deg_s, "stride profile"))
        object.__setattr__(self, "gyro_scale", check_gyro_scale(self.gyro_scale, "stride profile"))

    @classmethod
    def default(cls, model: str = "weinberg") -> StrideProfile:
        """A population-default profile of a model."""
        if model not in MODELS:
            raise ConfigError(f"stride model: expected one of {', '.join(MODELS)}, found {model!r}")
        return cls(model=model, params=dict(DEFAULT_PARAMS[model]))

    def vector(self) -> np.ndarray:
        """Parameters in design-matrix order."""
        return np.array([float(self.params[p]) for p in MODELS[self.model]])

    def lengths(self, steps) -> np.ndarray:
        """Step lengths for :class:`~pdr.motion.steps.StepEvents`, m, shape (M,)."""
        return stride_lengths(steps, self)

    def to_json(self) -> str:
        """JSON text (``from_json`` reads it back)."""
        return json.dumps(
            {
                "kind": "pdr.stride_profile",
                "version": 1,
                "model": self.model,
                "params": {k: float(v) for k, v in self.params.items()},
                "min_m": self.min_m,
                "max_m": self.max_m,
                "heading_offset_deg": self.heading_offset_deg,
                "gyro_bias_deg_s": self.gyro_bias_deg_s,
                "gyro_scale": self.gyro_scale,
                "fit": self.fit,
            },
            indent=2,
        )

    @classmethod
    def from_json(cls, text: str, where: str = "profile") -> StrideProfile:
        """Parse :meth:`to_json` output.

        Raises
        ------
        ConfigError
            Not JSON, or not a stride profile.
        """
        from pdr.strict_json import loads_json

        return cls.from_dict(loads_json(text, where), where)

    @classmethod
    def from_dict(cls, d, where: str = "profile") -> StrideProfile:
        """A profile from parsed JSON (:meth:`from_json`); ConfigError naming ``where`` and the field."""
        if not isinstance(d, dict) or d.get("kind") != "pdr.stride_profile":
            found = d.get("kind") if isinstance(d, dict) else type(d).__name__
            raise ConfigError(
                f"{where}: expected a stride profile (kind 'pdr.stride_profile'), found {short_text(found)}"
            )
        if d.get("version") != PROFILE_VERSION:
            raise ConfigError(f"{where}: version: expected {PROFILE_VERSION}, found {short_text(d.get('version'))}")
        if "model" not in d or "params" not in d:
            raise ConfigError(f"{where}: expected keys model and params, found {', '.join(d)[:80] or 'none'}")
        model, params = d["model"], d["params"]
        min_m, max_m = d.get("min_m", 0.25), d.get("max_m", 1.4)
        off = d.get("heading_offset_deg", 0.0)
        check_profile_fields(model, params, min_m, max_m, off, where, physical=True)
        bias = check_gyro_bias(d.get("gyro_bias_deg_s", 0.0), where)
        scale = check_gyro_scale(d.get("gyro_scale", 1.0), where)
        fit = d.get("fit", {})
        if not isinstance(fit, dict):
            raise ConfigError(f"{where}: fit: expected an object, found {type(fit).__name__}")
        check_fit(fit, where)
        return cls(
            model=str(model),
            params={k: float(v) for k, v in params.items()},
            min_m=float(min_m),
            max_m=float(max_m),
            heading_offset_deg=float(off),
            fit=dict(fit),
            gyro_bias_deg_s=bias,
            gyro_scale=scale,
        )

    def save(self, path: str | Path) -> None:
        """Write the JSON to ``path``."""
        Path(path).write_text(self.to_json() + "\n", encoding="utf-8")

    @classmethod
    def load(cls, path: str | Path) -> StrideProfile:
        """Read a profile written by :meth:`save`."""
        from pdr.strict_json import read_json_file

        d, where = read_json_file(path, "")
        return cls.from_dict(d, where)


def stride_lengths(steps, profile: StrideProfile | None = None, before_t_s=()) -> np.ndarray:  # noqa: ANN001
    """Length of each step, m.

    Parameters
    ----------
    steps : StepEvents
    profile : StrideProfile, optional
        Default: :meth:`StrideProfile.default` (Weinberg).
    before_t_s : sequence of float
        Times of the steps before ``steps`` (:func:`gait_start_factor`), s.

    Returns
    -------
    (M,) float, m, clipped to ``[profile.min_m, profile.max_m]``, the first steps of a bout scaled
    (:func:`gait_start_factor`).

    Examples
    --------
    >>> from pdr.motion.steps import StepEvents
    >>> ev = StepEvents(np.r_[0.5, 1.0], np.r_[0.5, 0.5], np.r_[4.0, 4.0], np.r_[1.0, 1.0],
    ...                 np.r_[1.0, 1.0], np.r_[0, 0], 100.0)
    >>> stride_lengths(ev, StrideProfile.default("frequency")).round(2).tolist()  # the first: the push-off
    [0.0, 0.75]
    """
    prof = profile or StrideProfile.default()
    x = design_matrix(prof.model, steps.period_s, steps.p2p_mps2, steps.mean_abs_mps2)
    return np.clip(x @ prof.vector(), prof.min_m, prof.max_m) * gait_start_factor(steps.t_s, before_t_s)


def fit_profile(
    walks, model: str = "weinberg", min_m: float = 0.25, max_m: float = 1.4, min_steps: int = 4
) -> StrideProfile:
    """Fit a stride profile from walks with positional truth.

    For each pair of consecutive truth points ``(t_k, p_k) → (t_k+1, p_k+1)``
    the steps with ``t_k < t ≤ t_k+1`` must add up to ``|p_k+1 − p_k|``:
    ``Σ_i X_i θ ≈ d_k``, solved by least squares over every segment of every
    walk. Consecutive segments are merged until each holds ``min_steps``
    steps (dense truth: the distance is then the truth polyline's length, and
    no distance is lost to segments between two steps).

    Parameters
    ----------
    walks : iterable of (StepEvents, truth_t_s (K,), truth_xy_m (K, 2))
    model : str
    min_m, max_m : float
    min_steps : int

    Returns
    -------
    StrideProfile
        With ``fit`` = walks, segments, rms_m (residual per segment).

    Raises
    ------
    ConfigError
        No segment with steps, or a degenerate fit (parameters outside reason).
    """
    rows, rhs, counts, per_step_x, nwalks = [], [], [], [], 0
    for steps, tt, xy in walks:
        tt = np.asarray(tt, dtype=np.float64)
        xy = np.asarray(xy, dtype=np.float64)
        if tt.size < 2 or len(steps) == 0:
            continue
        # each step's regressors as its length takes them (a bout's first steps scaled)
        x = design_matrix(model, steps.period_s, steps.p2p_mps2, steps.mean_abs_mps2) * gait_start_factor(
            steps.t_s)[:, None]
        seg = np.searchsorted(tt, steps.t_s, side="left") - 1  # step in (t_k, t_k+1] -> k
        ok = (seg >= 0) & (seg < tt.size - 1)
        if not ok.any():
            continue
        nseg = tt.size - 1
        sums = np.zeros((nseg, x.shape[1]))
        np.add.at(sums, seg[ok], x[ok])
        cnt = np.bincount(seg[ok], minlength=nseg)
        d = np.hypot(*np.diff(xy, axis=0).T)
        # merge consecutive truth segments until each holds min_steps steps (dense truth: path length)
        grp = np.zeros(nseg, dtype=np.int64)
        g, acc = 0, 0
        for i in range(nseg):
            grp[i] = g
            acc += cnt[i]
            if acc >= min_steps:
                g, acc = g + 1, 0
        ng = int(grp[-1]) + 1
        gs = np.zeros((ng, x.shape[1]))
        np.add.at(gs, grp, sums)
        gc = np.bincount(grp, cnt, ng)
        gd = np.bincount(grp, d, ng)
        use = gc > 0
        rows.append(gs[use])
        rhs.append(gd[use])
        counts.append(gc[use].astype(np.int64))
        per_step_x.append(x[ok])
        nwalks += 1
    if not rows:
        raise ConfigError("stride profile: expected walks with steps between truth points, found none")
    a = np.vstack(rows)
    b = np.concatenate(rhs)
    theta, *_ = np.linalg.lstsq(a, b, rcond=None)
    constrained = False
    if np.all(np.isfinite(theta)) and np.any(theta < 0.0):
        # a negative slope or intercept (cadences too alike to tell them apart): the best fit with θ >= 0
        from scipy.optimize import nnls

        theta, _ = nnls(a, b)
        constrained = True
    params = dict(zip(MODELS[model], (float(v) for v in theta), strict=True))
    lengths = np.vstack(per_step_x) @ theta
    if not np.all(np.isfinite(theta)) or not (0.1 < float(np.median(lengths)) < 2.0):
        raise ConfigError(f"stride profile ({model}): the fit is degenerate (parameters {params})")
    try:
        check_physical(model, params, f"stride profile ({model}) fit")
    except ConfigError as e:
        raise ConfigError(f"{e} (the fit is degenerate)") from None
    return StrideProfile(
        model=model,
        params=params,
        min_m=min_m,
        max_m=max_m,
        fit={
            "walks": nwalks,
            "segments": int(b.size),
            "steps": int(np.concatenate(counts).sum()),
            "distance_m": float(b.sum()),
            "rms_m": float(np.sqrt(np.mean((a @ theta - b) ** 2))),
            "median_step_m": float(np.median(lengths)),
            **({"constrained": "parameters >= 0 (non-negative least squares)"} if constrained else {}),
        },
    )
