"""Unit sanity of a trace's streams (:func:`check_units`) and the magnetometer's sensor glitches (:func:`magnetometer_glitches`).

Re-exported by :mod:`pdr.io._validate`, which says what is refused and what masked.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from pdr.io._stream import GAP_FACTOR, Report, subset_stream
from pdr.trace import (
    ACC,
    ACC_UNCAL,
    GRAVITY,
    GYRO,
    GYRO_UNCAL,
    MAG,
    MAG_UNCAL,
    SensorStream,
)

__all__ = [
    "MAG_GLITCH_FACTOR",
    "MAG_MAX_UT",
    "MAG_MIN_KEPT",
    "MAG_RANGE_UT",
    "check_units",
    "gyro_field_scale",
    "magnetometer_glitches",
]


#: Plausible median magnetic field strength, µT (Earth 20-70; hard iron and
#: indoor disturbance may raise the raw field to a few hundred).
MAG_RANGE_UT = (1.5, 4000.0)

#: Largest plausible magnetometer sample, µT: the Earth's field (up to 70) plus a phone's hard iron
#: (``|m - bias|`` where the stream has the OS's bias estimate). Samples beyond it are a glitch.
MAG_MAX_UT = 1000.0

#: A stretch at the start of a magnetometer stream whose ``|m|`` is more than this factor above
#: or below the stream's median is a start-up glitch (and masked).
MAG_GLITCH_FACTOR = 5.0

#: A glitch that leaves less than this fraction of the magnetometer's samples is refused.
MAG_MIN_KEPT = 0.1


def _median_norm(s: SensorStream, use_bias: bool = False) -> float:
    return float(np.median(_norm(s, use_bias)))


def _norm(s: SensorStream, use_bias: bool = False) -> np.ndarray:
    v = s.values[:, :3]
    if use_bias and s.bias is not None:
        v = v - s.bias
    with np.errstate(over="ignore", invalid="ignore"):
        return np.sqrt(np.einsum("ij,ij->i", v, v))


def _glitches(norm: np.ndarray) -> tuple[np.ndarray, float]:
    """The glitch mask of a magnetometer's ``|m|`` (:func:`magnetometer_glitches`) and the median of the rest."""
    bad = ~(norm <= MAG_MAX_UT)
    if bad.all():
        return bad, float("nan")
    level = float(np.median(norm[~bad] if bad.any() else norm))
    with np.errstate(invalid="ignore"):
        off = bad | (norm > MAG_GLITCH_FACTOR * level) | (norm < level / MAG_GLITCH_FACTOR)
    k = off.shape[0] if off.all() else int(np.argmin(off))  # the start-up stretch: samples 0..k-1
    if k:
        bad[:k] = True
        level = float(np.median(norm[~bad])) if not bad.all() else float("nan")
    return bad, level


def magnetometer_glitches(mag: SensorStream) -> np.ndarray:
    """The samples of a magnetometer stream that are a sensor glitch, not a field.

    A sample is a glitch when its magnitude is beyond the physical range,
    ``|m| > MAG_MAX_UT`` (1000 µT: the Earth's field plus a phone's hard
    iron; ``|m - bias|`` where the stream has the OS's bias estimate), and
    so is the stretch at the start of the stream (a sensor starting up)
    whose ``|m|`` is more than ``MAG_GLITCH_FACTOR`` (5) times above or
    below the median ``|m|`` of the physically plausible samples.

    Parameters
    ----------
    mag : magnetometer stream, µT, (N, >= 3) values.

    Returns
    -------
    (N,) bool, True for the glitch samples.

    Examples
    --------
    >>> t = np.arange(8) * 0.02
    >>> m = np.array([[1750.0, 0, 0]] * 2 + [[300.0, 0, 0]] + [[30.0, 0, -40]] * 4 + [[2e4, 0, 0]])
    >>> magnetometer_glitches(SensorStream("magnetometer", t, m)).astype(int).tolist()
    [1, 1, 1, 0, 0, 0, 0, 1]
    """
    return _glitches(_norm(mag, use_bias=True))[0]


def _check_mag_level(name: str, med: float, rep: Report) -> None:
    if med > MAG_RANGE_UT[1]:
        raise rep.error(
            f"{name}: expected a field of 20-70 µT (raw up to a few hundred), found a median |m| of "
            f"{med:.4g}: looks like nT (1000x µT)"
        )
    if med < MAG_RANGE_UT[0]:
        unit = "gauss (0.01x µT)" if med > 0.05 else "tesla or mT, far below µT"
        raise rep.error(f"{name}: expected a field of 20-70 µT, found a median |m| of {med:.4g}: looks like {unit}")


