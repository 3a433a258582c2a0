"""The streaming heading provider: the causal heading stages in a row, sample by sample.

``HeadingProvider.update(t_s, acc=..., gyro=..., mag=..., mag_uncal=...)`` takes the phone's
samples as they come (each sensor at its own rate, up to ``reorder_window_s`` out of order) and
gives, per gyroscope sample, a :class:`HeadingEstimate`: the walking direction, the device
heading, a 1-σ accuracy, the north it is counted from and whether the field is disturbed. The
stages (each an object with state, DESIGN.md "Causal core, batch on top"):

1. attitude: :class:`pdr.attitude.TiltFilter` (gyro-aided gravity, survives fast rotation);
2. calibration: a given :class:`pdr.calibration.MagCalibration` applied to ``mag_uncal``
   (``mag`` is the OS-calibrated field and is used as it is);
3. compass + field check: tilt-compensated azimuth of the walking axis
   (:func:`pdr.frames.walking_axis_device`), :class:`pdr.compass.FieldCheck` against the World
   Magnetic Model, the calibration's own field, or the running median where those disagree;
4. heading filter: :class:`pdr.fusion.HeadingFilter` (Kalman over heading and gyro bias) at
   nodes every ``fusion.dt_s``; between nodes the heading follows the gyroscope;
5. reference: magnetic → true (declination at ``place``) → grid (a floor plan's
   ``map_north_deg``), :class:`pdr.reference.HeadingReference`.

:func:`pdr.provider_batch.replay_heading` runs the very same stages over a whole recording, vectorized where that
gives the same numbers (the tilt as a blocked affine scan, the compass and the field check over
samples; the filter node by node through the same :class:`~pdr.fusion.HeadingFilter`), so that
batch without smoothing equals streaming to 1e-9° (measured ~1e-11°); ``smooth=True`` adds a Rauch–Tung–Striebel
pass over the nodes for offline tracks.

Event order: samples are processed in time order; equal times go accelerometer, gyroscope,
magnetometer, then arrival order.
"""

from __future__ import annotations

import datetime as _dt
import heapq
import math
from dataclasses import dataclass, field

import numpy as np

from pdr.attitude import GyroBias, GyroBiasConfig, TiltConfig, TiltFilter
from pdr.calibration.online import HardIronRefiner, RefineConfig
from pdr.compass import FieldCheck
from pdr.errors import ConfigError
from pdr.frames import UPRIGHT_BLEND_END_DEG, UPRIGHT_BLEND_START_DEG, azimuth_from_horizontal_rad
from pdr.fusion import FusionConfig, HeadingFilter
from pdr.reference import HeadingReference

__all__ = ["ProviderConfig", "HeadingEstimate", "HeadingProvider", "resolve_reference",
           "ACC", "GYRO", "MAG", "MAG_UNCAL"]

ACC, GYRO, MAG, MAG_UNCAL = 0, 1, 2, 3  # event kinds; also the order of equal times
_KINDS = {"acc": ACC, "gyro": GYRO, "mag": MAG, "mag_uncal": MAG_UNCAL}
_TWO_PI = 2.0 * math.pi
_FIRST_GUESS_VAR = math.radians(90.0) ** 2  # variance of a first north from a refused compass
_SESSION_CONFIRM = 3  # samples beyond a long gap that start a new session (fewer: strays, dropped)
_B0 = math.radians(UPRIGHT_BLEND_START_DEG)
_BW = math.radians(UPRIGHT_BLEND_END_DEG - UPRIGHT_BLEND_START_DEG)
_SIN_B0 = math.sin(_B0)


