"""The streaming heading provider: the causal heading stages in a row, sample by sample.

``HeadingProvider.update(t_s, acc=..., gyro=..., mag=..., mag_uncal=...)`` takes the phone's
samples as they come (each sensor at its own rate, up to ``reorder_window_s`` out of order) and
gives, per gyroscope sample, a :class:`HeadingEstimate`: the walking direction, the device
heading, a 1-σ accuracy, the north it is counted from and whether the field is disturbed. The
stages (DESIGN.md "Causal core, batch on top"; the maths of each in :mod:`pdr.heading_step`):

1. attitude: the gyro-aided tilt of :class:`pdr.motion.attitude.TiltFilter` (survives fast rotation),
   after the gyroscope bias of :class:`pdr.motion.attitude.GyroBias`;
2. calibration: a given :class:`pdr.calibration.MagCalibration` applied to ``mag_uncal``
   (``mag`` is the OS-calibrated field and is used as it is), its hard iron refined while
   walking (:class:`pdr.calibration.online.HardIronRefiner`);
3. compass + field check: tilt-compensated azimuth of the walking axis
   (:func:`pdr.frames.walking_axis_device`), strength and dip checked against the World Magnetic
   Model, the calibration's own field, or the running median where those disagree;
4. heading filter: the Kalman filter of :class:`pdr.heading.fusion.HeadingFilter` (heading and gyro bias)
   at nodes every ``fusion.dt_s``; between nodes the heading follows the gyroscope;
5. reference: magnetic → true (declination at ``place``) → grid (a floor plan's
   ``map_north_deg``), :class:`pdr.heading.reference.HeadingReference`.

:func:`pdr.heading.batch.replay_heading` runs the very same step over a whole recording: the
stages are written once, as compiled functions over arrays (:mod:`pdr.heading_step`); ``update``
is one compiled call, the batch one compiled loop over the recording's merged events, so batch
without smoothing equals streaming exactly; ``smooth=True`` adds a Rauch–Tung–Striebel pass over
the nodes for offline tracks. With ``NUMBA_DISABLE_JIT=1`` the same functions run as plain
Python (slow, readable, same numbers).

Event order: samples are processed in time order; equal times go gyroscope, accelerometer,
magnetometer, then arrival order (a gyroscope sample closes the interval that ends at its time, so
an accelerometer sample of the same time meets the tilt of its own instant).
"""

from __future__ import annotations

import datetime as _dt
import math
from dataclasses import dataclass, field

import numpy as np

from pdr.calibration.online import HardIronRefiner, RefineConfig
from pdr.errors import ConfigError, PdrInputError
from pdr.heading.fusion import FusionConfig
from pdr.heading.heading_estimate import HeadingEstimate
from pdr.heading.provider_inputs import (
    REAL_TYPES,
    calibration_arg,
    check_sample_arguments,
    expected_field,
    floorplan_arg,
    resolve_reference,
    show_value,
)
from pdr.heading.provider_step import compiled_entry, pack_parameters
from pdr.motion.attitude import GyroBiasConfig, TiltConfig

__all__ = ["ProviderConfig", "HeadingEstimate", "HeadingProvider", "resolve_reference",
           "ACC", "GYRO", "MAG", "MAG_UNCAL"]

ACC, GYRO, MAG, MAG_UNCAL = 0, 1, 2, 3  # event kinds (as pdr.heading_step; equal times: its TIE_ORDER)
_KINDS = {"acc": ACC, "gyro": GYRO, "mag": MAG, "mag_uncal": MAG_UNCAL}
_tuple = tuple.__new__  # a HeadingEstimate from its seven values, past NamedTuple's __new__


