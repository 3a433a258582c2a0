"""The provider's side of the compiled heading step: its options as the step's parameters, and the compiled call.

:func:`pack_parameters` writes a :class:`pdr.heading.provider.ProviderConfig` (with the
calibration, the heading offset and the expected field) into the step's parameter vector
(:mod:`pdr.heading_step.layout`); :func:`compiled_entry` is the compiled :func:`pdr.heading_step.provider_call` (or ``provider_call_fixed``) that
:meth:`HeadingProvider.update` calls.
"""

from __future__ import annotations

import math

import numpy as np

from pdr.heading.fusion import set_filter_parameters

__all__ = ["compiled_entry", "pack_parameters"]


def pack_parameters(step, cfg, calibration, off: float, exp_b: float | None,  # noqa: ANN001, PLR0913
                    exp_d: float | None, exp_d_is_model: bool = True) -> np.ndarray:
    """The provider's options as the step's parameter vector (:mod:`pdr.heading_step` layout).

    ``exp_d``: the expected dip, deg, the World Magnetic Model's (``exp_d_is_model``: checked within
    ``FusionConfig.model_dip_band_deg``) or a calibration's own (within ``max_dip_dev_deg``).
    """
    par = step.new_par()
    tc = cfg.tilt
    step.set_tilt(par, tc.tau_s, tc.acc_band_mps2, tc.rate_scale_radps, tc.max_gyro_dt_s, tc.inertial_tau_s, tc.raw_agree_deg)
    if cfg.gyro_bias is not None:
        b = cfg.gyro_bias
        step.set_bias(par, b.still_rate_radps, b.still_acc_band_mps2, b.still_min_s, b.tau_s)
    two_d = calibration is not None and calibration.azimuth_input != "tilt"
    if calibration is not None:
        par[step.P_CAL_ON] = 1.0
        par[step.P_H0:step.P_H0 + 3] = np.asarray(calibration.hard_iron_ut, dtype=np.float64).reshape(3)
        par[step.P_S:step.P_S + 9] = np.asarray(calibration.soft_iron, dtype=np.float64).reshape(9)
        if two_d:
            if calibration.azimuth_input == "sensor_xy":
                par[step.P_CAL_MODE] = step.CAL_SENSOR_XY
            else:
                par[step.P_CAL_MODE] = step.CAL_HORIZONTAL
                hc = calibration.horizontal_center_ut
                par[step.P_HC:step.P_HC + 2] = np.asarray(hc if hc is not None else np.zeros(2), dtype=np.float64)
                par[step.P_HM:step.P_HM + 4] = np.asarray(calibration.horizontal_matrix, dtype=np.float64).reshape(4)
    else:
        par[step.P_S:step.P_S + 9] = np.eye(3).reshape(9)
    if calibration is None or calibration.azimuth_input == "tilt" or par[step.P_CAL_MODE] == step.CAL_SENSOR_XY:
        par[step.P_HM:step.P_HM + 4] = (1.0, 0.0, 0.0, 1.0)
    if cfg.refine is not None and not two_d:
        r = cfg.refine
        par[step.P_REF_ON] = 1.0
        step.set_refine(par[step.PO_RF:step.PO_RF + step.N_RP], r.window_s, r.max_gap_s, r.age_s, r.bin_cap,
                        r.solve_every_s, r.min_bins, r.min_turn_deg, r.max_scale_error, r.max_sigma_ut, r.gate,
                        None if calibration is None else calibration.hard_iron_ut)
    if cfg.axis_device is not None:
        par[step.P_AXIS_ON] = 1.0
        par[step.P_AXIS:step.P_AXIS + 3] = cfg.axis_device
    par[step.P_USE_RAW] = cfg.magnetometer == "raw" or (cfg.magnetometer == "auto" and calibration is not None)
    par[step.P_OS_ONLY] = cfg.magnetometer == "os"
    fu = cfg.fusion
    set_filter_parameters(step, par, fu)
    par[step.P_CK_TOL_B], par[step.P_CK_TOL_D] = float(fu.max_field_dev_ut), float(fu.max_dip_dev_deg)
    par[step.P_CK_TOL_D_MODEL] = fu.model_dip_band_deg if exp_d_is_model else float(fu.max_dip_dev_deg)
    par[step.P_FIELD_TURN_DEG], par[step.P_FIELD_TAU] = float(fu.field_turn_max_deg), float(fu.field_turn_tau_s)
    par[step.P_FIELD_TURN_COS] = math.cos(math.radians(fu.field_turn_max_deg))  # the band as a cosine (no acos a sample)
    par[step.P_START_WIDE_S] = fu.start_wide_bands
    if exp_b is not None:
        par[step.P_CK_MODEL_B], par[step.P_CK_MODEL_B_ON] = float(exp_b), 1.0
    if exp_d is not None:
        par[step.P_CK_MODEL_D], par[step.P_CK_MODEL_D_ON] = float(exp_d), 1.0
    par[step.P_CK_WARMUP] = int(cfg.warmup_samples)
    par[step.P_DT] = float(fu.dt_s)
    par[step.P_MIN_FRAC] = max(float(fu.min_accept_fraction), 1e-9)
    par[step.P_SIG_C2] = math.radians(fu.sigma_compass_deg) ** 2
    par[step.P_TUMBLE_W] = float(fu.tumble_rate_radps)
    par[step.P_TUMBLE_K2] = float(fu.tumble_sigma_per_rad) ** 2
    par[step.P_TURN_SCALE] = fu.turn_scale
    par[step.P_ACC_SCALE] = float(fu.accuracy_scale)
    par[step.P_OFF] = off
    par[step.P_WINDOW] = float(cfg.reorder_window_s)
    par[step.P_MAX_GAP] = float(cfg.max_gap_s)
    return par


def compiled_entry(step, refine: bool):  # noqa: ANN001, ANN202
    """The compiled provider call (or loaded from the cache) for the provider's argument types: its entry point.

    ``refine``: :func:`pdr.heading_step.provider_call` (the hard-iron refinement on), else
    :func:`~pdr.heading_step.provider_call_fixed` (its code compiled out); only the one a provider
    uses is compiled. The entry point is the compiled function itself, past the dispatcher's type
    matching (~1 µs a call): it converts what it is given to those types (ints to floats) rather
    than compiling another signature. Under ``NUMBA_DISABLE_JIT=1`` it is the plain Python function.
    """
    f = step.provider_call if refine else step.provider_call_fixed
    if not hasattr(f, "overloads"):
        return f  # NUMBA_DISABLE_JIT=1: the Python function
    args = (step.provider_buffer(2 * step.OUT_SLACK), 0.0, 16, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    f(*args)  # end of input on an empty buffer: nothing done
    return f.overloads[tuple(f.typeof_pyval(a) for a in args)].entry_point
