"""Heading sources: the :class:`HeadingSource` protocol and its registry.

A heading source turns a prepared recording (:class:`HeadingContext`) into a
:class:`HeadingTrack`: the heading of the tracked device axis (the walking direction of a phone
held in front, or a pocket's reference axis) over time, in the north it names. The pipeline
(:func:`pdr.pipeline.run.estimate_heading`) picks one by name from :data:`HEADING_SOURCES`; the CLI's
``--heading`` choices are that registry's keys. Registered here:

- ``fusion``: the streaming provider's stages replayed over the recording
  (:func:`pdr.heading.batch.replay_heading`), with the Rauch–Tung–Striebel pass on top when
  ``config.heading.fusion.smooth`` (offline tracks; the default);
- ``compass``: the tilt-compensated compass alone, low-passed (zero-phase);
- ``gyro``: the gyroscope alone, from ``initial_heading_deg`` (reference ``given``) or 0
  (reference ``relative``);
- ``os``: the phone's own rotation vector (Android ``TYPE_ROTATION_VECTOR``, magnetic north);
- ``os-fused``: the rotation vector's turns with its north learned against ``fusion``
  (:mod:`pdr.heading.os_fused`).

A user's own source: any object with ``name``, ``needs`` and ``heading(ctx)``, registered with
:func:`register_heading_source`.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import math
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from pdr.errors import ConfigError, TraceError
from pdr.frames import walking_axis_device
from pdr.heading.os_fused import OFFSET_WINDOW_S as _OFFSET_WINDOW_S
from pdr.heading.os_fused import SIGMA_FLOOR_DEG as _SIGMA_FLOOR_DEG
from pdr.heading.os_fused import windowed_circular_mean_rad as _windowed_mean
from pdr.registry import Registry
from pdr.trace import GYRO, MAG, MAG_UNCAL, ROTATION_VECTOR

__all__ = [
    "HeadingContext",
    "HeadingTrack",
    "HeadingSource",
    "OSFusedSource",
    "HEADING_SOURCES",
    "register_defaults",
    "register_heading_source",
    "select_magnetometer",
]


@dataclass(frozen=True)
class HeadingContext:
    """What a heading source gets: the recording and what the pipeline prepared.

    Attributes
    ----------
    trace : Trace
    t_s : (N,) float
        The pipeline's uniform time base (the accelerometer's), s.
    up : (N, 3) float
        Unit up direction in the device frame on ``t_s`` (low-passed gravity).
    fs_hz : float
    config : PipelineConfig
    calibration : MagCalibration or None
    floorplan : FloorPlan or None
    place : (lat_deg, lon_deg) or None
        Where the magnetic model is evaluated (None: no declination).
    when_utc : datetime or None
    axis_device : (3,) float or None
        The fixed device axis to track (pocket carry), or None: the walking direction of a phone
        held in front (:func:`pdr.frames.walking_axis_device`, per sample).
    where : str
        The recording's name, for messages.
    """

    trace: Any
    t_s: np.ndarray
    up: np.ndarray
    fs_hz: float
    config: Any
    calibration: Any = None
    floorplan: Any = None
    place: tuple[float, float] | None = None
    when_utc: _dt.datetime | None = None
    axis_device: tuple[float, float, float] | None = None
    where: str = "trace"


@dataclass(frozen=True)
class HeadingTrack:
    """A heading source's output.

    Attributes
    ----------
    t_s : (M,) float, s
    heading_rad : (M,) float
        Heading of the tracked axis, rad clockwise from ``reference`` north, unwrapped.
    reference : str
        ``magnetic``, ``true``, ``grid``, ``relative`` or ``given``.
    source : str
    magnetometer : str
        Which magnetometer stream: ``os``, ``raw``, ``raw-minus-os-bias``, ``calibration:<m>``, ``none``.
    accuracy_deg : (M,) float or None
    disturbed : (M,) bool or None
    declination_deg : float or None
        The declination applied (None: none).
    map_north_deg : float or None
        The map north subtracted (None: none).
    accepted_fraction : float or None
        Share of magnetometer samples that passed the field check.
    refiner : HardIronRefiner or None
        The online hard-iron refinement of a raw magnetometer, after the recording.
    info : dict
        For display only (never read back).
    """

    t_s: np.ndarray
    heading_rad: np.ndarray
    reference: str
    source: str
    magnetometer: str = "none"
    accuracy_deg: np.ndarray | None = None
    disturbed: np.ndarray | None = None
    declination_deg: float | None = None
    map_north_deg: float | None = None
    accepted_fraction: float | None = None
    refiner: Any = None
    info: dict = field(default_factory=dict)


@runtime_checkable
class HeadingSource(Protocol):
    """A heading source: ``name``, the streams it ``needs``, and ``heading(ctx) -> HeadingTrack``."""

    name: str
    needs: tuple[str, ...]

    def heading(self, ctx: HeadingContext) -> HeadingTrack:
        """The heading over the recording."""
        ...


#: name -> heading source (``--heading NAME``); the built-in ones are added by :func:`register_defaults` on first use.
HEADING_SOURCES: Registry = Registry(lambda reg: register_defaults(reg))


def register_heading_source(source: HeadingSource) -> HeadingSource:
    """Add a source to :data:`HEADING_SOURCES` (``--heading NAME``); returns it."""
    if not isinstance(source, HeadingSource):
        raise ConfigError(f"heading source: expected name, needs and heading(ctx), found {source!r}")
    if source.name in ("auto",):
        raise ConfigError("heading source: 'auto' is reserved")
    HEADING_SOURCES.load().add(source.name, source)
    return source


# --- the magnetometer stream ------------------------------------------------------------------


def select_magnetometer(trace, config, calibration, where: str):  # noqa: ANN001, ANN201
    """The magnetometer stream a source reads: ``(t_s, values, kind, name)`` or None.

    ``kind`` is ``"mag"`` (used as it is) or ``"mag_uncal"`` (the calibration applies). Modes
    (``config.magnetometer``): ``auto`` = a given calibration on the raw stream, else the
    OS-calibrated stream, else the raw stream minus the OS's bias, else the raw stream; ``os``
    and ``raw`` force those.

    Raises
    ------
    TraceError, ConfigError
        The stream asked for is missing; ``os`` together with a calibration.
    """
    has_os, has_raw = trace.has(MAG), trace.has(MAG_UNCAL)
    mode = config.magnetometer
    if calibration is not None:
        if mode == "os":
            raise ConfigError(
                f"{where}: --magnetometer os: expected no --calibration (a calibration "
                "applies to the raw magnetometer), found both; drop one"
            )
        src = MAG_UNCAL if has_raw else (MAG if mode == "auto" else None)
        if src is None or not trace.has(src):
            raise TraceError(
                f"{where}: a calibration was given: expected a "
                f"{'raw ' if mode == 'raw' else ''}magnetometer to apply it to, found none"
            )
        s = trace[src]
        return s.t_s, s.values[:, :3], "mag_uncal", f"calibration:{getattr(calibration, 'method', '?')}"
    if mode in ("auto", "os") and has_os:
        s = trace[MAG]
        return s.t_s, s.values[:, :3], "mag", "os"
    if mode == "os":
        raise TraceError(f"{where}: expected an OS-calibrated magnetometer stream, found none")
    if has_raw:
        s = trace[MAG_UNCAL]
        if s.bias is not None and mode == "auto":
            return s.t_s, s.values[:, :3] - s.bias[:, :3], "mag", "raw-minus-os-bias"
        return s.t_s, s.values[:, :3], "mag", "raw"
    return None


def check_magnetometer_mode(trace, config, where: str) -> None:  # noqa: ANN001
    """An explicit ``magnetometer`` (``os``/``raw``) needs that stream."""
    mode = config.magnetometer
    if mode == "auto":
        return
    want, what = (MAG, "an OS-calibrated") if mode == "os" else (MAG_UNCAL, "an uncalibrated (raw)")
    if not trace.has(want):
        have = ", ".join(sorted(trace.sensors)) or "no streams"
        raise TraceError(
            f"{where}: magnetometer {mode!r} (--magnetometer {mode}): expected {what} magnetometer stream "
            f"({want}), found only {have}"
        )


_check_magnetometer_mode = check_magnetometer_mode  # the former private name


def provider_config_for(ctx: HeadingContext):  # noqa: ANN201
    """The pipeline's heading options (``ctx.config.heading``) with the recording's own filled in.

    Date, declination (the pipeline's ``declination``: ``auto``, a number, None), map north and
    the tracked axis; no reorder window (a recording's streams are already in order).
    """
    cfg = ctx.config
    d = cfg.declination
    return dataclasses.replace(
        cfg.heading,
        when_utc=ctx.when_utc,
        declination_deg=float(d) if isinstance(d, (int, float)) and not isinstance(d, bool) else None,
        apply_declination=d is not None and ctx.place is not None,
        map_north_deg=cfg.map_north_deg,
        axis_device=ctx.axis_device,
        reorder_window_s=0.0,
    )


def _reference(ctx: HeadingContext):  # noqa: ANN202
    """(offset rad, label, declination or None, map north or None, model field µT, model dip deg)."""
    from pdr.heading.provider import resolve_reference

    pc = provider_config_for(ctx)
    ref, label, fb, fd = resolve_reference(pc, ctx.place, ctx.floorplan)
    decl = ref.declination_deg if ref.source != "none" else None  # "none": no declination applied
    off = math.radians(ref.offset_from_magnetic_deg(label))
    return off, label, decl, ref.map_north_deg, fb, fd


# --- the sources ------------------------------------------------------------------------------


class FusionSource:
    """Gyroscope + compass Kalman filter: the provider's stages replayed (module docstring)."""

    name = "fusion"
    needs = (GYRO, MAG)

    def heading(self, ctx: HeadingContext) -> HeadingTrack:
        """Replay :func:`pdr.heading.batch.replay_heading` on the recording's own streams."""
        from pdr.heading.batch import replay_heading
        from pdr.trace import ACC

        tr = ctx.trace
        if not tr.has(GYRO):
            raise TraceError(f"{ctx.where}: heading source 'fusion' expected a gyroscope stream, found none")
        sel = select_magnetometer(tr, ctx.config, ctx.calibration, ctx.where)
        if sel is None:
            raise TraceError(f"{ctx.where}: heading source 'fusion' expected a magnetometer stream, found none")
        mt, mv, kind, name = sel
        a, g = tr[ACC], tr[GYRO]
        pc = provider_config_for(ctx)
        b = replay_heading(
            (a.t_s, a.values[:, :3]), (g.t_s, g.values[:, :3]),
            mag=(mt, mv) if kind == "mag" else None, mag_uncal=(mt, mv) if kind == "mag_uncal" else None,
            config=pc, place=ctx.place, calibration=ctx.calibration if kind == "mag_uncal" else None,
            floorplan=ctx.floorplan, smooth=ctx.config.heading.fusion.smooth,
        )
        _, label, decl, mn, _, _ = _reference(ctx)
        # from the first row with a magnetometer sample behind it, as the provider gives its first estimate
        # (before it the heading is the gyroscope's from an unknown north; steps there take the first estimate)
        k = slice(int(np.argmax(b.valid)) if b.valid.any() else 0, None)
        return HeadingTrack(
            t_s=b.t_s[k], heading_rad=b.heading_rad[k], reference=b.reference, source=self.name, magnetometer=name,
            accuracy_deg=b.accuracy_deg[k], disturbed=b.disturbed[k], declination_deg=decl, map_north_deg=mn,
            accepted_fraction=b.accepted_fraction, refiner=b.refiner,
            info={"field_reference": b.field_source, "running_reference_fraction": round(b.running_reference_fraction, 3),
                  "fusion_nodes_used": round(b.node_used_fraction, 3)},
        )


def _circ_lowpass(h: np.ndarray, fs: float, fc: float) -> np.ndarray:
    from pdr.motion.filters import zero_phase_filter

    bad = ~np.isfinite(h)
    if bad.all():
        raise TraceError("compass: expected headings, found none finite (magnetometer all zero or NaN?)")
    if bad.any():  # bridge missing compass samples (e.g. zeros at the start) on the circle
        idx = np.flatnonzero(~bad)
        ch = np.interp(np.arange(h.size), idx, np.cos(h[idx]))
        sh = np.interp(np.arange(h.size), idx, np.sin(h[idx]))
        h = np.arctan2(sh, ch)
    if h.size < 16 or fc >= 0.45 * fs:
        return np.unwrap(h)
    c = zero_phase_filter(np.cos(h), fs, high_hz=fc)
    s = zero_phase_filter(np.sin(h), fs, high_hz=fc)
    return np.unwrap(np.arctan2(s, c))


def _axis_on(ctx: HeadingContext) -> np.ndarray:
    if ctx.axis_device is not None:
        return np.broadcast_to(np.asarray(ctx.axis_device, dtype=np.float64), ctx.up.shape)
    return walking_axis_device(ctx.up)


class CompassSource:
    """The tilt-compensated compass alone, low-passed at ``config.compass_lowpass_hz`` (zero-phase)."""

    name = "compass"
    needs = (MAG,)

    def heading(self, ctx: HeadingContext) -> HeadingTrack:
        """Compass azimuth of the tracked axis on the pipeline's time base."""
        from pdr.frames import azimuth_of_device_axis_rad

        sel = select_magnetometer(ctx.trace, ctx.config, ctx.calibration, ctx.where)
        if sel is None:
            raise TraceError(f"{ctx.where}: heading source 'compass' expected a magnetometer stream, found none")
        mt, mv, kind, name = sel
        t, up = ctx.t_s, ctx.up
        mag = np.column_stack([np.interp(t, mt, mv[:, j]) for j in range(3)])
        axis = _axis_on(ctx)
        cal = ctx.calibration if kind == "mag_uncal" else None
        if cal is not None and cal.azimuth_input != "tilt":
            from pdr.heading.batch import axis_turn_rad

            comp = cal.heading_rad(mag, up * 9.80665) + axis_turn_rad(up, np.asarray(axis))
        else:
            m_cal = cal.apply(mag) if cal is not None else mag
            comp = azimuth_of_device_axis_rad(up, m_cal, axis)
        h = _circ_lowpass(comp, ctx.fs_hz, ctx.config.compass_lowpass_hz)
        off, label, decl, mn, _, _ = _reference(ctx)
        return HeadingTrack(t_s=t, heading_rad=h + off, reference=label, source=self.name, magnetometer=name,
                            declination_deg=decl, map_north_deg=mn)


class GyroSource:
    """The gyroscope alone: the heading turned through since the start, from ``initial_heading_deg``.

    Less the gyro yaw bias the heading filter would start from (``fusion.gyro_bias_deg_s``: a
    walker's profile's, or the configuration's own), its turn times the gyro scale
    (``fusion.gyro_scale``), as the filter's prediction takes them: ``ψ(t) = k sweep(t) − b (t − t₀)``.
    """

    name = "gyro"
    needs = (GYRO,)

    def heading(self, ctx: HeadingContext) -> HeadingTrack:
        """Integrated heading rate about the vertical, less the stated bias."""
        from pdr.motion.attitude import heading_sweep_rad

        if not ctx.trace.has(GYRO):
            raise TraceError(f"{ctx.where}: heading source 'gyro' expected a gyroscope stream, found none")
        gyro = ctx.trace[GYRO].interp(ctx.t_s)[:, :3]
        h = heading_sweep_rad(gyro, ctx.up, ctx.t_s) * ctx.config.fusion.turn_scale
        bias_deg_s = ctx.config.fusion.prior_bias_deg_s
        if bias_deg_s and ctx.t_s.size:
            h = h - math.radians(bias_deg_s) * (ctx.t_s - ctx.t_s[0])
        init = ctx.config.initial_heading_deg
        if init is None:
            return HeadingTrack(t_s=ctx.t_s, heading_rad=h, reference="relative", source=self.name)
        return HeadingTrack(t_s=ctx.t_s, heading_rad=h + math.radians(init), reference="given", source=self.name)


class OSRotationSource:
    """The phone's own fused attitude: Android's rotation vector (device → ENU, magnetic north)."""

    name = "os"
    needs = (ROTATION_VECTOR,)

    def heading(self, ctx: HeadingContext) -> HeadingTrack:
        """Azimuth of the tracked axis turned into the world by the rotation vector."""
        tr = ctx.trace
        if not tr.has(ROTATION_VECTOR):
            raise TraceError(f"{ctx.where}: heading source 'os' expected a rotation_vector stream, found none")
        s = tr[ROTATION_VECTOR]
        q = s.values
        x, y, z = q[:, 0], q[:, 1], q[:, 2]
        w = q[:, 3] if q.shape[1] >= 4 and np.all(np.isfinite(q[:, 3])) else np.sqrt(
            np.clip(1.0 - x * x - y * y - z * z, 0.0, None))  # Android may omit w (unit quaternion)
        # R (device → world): rows of the rotation matrix of the unit quaternion (w, x, y, z)
        r = np.stack([
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ], -2)
        up_dev = r[:, 2, :]  # world up in the device frame = third row of R
        axis = (np.broadcast_to(np.asarray(ctx.axis_device), up_dev.shape) if ctx.axis_device is not None
                else walking_axis_device(up_dev))
        v = np.einsum("nij,nj->ni", r, axis)
        h = np.unwrap(np.arctan2(v[:, 0], v[:, 1]))
        off, label, decl, mn, _, _ = _reference(ctx)
        return HeadingTrack(t_s=s.t_s, heading_rad=h + off, reference=label, source=self.name,
                            magnetometer="os", declination_deg=decl, map_north_deg=mn)


class OSFusedSource:
    """Rotation vector + an offset learned against the fused heading over ``window_s`` (:mod:`pdr.heading.os_fused`)."""

    needs = (ROTATION_VECTOR, GYRO, MAG)

    def __init__(self, window_s: float = _OFFSET_WINDOW_S, name: str = "os-fused") -> None:
        if not (window_s > 0):  # inf is allowed: one offset for the recording
            raise ConfigError(f"os-fused: expected a window > 0 s, found {window_s!r}")
        self.window_s = float(window_s)
        self.name = name

    def heading(self, ctx):  # noqa: ANN001, ANN201
        """The rotation vector's heading on its own clock plus the learned offset."""
        if not ctx.trace.has(ROTATION_VECTOR):
            raise TraceError(f"{ctx.where}: heading source {self.name!r} expected a rotation_vector stream "
                             "(the phone's own attitude), found none: use --heading fusion")
        fused = FusionSource().heading(ctx)
        rv = OSRotationSource().heading(ctx)
        t = rv.t_s
        h_fused = np.interp(t, fused.t_s, fused.heading_rad)
        diff = np.angle(np.exp(1j * (h_fused - rv.heading_rad)))
        sigma = None
        weight = np.ones_like(diff)
        if fused.accuracy_deg is not None:
            sigma = np.interp(t, fused.t_s, np.asarray(fused.accuracy_deg, dtype=np.float64))
            weight = 1.0 / np.maximum(sigma, _SIGMA_FLOOR_DEG) ** 2
        offset = np.unwrap(_windowed_mean(t, diff, weight, self.window_s))  # no 2π step near ±180°
        disturbed = None
        if fused.disturbed is not None:
            disturbed = np.interp(t, fused.t_s, np.asarray(fused.disturbed, dtype=np.float64)) > 0.5
        return HeadingTrack(
            t_s=t, heading_rad=rv.heading_rad + offset, reference=rv.reference, source=self.name,
            magnetometer=fused.magnetometer, accuracy_deg=sigma, disturbed=disturbed,
            declination_deg=rv.declination_deg, map_north_deg=rv.map_north_deg,
            accepted_fraction=fused.accepted_fraction, refiner=fused.refiner,
            info={**fused.info, "offset_window_s": self.window_s,
                  "offset_mean_deg": round(math.degrees(float(np.angle(np.mean(np.exp(1j * offset))))), 2)},
        )


def register_defaults(registry: Registry) -> None:
    """The built-in heading sources: fusion, compass, gyro, the phone's rotation vector (os) and os-fused."""
    for src in (FusionSource(), CompassSource(), GyroSource(), OSRotationSource(), OSFusedSource()):
        registry.add(src.name, src)
