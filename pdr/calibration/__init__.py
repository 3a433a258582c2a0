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

from pdr.lazy import lazy_exports

#: public name -> the module that defines it, imported on first use (PEP 562): the pipeline on a
#: recording without a raw magnetometer loads the calibration model, not the fits.
_LAZY = {
    "AZIMUTH_INPUTS": "pdr.calibration.model",
    "CalibrationData": "pdr.calibration.data",
    "CalibrationQuality": "pdr.calibration.model",
    "CalibrationResult": "pdr.calibration.from_trace",
    "CalibrationWindow": "pdr.calibration.data",
    "EARTH_FIELD_RANGE_UT": "pdr.calibration.quality",
    "ExpectedField": "pdr.calibration.quality",
    "GyroHardIronFit": "pdr.calibration.gyro",
    "METHODS": "pdr.calibration.fit",
    "MagCalibration": "pdr.calibration.model",
    "NotApplicable": "pdr.calibration.data",
    "SimulatedTurn": "pdr.calibration.simulate",
    "Tolerances": "pdr.calibration.quality",
    "as_expected": "pdr.calibration.fit",
    "assess_calibration": "pdr.calibration.fit",
    "attitude_matrices": "pdr.calibration.simulate",
    "circle_coverage": "pdr.calibration.quality",
    "find_calibration_data": "pdr.calibration.data",
    "fit_calibration": "pdr.calibration.fit",
    "fit_conic2d": "pdr.calibration.shape_fits",
    "fit_ellipsoid": "pdr.calibration.shape_fits",
    "fit_gyro_hard_iron": "pdr.calibration.gyro",
    "fit_method": "pdr.calibration.from_trace",
    "fit_sphere": "pdr.calibration.shape_fits",
    "hard_iron_minmax": "pdr.calibration.shape_fits",
    "paper_soft_iron_2d": "pdr.calibration.shape_fits",
    "simulate_turn_in_place": "pdr.calibration.simulate",
    "sphere_coverage": "pdr.calibration.quality",
    "window_for_method": "pdr.calibration.data",
}


__getattr__, __dir__ = lazy_exports(__name__, _LAZY, globals())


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
