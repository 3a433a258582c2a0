"""Options of the simulator: :class:`SimConfig` (frozen, validated where it is built)."""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from pdr.errors import ConfigError

__all__ = ["SimConfig", "CARRIES", "GRAVITY_MPS2", "MU0_4PI", "MAX_SAMPLES", "MAX_ROUTE_M", "MAX_ROUTE_POINTS",
           "MAX_ROUTE_COORD_M", "samples_limit_text"]

_OPTION = {
    "hard_iron_ut": "--hard-iron",
    "soft_iron": "--soft-iron",
    "anomaly_moment_am2": "--anomaly-moment",
    "calibration_motion_s": "--calibration-motion",
}
#: (field, low, high, what is expected) of every numeric option.
_RANGES: tuple[tuple[str, float, float, str], ...] = (
    ("rate_hz", 25.0, 200.0, "a rate between 25 and 200 Hz"),
    ("truth_rate_hz", 1.0, 200.0, "a rate between 1 and 200 Hz"),
    ("duration_s", 5.0, 86400.0, "a duration between 5 s and 24 h"),
    ("jitter_s", 0.0, 0.01, "a timestamp jitter between 0 and 0.01 s"),
    ("turn_in_place", 0.0, 5.0, "0 to 5 full turns"),
    ("turn_rate_dps", 10.0, 360.0, "a turn rate between 10 and 360 deg/s"),
    ("calibration_motion_s", 0.0, 120.0, "a calibration motion between 0 and 120 s"),
    ("stops", 0, 1000, "0 to 1000 pauses"),
    ("stop_s", 0.0, 600.0, "a pause between 0 and 600 s"),
    ("step_hz", 0.8, 3.0, "a step frequency between 0.8 and 3 Hz"),
    ("step_hz_cv", 0.0, 0.3, "a coefficient of variation between 0 and 0.3"),
    ("stride_m", 0.2, 1.5, "a stride between 0.2 and 1.5 m"),
    ("stride_cv", 0.0, 0.3, "a coefficient of variation between 0 and 0.3"),
    ("forward_osc", 0.0, 0.5, "a relative speed oscillation between 0 and 0.5"),
    ("bounce_m", 0.0, 0.2, "a bounce between 0 and 0.2 m"),
    ("impact_mps2", 0.0, 50.0, "a heel-strike jolt between 0 and 50 m/s²"),
    ("impact_deg", 0.0, 20.0, "a jolt between 0 and 20 deg"),
    ("tremor_deg", 0.0, 5.0, "a tremor between 0 and 5 deg"),
    ("pitch_deg", -90.0, 90.0, "a pitch between -90 and 90 deg"),
    ("roll_deg", -90.0, 90.0, "a roll between -90 and 90 deg"),
    ("sway_deg", 0.0, 30.0, "a sway between 0 and 30 deg"),
    ("turn_radius_m", 0.05, 10.0, "a corner radius between 0.05 and 10 m"),
    ("pivot_deg", 10.0, 180.0, "a pivot angle between 10 and 180 deg"),
    ("anomalies", 0, 10_000, "0 to 10000 dipoles"),
    ("anomaly_moment_am2", 0.0, 10_000.0, "a dipole moment between 0 and 10000 A·m²"),
    ("acc_noise_mps2", 0.0, 5.0, "a value between 0 and 5"),
    ("acc_bias_mps2", 0.0, 5.0, "a value between 0 and 5"),
    ("acc_scale", 0.0, 0.5, "a value between 0 and 0.5"),
    ("gyro_noise_radps", 0.0, 1.0, "a value between 0 and 1"),
    ("gyro_bias_radps", 0.0, 1.0, "a value between 0 and 1"),
    ("gyro_drift_radps", 0.0, 0.1, "a value between 0 and 0.1"),
    ("gyro_scale", 0.0, 0.5, "a value between 0 and 0.5"),
    ("mag_noise_ut", 0.0, 50.0, "a value between 0 and 50"),
)

