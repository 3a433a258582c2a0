"""Quality of a calibration: coverage, residual, field strength and dip against what is expected.

Acceptance is by the fit's own consistency (defaults, all configurable):

- the residual of ``|m_cal|`` (3-D) or of the horizontal radius (2-D) on its window, the
  coverage of directions, the spread of the per-sample dip (the calibrated field is one fixed
  vector), a field strength inside the Earth's range (20–70 µT at ground level anywhere);
- where a gyroscope exists, whether the calibrated field turns as the gyroscope says
  (:func:`pdr.calibration.gyro.turning_residual_pct`, :func:`turning_error_deg`): independent of
  any model of the Earth's field.

The World Magnetic Model's strength and dip at the place and date are a **warning** with the
numbers: indoors the local field is often 20–30 % away from it (steel; the seed paper's sites read
40–45 and 60–65 µT where the model says about 51, and it judged the field by an undisturbed place
of its own building). ``Tolerances.field_reference = "wmm"`` makes the model a gate again (the old
behaviour, ``--field-reference wmm``); a field the user states (``--expected-field``) is a gate.
Every rejection says by how much, and which option relaxes it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "Tolerances",
    "ExpectedField",
    "sphere_coverage",
    "circle_coverage",
    "robust_spread",
    "judge",
    "turning_error_deg",
    "EARTH_FIELD_RANGE_UT",
    "FIELD_REFERENCES",
]

#: Where the expected field gates a fit: ``self`` (its own consistency; the model only warns) or ``wmm``.
FIELD_REFERENCES = ("self", "wmm")

#: Field strength anywhere on the Earth's surface, µT (about 22–67 µT, with a margin).
EARTH_FIELD_RANGE_UT = (20.0, 70.0)

_N_BANDS, _N_SECTORS = 8, 16  # 128 equal-area cells on the sphere


@dataclass(frozen=True)
class ExpectedField:
    """What the field should be at the recording: total, dip, horizontal, and where that came from.

    Build from :func:`pdr.geomag.earth_field` with :meth:`from_earth_field`,
    or by hand (``source="user"``).
    """

    total_ut: float
    dip_deg: float | None = None
    horizontal_ut: float | None = None
    source: str = "user"

    def __post_init__(self) -> None:
        from pdr.errors import ConfigError

        for name, lo, hi in (("total_ut", 0.0, 1000.0), ("dip_deg", -90.0, 90.0), ("horizontal_ut", 0.0, 1000.0)):
            v = getattr(self, name)
            if v is None and name != "total_ut":
                continue
            ok = isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)
            if not (ok and np.isfinite(v) and lo <= float(v) <= hi and (name == "dip_deg" or float(v) > 0.0)):
                rng = f"{lo:g}..{hi:g}" if name == "dip_deg" else f"(0, {hi:g}]"
                raise ConfigError(f"expected field {name}: expected a finite number in {rng}, found {v!r}")

    @classmethod
    def from_earth_field(cls, f) -> ExpectedField:  # noqa: ANN001 - pdr.geomag.EarthField
        """From a :class:`pdr.geomag.EarthField` (``source="wmm"``)."""
        return cls(
            total_ut=float(f.total_ut),
            dip_deg=float(f.inclination_deg),
            horizontal_ut=float(f.horizontal_ut),
            source="wmm",
        )

    @property
    def horizontal(self) -> float | None:
        """Horizontal component, µT (from total and dip when not given)."""
        if self.horizontal_ut is not None:
            return self.horizontal_ut
        if self.dip_deg is None:
            return None
        return self.total_ut * float(np.cos(np.radians(self.dip_deg)))


@dataclass(frozen=True)
class Tolerances:
    """Acceptance limits of a fit (CLI options in brackets).

    Attributes
    ----------
    field_tolerance : float
        Relative band around the expected field (0.10 = ±10 %) [``--field-tolerance``].
    dip_tolerance_deg : float
        Band around the expected dip, degrees [``--dip-tolerance``].
    max_residual_pct : float
        Largest RMS residual of ``|m_cal|``, % of the field [``--max-residual``].
    max_dip_spread_deg : float
        Largest robust spread of the per-sample dip without an expected field (``dip_tolerance_deg``
        raises it too: ``--dip-tolerance`` relaxes both dip checks).
    min_circle_coverage : float
        Least fraction of the heading circle a 2-D fit needs [``--min-coverage``].
    min_sphere_coverage_ellipsoid, min_sphere_coverage_sphere : float
        Least fraction of the sphere of directions for those fits.
    min_turn_deg : float
        ``gyro-hard-iron``: least total turning the gyroscope must see, degrees.
    max_gyro_scale_error : float
        ``gyro-hard-iron``: largest ``|k − 1|`` of the gyroscope scale before the sensors are said to disagree.
    max_hard_iron_sigma_ut : float
        ``gyro-hard-iron``: largest 1-σ of ``h`` on any axis (turning about one axis only leaves
        ``h`` along it undetermined).
    accept_any_field : bool
        Report, do not reject, a fit that disagrees with the expected field [``--accept-any-field``].
    field_reference : {"self", "wmm"}
        ``self`` (default): the World Magnetic Model's strength and dip are a warning; ``wmm``: a gate
        [``--field-reference``].
    max_turning_residual_pct : float
        3-D fits with a gyroscope: largest part of the calibrated field's change that the gyroscope's
        turning does not explain, % (:func:`pdr.calibration.gyro.turning_residual_pct`; a hard-iron
        error of e % of the field leaves about e %).
    max_turning_error_deg : float
        2-D fits with a gyroscope: largest RMS difference between the calibrated heading's changes
        and the gyroscope's, degrees (:func:`turning_error_deg`; a hard-iron error of e % of the
        horizontal field leaves about 0.4 e degrees).
    report_only : bool
        Never raise for a failed gate: the fit is returned with ``accepted`` False and its reasons
        (the study scores every fit "as fitted").
    """

    field_tolerance: float = 0.10
    dip_tolerance_deg: float = 5.0
    max_residual_pct: float = 8.0
    max_dip_spread_deg: float = 5.0
    min_circle_coverage: float = 0.60
    min_sphere_coverage_ellipsoid: float = 0.45
    min_sphere_coverage_sphere: float = 0.15
    min_turn_deg: float = 180.0
    max_gyro_scale_error: float = 0.20
    max_hard_iron_sigma_ut: float = 5.0
    accept_any_field: bool = False
    field_reference: str = "self"
    max_turning_residual_pct: float = 30.0
    max_turning_error_deg: float = 6.0
    report_only: bool = False

    def __post_init__(self) -> None:
        from pdr.errors import ConfigError

        if self.field_reference not in FIELD_REFERENCES:
            raise ConfigError(f"field reference: expected one of {', '.join(FIELD_REFERENCES)}, "
                              f"found {self.field_reference!r}")


def _unit_rows(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = v / n
    return u[np.all(np.isfinite(u), axis=1)]


def sphere_coverage(v: np.ndarray, min_count: int = 1) -> float:
    """Fraction of the sphere of directions that vectors ``v`` (centred) point into.

    128 equal-area cells (8 bands uniform in z × 16 sectors); a cell counts
    when at least ``min_count`` vectors fall in it.

    >>> round(sphere_coverage(np.array([[0.0, 0.0, 1.0]])), 4)
    0.0078
    """
    u = _unit_rows(np.asarray(v, dtype=np.float64))
    if u.shape[0] == 0:
        return 0.0
    band = np.clip(((u[:, 2] + 1.0) * 0.5 * _N_BANDS).astype(int), 0, _N_BANDS - 1)
    sector = np.clip(((np.arctan2(u[:, 1], u[:, 0]) + np.pi) / (2 * np.pi) * _N_SECTORS).astype(int), 0, _N_SECTORS - 1)
    counts = np.bincount(band * _N_SECTORS + sector, minlength=_N_BANDS * _N_SECTORS)
    return float(np.mean(counts >= min_count))


def circle_coverage(angle_rad: np.ndarray, n_bins: int = 36, min_count: int = 1) -> float:
    """Fraction of the heading circle seen: 10° sectors (default) holding a sample.

    >>> circle_coverage(np.radians(np.arange(0, 180, 1.0)))
    0.5
    """
    a = np.asarray(angle_rad, dtype=np.float64)
    a = a[np.isfinite(a)]
    if a.size == 0:
        return 0.0
    idx = np.clip((np.mod(a, 2 * np.pi) / (2 * np.pi) * n_bins).astype(int), 0, n_bins - 1)
    return float(np.mean(np.bincount(idx, minlength=n_bins) >= min_count))


def robust_spread(x: np.ndarray) -> float:
    """1.4826 × median absolute deviation (σ for normal data)."""
    x = np.asarray(x, dtype=np.float64)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return float("nan")
    return float(1.4826 * np.median(np.abs(x - np.median(x))))


def judge(
    field_ut: float,
    field_kind: str,
    residual_pct: float,
    dip_deg: float | None,
    dip_spread_deg: float | None,
    expected: ExpectedField | None,
    tol: Tolerances,
    warnings: list[str] | None = None,
) -> tuple[bool, list[str], float | None, float | None, str]:
    """Accept or reject a fitted field; every reason says by how much and what relaxes it.

    A World Magnetic Model reference (``expected.source == "wmm"``) or the phone's own calibrated
    field (``"os"``) is a warning, appended to ``warnings`` (the model gates when
    ``tol.field_reference == "wmm"``); the fit is then judged on its own consistency as without
    one. A field the user states (``"user"``), or a calibration's own (``"calibration"``, judging it
    on new samples), is a gate.

    Returns
    -------
    accepted, reasons, expected_field_ut, expected_dip_deg, reference
    """
    reasons: list[str] = []
    exp_f: float | None = None
    exp_dip: float | None = None
    reference = "self"
    if not np.isfinite(field_ut):
        return False, ["fitted field is not a finite number"], None, None, reference
    if residual_pct > tol.max_residual_pct:
        reasons.append(
            f"residual {residual_pct:.1f} % of the field exceeds {tol.max_residual_pct:g} % "
            "(the data do not lie on one sphere/circle: a changing disturbance or a poor fit; "
            "relax with --max-residual)"
        )
    gate = expected is not None and (expected.source not in ("wmm", "os") or (expected.source == "wmm"
                                                                             and tol.field_reference == "wmm"))
    if expected is not None:
        exp_f = expected.total_ut if field_kind == "total" else expected.horizontal
        exp_dip = expected.dip_deg
        out = reasons if gate else (warnings if warnings is not None else [])
        if gate:
            reference = expected.source
        if exp_f is not None and exp_f > 0:
            rel = field_ut / exp_f - 1.0
            if abs(rel) > tol.field_tolerance:
                hint = (f"(relax with --field-tolerance {abs(rel) * 100 + 1:.0f} or --accept-any-field)" if gate
                        else "(a warning: indoors the local field often differs; --field-reference wmm makes it a gate)")
                out.append(
                    f"{field_kind} field {field_ut:.1f} µT is {rel * 100:+.1f} % from the expected "
                    f"{exp_f:.1f} µT ({expected.source}), beyond ±{tol.field_tolerance * 100:g} % {hint}"
                )
        if dip_deg is not None and exp_dip is not None:
            dd = dip_deg - exp_dip
            if abs(dd) > tol.dip_tolerance_deg:
                hint = (f"(relax with --dip-tolerance {abs(dd) + 1:.0f} or --accept-any-field)" if gate
                        else "(a warning; --field-reference wmm makes it a gate)")
                out.append(
                    f"dip {dip_deg:.1f}° is {dd:+.1f}° from the expected {exp_dip:.1f}° ({expected.source}), "
                    f"beyond ±{tol.dip_tolerance_deg:g}° {hint}"
                )
    if not gate:
        lo, hi = EARTH_FIELD_RANGE_UT
        if field_kind == "total" and not (lo <= field_ut <= hi):
            reasons.append(
                f"total field {field_ut:.1f} µT is outside the Earth's {lo:g}–{hi:g} µT "
                "(relax with --accept-any-field)"
            )
        # --dip-tolerance relaxes this check too (the hint must name an option that does)
        spread_limit = max(tol.max_dip_spread_deg, tol.dip_tolerance_deg)
        if dip_spread_deg is not None and dip_spread_deg > spread_limit:
            reasons.append(
                f"dip varies by {dip_spread_deg:.1f}° (robust σ) over the window, beyond "
                f"{spread_limit:g}° (the calibrated field is not one fixed vector; "
                f"relax with --dip-tolerance {dip_spread_deg + 1:.0f} or --accept-any-field)"
            )
    accepted = not reasons
    return accepted, reasons, exp_f, exp_dip, reference


def turning_error_deg(heading_rad: np.ndarray, sweep_rad: np.ndarray, t_s: np.ndarray) -> float:
    """RMS difference, degrees, between a compass heading's changes and the gyroscope's over a window.

    ``e = unwrap(ψ_compass − ψ_gyro)`` less its least-squares line in time (the start offset and
    the gyroscope's bias drift): what is left is the calibration's heading error as the device
    turns (a hard-iron error of e % of the horizontal field sweeps about ±0.57 e degrees once per
    turn). NaN with fewer than 10 finite samples.

    >>> t = np.linspace(0, 20, 401); sweep = t * 0.5
    >>> round(turning_error_deg(sweep + 1.0 + 0.001 * t, sweep, t), 6)
    0.0
    """
    h = np.asarray(heading_rad, dtype=np.float64)
    s = np.asarray(sweep_rad, dtype=np.float64)
    t = np.asarray(t_s, dtype=np.float64)
    ok = np.isfinite(h) & np.isfinite(s) & np.isfinite(t)
    if ok.sum() < 10:
        return float("nan")
    e = np.unwrap(h[ok] - s[ok])
    tt = t[ok] - t[ok][0]
    a = np.column_stack([np.ones_like(tt), tt])
    coef, *_ = np.linalg.lstsq(a, e, rcond=None)
    return float(np.degrees(np.sqrt(np.mean((e - a @ coef) ** 2))))
