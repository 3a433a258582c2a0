r"""Tilt-compensated magnetic azimuth, field strength and dip (the paper's eqs. 1, 2, 5, 12-13).

All headings here are **magnetic** (clockwise from magnetic north); turn them
into true / grid / map headings with :mod:`pdr.reference`.

Frames: Android device frame (x right of the screen, y top of the screen, z
out of the screen); the accelerometer gives the at-rest specific force,
pointing up. The *levelled device frame* used for horizontal vectors is the
device frame turned by −roll and −pitch so that it is level: its x is the
horizontal "right" of the device, its y the horizontal "forward" (the
projection of device +y), its z up.

Eq. 5 in the Android device frame (derivation)
----------------------------------------------
The paper writes eq. 5 in aerospace body axes (x forward, y right, z down):
with pitch θ (nose up positive) and roll φ (right side down positive), the
level-frame field is ``Ry(θ) Rx(φ) H``, whose horizontal rows are

    Xh = Hx cosθ + Hy sinθ sinφ + Hz sinθ cosφ,    Yh = Hy cosφ − Hz sinφ

(Xh forward, Yh right), and the azimuth clockwise from north is
``atan2(−Yh, Xh)`` (the field points north: forward = H cosψ, right = −H sinψ).
Android's axes relate to those by forward = +y, right = +x, down = −z, and
the pitch ``asin(a_y/|a|)`` (top edge up positive: minus Android ``getOrientation``'s
pitch) and roll ``atan2(−a_x, a_z)`` of :func:`pdr.frames.pitch_roll_rad` are exactly θ and φ:
at rest the aerospace specific force is ``g (sinθ, −sinφ cosθ, −cosφ cosθ)``
(forward, right, down), i.e. Android ``a = g (−sinφ cosθ, sinθ, cosφ cosθ)``.
Substituting Hx→m_y, Hy→m_x, Hz→−m_z:

    h_fwd   = m_y cosθ + m_x sinθ sinφ − m_z sinθ cosφ
    h_right = m_x cosφ + m_z sinφ
    h_up    = m_y sinθ − m_x cosθ sinφ + m_z cosθ cosφ

and the device heading (eq. 2 / 12 in this project's convention) is

    ψ = atan2(−h_right, h_fwd)         (clockwise from north, of device +y).

Lying flat (θ = φ = 0) this is ``atan2(−m_x, m_y)``: the paper's eq. 2 with its
axes mapped onto Android's. The same numbers come from the cross-product
construction of Android ``getRotationMatrix`` (:func:`pdr.frames.device_heading_rad`);
both are tested against ``scipy.spatial.transform.Rotation``. The trig-free form
used by :func:`tilt_compensated_heading_rad` writes ``sinθ = a_y/|a|``,
``cosθ = sqrt(a_x² + a_z²)/|a|``, ``sinφ = −a_x/sqrt(a_x² + a_z²)``,
``cosφ = a_z/sqrt(a_x² + a_z²)``.

References
----------
D. Lee, J. Oh, "A Study on magnetic sensor calibration for indoor smartphone
position tracking" (eqs. 1, 2, 5, 12, 13). T. Ozyagcilar, "Implementing a
Tilt-Compensated eCompass using Accelerometer and Magnetometer Sensors",
Freescale AN4248 (2012).
"""

from __future__ import annotations

import numpy as np

from pdr.errors import TraceError
from pdr.frames import (  # eq. 5 helpers live in pdr.frames so that calibration need not import compass
    azimuth_from_horizontal_rad,
    calibrated_heading_rad,
    device_heading_rad,
    dip_angle_deg,
    horizontal_vector_ut,
    walking_heading_rad,
)

__all__ = [
    "field_strength_ut",
    "dip_angle_deg",
    "levelled_field_ut",
    "horizontal_vector_ut",
    "azimuth_from_horizontal_rad",
    "tilt_compensated_heading_rad",
    "calibrated_heading_rad",
    "planar_heading_rad",
    "device_heading_rad",
    "walking_heading_rad",
    "disturbance_flags",
    "field_disturbance",
]


