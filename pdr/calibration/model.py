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

from pdr.calibration.limits import (
    MAX_FIELD_UT,
    MAX_HARD_IRON_UT,
    check_soft_iron,
    readonly_values,
    short_repr,
)
from pdr.calibration.quality_record import CalibrationQuality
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
        object.__setattr__(self, "hard_iron_ut", readonly_values(self.hard_iron_ut, (3,), "hard_iron_ut"))
        object.__setattr__(self, "soft_iron", readonly_values(self.soft_iron, (3, 3), "soft_iron"))
        if (self.horizontal_center_ut is None) != (self.horizontal_matrix is None):
            raise ConfigError("calibration: horizontal_center_ut and horizontal_matrix go together")
        if self.horizontal_center_ut is not None:
            object.__setattr__(
                self, "horizontal_center_ut", readonly_values(self.horizontal_center_ut, (2,), "horizontal_center_ut")
            )
            object.__setattr__(self, "horizontal_matrix", readonly_values(self.horizontal_matrix, (2, 2), "horizontal_matrix"))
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
            raise ConfigError(f"{where}: method: expected one of {', '.join(STORED_METHODS)}, found {short_repr(d['method'])}")
        ref = d.get("heading_reference", "magnetic")
        if ref != "magnetic":
            raise ConfigError(f"{where}: heading_reference: expected 'magnetic', found {short_repr(ref)}")
        f = d.get("field_ut")
        if f is not None and (
            isinstance(f, bool) or not isinstance(f, (int, float)) or not (0.0 < f <= MAX_FIELD_UT)
        ):
            raise ConfigError(f"{where}: field_ut: expected a number in (0, {MAX_FIELD_UT:g}] µT or null, found {short_repr(f)}")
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
