"""Magnetometer calibration: the paper's method and better fits, one model ``m_cal = S (m_raw − h)``.

- :class:`MagCalibration` (frozen; ``apply``, ``heading_rad``, JSON ``save``/``load``),
- :func:`fit_calibration` (methods :data:`METHODS`; raises :class:`~pdr.errors.CalibrationError`),
- :func:`assess_calibration` (does a calibration still hold on new samples?),
- quality: :class:`CalibrationQuality`, :class:`Tolerances`, :class:`ExpectedField`, coverages,
- :func:`fit_gyro_hard_iron` (h and the gyroscope's scale from how the field turns; method ``gyro-hard-iron``),
- :func:`simulate_turn_in_place` (seeded turns in place / tumbles with known hard and soft iron).
"""

from pdr.calibration.fit import METHODS, as_expected, assess_calibration, fit_calibration
from pdr.calibration.fits import (
    fit_conic2d,
    fit_ellipsoid,
    fit_sphere,
    hard_iron_minmax,
    paper_soft_iron_2d,
)
from pdr.calibration.gyro import GyroHardIronFit, fit_gyro_hard_iron
from pdr.calibration.model import AZIMUTH_INPUTS, CalibrationQuality, MagCalibration
from pdr.calibration.quality import (
    EARTH_FIELD_RANGE_UT,
    ExpectedField,
    Tolerances,
    circle_coverage,
    sphere_coverage,
)
from pdr.calibration.simulate import SimulatedTurn, attitude_matrices, simulate_turn_in_place

__all__ = [
    "AZIMUTH_INPUTS",
    "EARTH_FIELD_RANGE_UT",
    "METHODS",
    "CalibrationQuality",
    "ExpectedField",
    "GyroHardIronFit",
    "MagCalibration",
    "SimulatedTurn",
    "Tolerances",
    "as_expected",
    "assess_calibration",
    "attitude_matrices",
    "circle_coverage",
    "fit_calibration",
    "fit_conic2d",
    "fit_ellipsoid",
    "fit_gyro_hard_iron",
    "fit_sphere",
    "hard_iron_minmax",
    "paper_soft_iron_2d",
    "simulate_turn_in_place",
    "sphere_coverage",
]
