"""How good a fit is and whether it was accepted, as saved with it: :class:`CalibrationQuality`.

The judging itself is :mod:`pdr.calibration.quality`; :mod:`pdr.calibration.model` re-exports the class.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from pdr.calibration.limits import MAX_FIELD_UT, MAX_HARD_IRON_UT, number_in_range, short_repr
from pdr.errors import ConfigError

__all__ = ["CalibrationQuality"]


#: Physical range of each numeric quality field (None in the file: not known).
_QUALITY_RANGES: dict[str, tuple[float, float]] = {
    "residual_pct": (0.0, 1e4),
    "coverage": (0.0, 1.0),
    "sphere_coverage": (0.0, 1.0),
    "circle_coverage": (0.0, 1.0),
    "field_ut": (0.0, MAX_FIELD_UT),
    "dip_deg": (-90.0, 90.0),
    "dip_spread_deg": (0.0, 180.0),
    "expected_field_ut": (0.0, MAX_FIELD_UT),
    "expected_dip_deg": (-90.0, 90.0),
    "turn_coverage": (0.0, 1.0),
    "gyro_scale": (0.0, 100.0),
    "gyro_turned_deg": (0.0, 1e7),
    "gyro_residual_pct": (0.0, 1e4),
    "turning_residual_pct": (0.0, 1e4),
    "turning_error_deg": (0.0, 360.0),
}
#: Fields written as null when not finite, read back as NaN.
_QUALITY_REQUIRED = ("residual_pct", "coverage", "sphere_coverage", "circle_coverage", "field_ut")


@dataclass(frozen=True)
class CalibrationQuality:
    """How good a fit is, and whether it was accepted.

    Attributes
    ----------
    residual_pct : float
        RMS of ``|m_cal| − field_ut`` (3-D fits) or of the horizontal radius
        (2-D fits), in % of ``field_ut``.
    coverage : float
        Fraction (0–1) of directions seen: of the sphere for 3-D fits
        (``coverage_kind="sphere"``), of the heading circle for 2-D fits.
    coverage_kind : ``"sphere"`` or ``"circle"``.
    sphere_coverage, circle_coverage : float
        Both coverages, whatever the fit.
    field_ut : float
        Fitted field strength, µT (total for 3-D fits, horizontal for 2-D).
    field_kind : ``"total"`` or ``"horizontal"``.
    dip_deg : float or None
        Median dip of the calibrated field (None when not observable: 2-D fits
        or no accelerometer).
    dip_spread_deg : float or None
        Robust spread (1.4826 × MAD) of the per-sample dip.
    expected_field_ut, expected_dip_deg : float or None
        What the field should be (World Magnetic Model at the place and date,
        ``reference="wmm"``) or None when judged on its own consistency.
    reference : ``"wmm"``, ``"user"`` or ``"self"``.
    accepted : bool
    reasons : tuple of str
        Why it was rejected, each with by how much and the option that relaxes it.
    n_samples : int
    turn_coverage : float or None
        Fraction of the heading circle the device turned through by the
        gyroscope alone (independent of the fit), where known.
    notes : tuple of str
        Anything else worth knowing (fallbacks taken, constrained components).
    gyro_scale : float or None
        ``gyro-hard-iron``: the fitted gyroscope scale ``k`` (≈ 1 when gyroscope and magnetometer agree).
    gyro_turned_deg : float or None
        ``gyro-hard-iron``: total turning the gyroscope saw, degrees.
    gyro_residual_pct : float or None
        ``gyro-hard-iron``: RMS of the field change the gyroscope does not explain, % of the RMS change.
    hard_iron_sigma_ut : tuple of 3 float or None
        ``gyro-hard-iron``: 1-σ uncertainty of ``h`` per axis from the fit's covariance, µT.
    warnings : tuple of str
        What disagrees without refusing the fit: the World Magnetic Model's strength or dip (indoors
        the local field often differs), with the numbers.
    turning_residual_pct : float or None
        3-D fits with a gyroscope: the part of the calibrated field's change its turning does not
        explain, % (:func:`pdr.calibration.gyro.turning_residual_pct`).
    turning_error_deg : float or None
        2-D fits with a gyroscope: RMS of the calibrated heading's changes less the gyroscope's, deg
        (:func:`pdr.calibration.quality.turning_error_deg`).
    """

    residual_pct: float
    coverage: float
    coverage_kind: str
    sphere_coverage: float
    circle_coverage: float
    field_ut: float
    field_kind: str
    dip_deg: float | None = None
    dip_spread_deg: float | None = None
    expected_field_ut: float | None = None
    expected_dip_deg: float | None = None
    reference: str = "self"
    accepted: bool = True
    reasons: tuple[str, ...] = ()
    n_samples: int = 0
    turn_coverage: float | None = None
    notes: tuple[str, ...] = ()
    gyro_scale: float | None = None
    gyro_turned_deg: float | None = None
    gyro_residual_pct: float | None = None
    hard_iron_sigma_ut: tuple[float, float, float] | None = None
    warnings: tuple[str, ...] = ()
    turning_residual_pct: float | None = None
    turning_error_deg: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        d = dataclasses.asdict(self)
        d["reasons"] = list(self.reasons)
        d["notes"] = list(self.notes)
        d["warnings"] = list(self.warnings)
        if self.hard_iron_sigma_ut is not None:
            d["hard_iron_sigma_ut"] = [float(v) for v in self.hard_iron_sigma_ut]
        for k, v in d.items():
            if isinstance(v, float) and not np.isfinite(v):
                d[k] = None
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> CalibrationQuality:
        """Inverse of :meth:`to_dict` (unknown keys are ignored)."""
        names = {f.name for f in dataclasses.fields(cls)}
        kw = {k: v for k, v in d.items() if k in names}
        for k, (lo, hi) in _QUALITY_RANGES.items():
            v = kw.get(k)
            if v is None:
                if k in _QUALITY_REQUIRED:
                    kw[k] = float("nan")
                continue
            kw[k] = number_in_range(v, f"quality.{k}", lo, hi)
        for k in ("coverage_kind", "field_kind", "reference"):
            if k in kw and not (isinstance(kw[k], str) and len(kw[k]) <= 100):
                raise ConfigError(f"calibration quality.{k}: expected a short string, found {short_repr(kw[k])}")
        kw.setdefault("coverage_kind", "sphere")
        kw.setdefault("field_kind", "total")
        if not isinstance(kw.get("accepted", True), bool):
            raise ConfigError(f"calibration quality.accepted: expected true or false, found {short_repr(kw['accepted'])}")
        n = kw.get("n_samples", 0)
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            raise ConfigError(f"calibration quality.n_samples: expected a count, found {short_repr(n)}")
        for k in ("reasons", "notes", "warnings"):
            v = kw.get(k, ())
            if not isinstance(v, (list, tuple)) or not all(
                isinstance(x, str) and len(x) <= 1000 and x.isprintable() for x in v
            ):
                raise ConfigError(f"calibration quality.{k}: expected a list of one-line strings, found {short_repr(v)}")
            kw[k] = tuple(v)
        if kw.get("hard_iron_sigma_ut") is not None:
            v = kw["hard_iron_sigma_ut"]
            if not isinstance(v, (list, tuple)) or len(v) != 3:
                raise ConfigError(f"calibration quality.hard_iron_sigma_ut: expected 3 numbers, found {short_repr(v)}")
            kw["hard_iron_sigma_ut"] = tuple(
                number_in_range(x, "quality.hard_iron_sigma_ut", 0.0, MAX_HARD_IRON_UT) for x in v
            )
        try:
            return cls(**kw)
        except TypeError as e:
            raise ConfigError(f"calibration quality: {e}") from None
