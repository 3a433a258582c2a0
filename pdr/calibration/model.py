r"""The magnetometer calibration model: :class:`MagCalibration`, saved as JSON.

One model for every method::

    m_cal = S (m_raw − h)

with ``h`` = :attr:`MagCalibration.hard_iron_ut` (3,) µT and ``S`` =
:attr:`MagCalibration.soft_iron` (3, 3), scaled so that ``|m_cal|`` is the
fitted field strength in µT. The paper's pipeline (a) corrects the
tilt-compensated *horizontal* vector instead, so it keeps its own 2-D block
beside ``h``::

    h_cal = B (h_level(m_raw − h) − c)

with ``c`` = :attr:`horizontal_center_ut` (2,) and ``B`` =
:attr:`horizontal_matrix` (2, 2), where ``h_level`` is eq. 5
(:func:`pdr.frames.horizontal_vector_ut`, columns level-right, level-forward).

:attr:`azimuth_input` says which vector the heading is taken from:

- ``"tilt"``: the calibrated 3-D vector, tilt-compensated (eq. 5), then eq. 12;
- ``"horizontal"``: the 2-D block above (pipeline (a), eq. 12);
- ``"sensor_xy"``: the calibrated sensor x, y values, no tilt (pipeline (b), eq. 13).
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pdr.errors import ConfigError
from pdr.frames import wrap_360_deg
from pdr.strict_json import MAX_JSON_BYTES, loads_json, read_json_file  # noqa: F401 - loads_json, MAX_JSON_BYTES: re-exported

__all__ = ["MagCalibration", "CalibrationQuality", "AZIMUTH_INPUTS", "SCHEMA", "STORED_METHODS", "check_soft_iron",
           "loads_json", "read_json_file"]

#: Valid values of :attr:`MagCalibration.azimuth_input`.
AZIMUTH_INPUTS = ("tilt", "horizontal", "sensor_xy")
#: Schema tag written into the JSON file.
SCHEMA = "pdr.mag_calibration/1"


#: Methods a stored calibration may name (:data:`pdr.calibration.METHODS` less ``auto``).
STORED_METHODS = ("none", "os", "paper-hard-iron", "paper-hv", "paper-sensor", "conic2d", "sphere", "ellipsoid",
                  "gyro-hard-iron")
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
        raise ConfigError(f"{where}: {key}: expected finite numbers, found {_short(m.tolist())}")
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


def _short(a: Any, n: int = 60) -> str:
    r = repr(a)
    return r if len(r) <= n else r[: n - 3] + "..."


def _ro(a: Any, shape: tuple[int, ...], name: str) -> np.ndarray:
    try:
        arr = np.array(a, dtype=np.float64, copy=True)
    except OverflowError:  # an int beyond the float range
        raise ConfigError(f"calibration {name}: expected finite numbers, found {_short(a)}") from None
    except (TypeError, ValueError):
        raise ConfigError(
            f"calibration {name}: expected numbers of shape {shape}, found {_short(a)}"
        ) from None
    if arr.shape != shape:
        raise ConfigError(f"calibration {name}: expected shape {shape}, found {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"calibration {name}: expected finite numbers, found {arr.tolist()}")
    arr.setflags(write=False)
    return arr


def _in_range(v: Any, what: str, lo: float, hi: float) -> float:
    """``v`` as a float in [lo, hi], else ConfigError naming ``what``."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ConfigError(f"calibration {what}: expected a number, found {_short(v)}")
    try:
        x = float(v)
    except OverflowError:
        x = float("inf")
    if not (lo <= x <= hi):
        raise ConfigError(f"calibration {what}: expected a number in [{lo:g}, {hi:g}], found {_short(v)}")
    return x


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
            kw[k] = _in_range(v, f"quality.{k}", lo, hi)
        for k in ("coverage_kind", "field_kind", "reference"):
            if k in kw and not (isinstance(kw[k], str) and len(kw[k]) <= 100):
                raise ConfigError(f"calibration quality.{k}: expected a short string, found {_short(kw[k])}")
        kw.setdefault("coverage_kind", "sphere")
        kw.setdefault("field_kind", "total")
        if not isinstance(kw.get("accepted", True), bool):
            raise ConfigError(f"calibration quality.accepted: expected true or false, found {_short(kw['accepted'])}")
        n = kw.get("n_samples", 0)
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            raise ConfigError(f"calibration quality.n_samples: expected a count, found {_short(n)}")
        for k in ("reasons", "notes", "warnings"):
            v = kw.get(k, ())
            if not isinstance(v, (list, tuple)) or not all(
                isinstance(x, str) and len(x) <= 1000 and x.isprintable() for x in v
            ):
                raise ConfigError(f"calibration quality.{k}: expected a list of one-line strings, found {_short(v)}")
            kw[k] = tuple(v)
        if kw.get("hard_iron_sigma_ut") is not None:
            v = kw["hard_iron_sigma_ut"]
            if not isinstance(v, (list, tuple)) or len(v) != 3:
                raise ConfigError(f"calibration quality.hard_iron_sigma_ut: expected 3 numbers, found {_short(v)}")
            kw["hard_iron_sigma_ut"] = tuple(
                _in_range(x, "quality.hard_iron_sigma_ut", 0.0, MAX_HARD_IRON_UT) for x in v
            )
        try:
            return cls(**kw)
        except TypeError as e:
            raise ConfigError(f"calibration quality: {e}") from None


