"""Helpers for the calibration tests: heading RMSE of a calibration on a simulated turn.

Headings are scored the way a compass would be read: the magnetometer low-passed
at ``smooth_hz`` (zero-phase; white noise of 0.5 µT on a 25 µT horizontal field is
1.1° per raw sample, which no calibration can remove) and gravity at 1.5 Hz. The
same smoothing for every method; ``smooth_hz=None`` scores the raw samples.
"""

from __future__ import annotations

import numpy as np

from pdr.calibration import MagCalibration, SimulatedTurn
from pdr.frames import angle_diff_deg
from pdr.motion.filters import gravity_lowpass, zero_phase_filter


def rate_hz(sim: SimulatedTurn) -> float:
    """Sample rate of a simulated recording."""
    return 1.0 / float(np.median(np.diff(sim.t_s)))


def gravity(sim: SimulatedTurn, cutoff_hz: float = 1.5) -> np.ndarray:
    """Low-passed specific force of a simulated recording."""
    return gravity_lowpass(sim.acc_mps2, rate_hz(sim), cutoff_hz)


def heading_error_deg(cal: MagCalibration, sim: SimulatedTurn, smooth_hz: float | None = 2.0) -> np.ndarray:
    """Calibrated device heading minus the truth, degrees in [-180, 180)."""
    mag = sim.mag_ut if smooth_hz is None else zero_phase_filter(sim.mag_ut, rate_hz(sim), high_hz=smooth_hz)
    return angle_diff_deg(cal.heading_deg(mag, gravity(sim)), sim.heading_deg)


def heading_rmse_deg(cal: MagCalibration, sim: SimulatedTurn, smooth_hz: float | None = 2.0) -> float:
    """RMSE of the calibrated device heading against the truth, no offset removed, degrees."""
    return float(np.sqrt(np.mean(heading_error_deg(cal, sim, smooth_hz) ** 2)))


def sim_trace_file(tmp_path, sim: SimulatedTurn, name: str = "turn.pdr.zip", place: bool = True,
                   uncalibrated: bool = True):
    """Write a simulated turn as a pdr trace (MAG_UNCAL with an OS bias, ACC), Seoul, 2026-12-01."""
    import datetime as dt

    from pdr.io.native import write_trace
    from pdr.trace import ACC, MAG, MAG_UNCAL, SensorStream, Trace, TraceMetadata

    n = len(sim.t_s)
    if uncalibrated:
        mag = SensorStream(MAG_UNCAL, sim.t_s, sim.mag_ut, bias=np.tile(sim.hard_iron_ut + [2.0, -1.0, 3.0], (n, 1)))
    else:
        mag = SensorStream(MAG, sim.t_s, sim.mag_ut)
    md = TraceMetadata(source_format="pdr", start_utc=dt.datetime(2026, 12, 1, tzinfo=dt.timezone.utc),
                       lat_deg=37.5665 if place else None, lon_deg=126.978 if place else None)
    tr = Trace({mag.name: mag, ACC: SensorStream(ACC, sim.t_s, sim.acc_mps2)}, md)
    return write_trace(tr, tmp_path / name)