@dataclass(frozen=True)
class ProviderConfig:
    """Options of the heading provider (and of the pipeline's fused heading).

    Attributes
    ----------
    tilt : TiltConfig
    gyro_bias : GyroBiasConfig or None
        The gyroscope bias learnt from still moments (:class:`pdr.motion.attitude.GyroBias`); None: off.
    refine : RefineConfig or None
        The hard iron of a raw magnetometer (``mag_uncal``) refined while walking
        (:class:`pdr.calibration.online.HardIronRefiner`, starting from the calibration's ``h``);
        None: the calibration as given. Not for 2-D calibrations.
    fusion : FusionConfig
        The heading filter and the field-check bands (``max_field_dev_ut``, ``max_dip_dev_deg``).
    reorder_window_s : float
        Samples may arrive this late (s); each is held that long, then processed in time order
        (equal times: gyroscope, accelerometer, magnetometer). A sample later than that is dropped and
        counted (``HeadingProvider.late_samples``). With 0, samples are processed as they arrive: push
        the gyroscope's sample of a time before the accelerometer's (``update`` with both does).
    warmup_samples : int
        Magnetometer samples before the running field medians may overrule the model's.
    when_utc : datetime or None
        Date of the magnetic model (declination, expected field); None: today (UTC).
    declination_deg : float or None
        A declination to use instead of the model's (east positive).
    map_north_deg : float or None
        True azimuth of the map's +y axis (overrides the floor plan's): headings become ``grid``.
    heading_offset_deg : float
        Added to every heading, deg clockwise (a holding offset).
    apply_declination : bool
        False: no declination even where a place is known (the heading stays magnetic, or the map
        heading takes magnetic north for true north).
    axis_device : (3,) float or None
        Track the azimuth of this fixed device axis instead of the walking direction of a phone
        held in front (:func:`pdr.frames.walking_axis_device`): the pocket carry's reference axis.
    magnetometer : {"auto", "os", "raw"}
        Which magnetometer stream the compass reads (the two are never mixed): ``os`` the
        OS-calibrated ``mag`` samples, ``raw`` the ``mag_uncal`` samples (calibrated and refined
        here); ``auto``: ``raw`` when a calibration is given, else ``mag``, and ``mag_uncal``
        only until the first ``mag`` sample arrives.
    max_gap_s : float
        Samples more than this far ahead of the newest one (a pause) start a new session: every
        stage starts again (``HeadingProvider.sessions`` counts them), rather than the filter
        stepping through every empty node of the gap. Fewer than three such samples followed by
        the stream going on where it was are strays (a corrupt timestamp): dropped and counted in
        ``HeadingProvider.stray_samples``.
    """

    tilt: TiltConfig = field(default_factory=TiltConfig)
    gyro_bias: GyroBiasConfig | None = field(default_factory=GyroBiasConfig)
    refine: RefineConfig | None = field(default_factory=RefineConfig)
    fusion: FusionConfig = field(default_factory=lambda: FusionConfig(smooth=False))
    reorder_window_s: float = 0.05
    warmup_samples: int = 500
    when_utc: _dt.datetime | None = None
    declination_deg: float | None = None
    map_north_deg: float | None = None
    heading_offset_deg: float = 0.0
    apply_declination: bool = True
    axis_device: tuple[float, float, float] | None = None
    magnetometer: str = "auto"
    max_gap_s: float = 600.0

    def __post_init__(self) -> None:
        if self.magnetometer not in ("auto", "os", "raw"):
            raise ConfigError(f"provider.magnetometer: expected auto, os or raw, found {self.magnetometer!r}")
        if self.axis_device is not None:
            a = tuple(float(v) for v in self.axis_device)
            if len(a) != 3 or not all(math.isfinite(v) for v in a) or math.hypot(*a) == 0.0:
                raise ConfigError(f"provider.axis_device: expected a non-zero device axis (x, y, z), found {a!r}")
            n = math.hypot(*a)
            object.__setattr__(self, "axis_device", (a[0] / n, a[1] / n, a[2] / n))
        if not (math.isfinite(self.max_gap_s) and self.max_gap_s >= 1.0):
            raise ConfigError(f"provider.max_gap_s: expected at least 1 s, found {self.max_gap_s}")
        if not (math.isfinite(self.reorder_window_s) and 0.0 <= self.reorder_window_s <= 5.0):
            raise ConfigError(f"provider.reorder_window_s: expected 0..5 s, found {self.reorder_window_s}")
        for name in ("declination_deg", "map_north_deg", "heading_offset_deg"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and -360.0 <= v <= 360.0):
                raise ConfigError(f"provider.{name}: expected a finite angle in -360..360 deg, found {v}")


def _capacity(window_s: float) -> int:
    """Rows of the reorder buffer to start with: the window of four sensors at 200 Hz (it grows when full)."""
    return 64 + int(4 * 200 * window_s)