def _vec3(a: np.ndarray, name: str) -> np.ndarray:
    v = np.asarray(a, dtype=np.float64)
    if v.shape[-1:] != (3,):
        raise TraceError(f"{name}: expected (N, 3) or (3,) vectors, found shape {v.shape}")
    return v


def field_strength_ut(mag_ut: np.ndarray) -> np.ndarray:
    """Field strength ``A = sqrt(Hx² + Hy² + Hz²)`` per sample (the paper's eq. 1), µT.

    >>> float(field_strength_ut(np.array([3.0, 4.0, 12.0])))
    13.0
    """
    m = _vec3(mag_ut, "mag_ut")
    return np.sqrt(np.einsum("...i,...i->...", m, m))


def levelled_field_ut(mag_ut: np.ndarray, pitch_rad: np.ndarray, roll_rad: np.ndarray) -> np.ndarray:
    """The field in the levelled device frame (right, forward, up), µT: eq. 5 for Android axes.

    Parameters
    ----------
    mag_ut : (N, 3) float, device frame, µT.
    pitch_rad, roll_rad : (N,) float (:func:`pdr.frames.pitch_roll_rad`).

    Returns
    -------
    (N, 3) float: ``h_right, h_fwd, h_up`` (see the module docstring).
    """
    m = _vec3(mag_ut, "mag_ut")
    st, ct = np.sin(pitch_rad), np.cos(pitch_rad)
    sp, cp = np.sin(roll_rad), np.cos(roll_rad)
    mx, my, mz = m[..., 0], m[..., 1], m[..., 2]
    h_fwd = my * ct + mx * st * sp - mz * st * cp
    h_right = mx * cp + mz * sp
    h_up = my * st - mx * ct * sp + mz * ct * cp
    return np.stack([h_right, h_fwd, h_up], axis=-1)


def tilt_compensated_heading_rad(mag_ut: np.ndarray, acc_mps2: np.ndarray) -> np.ndarray:
    """Tilt-compensated device heading by eq. 5 (Android getOrientation azimuth), radians in [0, 2π).

    Equal to :func:`pdr.frames.device_heading_rad` (the cross-product
    construction); undefined where device +y is vertical.
    """
    return azimuth_from_horizontal_rad(horizontal_vector_ut(mag_ut, acc_mps2))


def planar_heading_rad(mag_ut: np.ndarray) -> np.ndarray:
    """Heading from the sensor's own x, y values, no tilt compensation (the paper's eq. 13), radians.

    Right only when the phone lies flat; the paper's pipeline (b) uses it.
    """
    m = _vec3(mag_ut, "mag_ut")
    return azimuth_from_horizontal_rad(m[..., :2])


