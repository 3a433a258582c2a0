"""The stride profile's limits and field checks: the models' names, their defaults, physical ranges.

A profile file is untrusted input: :mod:`pdr.motion.stride` reads it through these checks, each a
:class:`~pdr.errors.ConfigError` naming the file and the field. The models' maths and the profile
itself are :mod:`pdr.motion.stride`, which re-exports the public names here.
"""

from __future__ import annotations

import numpy as np

from pdr.errors import ConfigError

__all__ = [
    "DEFAULT_PARAMS", "GYRO_BIAS_MAX_DEG_S", "MAX_STEP_M", "MODELS", "PROFILE_VERSION", "STEP_RATE_RANGE_HZ",
    "STRIDE_RANGE_M", "TYPICAL_REGRESSOR", "check_fit", "check_gyro_bias", "check_gyro_scale", "check_physical", "check_profile_fields",
    "finite_number", "finite_within", "short_text",
]

#: Model name -> parameter names, in design-matrix order.
MODELS: dict[str, tuple[str, ...]] = {
    "constant": ("c_m",),
    "weinberg": ("k",),
    "kim": ("k",),
    "frequency": ("a_m_per_hz", "b_m"),
}

#: Population defaults (used when no profile is given), each giving ~0.7 m at a normal walk.
DEFAULT_PARAMS: dict[str, dict[str, float]] = {
    "constant": {"c_m": 0.7},
    "weinberg": {"k": 0.42},
    "kim": {"k": 0.52},
    "frequency": {"a_m_per_hz": 0.3, "b_m": 0.15},
}


#: Largest plausible single step length, m (clip range and constant model).
MAX_STEP_M = 5.0
#: The profile file version this code reads and writes.
PROFILE_VERSION = 1
#: The largest gyro yaw bias a profile (or the heading filter's configuration) may state, deg/s: a
#: phone's calibrated gyroscope is within a few tenths; 5 deg/s is an uncalibrated one's
GYRO_BIAS_MAX_DEG_S = 5.0
#: a phone gyroscope's scale factor, as a profile may state it (a few % off at most; beyond that it is broken)
GYRO_SCALE_RANGE = (0.9, 1.1)


#: Physical range of a single step length, m: ``min_m``, ``max_m``, the constant model's ``c_m``.
STRIDE_RANGE_M = (0.1, 3.0)
#: Step frequencies a walk or a run has, Hz (the frequency model must give a stride in range over them).
STEP_RATE_RANGE_HZ = (0.5, 4.0)
#: Typical regressor of a walk per model (Weinberg: (8 m/s² peak to peak)^¼; Kim: (2 m/s² mean |a|)^⅓):
#: ``k`` times it must be a stride in :data:`STRIDE_RANGE_M`.
TYPICAL_REGRESSOR = {"weinberg": 8.0 ** 0.25, "kim": 2.0 ** (1.0 / 3.0)}


def short_text(v, n: int = 60) -> str:
    """``repr(v)``, cut to ``n`` characters (a value from a file, in an error line)."""
    r = repr(v)
    return r if len(r) <= n else r[: n - 3] + "..."


def finite_number(v, what: str, where: str) -> float:
    """``v`` as a finite float, else ConfigError naming ``where`` and ``what``."""
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise ConfigError(f"{where}: {what}: expected a finite number, found {short_text(v)}")
    try:
        x = float(v)
    except OverflowError:
        x = float("inf")
    if not np.isfinite(x):
        raise ConfigError(f"{where}: {what}: expected a finite number, found {x}")
    return x


def check_fit(v, where: str, key: str = "fit", depth: int = 0) -> None:
    """The ``fit`` summary holds only strings, booleans, null and finite numbers, a few levels deep."""
    if depth > 4:
        raise ConfigError(f"{where}: {key}: expected a summary a few levels deep, found deeper nesting")
    if isinstance(v, dict):
        for k, x in v.items():
            check_fit(x, where, f"{key}.{k}", depth + 1)
    elif isinstance(v, list):
        for i, x in enumerate(v):
            check_fit(x, where, f"{key}[{i}]", depth + 1)
    elif isinstance(v, (int, float)) and not isinstance(v, bool):
        finite_number(v, key, where)
    elif v is not None and not isinstance(v, (str, bool)):
        raise ConfigError(f"{where}: {key}: expected JSON values, found {type(v).__name__}")