def check_units(sensors: Mapping[str, SensorStream], rep: Report) -> None:
    """Refuse streams whose magnitudes say the unit is wrong.

    A magnetometer is judged on its plausible samples only (a sensor glitch,
    :func:`magnetometer_glitches`, left out), and so is the gyroscope's
    check against it (:func:`gyro_field_scale`).

    Parameters
    ----------
    sensors : the streams by name.
    rep : the reader's report.

    Raises
    ------
    TraceError
        Magnetometer median ``|m|`` outside 1.5-4000 µT (naming nT or gauss),
        or glitched in more than 90 % of its samples; accelerometer median
        ``|a|`` near 1 (g) or outside 3-30 m/s²; gyroscope median ``|w|``
        above 15 rad/s, or rates about 57x the turning of the magnetic field
        (deg/s).
    """
    check_units_and_glitches(sensors, rep)


def check_units_and_glitches(sensors: Mapping[str, SensorStream], rep: Report) -> dict[str, tuple[np.ndarray, float]]:
    """:func:`check_units`; returns per magnetometer stream with a glitch its mask and the rest's median |m|."""
    glitches: dict[str, tuple[np.ndarray, float]] = {}
    plausible: dict[str, SensorStream] = {}
    for name in (MAG, MAG_UNCAL):
        s = sensors.get(name)
        if s is None or len(s) == 0 or s.values.shape[1] < 3:
            continue
        norm = _norm(s, use_bias=True)
        g, level = _glitches(norm)
        if g.any():
            nkept = int((~g).sum())
            if nkept < max(10, MAG_MIN_KEPT * g.shape[0]):
                with np.errstate(invalid="ignore"):
                    med = float(np.median(norm))
                _check_mag_level(name, med, rep)  # all of it off: more likely a unit than a glitch
                raise rep.error(
                    f"{name}: expected a field of 20-70 µT (at most {MAG_MAX_UT:g} µT with a phone's hard iron), "
                    f"found {100.0 * (1 - nkept / g.shape[0]):.0f} % of the samples implausible (median |m| {med:.4g} "
                    f"µT; beyond {MAG_MAX_UT:g} µT, or a start-up stretch {MAG_GLITCH_FACTOR:g}x off the rest): "
                    f"a magnetometer fault, too little left to mask it"
                )
            glitches[name] = (g, level)
            plausible[name] = subset_stream(s, ~g)
        _check_mag_level(name, level, rep)
    for name in (ACC, ACC_UNCAL, GRAVITY):
        s = sensors.get(name)
        if s is None or len(s) == 0 or s.values.shape[1] < 3:
            continue
        med = _median_norm(s)
        if 0.5 < med < 2.0:
            raise rep.error(
                f"{name}: expected m/s² including gravity (median |a| ≈ 9.8), found {med:.4g}: looks like g"
            )
        if not 3.0 <= med <= 30.0:
            raise rep.error(
                f"{name}: expected a specific force including gravity (median |a| ≈ 9.8 m/s²), "
                f"found a median |a| of {med:.4g}"
            )
    for name in (GYRO, GYRO_UNCAL):
        s = sensors.get(name)
        if s is None or len(s) == 0 or s.values.shape[1] < 3:
            continue
        med = _median_norm(s)
        if med > 15.0:
            raise rep.error(
                f"{name}: expected rad/s (median |w| below a few rad/s), found {med:.4g}: looks like deg/s"
            )
    _check_gyro_against_magnetometer({**sensors, **plausible}, rep)
    return glitches


def gyro_field_scale(gyro: SensorStream, mag: SensorStream, max_rows: int = 20000) -> tuple[float, float, np.ndarray]:
    """How the gyroscope's rate explains the turning of the field in the device frame.

    A field fixed in the world turns in the device frame as
    ``dm/dt = −ω × (m − h)`` (h: the phone's hard iron, constant). Fitting
    ``Δm ≈ k · (−ω Δt × m) + (ω Δt) × c`` by least squares (c = k h) gives the
    scale ``k``: about 1 when the gyroscope is in rad/s and its axes match
    the magnetometer's, about 1/57.3 when it is in deg/s, about −1 when its
    sign is flipped. The hard iron comes out as ``h = c / k``. Only
    plausible magnetometer samples are used (a glitch,
    :func:`magnetometer_glitches`, is left out), and no interval longer than
    ``GAP_FACTOR`` median intervals (a gap, or the place of a masked glitch).

    Parameters
    ----------
    gyro : rad/s stream; mag : µT stream (raw or calibrated).
    max_rows : at most this many sample intervals are used (evenly spread).

    Returns
    -------
    k : float (nan when there is too little turning to tell)
    turned_rad : total turning seen, Σ|ω|Δt, rad
    hard_iron_ut : (3,) the fitted h (nan when k is 0 or nan)
    """
    g = magnetometer_glitches(mag) if mag.values.shape[1] >= 3 and len(mag) else None
    return gyro_field_scale_unmasked(gyro, mag if g is None or not g.any() else subset_stream(mag, ~g), max_rows)


