"""Magnetometer calibration: the paper's method and better fits, one model ``m_cal = S (m_raw − h)``.

- :class:`MagCalibration` (frozen; ``apply``, ``heading_rad``, JSON ``save``/``load``),
- :func:`fit_calibration` (methods :data:`METHODS`; raises :class:`~pdr.errors.CalibrationError`),
- :func:`assess_calibration` (does a calibration still hold on new samples?),
- quality: :class:`CalibrationQuality`, :class:`Tolerances`, :class:`ExpectedField`, coverages,
- :func:`fit_gyro_hard_iron` (h and the gyroscope's scale from how the field turns; method ``gyro-hard-iron``),
- :func:`simulate_turn_in_place` (seeded turns in place / tumbles with known hard and soft iron),
- the calibration data in a recording and which of it each method is fitted on:
  :func:`find_calibration_data`, :func:`window_for_method`, :func:`fit_method` (a
  :class:`CalibrationResult`: accepted, refused, not applicable or failed).
"""

from pdr.calibration.data import (
    CalibrationData,
    CalibrationWindow,
    NotApplicable,
    find_calibration_data,
    window_for_method,
)
from pdr.calibration.fit import METHODS, as_expected, assess_calibration, fit_calibration
from pdr.calibration.from_trace import CalibrationResult, fit_method
from pdr.calibration.gyro import GyroHardIronFit, fit_gyro_hard_iron
from pdr.calibration.model import AZIMUTH_INPUTS, CalibrationQuality, MagCalibration
from pdr.calibration.quality import (
    EARTH_FIELD_RANGE_UT,
    ExpectedField,
    Tolerances,
    circle_coverage,
    sphere_coverage,
)
from pdr.calibration.shape_fits import (
    fit_conic2d,
    fit_ellipsoid,
    fit_sphere,
    hard_iron_minmax,
    paper_soft_iron_2d,
)
from pdr.calibration.simulate import SimulatedTurn, attitude_matrices, simulate_turn_in_place

__all__ = [
    "AZIMUTH_INPUTS",
    "EARTH_FIELD_RANGE_UT",
    "METHODS",
    "CalibrationData",
    "CalibrationQuality",
    "CalibrationResult",
    "CalibrationWindow",
    "ExpectedField",
    "GyroHardIronFit",
    "MagCalibration",
    "NotApplicable",
    "SimulatedTurn",
    "Tolerances",
    "as_expected",
    "assess_calibration",
    "attitude_matrices",
    "circle_coverage",
    "find_calibration_data",
    "fit_calibration",
    "fit_conic2d",
    "fit_ellipsoid",
    "fit_gyro_hard_iron",
    "fit_method",
    "fit_sphere",
    "hard_iron_minmax",
    "paper_soft_iron_2d",
    "simulate_turn_in_place",
    "sphere_coverage",
    "window_for_method",
]
