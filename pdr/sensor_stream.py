"""The sensor streams of a recording: their names and units (``ACC``, ``MAG``, ...) and :class:`SensorStream`.

Re-exported by :mod:`pdr.trace` (the data model), where the conventions are stated.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np

from pdr.errors import TraceError
from pdr.signal import robust_rate_hz

__all__ = [
    "ACC",
    "ACC_UNCAL",
    "AHRS",
    "GRAVITY",
    "GYRO",
    "GYRO_UNCAL",
    "LINEAR_ACC",
    "MAG",
    "MAG_UNCAL",
    "ORIENTATION",
    "PRESSURE",
    "ROTATION_VECTOR",
    "SENSOR_UNITS",
    "SensorStream",
    "estimate_rate_hz",
]


ACC = "accelerometer"
ACC_UNCAL = "accelerometer_uncalibrated"
GYRO = "gyroscope"
GYRO_UNCAL = "gyroscope_uncalibrated"
MAG = "magnetometer"
MAG_UNCAL = "magnetometer_uncalibrated"
GRAVITY = "gravity"
LINEAR_ACC = "linear_acceleration"
ROTATION_VECTOR = "rotation_vector"
ORIENTATION = "orientation"
PRESSURE = "pressure"
AHRS = "ahrs"

#: Unit suffix of each known sensor's values (used in column names).
SENSOR_UNITS: Mapping[str, str] = MappingProxyType(
    {
        ACC: "mps2",
        ACC_UNCAL: "mps2",
        GRAVITY: "mps2",
        LINEAR_ACC: "mps2",
        GYRO: "radps",
        GYRO_UNCAL: "radps",
        MAG: "ut",
        MAG_UNCAL: "ut",
        ROTATION_VECTOR: "1",
        ORIENTATION: "deg",
        PRESSURE: "hpa",
        AHRS: "deg",
    }
)


def readonly_array(a: Any, dtype: Any = np.float64, ndim: int | None = None, name: str = "array") -> np.ndarray:
    """A read-only copy of ``a`` as ``dtype`` (a :class:`TraceError` naming ``name`` when not ``ndim``-D)."""
    arr = np.array(a, dtype=dtype, copy=True)
    if ndim is not None and arr.ndim != ndim:
        raise TraceError(f"{name}: expected a {ndim}-D array, found shape {arr.shape}")
    arr.setflags(write=False)
    return arr


def estimate_rate_hz(t_s: np.ndarray) -> float:
    """Sample rate of a stream from its timestamps, robust to jitter and gaps.

    The median of the intervals of at least 0.1 ms
    (:func:`pdr.signal.robust_rate_hz`): jitter averages out, a few gaps do not
    move it and bursts of near-duplicate times are not taken for the rate.

    Parameters
    ----------
    t_s : (N,) float, s, non-decreasing.

    Returns
    -------
    float
        Rate in Hz, or ``nan`` when fewer than two distinct times exist.

    Examples
    --------
    >>> round(estimate_rate_hz(np.r_[0:1:0.02, 5:6:0.02]), 6)
    50.0
    """
    return robust_rate_hz(t_s)


@dataclass(frozen=True)
class SensorStream:
    """One sensor's samples on its own clock.

    Attributes
    ----------
    name : str
        One of the module constants (``ACC``, ``MAG_UNCAL``...), or a
        format-specific name.
    t_s : (N,) float, s, strictly increasing.
    values : (N, k) float, in the sensor's unit (``SENSOR_UNITS``).
    bias : (N, 3) float or None
        The OS's own bias estimate for ``*_uncalibrated`` streams (same unit).
    accuracy : (N,) float or None
        The OS's accuracy flag per sample where the format has one.
    """

    name: str
    t_s: np.ndarray
    values: np.ndarray
    bias: np.ndarray | None = None
    accuracy: np.ndarray | None = None

    def __post_init__(self) -> None:
        t = readonly_array(self.t_s, ndim=1, name=f"{self.name}.t_s")
        v = readonly_array(self.values, name=f"{self.name}.values")
        if v.ndim == 1:
            v = readonly_array(v.reshape(-1, 1), name=f"{self.name}.values")
        if v.ndim != 2 or v.shape[0] != t.shape[0]:
            raise TraceError(f"{self.name}: expected values of shape ({t.shape[0]}, k), found {v.shape}")
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "values", v)
        if self.bias is not None:
            b = readonly_array(self.bias, ndim=2, name=f"{self.name}.bias")
            if b.shape[0] != t.shape[0]:
                raise TraceError(f"{self.name}: bias has {b.shape[0]} rows, expected {t.shape[0]}")
            object.__setattr__(self, "bias", b)
        if self.accuracy is not None:
            a = readonly_array(self.accuracy, ndim=1, name=f"{self.name}.accuracy")
            if a.shape[0] != t.shape[0]:
                raise TraceError(f"{self.name}: accuracy has {a.shape[0]} rows, expected {t.shape[0]}")
            object.__setattr__(self, "accuracy", a)

    def __len__(self) -> int:
        return int(self.t_s.shape[0])

    @property
    def rate_hz(self) -> float:
        """Sample rate in Hz estimated from the timestamps (:func:`estimate_rate_hz`)."""
        return estimate_rate_hz(self.t_s)

    @property
    def duration_s(self) -> float:
        """Time from the first to the last sample, s (0 for fewer than two samples)."""
        return float(self.t_s[-1] - self.t_s[0]) if len(self) > 1 else 0.0

    def slice(self, t0_s: float, t1_s: float) -> SensorStream:
        """Samples with ``t0_s <= t_s <= t1_s`` (source clock)."""
        i0, i1 = np.searchsorted(self.t_s, [t0_s, t1_s], side="left")
        i1 = int(np.searchsorted(self.t_s, t1_s, side="right"))
        sel = slice(int(i0), i1)
        return dataclasses.replace(
            self,
            t_s=self.t_s[sel],
            values=self.values[sel],
            bias=None if self.bias is None else self.bias[sel],
            accuracy=None if self.accuracy is None else self.accuracy[sel],
        )

    def interp(self, t_s: np.ndarray) -> np.ndarray:
        """Values linearly interpolated at times ``t_s`` (held at the ends), (M, k)."""
        t = np.asarray(t_s, dtype=np.float64)
        if len(self) == 0:
            raise TraceError(f"{self.name}: cannot resample an empty stream")
        out = np.empty((t.shape[0], self.values.shape[1]))
        for j in range(self.values.shape[1]):
            out[:, j] = np.interp(t, self.t_s, self.values[:, j])
        return out
