"""What a stored calibration may hold: the plausible hard iron, field and soft iron, and the checks of a value read.

Used by :mod:`pdr.calibration.model` (which re-exports :func:`check_soft_iron`) and
:mod:`pdr.calibration.quality_record`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pdr.errors import ConfigError

__all__ = ["CAL_SCALE_RANGE_UT", "MAX_FIELD_UT", "MAX_HARD_IRON_UT", "MAX_SOFT_IRON_CONDITION", "check_soft_iron"]


#: Largest plausible hard-iron offset, µT (phone magnetometers saturate at ~2000-5000 µT).
MAX_HARD_IRON_UT = 2000.0
#: Plausible fitted field strength, µT (the Earth's is 22-67 µT; indoor steel can distort it).
MAX_FIELD_UT = 1000.0
#: Largest condition number (largest / smallest singular value) of a stored soft iron.
MAX_SOFT_IRON_CONDITION = 100.0
#: |m_cal| of a 50 µT field must fall in this range, µT, whatever its direction.
CAL_SCALE_RANGE_UT = (1.0, 1000.0)


def check_soft_iron(m: np.ndarray, where: str, key: str = "soft_iron") -> None:
    """Refuse a soft iron no magnetometer has: ConfigError naming ``where`` and ``key``.

    ``S`` must be positive definite (the eigenvalues of ``(S + Sᵀ)/2`` > 0, so no
    mirror and no half-turn), its condition number at most
    :data:`MAX_SOFT_IRON_CONDITION`, and ``|S m|`` of a 50 µT field ``m`` within
    :data:`CAL_SCALE_RANGE_UT` in every direction.
    """
    m = np.asarray(m, dtype=np.float64)
    if not np.all(np.isfinite(m)):
        raise ConfigError(f"{where}: {key}: expected finite numbers, found {short_repr(m.tolist())}")
    with np.errstate(all="ignore"):
        sv = np.linalg.svd(m, compute_uv=False)
        eig = np.linalg.eigvalsh((m + m.T) / 2.0)
    lo, hi = CAL_SCALE_RANGE_UT
    if not (sv[-1] * 50.0 >= lo and sv[0] * 50.0 <= hi):
        raise ConfigError(
            f"{where}: {key}: expected |m_cal| of a 50 µT field within {lo:g}-{hi:g} µT, "
            f"found {sv[-1] * 50.0:.4g}-{sv[0] * 50.0:.4g} µT (singular values {np.round(sv, 6).tolist()})"
        )
    if not eig[0] > 0.0:
        raise ConfigError(
            f"{where}: {key}: expected a positive definite matrix (no mirror or half-turn), "
            f"found eigenvalues of its symmetric part {np.round(eig, 6).tolist()}"
        )
    cond = sv[0] / sv[-1]
    if not cond <= MAX_SOFT_IRON_CONDITION:
        raise ConfigError(
            f"{where}: {key}: expected a condition number <= {MAX_SOFT_IRON_CONDITION:g}, found {cond:.4g}"
        )


def short_repr(a: Any, n: int = 60) -> str:
    """``repr(a)``, cut to ``n`` characters (for error messages)."""
    r = repr(a)
    return r if len(r) <= n else r[: n - 3] + "..."


def readonly_values(a: Any, shape: tuple[int, ...], name: str) -> np.ndarray:
    """``a`` as a read-only float array of ``shape`` with finite values, else ConfigError naming ``name``."""
    try:
        arr = np.array(a, dtype=np.float64, copy=True)
    except OverflowError:  # an int beyond the float range
        raise ConfigError(f"calibration {name}: expected finite numbers, found {short_repr(a)}") from None
    except (TypeError, ValueError):
        raise ConfigError(
            f"calibration {name}: expected numbers of shape {shape}, found {short_repr(a)}"
        ) from None
    if arr.shape != shape:
        raise ConfigError(f"calibration {name}: expected shape {shape}, found {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"calibration {name}: expected finite numbers, found {arr.tolist()}")
    arr.setflags(write=False)
    return arr


def number_in_range(v: Any, what: str, lo: float, hi: float) -> float:
    """``v`` as a float in [lo, hi], else ConfigError naming ``what``."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ConfigError(f"calibration {what}: expected a number, found {short_repr(v)}")
    try:
        x = float(v)
    except OverflowError:
        x = float("inf")
    if not (lo <= x <= hi):
        raise ConfigError(f"calibration {what}: expected a number in [{lo:g}, {hi:g}], found {short_repr(v)}")
    return x