def check_profile_fields(model, params, min_m, max_m, heading_offset_deg, where: str, physical: bool = False) -> None:
    """Check a profile's fields; ConfigError naming ``where`` and the field.

    Always: the model's parameters, finite, ``0 < min_m < max_m <= MAX_STEP_M``,
    a positive ``k`` or ``c_m``, ``|heading_offset_deg| <= 360``. With ``physical``
    (a profile file) also the physical ranges of :func:`check_physical`.
    """
    if not isinstance(model, str) or model not in MODELS:
        raise ConfigError(f"{where}: model: expected one of {', '.join(MODELS)}, found {short_text(model)}")
    if not isinstance(params, dict):
        raise ConfigError(f"{where}: params: expected an object, found {type(params).__name__}")
    names = MODELS[model]
    missing = [p for p in names if p not in params]
    if missing:
        raise ConfigError(
            f"{where}: params: expected {', '.join(names)} for model {model}, missing {', '.join(missing)}"
        )
    unknown = [p for p in params if p not in names]
    if unknown:
        raise ConfigError(
            f"{where}: params: expected only {', '.join(names)} for model {model}, found {short_text(', '.join(map(str, unknown)))}"
        )
    vals = {k: finite_number(params[k], f"params.{k}", where) for k in names}
    lo = finite_number(min_m, "min_m", where)
    hi = finite_number(max_m, "max_m", where)
    s_lo, s_hi = STRIDE_RANGE_M if physical else (0.0, MAX_STEP_M)
    if not (0.0 < lo < hi <= MAX_STEP_M and s_lo <= lo and hi <= s_hi):
        raise ConfigError(
            f"{where}: min_m, max_m: expected 0 < min_m < max_m with both in {s_lo:g}..{s_hi:g} m, found {lo:g}, {hi:g}"
        )
    off = finite_number(heading_offset_deg, "heading_offset_deg", where)
    lim = 180.0 if physical else 360.0
    if abs(off) > lim:
        raise ConfigError(f"{where}: heading_offset_deg: expected -{lim:g}..{lim:g} deg, found {off:g}")
    if model in ("weinberg", "kim") and vals["k"] <= 0.0:
        raise ConfigError(f"{where}: params.k: expected > 0 (a step has a positive length), found {vals['k']:g}")
    if model == "constant" and not (0.0 < vals["c_m"] <= MAX_STEP_M):
        raise ConfigError(f"{where}: params.c_m: expected 0 < c_m <= {MAX_STEP_M} m, found {vals['c_m']:g}")
    if physical:
        check_physical(model, vals, where)


def finite_within(v, what: str, where: str, lo: float, hi: float, unit: str) -> float:  # noqa: ANN001
    """``v`` as a finite float within ``lo..hi``; ConfigError naming ``where``, ``what`` and the range (``unit`` after it)."""
    x = finite_number(v, what, where)
    if not lo <= x <= hi:
        raise ConfigError(f"{where}: {what}: expected {lo:g}..{hi:g}{unit}, found {x:g}")
    return x


def check_gyro_scale(k, where: str) -> float:  # noqa: ANN001
    """``gyro_scale`` as a float within :data:`GYRO_SCALE_RANGE`; ConfigError naming ``where``."""
    return finite_within(k, "gyro_scale", where, *GYRO_SCALE_RANGE, " (the turn's factor)")


def check_gyro_bias(b, where: str) -> float:  # noqa: ANN001
    """``gyro_bias_deg_s`` as a float within ±:data:`GYRO_BIAS_MAX_DEG_S`; ConfigError naming ``where``."""
    return finite_within(b, "gyro_bias_deg_s", where, -GYRO_BIAS_MAX_DEG_S, GYRO_BIAS_MAX_DEG_S, " deg/s")


def check_physical(model: str, vals: dict[str, float], where: str) -> None:
    """The model must give a step of 0.1-3 m (:data:`STRIDE_RANGE_M`) at a typical walk.

    Weinberg / Kim: ``k`` times :data:`TYPICAL_REGRESSOR`; constant: ``c_m``;
    frequency: ``a f + b`` over :data:`STEP_RATE_RANGE_HZ` with ``a, b >= 0``.
    """
    s_lo, s_hi = STRIDE_RANGE_M
    if model in TYPICAL_REGRESSOR:
        k, r = vals["k"], TYPICAL_REGRESSOR[model]
        if not (s_lo <= k * r <= s_hi):
            raise ConfigError(
                f"{where}: params.k: expected a step of {s_lo:g}-{s_hi:g} m at a typical walk "
                f"(k in {s_lo / r:.3g}..{s_hi / r:.3g}), found k = {k:g}"
            )
    elif model == "constant":
        if not (s_lo <= vals["c_m"] <= s_hi):
            raise ConfigError(f"{where}: params.c_m: expected {s_lo:g}..{s_hi:g} m, found {vals['c_m']:g}")
    elif model == "frequency":
        a, b = vals["a_m_per_hz"], vals["b_m"]
        for key, x in (("a_m_per_hz", a), ("b_m", b)):
            if x < 0.0:
                raise ConfigError(f"{where}: params.{key}: expected >= 0, found {x:g}")
        f_lo, f_hi = STEP_RATE_RANGE_HZ
        l_lo, l_hi = a * f_lo + b, a * f_hi + b
        if not (s_lo <= l_lo and l_hi <= s_hi):
            raise ConfigError(
                f"{where}: params: expected a step of {s_lo:g}-{s_hi:g} m at {f_lo:g}-{f_hi:g} Hz, "
                f"found {l_lo:.3g}-{l_hi:.3g} m (a_m_per_hz = {a:g}, b_m = {b:g})"
            )