def field_disturbance(
    mag_ut: np.ndarray,
    acc_mps2: np.ndarray | None,
    expected_total_ut: float,
    expected_dip_deg: float | None,
    field_tolerance_ut: float,
    dip_tolerance_deg: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Field strength and dip per sample, and where they leave the expected field's band.

    Parameters
    ----------
    mag_ut : (N, 3) calibrated field, µT.
    acc_mps2 : (N, 3) up-pointing specific force (any length: unit up vectors
        too), or None (no dip).
    expected_total_ut : float, µT.
    expected_dip_deg : float or None (the dip is then not tested), degrees.
    field_tolerance_ut : float
        Band on the field strength, ± µT.
    dip_tolerance_deg : float
        Band on the dip, ± degrees.

    Returns
    -------
    disturbed : (N,) bool
        True where the strength (:func:`field_strength_ut`) or the dip
        (:func:`dip_angle_deg`) is outside its band, or is not finite.
    total_ut : (N,) float, µT.
    dip_deg : (N,) float, degrees, down positive (NaN without ``acc_mps2``).
    """
    total = field_strength_ut(mag_ut)
    bad = ~(np.abs(total - expected_total_ut) <= field_tolerance_ut)
    if acc_mps2 is None:
        return bad, total, np.full(total.shape, np.nan)
    dip = dip_angle_deg(mag_ut, acc_mps2)
    if expected_dip_deg is not None:
        bad |= ~(np.abs(dip - expected_dip_deg) <= dip_tolerance_deg)
    return bad, total, dip


def disturbance_flags(
    mag_ut: np.ndarray,
    acc_mps2: np.ndarray | None,
    expected_total_ut: float,
    expected_dip_deg: float | None = None,
    field_tolerance: float = 0.10,
    dip_tolerance_deg: float = 5.0,
) -> np.ndarray:
    """True where a (calibrated) sample disagrees with the expected field: a disturbed reading.

    The paper's field-strength indicator (eq. 1, its "35–40 µT" band) with the
    band centred on the expected field (the World Magnetic Model at the place,
    or a calibration's own fitted field), plus the dip angle where the
    accelerometer and an expected dip are given.

    Parameters
    ----------
    mag_ut : (N, 3) calibrated field, µT.
    acc_mps2 : (N, 3) or None.
    expected_total_ut : float
    expected_dip_deg : float or None
    field_tolerance : float
        Relative band on the field strength (0.10 = ±10 %).
    dip_tolerance_deg : float

    Returns
    -------
    (N,) bool
    """
    return field_disturbance(
        mag_ut, acc_mps2, expected_total_ut, expected_dip_deg, field_tolerance * expected_total_ut, dip_tolerance_deg
    )[0]



_TOTAL_BIN_UT, _TOTAL_BINS = 0.5, 500  # running field-strength histogram: 0..250 µT
_DIP_BIN_DEG, _DIP_BINS = 0.5, 360  # running dip histogram: −90..90°
_MODEL_FIT_MIN = 0.10  # the model's dip band must have held this share of the samples, else running


def _hist_median(counts: np.ndarray, width: float, lo: float) -> float:
    """Median of a histogram (bin centre), NaN when empty."""
    c = np.cumsum(counts)
    if c.size == 0 or c[-1] == 0:
        return float("nan")
    return lo + (int(np.searchsorted(c, 0.5 * c[-1])) + 0.5) * width


class FieldCheck:
    """Causal field-strength and dip check of calibrated magnetometer samples.

    A sample is accepted when ``| |B| − B_ref | ≤ max_field_dev_ut`` and
    ``| dip − dip_ref | ≤ max_dip_dev_deg``. The references come from the World Magnetic Model
    (or a calibration's own fitted field) when given; the samples seen so far build running
    histograms of strength and dip, whose medians stand in where no model is given; the running
    strength also replaces the model's where, after ``warmup_samples``, the two disagree by more
    than the band (a steel building, a phone whose OS calibration reads low): ``source_b`` then
    says ``running``. The model's dip is kept (a scale error does not move the dip, and a long
    disturbed stretch must not teach the check its dip), unless its band has held under 10 % of
    the samples so far: then the model does not fit the recording at all and the running dip
    stands in (degrade, not refuse the walk).
    The references move only at :meth:`close_interval` (the heading filter's node), so the
    batch replay (:func:`field_check_replay`) gives the same flags.

    Parameters
    ----------
    max_field_dev_ut, max_dip_dev_deg : float
        Bands, µT and degrees.
    expected_total_ut, expected_dip_deg : float or None
        Model references (None: none).
    warmup_samples : int
        Samples before the running medians may overrule (or stand in for) a reference.
    """

    def __init__(self, max_field_dev_ut: float, max_dip_dev_deg: float, expected_total_ut: float | None = None,
                 expected_dip_deg: float | None = None, warmup_samples: int = 500) -> None:
        self.tol_b, self.tol_d = float(max_field_dev_ut), float(max_dip_dev_deg)
        self.model_b, self.model_d = expected_total_ut, expected_dip_deg
        self.warmup = int(warmup_samples)
        self.reset()

    def reset(self) -> None:
        """Forget the running histograms."""
        self.hist_b = [0] * _TOTAL_BINS  # plain lists: a sample's increment costs ~0.1 µs
        self.hist_d = [0] * _DIP_BINS
        self.n = 0
        self._n_closed = -1
        self.ref_b, self.ref_d = self.model_b, self.model_d
        self.source_b = "model" if self.model_b is not None else "running"

    def update(self, total_ut: float, dip_deg: float) -> bool:
        """Check one sample against the current references (and record it). Returns accepted."""
        if total_ut == total_ut:  # not NaN
            i = int(total_ut / _TOTAL_BIN_UT)
            self.hist_b[i if 0 <= i < _TOTAL_BINS else (0 if i < 0 else _TOTAL_BINS - 1)] += 1
            self.n += 1
            if dip_deg == dip_deg:
                j = int((dip_deg + 90.0) / _DIP_BIN_DEG)
                self.hist_d[j if 0 <= j < _DIP_BINS else (0 if j < 0 else _DIP_BINS - 1)] += 1
        rb, rd = self.ref_b, self.ref_d
        ok = rb is None or abs(total_ut - rb) <= self.tol_b
        if rd is not None:
            ok = ok and abs(dip_deg - rd) <= self.tol_d
        return bool(ok)

    def close_interval(self) -> None:
        """Re-evaluate the references from what has been seen (called once per filter node)."""
        if self.n < self.warmup or self.n == self._n_closed:
            return  # before the warm-up the model's; nothing new seen: the references stand
        self._n_closed = self.n
        self.ref_b, self.ref_d, self.source_b = _field_references(
            np.asarray(self.hist_b), np.asarray(self.hist_d), self.n, self.model_b, self.model_d,
            self.tol_b, self.tol_d, self.warmup
        )


def _field_references(hist_b, hist_d, n, model_b, model_d, tol_b, tol_d, warmup):  # noqa: ANN001, ANN202
    if n < warmup:
        return model_b, model_d, "model" if model_b is not None else "running"
    mb = _hist_median(hist_b, _TOTAL_BIN_UT, 0.0)
    md = _hist_median(hist_d, _DIP_BIN_DEG, -90.0)
    if model_b is not None and abs(mb - model_b) <= tol_b:
        rb, src = model_b, "model"
    else:
        rb, src = mb, "running"
    # the dip keeps the model's where there is one (a magnetometer's scale error, an OS calibration
    # reading low, moves the strength, not the dip; a disturbed stretch must not teach its dip),
    # unless the model's band has held almost none of the samples so far: then the model does not
    # fit this recording (a building's own field, a phone whose axes are off) and the running dip
    # stands in rather than refusing the whole walk
    rd = model_d if model_d is not None else (md if md == md else None)
    if model_d is not None and md == md:
        n_d = int(hist_d.sum())
        lo = max(int((model_d - tol_d + 90.0) / _DIP_BIN_DEG), 0)
        hi = min(int((model_d + tol_d + 90.0) / _DIP_BIN_DEG) + 1, _DIP_BINS)
        if n_d and int(hist_d[lo:hi].sum()) < _MODEL_FIT_MIN * n_d:
            rd, src = md, "running"
    return rb, rd, src


def _field_references_vec(hb: np.ndarray, hd: np.ndarray, nn: np.ndarray, check: FieldCheck):  # noqa: ANN202
    """:func:`_field_references` for every row of cumulated histograms (K, bins): NaN for None."""
    k = hb.shape[0]
    mb0 = np.nan if check.model_b is None else float(check.model_b)
    md0 = np.nan if check.model_d is None else float(check.model_d)
    cb = np.cumsum(hb, axis=1)
    cd = np.cumsum(hd, axis=1)
    nb_tot, nd_tot = cb[:, -1], cd[:, -1]
    with np.errstate(invalid="ignore"):
        ib = np.argmax(cb >= 0.5 * nb_tot[:, None], axis=1)
        idd = np.argmax(cd >= 0.5 * nd_tot[:, None], axis=1)
    mb = np.where(nb_tot > 0, 0.0 + (ib + 0.5) * _TOTAL_BIN_UT, np.nan)
    md = np.where(nd_tot > 0, -90.0 + (idd + 0.5) * _DIP_BIN_DEG, np.nan)
    warm = nn >= check.warmup
    if check.model_b is not None:
        model_ok = np.abs(mb - mb0) <= check.tol_b
        rb = np.where(model_ok, mb0, mb)
        run = ~model_ok
    else:
        rb, run = mb, np.ones(k, dtype=bool)
    if check.model_d is not None:
        rd = np.full(k, md0)
        lo = max(int((md0 - check.tol_d + 90.0) / _DIP_BIN_DEG), 0)
        hi = min(int((md0 + check.tol_d + 90.0) / _DIP_BIN_DEG) + 1, _DIP_BINS)
        band = cd[:, hi - 1] - (cd[:, lo - 1] if lo > 0 else 0)
        off = np.isfinite(md) & (nd_tot > 0) & (band < _MODEL_FIT_MIN * nd_tot)
        rd = np.where(off, md, rd)
        run = run | off
    else:
        rd = md
    rb = np.where(warm, rb, mb0)
    rd = np.where(warm, rd, md0)
    run = np.where(warm, run, check.model_b is None)
    return rb, rd, run


def field_check_replay(
    total_ut: np.ndarray, dip_deg: np.ndarray, node: np.ndarray, check: FieldCheck
) -> tuple[np.ndarray, np.ndarray]:
    """:class:`FieldCheck` over a recording: accepted flags per sample, vectorized over samples.

    Parameters
    ----------
    total_ut, dip_deg : (N,) float, per magnetometer sample, in time order.
    node : (N,) int, non-decreasing
        The filter interval of each sample (the references move between intervals).
    check : FieldCheck
        Gives the bands and the model references (its state is not used or changed).

    Returns
    -------
    accepted : (N,) bool
    source_running : (K,) bool
        Per interval up to ``node.max()``, whether the running median was the strength reference.
    """
    b = np.asarray(total_ut, dtype=np.float64)
    d = np.asarray(dip_deg, dtype=np.float64)
    node = np.asarray(node, dtype=np.int64)
    k = int(node.max()) + 1 if node.size else 0
    fin = np.isfinite(b)
    bi = np.clip((b[fin] / _TOTAL_BIN_UT).astype(np.int64), 0, _TOTAL_BINS - 1)
    # (node, bin) counts, cumulated over nodes: what close_interval() had seen after each node
    hb = np.bincount(node[fin] * _TOTAL_BINS + bi, minlength=k * _TOTAL_BINS).reshape(k, _TOTAL_BINS)
    fd = fin & np.isfinite(d)
    di = np.clip(((d[fd] + 90.0) / _DIP_BIN_DEG).astype(np.int64), 0, _DIP_BINS - 1)
    hd = np.bincount(node[fd] * _DIP_BINS + di, minlength=k * _DIP_BINS).reshape(k, _DIP_BINS)
    np.cumsum(hb, axis=0, out=hb)
    np.cumsum(hd, axis=0, out=hd)
    nn = hb.sum(axis=1)
    # the references after closing each interval, all intervals at once (as _field_references)
    rb_after, rd_after, run_after = _field_references_vec(hb, hd, nn, check)
    # in force during interval j: as closed after j − 1 (the model's, or none, for the first)
    mb0 = np.nan if check.model_b is None else check.model_b
    md0 = np.nan if check.model_d is None else check.model_d
    ref_b = np.r_[mb0, rb_after[:-1]]
    ref_d = np.r_[md0, rd_after[:-1]]
    run = np.r_[check.model_b is None, run_after[:-1]]
    rb_s, rd_s = ref_b[node], ref_d[node]
    ok = np.isnan(rb_s) | (np.abs(b - rb_s) <= check.tol_b)
    ok &= np.isnan(rd_s) | (np.abs(d - rd_s) <= check.tol_d)
    return ok, run