def gyro_field_scale_unmasked(gyro: SensorStream, mag: SensorStream, max_rows: int = 20000) -> tuple[float, float, np.ndarray]:
    """:func:`gyro_field_scale` on a magnetometer stream already free of glitches."""
    # the magnetometer strictly inside the gyroscope's span (a stream's times are in order: a slice)
    i0 = int(np.searchsorted(mag.t_s, gyro.t_s[0], side="right"))
    i1 = int(np.searchsorted(mag.t_s, gyro.t_s[-1], side="left"))
    t, m = mag.t_s[i0:i1], mag.values[i0:i1, :3]
    nan3 = np.full(3, np.nan)
    if t.shape[0] < 50:
        return float("nan"), 0.0, nan3
    dt_all = np.diff(t)
    i = np.arange(dt_all.shape[0])  # the intervals used: [t[i], t[i + 1]]
    if dt_all.max() > GAP_FACTOR * dt_all.min():  # (else no interval can be a gap; spares a median)
        gap = dt_all > GAP_FACTOR * float(np.median(dt_all))
        if gap.any():  # the field's change across a gap is not the rate at its two ends times the gap
            i = i[~gap]
    step = max(1, i.shape[0] // max_rows)
    i = i[::step]
    # the gyroscope only at the ends of the intervals used
    w0, w1 = gyro.interp(t[i])[:, :3], gyro.interp(t[i + 1])[:, :3]
    wd = 0.5 * (w1 + w0) * dt_all[i][:, None]
    mm = 0.5 * (m[i + 1] + m[i])
    dm = m[i + 1] - m[i]
    turned = float(np.sum(np.linalg.norm(wd, axis=1))) * step
    n = wd.shape[0]
    a = np.zeros((n, 3, 4))
    a[:, :, 0] = -np.cross(wd, mm)
    wx, wy, wz = wd.T
    a[:, 0, 2], a[:, 0, 3] = -wz, wy
    a[:, 1, 1], a[:, 1, 3] = wz, -wx
    a[:, 2, 1], a[:, 2, 2] = -wy, wx
    a2 = a.reshape(-1, 4)
    with np.errstate(all="ignore"):
        sol, *_ = np.linalg.lstsq(a2, dm.reshape(-1), rcond=None)
    k = float(sol[0])
    if not np.isfinite(k):
        return float("nan"), turned, nan3
    return k, turned, (sol[1:] / k if k != 0 else nan3)


def _check_gyro_against_magnetometer(sensors: Mapping[str, SensorStream], rep: Report) -> None:
    """Refuse a gyroscope in deg/s (or one whose sign disagrees) that the median test cannot see.

    A calm walk in deg/s has a median rate of a few units, like a lively one in
    rad/s; the magnetometer tells them apart (:func:`gyro_field_scale`).
    """
    gyro = sensors.get(GYRO) or sensors.get(GYRO_UNCAL)
    mag = sensors.get(MAG_UNCAL) or sensors.get(MAG)
    if gyro is None or mag is None or len(gyro) < 50 or len(mag) < 50:
        return
    if gyro.values.shape[1] < 3 or mag.values.shape[1] < 3:
        return
    k, turned, _ = gyro_field_scale_unmasked(gyro, mag)
    if not np.isfinite(k) or turned < np.pi:  # less than half a turn in all: cannot tell
        return
    if 0.005 < k < 0.05:
        raise rep.error(
            f"{gyro.name}: expected rad/s, found rates {1 / k:.0f}x too large for the turning of the "
            f"magnetic field ({mag.name}): looks like deg/s"
        )
    if -1.5 < k < -0.5:
        rep.warn(
            f"{gyro.name}: its rotation has the opposite sign to the turning of the magnetic field "
            f"({mag.name}; scale {k:.2f}): check the axes and sign convention"
        )


def glitch_warning(s: SensorStream, g: np.ndarray, level: float, t0: float) -> str:
    """``'<stream>: masked a sensor glitch: N samples from A to B s after the trace start (|m| ..., why)'``."""
    edges = np.flatnonzero(np.diff(np.r_[0, g.view(np.int8), 0]))
    first, last = edges[0::2], edges[1::2] - 1
    span = [f"from {s.t_s[i] - t0:.2f} to {s.t_s[j] - t0:.2f} s" for i, j in zip(first.tolist(), last.tolist(), strict=True)]
    n = int(g.sum())
    if len(span) == 1:
        where = f"{n} sample{'s' * (n != 1)} {span[0]}"
    else:
        parts = [f"{sp} ({j - i + 1})" for sp, i, j in zip(span, first.tolist(), last.tolist(), strict=True)]
        where = f"{n} samples in {len(span)} stretches, " + ", ".join(parts[:3]) + (", ..." if len(span) > 3 else "")
    norm = _norm(subset_stream(s, g), use_bias=True)
    what = f"|m| {norm.min():.4g} to {norm.max():.4g} µT"
    if s.accuracy is not None:
        acc = np.unique(s.accuracy[g])
        what += f", accuracy {acc[0]:g}" + (f" to {acc[-1]:g}" if acc.size > 1 else "")
    return (
        f"{s.name}: masked a sensor glitch: {where} after the trace start ({what}; the rest of the stream reads a "
        f"median {level:.3g} µT; plausible: at most {MAG_MAX_UT:g} µT, and at the start within "
        f"{MAG_GLITCH_FACTOR:g}x of that median)"
    )
