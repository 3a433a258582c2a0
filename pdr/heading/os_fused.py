"""The phone's own rotation vector as an input: its shape kept, its offset and drift learned against pdr's compass.

The source itself is :class:`pdr.heading.sources.OSFusedSource`; this module holds its offset.

The phone's rotation vector (Android ``TYPE_ROTATION_VECTOR``; Sensor Logger's ``orientation``)
turns smoothly with the phone: its fusion has the phone's own gyroscope calibration behind it.
Its north is another matter: it carries the phone's own magnetometer calibration and drifts with
it. The source ``os-fused`` keeps the rotation vector's turns and takes its north from pdr's
fused heading (the ``fusion`` source: the calibrated, field-checked compass with the gyroscope):

    offset(t) = circular mean of wrap(fusion − rotation vector) over t ± window_s / 2,
    weighted by 1 / σ² of the fused heading (its ``accuracy_deg``: a disturbed stretch weighs little),
    heading(t) = rotation vector(t) + offset(t).

A short window follows pdr's compass, a long one keeps the rotation vector with one offset. The
window (20 s) was chosen leave-one-floor-out on the five MS site1 floors (the held-out P75 of each
floor with the window chosen on the other four; ``bench/bench_heading_peers.py`` prints the
column ``os-fused``).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["OFFSET_WINDOW_S", "SIGMA_FLOOR_DEG", "windowed_circular_mean_rad"]

#: The offset's averaging window, s (chosen leave-one-floor-out on MS site1; module docstring)
OFFSET_WINDOW_S = 20.0
#: The smallest σ a fused sample is weighted with, deg (so that no sample outweighs its neighbours alone)
SIGMA_FLOOR_DEG = 0.5


def windowed_circular_mean_rad(t_s: np.ndarray, angle_rad: np.ndarray, weight: np.ndarray,
                               window_s: float) -> np.ndarray:
    """Weighted circular mean of ``angle_rad`` over ``t_s ± window_s / 2`` at every sample (zero phase).

    ``t_s`` non-decreasing; ``window_s`` = inf: one mean over the whole recording. Where the
    window holds no weight, the angle itself.
    """
    c, s = np.cos(angle_rad) * weight, np.sin(angle_rad) * weight
    if not math.isfinite(window_s):
        return np.full(angle_rad.shape, math.atan2(float(s.sum()), float(c.sum())))
    cc = np.concatenate([[0.0], np.cumsum(c)])
    cs = np.concatenate([[0.0], np.cumsum(s)])
    lo = np.searchsorted(t_s, t_s - 0.5 * window_s, side="left")
    hi = np.searchsorted(t_s, t_s + 0.5 * window_s, side="right")
    cm, sm = cc[hi] - cc[lo], cs[hi] - cs[lo]
    empty = np.hypot(cm, sm) <= 1e-12
    return np.where(empty, angle_rad, np.arctan2(sm, cm))