class HeadingProvider:
    """Heading of a walking phone, sample by sample (module docstring).

    Parameters
    ----------
    config : ProviderConfig, optional
    place : (lat_deg, lon_deg), optional
        Where the phone is: the declination (headings ``true``) and the expected field.
    calibration : MagCalibration, str or path, optional
        Applied to ``mag_uncal`` samples (a raw magnetometer); ``mag`` samples are taken as
        OS-calibrated and used as they are. A ``*.json`` path is a saved calibration (``pdr
        calibrate``); another path is a calibration recording, fitted here with ``auto`` on the
        data made for it (:func:`pdr.calibration.fit_method`: a tumble, else a flat turn, else the
        whole recording), refused with :class:`~pdr.errors.ConfigError` when its checks fail. A
        3-D fit's own field strength and dip are the reference of the field check.
    floorplan : FloorPlan, str or path, optional
        Its ``map_north_deg`` turns headings into the map's grid (reference ``grid``); a
        georeferenced plan also gives the place when ``place`` is not given. A path is read with
        :func:`pdr.floorplan.load_floorplan`.

    Attributes
    ----------
    calibration : MagCalibration or None
        The calibration given.
    field_source : str
        Reference of the field check at the start: ``wmm``, ``calibration`` or ``running``.

    Examples
    --------
    A phone lying flat, still, its top edge pointing magnetic east:

    >>> p = HeadingProvider(config=ProviderConfig(reorder_window_s=0.0))
    >>> for i in range(200):
    ...     t = i * 0.01
    ...     _ = p.update(t, acc=(0.0, 0.0, 9.81), mag=(-20.0, 0.0, -40.0))
    ...     est = p.update(t, gyro=(0.0, 0.0, 0.0))
    >>> round(est.heading_deg, 6), est.reference
    (90.0, 'magnetic')

    Memory is bounded: the state is a few thousand numbers (two small histograms, the refiner's
    bins) and the reorder buffer (``reorder_window_s`` of samples). Each ``update`` is one call of
    the compiled :func:`pdr.heading_step.provider_call`.
    """

    def __init__(self, config: ProviderConfig | None = None, *, place=None, calibration=None,  # noqa: ANN001
                 floorplan=None) -> None:
        from pdr import heading_step as step

        self.config = cfg = config or ProviderConfig()
        if place is not None:
            lat, lon = (float(v) for v in place)
            if not (math.isfinite(lat) and math.isfinite(lon) and -90 <= lat <= 90 and -180 <= lon <= 180):
                raise ConfigError(f"place: expected (lat, lon) in degrees, found {place!r}")
        calibration = calibration_arg(calibration)
        floorplan = floorplan_arg(floorplan)
        self._no_gyro_since: float | None | bool = None  # False once a gyroscope sample came
        self._dropped = 0  # samples dropped at a full reorder buffer (MAX_PENDING)
        self.reference, label, mb, md = resolve_reference(cfg, place, floorplan)
        exp_b, self.field_source = expected_field(calibration, mb)
        md_is_model = True  # the dip, where known, is the World Magnetic Model's
        if self.field_source == "calibration" and calibration.quality is not None and (
                calibration.quality.dip_deg is not None and math.isfinite(calibration.quality.dip_deg)):
            md = float(calibration.quality.dip_deg)  # the accepted fit's own dip, not the model's
            md_is_model = False
        if calibration is not None and calibration.azimuth_input != "tilt":
            exp_b, md = None, None  # a 2-D calibration: its horizontal field, checked against its running median
            self.field_source = "running"
        off = math.radians(self.reference.offset_from_magnetic_deg(label) + cfg.heading_offset_deg)
        self.calibration = calibration
        self._label = label
        # by R_CAL (step.CAL_OS 0, CAL_REFINED 1, CAL_GIVEN 2): a tuple, indexed by the int the compiled call returns
        self._names = ("os", "refined:gyro-hard-iron", "none" if calibration is None else f"calibration:{calibration.method}")
        self._step = step
        # the compiled call's one array: parameters + state (+ room for a third and fourth sample), then the
        # reorder buffer and its rows (it grows); _par, _st and _rows are views of it
        self._buf = step.provider_buffer(_capacity(cfg.reorder_window_s))
        self._views()
        self._par[:] = pack_parameters(step, cfg, calibration, off, exp_b, md, md_is_model)
        self._refine = bool(self._par[step.P_REF_ON])  # False: the refinement compiled out
        self._refiner = None
        if self._refine:
            self._refiner = HardIronRefiner(cfg.refine, None if calibration is None else calibration.hard_iron_ut,
                                            state=self._st[step.O_RF:step.O_RF + step.N_RF])
        step.intake_reset(self._par, self._st)
        self._call = self._first_call

    def _views(self) -> None:
        """The parameter, state and row views of the one buffer (again after it grows)."""
        step, buf = self._step, self._buf
        self._par = buf[:step.N_PAR]
        self._st = buf[step.N_PAR:step.N_PAR + step.N_ST]
        self._rows = step.provider_rows(buf)
        self._out_at = (self._rows.shape[0] - step.OUT_SLACK) // 2  # the rows written begin after the reorder buffer

    def step_parameters(self) -> np.ndarray:
        """A copy of the step's parameter vector (:mod:`pdr.heading_step` layout), for a batch run of the same step."""
        return self._par.copy()

    def step_state(self) -> np.ndarray:
        """The step's state vector itself (live: what :meth:`update` and the batch advance)."""
        return self._st

    @property
    def refiner(self) -> HardIronRefiner | None:
        """The online hard-iron refinement of a raw magnetometer (None when off); a live view of the step's state."""
        return self._refiner

    def calibration_in_use(self):  # noqa: ANN201
        """The raw magnetometer's calibration now: the given one with the refined ``h`` (None: none)."""
        from pdr.calibration import MagCalibration

        step, ref = self._step, self._refiner
        refined = ref is not None and ref.accepted > 0
        if self.calibration is None and not refined:
            return None
        method = "gyro-hard-iron-online" if refined else self.calibration.method
        h = self._st[step.O_CO + step.CO_H:step.O_CO + step.CO_H + 3].copy()
        s = self._par[step.P_S:step.P_S + 9].reshape(3, 3).copy()
        return MagCalibration(method=method, hard_iron_ut=h, soft_iron=s)

    @property
    def heading_reference(self) -> str:
        """The north of every estimate: ``magnetic``, ``true`` or ``grid``."""
        return self._label

    def reset(self) -> None:
        """Start again (a new recording): every stage's state and the reorder buffer are cleared."""
        self._step.intake_reset(self._par, self._st)

    def _count(self, i: int) -> int:
        return int(self._st[self._step.O_IN + i])

    @property
    def late_samples(self) -> int:
        """Samples dropped as later than the reorder window."""
        return self._count(self._step.IN_LATE)

    @property
    def sessions(self) -> int:
        """Sessions so far (a pause over ``max_gap_s`` starts one)."""
        return self._count(self._step.IN_SESSIONS)

    @property
    def stray_samples(self) -> int:
        """Samples dropped as strays (a few far ahead of the stream, which then went on where it was)."""
        return self._count(self._step.IN_STRAYS)

    @property
    def pending_samples(self) -> int:
        """Samples held in the reorder buffer (and held beyond a long gap), not processed yet."""
        return self._count(self._step.IN_QN) + self._count(self._step.IN_N_JUMP)

    @property
    def released_until_s(self) -> float:
        """Time of the last sample processed (−inf before any): a sample older than this is late and dropped."""
        return float(self._st[self._step.O_IN + self._step.IN_RELEASED])

    #: Most samples the reorder buffer holds (by count; by time it holds ``reorder_window_s``): a
    #: stuck clock or a flood within one window fills it to this and no further, about 2.5 MB (a
    #: flood's out-of-order inserts cost O(n²) up to it: about 0.5 s); the samples beyond are
    #: dropped and counted (:attr:`dropped_samples`).
    MAX_PENDING = 1 << 14

    def _grow(self) -> bool:
        """The reorder buffer is full: twice the room, the held samples moved to its front; False at MAX_PENDING."""
        step = self._step
        qh, qn, cap = self._count(step.IN_QH), self._count(step.IN_QN), self._out_at
        if cap >= self.MAX_PENDING:
            return False
        buf = step.provider_buffer(min(2 * cap, self.MAX_PENDING))
        buf[:step.N_HEAD] = self._buf[:step.N_HEAD]
        rows = step.provider_rows(buf)
        rows[:qn] = self._rows[qh:qh + qn]
        self._buf = buf
        self._views()
        self._st[step.O_IN + step.IN_QH] = 0.0
        if self._refiner is not None:  # the refiner views the state block: the new one
            self._refiner.state = self._st[step.O_RF:step.O_RF + step.N_RF]
        return True

    @property
    def dropped_samples(self) -> int:
        """Samples dropped because the reorder buffer held :data:`MAX_PENDING` (a stuck clock, a flood)."""
        return self._dropped

    def _failed(self, n: int, t_s: float, samples: dict | None = None) -> bool:
        """A call refused (n < 0): raise for bad input; grow the buffer and True (call again), or False (dropped)."""
        if n == -2:
            raise PdrInputError(f"t_s: expected a finite time in seconds, found {t_s!r}")
        if n <= -3:
            kind = ("acc", "gyro", "mag", "mag_uncal")[-3 - n]
            unit = ("m/s²", "rad/s", "µT", "µT")[-3 - n]
            raise PdrInputError(f"{kind}: expected three finite numbers with |(x, y, z)| <= "
                                f"{self._step.SAMPLE_LIMITS[-3 - n]:g} {unit}, found {show_value((samples or {}).get(kind))}")
        if self._grow():
            return True
        self._dropped += 1
        return False

    def _first_call(self, *args):  # noqa: ANN002, ANN202
        self._call = compiled_entry(self._step, self._refine)  # the compiled step loaded on first use (replay_heading never needs it)
        return self._call(*args)

    def _estimates(self, n: int) -> list[HeadingEstimate]:
        """The first ``n`` rows of the last call as estimates."""
        label, names, at = self._label, self._names, self._out_at
        return [_tuple(HeadingEstimate, (t, h, d, acc, label, dist != 0.0, names[int(cal)]))
                for t, h, d, acc, dist, cal in self._rows[at:at + n, :self._step.N_ESTIMATE].tolist()]

    def _calls(self, t_s: float, mask: int, a0, a1, a2, b0=0.0, b1=0.0, b2=0.0, samples=None) -> int:  # noqa: ANN001
        """The compiled call, again with a larger buffer while it is full; its rows written (≥ 0, 0 when dropped)."""
        while True:
            n = self._call(self._buf, t_s, mask, a0, a1, a2, b0, b1, b2)[0]
            if n >= 0:
                return n
            if not self._failed(n, t_s, samples):
                return 0

    def _pack(self, acc, gyro, mag, mag_uncal) -> tuple:  # noqa: ANN001
        """The compiled call's sample arguments for any set of sensors: (mask, first three, second three).

        A third and fourth sample go into the extra room of the buffer. Raises TypeError when a
        value is not of :data:`REAL_TYPES` (``update`` then says which).
        """
        mask, vals = 0, []
        for bit, v in ((1, acc), (2, gyro), (4, mag), (8, mag_uncal)):
            if v is not None:
                x, y, z = v
                mask |= bit
                vals += (x, y, z)
        if not all(type(v) in REAL_TYPES for v in vals):
            raise TypeError  # a third or fourth sample goes through numpy, which would take "1.5" or True
        if len(vals) < 6:
            vals += [0.0] * (6 - len(vals))
        elif len(vals) > 6:
            e = self._step.N_PAR + self._step.N_ST
            self._buf[e:e + len(vals) - 6] = vals[6:]
        return (mask, *vals[:6])

    def push(self, t_s: float, kind: str, xyz) -> list[HeadingEstimate]:  # noqa: ANN001
        """One sample of one sensor (``acc``, ``gyro``, ``mag``, ``mag_uncal``); every estimate it releases."""
        k = _KINDS.get(kind)
        if k is None:
            raise ConfigError(f"sample type: expected one of {', '.join(_KINDS)}, found {kind!r}")
        try:
            x, y, z = xyz
            r = REAL_TYPES
            if not (type(t_s) in r and type(x) in r and type(y) in r and type(z) in r):
                raise TypeError
            return self._estimates(self._calls(t_s, 1 << k, x, y, z, samples={kind: xyz}))
        except PdrInputError:
            raise
        except (TypeError, ValueError):
            check_sample_arguments(t_s, {kind: xyz})
            return self.push(float(t_s), kind, tuple(float(v) for v in xyz))

    #: Seconds of samples without a gyroscope sample after which :meth:`update` refuses.
    NO_GYRO_S = 2.0

    def _check_gyroscope(self, t_s: float) -> None:
        """No gyroscope yet: remember when the samples began; refuse after ``NO_GYRO_S`` of them."""
        if self._no_gyro_since is None:
            self._no_gyro_since = float(t_s)
        elif float(t_s) - self._no_gyro_since > self.NO_GYRO_S:
            raise ConfigError(
                f"HeadingProvider.update: expected gyroscope samples (update(t_s, gyro=(x, y, z))), found "
                f"{float(t_s) - self._no_gyro_since:.1f} s of samples with none: the heading is the gyroscope fused "
                "with the compass, one estimate per gyroscope sample (for the compass alone: pdr track --heading "
                "compass, or pdr.heading.compass)")

    def update(self, t_s: float, *, acc=None, gyro=None, mag=None, mag_uncal=None) -> HeadingEstimate | None:  # noqa: ANN001
        """Samples taken at ``t_s`` (any subset of the sensors); the newest estimate released, or None.

        Parameters
        ----------
        t_s : float
            Sample time, s (any clock, the same for every sensor).
        acc : (3,) m/s², specific force with gravity; gyro : (3,) rad/s; mag : (3,) µT, OS-calibrated;
        mag_uncal : (3,) µT, raw. All in the Android device frame.

        Returns
        -------
        HeadingEstimate or None
            None until an accelerometer and a magnetometer sample have been seen, and when the
            call released no gyroscope sample (use :meth:`push` to get every estimate).

        Raises
        ------
        ConfigError
            ``NO_GYRO_S`` seconds of samples and not one gyroscope sample among them: the heading is
            the gyroscope fused with the compass, an estimate comes with each gyroscope sample, so
            without one there would be none, ever (for a compass alone, ``pdr track --heading compass``
            or :func:`pdr.heading.compass.compass_heading_rad`).
        """
        try:
            if self._no_gyro_since is not False:
                if gyro is not None:
                    self._no_gyro_since = False
                else:
                    self._check_gyroscope(t_s)
            # the usual calls (acc + gyro, one sensor) unpacked here; any other set by _pack. Every value
            # checked: the compiled entry would turn "1.5" or True into a number (the zeros put here need not be)
            r = REAL_TYPES
            if mag is None and mag_uncal is None and (acc is not None or gyro is not None):
                if acc is not None and gyro is not None:
                    mask, (a0, a1, a2), (b0, b1, b2) = 3, acc, gyro
                    ok = type(b0) in r and type(b1) in r and type(b2) in r
                else:
                    mask, (a0, a1, a2) = (1, acc) if gyro is None else (2, gyro)
                    b0 = b1 = b2 = 0.0
                    ok = True
            elif acc is None and gyro is None and (mag is None) != (mag_uncal is None):
                mask, (a0, a1, a2) = (4, mag) if mag is not None else (8, mag_uncal)
                b0 = b1 = b2 = 0.0
                ok = True
            else:
                mask, a0, a1, a2, b0, b1, b2 = self._pack(acc, gyro, mag, mag_uncal)
                ok = True  # _pack checked them
            if not (ok and type(t_s) in r and type(a0) in r and type(a1) in r and type(a2) in r):
                raise TypeError  # said below, argument by argument
            n, t, h, d, acc_deg, dist, cal = self._call(self._buf, t_s, mask, a0, a1, a2, b0, b1, b2)
        except PdrInputError:
            raise
        except (TypeError, ValueError):  # a string, a bool, not three values: which argument, said
            samples = {"acc": acc, "gyro": gyro, "mag": mag, "mag_uncal": mag_uncal}
            check_sample_arguments(t_s, samples)
            # real numbers of other types (np.float16, a 3-element array...): as floats
            return self.update(float(t_s), **{k: None if v is None else tuple(float(x) for x in v)
                                               for k, v in samples.items()})
        if n <= 0:
            if n == 0:
                return None
            if not self._failed(n, t_s, {"acc": acc, "gyro": gyro, "mag": mag, "mag_uncal": mag_uncal}):
                return None
            n = self._calls(t_s, mask, a0, a1, a2, b0, b1, b2)  # with room now
            return self._estimates(n)[-1] if n else None
        # the newest estimate (the compiled call returns it)
        return _tuple(HeadingEstimate, (t, h, d, acc_deg, self._label, dist, self._names[cal]))

    def flush(self) -> list[HeadingEstimate]:
        """End of input: process what the reorder buffer still holds (held strays are dropped)."""
        return self._estimates(self._calls(0.0, 16, 0.0, 0.0, 0.0))