@dataclass(frozen=True)
class MagCalibration:
    """A magnetometer calibration ``m_cal = S (m_raw − h)`` (+ optional 2-D horizontal block).

    Attributes
    ----------
    method : str
        How it was made: ``none``, ``os``, ``paper-hard-iron``, ``paper-hv``,
        ``paper-sensor``, ``conic2d``, ``sphere``, ``ellipsoid``, ``gyro-hard-iron``.
    hard_iron_ut : (3,) float, µT
        ``h``.
    soft_iron : (3, 3) float
        ``S``, scaled so ``|m_cal|`` is the fitted field in µT.
    horizontal_center_ut : (2,) float or None
        ``c`` of the 2-D block (pipeline (a) and ``conic2d`` with an accelerometer).
    horizontal_matrix : (2, 2) float or None
        ``B`` of the 2-D block.
    azimuth_input : ``"tilt"``, ``"horizontal"`` or ``"sensor_xy"``
        Which vector the heading comes from (module docstring).
    field_ut : float
        Fitted field strength, µT (horizontal for 2-D methods).
    quality : CalibrationQuality or None

    Examples
    --------
    >>> cal = MagCalibration.identity()
    >>> cal.apply(np.array([[1.0, 2.0, 3.0]])).tolist()
    [[1.0, 2.0, 3.0]]
    >>> MagCalibration.from_json(cal.to_json()) == cal
    True
    """

    method: str
    hard_iron_ut: np.ndarray
    soft_iron: np.ndarray
    horizontal_center_ut: np.ndarray | None = None
    horizontal_matrix: np.ndarray | None = None
    azimuth_input: str = "tilt"
    field_ut: float = float("nan")
    quality: CalibrationQuality | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "hard_iron_ut", _ro(self.hard_iron_ut, (3,), "hard_iron_ut"))
        object.__setattr__(self, "soft_iron", _ro(self.soft_iron, (3, 3), "soft_iron"))
        if (self.horizontal_center_ut is None) != (self.horizontal_matrix is None):
            raise ConfigError("calibration: horizontal_center_ut and horizontal_matrix go together")
        if self.horizontal_center_ut is not None:
            object.__setattr__(
                self, "horizontal_center_ut", _ro(self.horizontal_center_ut, (2,), "horizontal_center_ut")
            )
            object.__setattr__(self, "horizontal_matrix", _ro(self.horizontal_matrix, (2, 2), "horizontal_matrix"))
        if self.azimuth_input not in AZIMUTH_INPUTS:
            raise ConfigError(
                f"calibration azimuth_input: expected one of {', '.join(AZIMUTH_INPUTS)}, found {self.azimuth_input!r}"
            )
        if self.azimuth_input == "horizontal" and self.horizontal_matrix is None:
            raise ConfigError("calibration: azimuth_input 'horizontal' needs horizontal_center_ut/horizontal_matrix")
        object.__setattr__(self, "field_ut", float(self.field_ut))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, MagCalibration):
            return NotImplemented

        def same(a: np.ndarray | None, b: np.ndarray | None) -> bool:
            return (a is None and b is None) or (a is not None and b is not None and bool(np.array_equal(a, b)))

        return (
            self.method == other.method
            and same(self.hard_iron_ut, other.hard_iron_ut)
            and same(self.soft_iron, other.soft_iron)
            and same(self.horizontal_center_ut, other.horizontal_center_ut)
            and same(self.horizontal_matrix, other.horizontal_matrix)
            and self.azimuth_input == other.azimuth_input
            and (self.field_ut == other.field_ut or bool(np.isnan(self.field_ut) and np.isnan(other.field_ut)))
        )

    __hash__ = None  # type: ignore[assignment]

    @classmethod
    def identity(cls, method: str = "none") -> MagCalibration:
        """No correction: ``h = 0``, ``S = I``, heading by tilt compensation."""
        return cls(method=method, hard_iron_ut=np.zeros(3), soft_iron=np.eye(3), azimuth_input="tilt")

    @property
    def accepted(self) -> bool:
        """The quality verdict (True when no quality is attached)."""
        return True if self.quality is None else bool(self.quality.accepted)

    def apply(self, mag_ut: np.ndarray) -> np.ndarray:
        """Calibrated field ``S (m_raw − h)``, (N, 3) µT (vectorized).

        The 2-D horizontal block (if any) needs the attitude: see :meth:`horizontal_ut`.
        """
        m = np.asarray(mag_ut, dtype=np.float64)
        return (m - self.hard_iron_ut) @ self.soft_iron.T

    def horizontal_ut(self, mag_ut: np.ndarray, acc_mps2: np.ndarray | None = None) -> np.ndarray:
        """The calibrated horizontal vector the heading is taken from, (N, 2) µT (level right, forward).

        ``sensor_xy`` needs no accelerometer; the others do.
        """
        from pdr.errors import CalibrationError
        from pdr.frames import horizontal_vector_ut

        m = self.apply(mag_ut)
        if self.azimuth_input == "sensor_xy":
            return m[..., :2]
        if acc_mps2 is None:
            raise CalibrationError(
                f"calibration '{self.method}' (azimuth_input={self.azimuth_input}): expected an "
                "accelerometer for tilt compensation, found none"
            )
        h = horizontal_vector_ut(m, acc_mps2)
        if self.azimuth_input == "horizontal":
            h = (h - self.horizontal_center_ut) @ self.horizontal_matrix.T
        return h

    def heading_rad(self, mag_ut: np.ndarray, acc_mps2: np.ndarray | None = None) -> np.ndarray:
        """Magnetic device heading (azimuth of device +y, clockwise from magnetic north), radians in [0, 2π)."""
        from pdr.frames import azimuth_from_horizontal_rad, calibrated_heading_rad

        if self.azimuth_input == "tilt" and acc_mps2 is not None:
            m = np.asarray(mag_ut, dtype=np.float64)
            if m.ndim == 2:
                return calibrated_heading_rad(m, acc_mps2, self.soft_iron, self.hard_iron_ut)
        return azimuth_from_horizontal_rad(self.horizontal_ut(mag_ut, acc_mps2))

    def heading_deg(self, mag_ut: np.ndarray, acc_mps2: np.ndarray | None = None) -> np.ndarray:
        """:meth:`heading_rad` in degrees [0, 360), reference ``magnetic``."""
        return wrap_360_deg(np.degrees(self.heading_rad(mag_ut, acc_mps2)))

    def with_quality(self, quality: CalibrationQuality | None) -> MagCalibration:
        """A copy with another quality attached."""
        return dataclasses.replace(self, quality=quality)

    # ---- JSON -------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict: ``method``, ``hard_iron_ut``, ``soft_iron``, ``quality``..."""
        d: dict[str, Any] = {
            "schema": SCHEMA,
            "method": self.method,
            "hard_iron_ut": self.hard_iron_ut.tolist(),
            "soft_iron": self.soft_iron.tolist(),
            "azimuth_input": self.azimuth_input,
            "field_ut": None if not np.isfinite(self.field_ut) else self.field_ut,
            "heading_reference": "magnetic",
        }
        if self.horizontal_matrix is not None:
            d["horizontal_center_ut"] = self.horizontal_center_ut.tolist()
            d["horizontal_matrix"] = self.horizontal_matrix.tolist()
        d["quality"] = None if self.quality is None else self.quality.to_dict()
        return d

    def to_json(self, indent: int | None = 2) -> str:
        """The calibration as a JSON string (floats kept to full precision)."""
        return json.dumps(self.to_dict(), indent=indent)

    @classmethod
    def from_dict(cls, d: dict[str, Any], where: str = "calibration") -> MagCalibration:
        """Inverse of :meth:`to_dict`; :class:`~pdr.errors.ConfigError` naming ``where`` on bad input."""
        if not isinstance(d, dict):
            raise ConfigError(f"{where}: expected a JSON object, found {type(d).__name__}")
        if d.get("schema") != SCHEMA:
            raise ConfigError(f"{where}: schema: expected {SCHEMA!r}, found {d.get('schema')!r} (write one with pdr calibrate --out)")
        missing = [k for k in ("method", "hard_iron_ut", "soft_iron") if k not in d]
        if missing:
            raise ConfigError(f"{where}: expected keys method, hard_iron_ut, soft_iron; missing {', '.join(missing)}")
        if d["method"] not in STORED_METHODS:
            raise ConfigError(f"{where}: method: expected one of {', '.join(STORED_METHODS)}, found {_short(d['method'])}")
        ref = d.get("heading_reference", "magnetic")
        if ref != "magnetic":
            raise ConfigError(f"{where}: heading_reference: expected 'magnetic', found {_short(ref)}")
        f = d.get("field_ut")
        if f is not None and (
            isinstance(f, bool) or not isinstance(f, (int, float)) or not (0.0 < f <= MAX_FIELD_UT)
        ):
            raise ConfigError(f"{where}: field_ut: expected a number in (0, {MAX_FIELD_UT:g}] µT or null, found {_short(f)}")
        q = d.get("quality")
        if q is not None and not isinstance(q, dict):
            raise ConfigError(f"{where}: quality: expected an object or null, found {type(q).__name__}")
        try:
            cal = cls(
                method=str(d["method"]),
                hard_iron_ut=d["hard_iron_ut"],
                soft_iron=d["soft_iron"],
                horizontal_center_ut=d.get("horizontal_center_ut"),
                horizontal_matrix=d.get("horizontal_matrix"),
                azimuth_input=str(d.get("azimuth_input", "tilt")),
                field_ut=float("nan") if d.get("field_ut") is None else float(d["field_ut"]),
                quality=None if q is None else CalibrationQuality.from_dict(q),
            )
        except ConfigError as e:
            raise ConfigError(f"{where}: {e}") from None
        except (TypeError, ValueError) as e:
            raise ConfigError(f"{where}: {e}") from None
        cal._check_plausible(where)
        return cal

    def _check_plausible(self, where: str) -> None:
        """Refuse a calibration no fit would produce (file input): ConfigError naming ``where`` and the key."""
        h = float(np.linalg.norm(self.hard_iron_ut))
        if h > MAX_HARD_IRON_UT:
            raise ConfigError(
                f"{where}: hard_iron_ut: expected |h| <= {MAX_HARD_IRON_UT:g} µT, found {h:.4g} µT"
            )
        for key, m in (("soft_iron", self.soft_iron), ("horizontal_matrix", self.horizontal_matrix)):
            if m is None:
                continue
            sv = np.linalg.svd(m, compute_uv=False)
            if not sv[-1] > 1e-6 * max(sv[0], 1e-300):
                raise ConfigError(
                    f"{where}: {key}: expected an invertible matrix, found singular values {np.round(sv, 6).tolist()}"
                )
            check_soft_iron(m, where, key)

    @classmethod
    def from_json(cls, text: str, where: str = "calibration") -> MagCalibration:
        """Parse :meth:`to_json` output."""
        return cls.from_dict(loads_json(text, where), where=where)

    def save(self, path: str | Path) -> Path:
        """Write the JSON file; returns the path."""
        p = Path(path)
        p.write_text(self.to_json() + "\n", encoding="utf-8")
        return p

    @classmethod
    def load(cls, path: str | Path) -> MagCalibration:
        """Read a file written by :meth:`save` (``--calibration CAL.json``)."""
        d, where = read_json_file(path, "")
        return cls.from_dict(d, where=where)