@dataclass(frozen=True)
class ProviderConfig:
    """Options of the heading provider (and of the pipeline's fused heading).

    Attributes
    ----------
    tilt : TiltConfig
    gyro_bias : GyroBiasConfig or None
        The gyroscope bias learnt from still moments (:class:`pdr.attitude.GyroBias`); None: off.
    refine : RefineConfig or None
        The hard iron of a raw magnetometer (``mag_uncal``) refined while walking
        (:class:`pdr.calibration.online.HardIronRefiner`, starting from the calibration's ``h``);
        None: the calibration as given. Not for 2-D calibrations.
    fusion : FusionConfig
        The heading filter and the field-check bands (``max_field_dev_ut``, ``max_dip_dev_deg``).
    reorder_window_s : float
        Samples may arrive this late (s); each is held that long, then processed in time order.
        A sample later than that is dropped and counted (``HeadingProvider.late_samples``).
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


@dataclass(frozen=True)
class HeadingEstimate:
    """One heading estimate (per gyroscope sample).

    Attributes
    ----------
    t_s : float
        Time of the gyroscope sample, s (the input's clock).
    heading_deg : float
        Walking direction, degrees clockwise from ``reference`` north, [0, 360).
    device_heading_deg : float
        Azimuth of device +y (Android ``getOrientation``'s azimuth), same north, [0, 360).
    accuracy_deg : float
        1-σ of the heading, deg (180 before any undisturbed compass measurement).
    reference : str
        ``magnetic``, ``true`` (a place known) or ``grid`` (a map north known).
    disturbed : bool
        The latest magnetometer sample failed the field check, or the latest compass
        measurement was refused by the filter's gate.
    calibration : str
        The magnetometer calibration in use: ``os`` (the OS-calibrated ``mag``), ``none`` (raw,
        uncorrected), or ``calibration:<method>``.
    """

    t_s: float
    heading_deg: float
    device_heading_deg: float
    accuracy_deg: float
    reference: str
    disturbed: bool
    calibration: str

    def to_dict(self) -> dict:
        """The ``pdr stream`` output line."""
        return {"t_s": self.t_s, "heading_deg": self.heading_deg, "device_heading_deg": self.device_heading_deg,
                "accuracy_deg": self.accuracy_deg, "heading_reference": self.reference,
                "disturbed": self.disturbed}


def resolve_reference(cfg: ProviderConfig, place, floorplan):  # noqa: ANN001, ANN202
    """(HeadingReference, reference label, expected total µT or None, expected dip deg or None)."""
    field_b = field_d = None
    decl = cfg.declination_deg
    source = "user" if decl is not None else "none"
    if place is None and floorplan is not None and getattr(floorplan, "georeferenced", False):
        place = (float(floorplan.origin_lat_deg), float(floorplan.origin_lon_deg))
    if place is not None:
        from pdr.geomag import earth_field

        when = cfg.when_utc or _dt.datetime.now(_dt.timezone.utc)
        ef = earth_field(float(place[0]), float(place[1]), when, allow_outside=True)
        field_b, field_d = ef.total_ut, ef.inclination_deg
        if decl is None and cfg.apply_declination:
            decl, source = ef.declination_deg, ef.model
    mn = cfg.map_north_deg
    if mn is None and floorplan is not None:
        mn = float(floorplan.map_north_deg)
    ref = HeadingReference(declination_deg=0.0 if decl is None else float(decl), map_north_deg=mn, source=source)
    label = "grid" if mn is not None else ("true" if decl is not None else "magnetic")
    return ref, label, field_b, field_d


def _expected_field(calibration, model_b):  # noqa: ANN001, ANN202
    """The calibration's own fitted field (3-D methods) where it is known, else the model's."""
    if calibration is not None and calibration.azimuth_input == "tilt" and math.isfinite(calibration.field_ut) and (
        calibration.method not in ("none", "os")
    ):
        return float(calibration.field_ut), "calibration"
    return model_b, "wmm" if model_b is not None else "running"


class _Core:
    """The stages over one time-ordered event stream (shared by the provider; mirrored by replay)."""

    def __init__(self, cfg: ProviderConfig, calibration, ref_offset_rad: float, label: str,
                 exp_b: float | None, exp_d: float | None) -> None:
        self.cfg = cfg
        self.cal = calibration
        self.two_d = calibration is not None and calibration.azimuth_input != "tilt"
        self.h0 = [0.0, 0.0, 0.0] if calibration is None else [float(v) for v in calibration.hard_iron_ut]
        self.s = ([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] if calibration is None
                  else [[float(v) for v in row] for row in calibration.soft_iron])
        self.refiner = (HardIronRefiner(cfg.refine, None if calibration is None else calibration.hard_iron_ut)
                        if cfg.refine is not None and not self.two_d else None)
        self.off = ref_offset_rad
        self.label = label
        self.fixed_axis = cfg.axis_device
        self.cal_name = "none" if calibration is None else f"calibration:{calibration.method}"
        self.use_raw = cfg.magnetometer == "raw" or (cfg.magnetometer == "auto" and calibration is not None)
        self.tilt = TiltFilter(cfg.tilt)
        self.bias = GyroBias(cfg.gyro_bias) if cfg.gyro_bias is not None else None
        self.kf = HeadingFilter(cfg.fusion)
        self.check = FieldCheck(cfg.fusion.max_field_dev_ut, cfg.fusion.max_dip_dev_deg, exp_b, exp_d,
                                cfg.warmup_samples)
        self.dt = float(cfg.fusion.dt_s)
        self.min_frac = max(float(cfg.fusion.min_accept_fraction), 1e-9)
        self.sig_c2 = math.radians(cfg.fusion.sigma_compass_deg) ** 2
        self.tumble_w = float(cfg.fusion.tumble_rate_radps)
        self.tumble_k2 = float(cfg.fusion.tumble_sigma_per_rad) ** 2
        self.reset()

    def reset(self) -> None:
        self.tilt.reset()
        self.h = list(self.h0)
        self.w_last = (0.0, 0.0, 0.0)
        if self.refiner is not None:
            self.refiner.reset()
        if self.bias is not None:
            self.bias.reset()
        self.kf.reset()
        self.check.reset()
        self.G = 0.0  # gyro heading integral, rad
        self.t0 = None  # node origin (first gyroscope sample after the first accelerometer one)
        self.node = 0
        self.node_end = math.inf
        self.G_node = 0.0  # G at the last closed node
        self.t_node = 0.0
        self.cs = self.sn = 0.0
        self.cs_all = self.sn_all = 0.0
        self.n_mag = self.n_ok = self.n_fin = 0
        self.tumble = 0.0
        self.have_mag = False
        self.saw_os = False
        self.mag_os = False
        self._a1 = (0.0, 1.0, 0.0)
        self.mag_bad = False

    # --- nodes --------------------------------------------------------------------------------
    def _close_nodes(self, t: float) -> None:
        while t > self.node_end:
            kf = self.kf
            du = self.G - self.G_node
            kf.predict(du, self.dt, self.tumble_k2 * self.tumble * self.tumble)
            frac = self.n_ok / self.n_mag if self.n_mag else 0.0
            if self.n_ok and frac >= self.min_frac:
                z = math.atan2(self.sn, self.cs) + self.G
                kf.update(z, _meas_var(self.sig_c2, frac, self.cs, self.sn, self.n_ok), self.dt)
            elif not kf.initialized and self.n_fin:
                # no north yet and the field check refuses: a first guess from the compass anyway
                z = math.atan2(self.sn_all, self.cs_all) + self.G
                kf.update(z, _FIRST_GUESS_VAR, self.dt)
                kf.no_update()
            else:
                kf.no_update()
            self.check.close_interval()
            self.G_node, self.t_node = self.G, self.node_end
            self.node += 1
            self.node_end = self.t0 + (self.node + 1) * self.dt
            self.cs = self.sn = 0.0
            self.cs_all = self.sn_all = 0.0
            self.n_mag = self.n_ok = self.n_fin = 0
            self.tumble = 0.0

    # --- events -------------------------------------------------------------------------------
    def event(self, kind: int, t: float, x: float, y: float, z: float) -> HeadingEstimate | None:
        if kind <= GYRO and (x + y + z) * 0.0 != 0.0:
            return None  # a NaN or infinite accelerometer / gyroscope sample is left out (it would stay)
        if t > self.node_end:
            self._close_nodes(t)
        tilt = self.tilt
        if kind == ACC:
            tilt.correct(t, x, y, z)
            if self.bias is not None:
                self.bias.acc_dev = tilt.acc_dev  # the same | |a| − g |, computed once
            return None
        if kind == GYRO:
            if self.bias is not None:
                x, y, z = self.bias.correct(t, x, y, z)
            self.w_last = (x, y, z)
            ready = tilt.ready and self.t0 is not None
            if ready:
                gx, gy, gz = tilt.gx, tilt.gy, tilt.gz
                inv = 1.0 / math.sqrt(gx * gx + gy * gy + gz * gz)
                px, py, pz = gx * inv, gy * inv, gz * inv  # up before this sample's turn
            dt = tilt.predict(t, x, y, z)
            if not tilt.ready:
                return None
            gx, gy, gz = tilt.gx, tilt.gy, tilt.gz
            inv = 1.0 / math.sqrt(gx * gx + gy * gy + gz * gz)
            ux, uy, uz = gx * inv, gy * inv, gz * inv
            if not ready:
                self.t0, self.t_node = t, t
                self.node_end = t + self.dt
            else:
                self.G += self._axis_turned(px, py, pz, ux, uy, uz, x, y, z, dt)
                if self.tumble_k2 > 0.0:
                    wv = x * px + y * py + z * pz
                    wh = math.sqrt(max(x * x + y * y + z * z - wv * wv, 0.0))  # rate about horizontal axes
                    if wh > self.tumble_w:
                        self.tumble += (wh - self.tumble_w) * dt
            if not self.have_mag:
                return None
            return self._estimate(t, ux, uy, uz, self._a1)
        # magnetometer: one stream only (ProviderConfig.magnetometer)
        if not tilt.ready or self.t0 is None:
            return None
        if kind == MAG:
            if self.use_raw:
                return None
            self.saw_os = True
        elif not self.use_raw and (self.cfg.magnetometer == "os" or self.saw_os):
            return None
        self.have_mag = True
        self.mag_os = kind == MAG
        gx, gy, gz = tilt.gx, tilt.gy, tilt.gz
        inv = 1.0 / math.sqrt(gx * gx + gy * gy + gz * gz)
        ux, uy, uz = gx * inv, gy * inv, gz * inv
        if self.two_d and kind == MAG_UNCAL:
            # a 2-D calibration corrects the horizontal vector only (the paper's pipelines, conic2d):
            # its heading and its horizontal field strength (no dip) come from the calibration itself
            m1, u1 = np.array([[x, y, z]]), np.array([[ux, uy, uz]])
            hv = self.cal.horizontal_ut(m1, u1)[0]
            total, dip = math.hypot(float(hv[0]), float(hv[1])), math.nan
            ax, ay, az = self.fixed_axis or (0.0, *_walk_axis_yz(uy))
            comp = float(azimuth_from_horizontal_rad(hv)) + _axis_turn(ux, uy, uz, ax, ay, az)
            ok = math.isfinite(total) and math.isfinite(comp) and self.check.update(total, dip)
        else:
            if kind == MAG_UNCAL and (self.cal is not None or self.refiner is not None):
                if self.refiner is not None and (x + y + z) * 0.0 == 0.0 and self.refiner.update(t, (x, y, z), self.w_last):
                    self.h = [float(v) for v in self.refiner.hard_iron_ut]
                h, s = self.h, self.s
                dx, dy, dz = x - h[0], y - h[1], z - h[2]
                x = s[0][0] * dx + s[0][1] * dy + s[0][2] * dz
                y = s[1][0] * dx + s[1][1] * dy + s[1][2] * dz
                z = s[2][0] * dx + s[2][1] * dy + s[2][2] * dz
            total = math.sqrt(x * x + y * y + z * z)
            if not (total > 0.0 and math.isfinite(total)):
                self.mag_bad = True
                self.n_mag += 1
                return None
            sd = -(x * ux + y * uy + z * uz) / total
            dip = math.degrees(math.asin(sd if -1.0 <= sd <= 1.0 else (1.0 if sd > 0 else -1.0)))
            ok = self.check.update(total, dip)
            # east = unit(m × up), north = up × east; azimuth of the walking axis (0, ay, az)
            ex, ey, ez = y * uz - z * uy, z * ux - x * uz, x * uy - y * ux
            nx, ny, nz = uy * ez - uz * ey, uz * ex - ux * ez, ux * ey - uy * ex
            ax, ay, az = self.fixed_axis or (0.0, *_walk_axis_yz(uy))
            comp = math.atan2(ex * ax + ey * ay + ez * az, nx * ax + ny * ay + nz * az)
            ok = ok and comp == comp
        self.n_mag += 1
        self.mag_bad = not ok
        if comp == comp:
            rel = comp - self.G
            cr, sr = math.cos(rel), math.sin(rel)
            self.n_fin += 1
            self.cs_all += cr
            self.sn_all += sr
            if ok:
                self.n_ok += 1
                self.cs += cr
                self.sn += sr
        return None

    def _axis_turned(self, px, py, pz, ux, uy, uz, wx, wy, wz, dt):  # noqa: ANN001, ANN202
        """Azimuth change of the tracked axis over one gyroscope sample (exact kinematics, no yaw).

        The body turns by ``E = exp([ω Δt]×)``; in the levelled frame of the previous up ``p`` the
        axis goes from ``a(p)`` to ``E a(u)``: the change is the clockwise angle about ``p`` between
        their horizontal parts. Equal to ``−ω·û Δt`` for a horizontal axis; right as well for an
        axis tilted toward (or swinging through) the vertical, where ``−ω·û`` is not.
        """
        ax0, ay0, az0 = self.fixed_axis or (0.0, *_walk_axis_yz(py))
        ax1, ay1, az1 = self._a1 = self.fixed_axis or (0.0, *_walk_axis_yz(uy))
        turn = self.tilt.turn  # the same θ, k as the tilt's turn of this sample
        if turn is not None:  # Rodrigues: E a = a cosθ + (k × a) sinθ + k (k·a)(1 − cosθ)
            c, sn, kx, ky, kz = turn
            ka = (kx * ax1 + ky * ay1 + kz * az1) * (1.0 - c)
            bx = ax1 * c + (ky * az1 - kz * ay1) * sn + kx * ka
            by = ay1 * c + (kz * ax1 - kx * az1) * sn + ky * ka
            bz = az1 * c + (kx * ay1 - ky * ax1) * sn + kz * ka
        else:
            bx, by, bz = ax1, ay1, az1
        d0 = ax0 * px + ay0 * py + az0 * pz
        h0x, h0y, h0z = ax0 - d0 * px, ay0 - d0 * py, az0 - d0 * pz
        d1 = bx * px + by * py + bz * pz
        h1x, h1y, h1z = bx - d1 * px, by - d1 * py, bz - d1 * pz
        cr = px * (h0y * h1z - h0z * h1y) + py * (h0z * h1x - h0x * h1z) + pz * (h0x * h1y - h0y * h1x)
        return -math.atan2(cr, h0x * h1x + h0y * h1y + h0z * h1z)

    def _estimate(self, t: float, ux: float, uy: float, uz: float, axis=None) -> HeadingEstimate:  # noqa: ANN001
        kf = self.kf
        tau = t - self.t_node
        psi = kf.psi + (self.G - self.G_node) - kf.b * tau + self.off
        ax, ay, az = axis or self.fixed_axis or (0.0, *_walk_axis_yz(uy))
        dev = psi if (az == 0.0 and ax == 0.0) else psi - _axis_turn(ux, uy, uz, ax, ay, az)
        h = math.degrees(psi % _TWO_PI)  # [0, 360), folding 360 to 0 (as _deg360)
        d = math.degrees(dev % _TWO_PI)
        if kf.initialized:  # 1-σ after the last node, as HeadingFilter.sigma_after_deg
            p = kf.p00 - 2.0 * tau * kf.p01 + tau * tau * kf.p11 + kf.q_h * tau
            acc = math.degrees(math.sqrt(p)) if p > 0.0 else 0.0
            acc = acc if acc < 180.0 else 180.0
        else:
            acc = 180.0
        est = _new_estimate()  # the frozen dataclass, filled without its __init__ (≈1 µs less per sample)
        est.__dict__.update(
            t_s=t,
            heading_deg=0.0 if h >= 360.0 else h,
            device_heading_deg=0.0 if d >= 360.0 else d,
            accuracy_deg=acc,
            reference=self.label,
            disturbed=self.mag_bad or (kf.initialized and not kf.used),
            calibration=("os" if self.mag_os else "refined:gyro-hard-iron"
                         if self.refiner is not None and self.refiner.accepted else self.cal_name),
        )
        return est


def _new_estimate() -> HeadingEstimate:
    return object.__new__(HeadingEstimate)


def _meas_var(sig_c2: float, frac: float, cs: float, sn: float, n_ok: int) -> float:
    """Variance of a node's compass measurement: ``σ_c² / f``, inflated by ``1 / R̄²``.

    ``R̄`` is the mean resultant length of (compass − gyro) over the node's accepted samples: small
    where they disagree.
    """
    rbar = math.sqrt(cs * cs + sn * sn) / n_ok
    return sig_c2 / frac / max(rbar, 0.05) ** 2


def _deg360(a_rad: float) -> float:
    d = math.degrees(a_rad % _TWO_PI)
    return 0.0 if d >= 360.0 else d


def _walk_axis_yz(uy: float) -> tuple[float, float]:
    """Scalar twin of :func:`pdr.frames.walking_axis_device` for a unit up: (axis_y, axis_z)."""
    if uy <= _SIN_B0:
        return 1.0, 0.0  # pitch at most 60°: device +y exactly
    sp = uy if uy <= 1.0 else 1.0
    tt = (math.asin(sp) - _B0) / _BW
    if tt <= 0.0:
        return 1.0, 0.0
    if tt >= 1.0:
        return 0.0, -1.0
    f = tt * tt * (3.0 - 2.0 * tt)
    fc = f * math.sqrt(max(1.0 - sp * sp, 0.0))
    s = fc / (fc + (1.0 - f) * sp)
    return 1.0 - s, 0.0 - s


def _axis_turn(ux: float, uy: float, uz: float, ax: float, ay: float, az: float) -> float:
    """Clockwise angle about up from device +y's horizontal direction to the axis ``a``'s."""
    if az == 0.0 and ax == 0.0:
        return 0.0
    # up·(y × a) with y × a = (a_z, 0, −a_x); y_h · a_h = a_y − u_y (u·a)
    return -math.atan2(ux * az - uz * ax, ay - uy * (ux * ax + uy * ay + uz * az))


class HeadingProvider:
    """Heading of a walking phone, sample by sample (module docstring).

    Parameters
    ----------
    config : ProviderConfig, optional
    place : (lat_deg, lon_deg), optional
        Where the phone is: the declination (headings ``true``) and the expected field.
    calibration : MagCalibration, optional
        Applied to ``mag_uncal`` samples (a raw magnetometer); ``mag`` samples are taken as
        OS-calibrated and used as they are.
    floorplan : FloorPlan, optional
        Its ``map_north_deg`` turns headings into the map's grid (reference ``grid``); a
        georeferenced plan also gives the place when ``place`` is not given.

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

    Memory is bounded: the state is a few numbers, two small histograms and the reorder buffer
    (``reorder_window_s`` of samples).
    """

    def __init__(self, config: ProviderConfig | None = None, *, place=None, calibration=None,  # noqa: ANN001
                 floorplan=None) -> None:
        self.config = cfg = config or ProviderConfig()
        if place is not None:
            lat, lon = (float(v) for v in place)
            if not (math.isfinite(lat) and math.isfinite(lon) and -90 <= lat <= 90 and -180 <= lon <= 180):
                raise ConfigError(f"place: expected (lat, lon) in degrees, found {place!r}")
        self.reference, label, mb, md = resolve_reference(cfg, place, floorplan)
        exp_b, self.field_source = _expected_field(calibration, mb)
        if calibration is not None and calibration.azimuth_input != "tilt":
            exp_b, md = None, None  # a 2-D calibration: its horizontal field, checked against its running median
            self.field_source = "running"
        off = math.radians(self.reference.offset_from_magnetic_deg(label) + cfg.heading_offset_deg)
        self._core = _Core(cfg, calibration, off, label, exp_b, md)
        self._heap: list = []
        self._window = float(cfg.reorder_window_s)
        self._max_gap = float(cfg.max_gap_s)
        self.sessions = 1
        self.stray_samples = 0
        self._jump: list = []
        self._seq = 0
        self._newest = -math.inf
        self._released = -math.inf
        self.late_samples = 0

    @property
    def refiner(self) -> HardIronRefiner | None:
        """The online hard-iron refinement of a raw magnetometer (None when off)."""
        return self._core.refiner

    def calibration_in_use(self):  # noqa: ANN201
        """The raw magnetometer's calibration now: the given one with the refined ``h`` (None: none)."""
        from pdr.calibration import MagCalibration

        core = self._core
        if core.cal is None and (core.refiner is None or not core.refiner.accepted):
            return None
        method = "gyro-hard-iron-online" if core.refiner is not None and core.refiner.accepted else core.cal.method
        return MagCalibration(method=method, hard_iron_ut=np.asarray(core.h), soft_iron=np.asarray(core.s))

    @property
    def heading_reference(self) -> str:
        """The north of every estimate: ``magnetic``, ``true`` or ``grid``."""
        return self._core.label

    def reset(self) -> None:
        """Start again (a new recording): every stage's state and the reorder buffer are cleared."""
        self._core.reset()
        self._heap.clear()
        self._seq = 0
        self._newest = self._released = -math.inf
        self.late_samples = 0
        self.sessions = 1
        self.stray_samples = 0
        self._jump = []

    @property
    def released_until_s(self) -> float:
        """Time of the last sample processed (−inf before any): a sample older than this is late and dropped."""
        return self._released

    def push(self, t_s: float, kind: str, xyz) -> list[HeadingEstimate]:  # noqa: ANN001
        """One sample of one sensor (``acc``, ``gyro``, ``mag``, ``mag_uncal``); every estimate it releases."""
        k = _KINDS.get(kind)
        if k is None:
            raise ConfigError(f"sample type: expected one of {', '.join(_KINDS)}, found {kind!r}")
        return self._push(k, t_s, xyz)

    def _push(self, k: int, t_s: float, xyz) -> list[HeadingEstimate]:  # noqa: ANN001
        t = float(t_s)
        x, y, z = xyz
        if not math.isfinite(t):
            raise ConfigError(f"t_s: expected a finite time in seconds, found {t_s!r}")
        if t < self._released:
            self.late_samples += 1  # later than the reorder window: dropped
            return []
        if self._jump:  # samples far ahead of the rest, held: a new session, or strays?
            if t > self._newest + self._max_gap:
                self._jump.append((k, t_s, xyz))
                if len(self._jump) < _SESSION_CONFIRM:
                    return []
                held, self._jump = self._jump, []
                out = self._new_session()
                for kk, tt, vv in held:
                    out += self._push(kk, tt, vv)
                return out
            self.stray_samples += len(self._jump)  # the stream went on where it was: they were strays
            self._jump = []
        if t > self._newest + self._max_gap and self._newest > -math.inf:
            self._jump = [(k, t_s, xyz)]
            return []
        if self._window == 0.0 and not self._heap:
            self._released = t  # in order, nothing held: straight through
            if t > self._newest:
                self._newest = t
            est = self._core.event(k, t, float(x), float(y), float(z))
            return [] if est is None else [est]
        heapq.heappush(self._heap, (t, k, self._seq, float(x), float(y), float(z)))
        self._seq += 1
        if t > self._newest:
            self._newest = t
        return self._release(self._newest - self._window)

    def _new_session(self) -> list[HeadingEstimate]:
        """A long pause: what the buffer holds ends the old session, then every stage starts again."""
        out = self._release(math.inf)
        self._core.reset()
        self._heap.clear()
        self._newest = self._released = -math.inf
        self.sessions += 1
        return out

    def _release(self, upto: float) -> list[HeadingEstimate]:
        out = []
        heap, event = self._heap, self._core.event
        pop = heapq.heappop
        while heap and heap[0][0] <= upto:
            t, k, _, x, y, z = pop(heap)
            self._released = t
            est = event(k, t, x, y, z)
            if est is not None:
                out.append(est)
        return out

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
        """
        out = None
        if acc is not None:
            out = self._push(ACC, t_s, acc) or out
        if gyro is not None:
            out = self._push(GYRO, t_s, gyro) or out
        if mag is not None:
            out = self._push(MAG, t_s, mag) or out
        if mag_uncal is not None:
            out = self._push(MAG_UNCAL, t_s, mag_uncal) or out
        return out[-1] if out else None

    def flush(self) -> list[HeadingEstimate]:
        """End of input: process what the reorder buffer still holds (held strays are dropped)."""
        self.stray_samples += len(self._jump)
        self._jump = []
        return self._release(math.inf)