CARRIES = ("hand", "pocket", "swing")
#: Most samples of one stream a simulated walk may have: its length (s) × the higher of ``rate_hz``
#: and ``truth_rate_hz``. 750,000 = 62 min at 200 Hz, 2 h 5 min at 100 Hz, 8 h 20 min at 25 Hz;
#: the simulator peaks at about 2.1 kB of memory per sample (1.7 GB for 1 h at 200 Hz, measured),
#: so under 2 GB at the limit.
MAX_SAMPLES = 750_000
#: Longest explicit route (the sum of its legs), metres.
MAX_ROUTE_M = 100_000.0
#: Most waypoints of an explicit route.
MAX_ROUTE_POINTS = 10_000
#: Largest |x| or |y| of a route waypoint, map metres.
MAX_ROUTE_COORD_M = 1e7
#: Largest |hard iron| component, µT, and |soft iron| entry of a simulated phone.
MAX_HARD_IRON_UT = 2000.0
MAX_SOFT_IRON = 10.0
#: Years a simulated walk may start in.
START_YEARS = (1900, 2200)


def samples_limit_text() -> str:
    """The sample limit in words, for ``--help`` and for errors."""
    return (f"at most {MAX_SAMPLES:,} samples per stream (walk length × rate: about 1 h at 200 Hz, 2 h at "
            f"100 Hz, 8 h at 25 Hz)")
#: Standard gravity, m/s².
GRAVITY_MPS2 = 9.80665
#: µ0 / 4π in µT·m³/(A·m²): a dipole of m A·m² gives 0.1·m/r³ µT broadside.
MU0_4PI = 0.1
DEFAULT_PLACE = (37.5665, 126.9780)  # Seoul (the seed paper's site), used when the plan has no place


@dataclass(frozen=True)
class SimConfig:
    """Every option of the simulator (units in the names; defaults = a phone held in front).

    Attributes
    ----------
    seed : int
        Seed of every random choice; the same seed gives the same trace, bit for bit.
    route : tuple of (x, y) or None
        Map-metre waypoints; None = a random walk of about ``duration_s`` on the plan.
    duration_s : float
        Approximate walking time of a random route, s.
    carry : {"hand", "pocket", "swing"}
    rate_hz : float
        Nominal sample rate of every sensor, 25–200 Hz.
    truth_rate_hz : float or None
        Rate of the dense truth; default ``rate_hz``.
    jitter_s : float
        Standard deviation of timestamp jitter, s (clipped to ±0.4 sample).
    turn_in_place : float
        Full turns in place before walking (the seed paper's calibration, 1–2), 0 = none.
    turn_rate_dps : float
        Mean yaw rate of turning in place, deg/s.
    calibration_motion_s : float
        Seconds of a vigorous figure-eight calibration motion before walking (the seed paper's
        procedure, how competition logfiles begin): the phone tumbles at up to ~5 rad/s about
        all three axes while it is waved through a 0.15 m figure-eight, standing; then 2 s still.
    stops, stop_s : int, float
        Pauses at route vertices and their length, s.
    step_hz, step_hz_cv, stride_m, stride_cv : float
        Mean step frequency (Hz), stride (m) and their step-to-step coefficients of variation.
    forward_osc : float
        Relative forward speed oscillation within a step (a above).
    bounce_m : float
        Vertical bounce amplitude A, m (hand; pocket and swing use 1.5×).
    impact_mps2, impact_deg : float
        Heel-strike jolt: peak vertical specific force (m/s²) and attitude amplitude (deg) of a
        damped 12 Hz oscillation starting at each heel strike (pocket: 2×).
    tremor_deg : float
        Hand tremor: std of a band-limited (≲ 12 Hz) random attitude jitter per axis, deg (hand).
    pitch_deg, roll_deg : float
        Hand carry attitude (pitch: top edge raised, 90 = upright; roll: right edge lowered).
    sway_deg : float
        Hand sway scale, deg (slow random wander of yaw, pitch and roll, and a step-synchronous part).
    turn_radius_m, pivot_deg : float
        Corner rounding: a corner starts where a circle of this radius would (m), with a smooth
        (sin²) curvature profile, cutting the vertex by at most 0.4 m; corners sharper than
        pivot_deg are turned standing.
    lat_deg, lon_deg : float or None
        Place for the magnetic model; default the plan's origin, else Seoul.
    start_utc : str
        ISO start time (UTC) of the walk; selects the WMM epoch.
    hard_iron_ut : (3,) or None
        Phone hard iron h, µT; None = drawn from the seed (±60 µT per axis).
    soft_iron : (3, 3) or None
        Distortion W (``m_raw = W b + h``); None = drawn near identity (±6 %).
    anomalies : int
        Extra random steel-column dipoles placed on the plan's walls (besides its steel columns).
    anomaly_moment_am2 : float
        Mean dipole moment, A·m².
    acc_noise_mps2, acc_bias_mps2, acc_scale : float
        Accelerometer white noise std, bias std per axis, scale error std.
    gyro_noise_radps, gyro_bias_radps, gyro_drift_radps, gyro_scale : float
        Gyroscope white noise std, bias std, bias random walk (rad/s per √s), scale error std.
    mag_noise_ut : float
        Magnetometer white noise std, µT.
    os_calibration : bool
        Emit the OS-calibrated MAG stream and the OS bias estimate on MAG_UNCAL.
    round_output : bool
        Round like a sensor's output register, finer than a phone's resolution: times to 1 µs,
        acceleration to 0.001 m/s², rates to 0.0001 rad/s, field to 0.01 µT (short files).
    """

    seed: int = 0
    route: tuple[tuple[float, float], ...] | None = None
    duration_s: float = 120.0
    carry: str = "hand"
    rate_hz: float = 100.0
    truth_rate_hz: float | None = None
    jitter_s: float = 0.0005
    turn_in_place: float = 0.0
    turn_rate_dps: float = 45.0
    calibration_motion_s: float = 0.0
    stops: int = 1
    stop_s: float = 3.0
    step_hz: float = 1.8
    step_hz_cv: float = 0.04
    stride_m: float = 0.70
    stride_cv: float = 0.05
    forward_osc: float = 0.12
    bounce_m: float = 0.055
    impact_mps2: float = 8.0
    tremor_deg: float = 0.08
    impact_deg: float = 1.5
    pitch_deg: float = 30.0
    roll_deg: float = 0.0
    sway_deg: float = 3.0
    turn_radius_m: float = 1.0
    pivot_deg: float = 100.0
    lat_deg: float | None = None
    lon_deg: float | None = None
    start_utc: str = "2026-03-02T09:00:00+00:00"
    hard_iron_ut: tuple[float, float, float] | None = None
    soft_iron: tuple[tuple[float, float, float], ...] | None = None
    anomalies: int = 0
    anomaly_moment_am2: float = 60.0
    acc_noise_mps2: float = 0.03
    acc_bias_mps2: float = 0.05
    acc_scale: float = 0.005
    gyro_noise_radps: float = 0.003
    gyro_bias_radps: float = 0.005
    gyro_drift_radps: float = 2e-4
    gyro_scale: float = 0.01
    mag_noise_ut: float = 0.4
    os_calibration: bool = True
    round_output: bool = True

    def __post_init__(self) -> None:
        def bad(name: str, expected: str) -> ConfigError:
            opt = _OPTION.get(name, "--" + name.replace("_", "-"))
            return ConfigError(f"simulate: {opt}: expected {expected}, found {getattr(self, name)!r}")

        if self.carry not in CARRIES:
            raise bad("carry", "one of " + ", ".join(CARRIES))
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or not (
            0 <= int(self.seed) < 2**63
        ):
            raise bad("seed", "an integer 0..2**63-1")
        for name, lo, hi, what in _RANGES:
            v = getattr(self, name)
            if v is None and name == "truth_rate_hz":
                continue
            if not (isinstance(v, (int, float)) and np.isfinite(v) and lo <= v <= hi):
                raise bad(name, what)
        if self.hard_iron_ut is not None and (
            np.shape(self.hard_iron_ut) != (3,)
            or not np.all(np.isfinite(np.asarray(self.hard_iron_ut, dtype=float)))
            or np.abs(np.asarray(self.hard_iron_ut, dtype=float)).max() > MAX_HARD_IRON_UT
        ):
            raise bad("hard_iron_ut", f"three values X,Y,Z in µT, each within ±{MAX_HARD_IRON_UT:g}")
        if self.soft_iron is not None:
            w = np.asarray(self.soft_iron, dtype=float)
            if w.shape != (3, 3) or not np.all(np.isfinite(w)) or np.abs(w).max() > MAX_SOFT_IRON \
                    or abs(np.linalg.det(w)) < 1e-6:
                raise bad("soft_iron", f"an invertible 3×3 matrix with entries within ±{MAX_SOFT_IRON:g}")
        if self.route is not None:
            self._check_route(bad)
        if self.route is None:
            rate = max(self.rate_hz, self.truth_rate_hz or 0.0)
            if self.duration_s * rate > MAX_SAMPLES:
                raise ConfigError(
                    f"simulate: --duration-s {self.duration_s:g} at {rate:g} Hz: "
                    f"{self.duration_s * rate:,.0f} samples per stream, over the limit: expected "
                    f"{samples_limit_text()}; shorten the walk or lower --rate-hz / --truth-rate-hz")
        if (self.lat_deg is None) != (self.lon_deg is None):
            raise bad("lat_deg", "latitude and longitude together")
        for name, lim in (("lat_deg", 90.0), ("lon_deg", 180.0)):
            v = getattr(self, name)
            if v is not None and not (isinstance(v, (int, float)) and np.isfinite(v) and abs(v) <= lim):
                raise bad(name, f"degrees from {-lim:g} to {lim:g}")
        try:
            when = _dt.datetime.fromisoformat(self.start_utc)
        except (TypeError, ValueError):
            raise bad("start_utc", "an ISO date-time such as 2026-03-02T09:00:00+00:00") from None
        if when.tzinfo is None:
            raise bad("start_utc", "a date-time with a UTC offset (+00:00)")
        if not START_YEARS[0] <= when.year <= START_YEARS[1]:
            raise bad("start_utc", f"a date-time in the years {START_YEARS[0]} to {START_YEARS[1]}")

    def _check_route(self, bad: Callable[[str, str], ConfigError]) -> None:
        """Waypoints finite, within ±MAX_ROUTE_COORD_M, at most MAX_ROUTE_POINTS, legs ≤ MAX_ROUTE_M in all."""
        try:
            xy = np.asarray(self.route, dtype=float)
        except (TypeError, ValueError, OverflowError):
            raise bad("route", "waypoints x,y in metres") from None
        if xy.ndim != 2 or xy.shape[1] != 2 or len(xy) < 2:
            raise bad("route", "at least two points x,y;x,y")
        if len(xy) > MAX_ROUTE_POINTS:
            raise ConfigError(f"simulate: --route: expected at most {MAX_ROUTE_POINTS:,} points, found {len(xy):,}")
        ok = np.isfinite(xy).all(axis=1) & (np.abs(xy) <= MAX_ROUTE_COORD_M).all(axis=1)
        if not ok.all():
            k = int(np.argmin(ok))
            raise ConfigError(f"simulate: --route: point {k + 1}: expected x,y in metres within "
                              f"±{MAX_ROUTE_COORD_M:g}, found ({xy[k][0]:g}, {xy[k][1]:g})")
        length = float(np.hypot(*np.diff(xy, axis=0).T).sum())
        if length > MAX_ROUTE_M:
            raise ConfigError(f"simulate: --route: {length:,.0f} m long, over the limit: expected a route of at "
                              f"most {MAX_ROUTE_M / 1000:g} km")

    @classmethod
    def ideal(cls, **kwargs: Any) -> SimConfig:
        """No sensor errors, jitter, iron, sway, tremor or jolt of the attitude (for exact checks); kwargs override."""
        zero = dict(
            jitter_s=0.0, acc_noise_mps2=0.0, acc_bias_mps2=0.0, acc_scale=0.0, gyro_noise_radps=0.0,
            gyro_bias_radps=0.0, gyro_drift_radps=0.0, gyro_scale=0.0, mag_noise_ut=0.0,
            round_output=False, hard_iron_ut=(0.0, 0.0, 0.0), soft_iron=((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
            sway_deg=0.0, tremor_deg=0.0, impact_deg=0.0, anomalies=0,
        )  # fmt: skip
        zero.update(kwargs)
        return cls(**zero)

    def to_json(self) -> str:
        """The configuration as a JSON object (stored in the trace's metadata)."""
        return json.dumps(dataclasses.asdict(self), sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> SimConfig:
        """The configuration :meth:`to_json` wrote (e.g. ``trace.metadata.extra["simulator_config"]``).

        Raises
        ------
        ConfigError
            Not a JSON object of SimConfig fields.
        """
        try:
            d = json.loads(text)
        except (TypeError, ValueError) as e:
            raise ConfigError(
                f"simulator config: expected a JSON object, found {str(text)[:40]!r} ({e})"
            ) from None
        names = {f.name for f in dataclasses.fields(cls)}
        if not isinstance(d, dict) or not set(d) <= names:
            extra = sorted(set(d) - names) if isinstance(d, dict) else type(d).__name__
            raise ConfigError(f"simulator config: expected SimConfig fields, found {extra}")

        def tup(v: Any) -> Any:
            return tuple(tup(x) for x in v) if isinstance(v, list) else v

        return cls(**{k: tup(v) for k, v in d.items()})
