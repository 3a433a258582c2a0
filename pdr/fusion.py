"""Gyro + compass heading filter (Kalman), with disturbance rejection.

Indoors the magnetic field is bent by steel: the compass heading is right on
average but wrong by tens of degrees in places. The gyroscope turns the
heading accurately over a minute but knows no north. This filter takes the
turns from the gyroscope and the north from the compass, and ignores the
compass where the field is visibly disturbed.

State (per filter node, every ``dt_s``): ``x = [ψ, b]``, the heading of the
walking axis (radians, clockwise from the compass's north, unwrapped) and the
gyro's yaw-rate bias (rad/s, in the heading's sense).

- Predict: ``ψ ← ψ + (u − b)·dt`` with ``u`` the mean heading rate from the
  gyroscope over the interval (``−ω·ĝ``, the rate about the up axis, clockwise
  positive); ``F = [[1, −dt], [0, 1]]``, ``Q = diag(σ_ψ² dt, σ_b² dt)``.
- Update: ``z`` = circular mean of the compass headings of the accepted samples
  in the interval, ``H = [1, 0]``, ``R = σ_c² / f`` with ``f`` the accepted
  fraction. The innovation is wrapped to [−π, π).
- Rejection: a sample is refused when its field strength differs from the
  expected total field by more than ``max_field_dev_ut`` or its dip from the
  expected inclination by more than ``max_dip_dev_deg`` (World Magnetic Model
  for the place and date, :mod:`pdr.geomag`); an interval is refused when
  fewer than ``min_accept_fraction`` of its samples pass, or when the
  innovation exceeds ``gate_sigma`` standard deviations (chi-square gate).
- Offline, a Rauch–Tung–Striebel smoother runs backwards over the nodes, so
  the north found later in the walk also corrects its start.

Between nodes the heading follows the gyroscope sample by sample.

The two-state filter is written out in plain floats, equation by equation
(a few µs per node instead of ~40 µs through ``filterpy`` and no import of
``scipy.stats`` on the ``pdr track`` path); ``tests/test_fusion.py`` checks
it step by step against ``filterpy.kalman.KalmanFilter`` and a matrix RTS.

References
----------
Rauch, H. E., Tung, F., Striebel, C. T. (1965). Maximum likelihood estimates
of linear dynamic systems. AIAA J. 3(8).
Afzal, M. H., Renaudin, V., Lachapelle, G. (2011). Magnetic field based
heading estimation for pedestrian navigation environments. IPIN 2011.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pdr.attitude import gyro_heading_rate  # the one implementation; re-exported here
from pdr.compass import field_disturbance
from pdr.errors import ConfigError

__all__ = ["FusionConfig", "FusionResult", "HeadingFilter", "field_quality", "fuse_heading", "gyro_heading_rate"]


@dataclass(frozen=True)
class FusionConfig:
    """Options of :func:`fuse_heading`.

    Attributes
    ----------
    dt_s : float
        Interval between filter nodes, s.
    sigma_compass_deg : float
        Standard deviation of an accepted compass heading (indoor field), deg.
    sigma_heading_deg_per_sqrt_s : float
        Heading random walk of the gyro integration, deg/√s.
    sigma_bias_deg_s_per_sqrt_s : float
        Gyro yaw bias random walk, (deg/s)/√s.
    initial_bias_sigma_deg_s : float
        Prior standard deviation of the gyro yaw bias, deg/s.
    max_field_dev_ut : float
        Largest accepted |‖B‖ − expected total field|, µT.
    max_dip_dev_deg : float
        Largest accepted |dip − expected inclination|, deg.
    min_accept_fraction : float
        Fewest accepted samples in an interval for it to update the filter.
    gate_sigma : float
        Innovation gate, in standard deviations of the innovation.
    init_window_s : float
        The initial heading is the circular mean of compass minus gyro integral
        over the accepted samples of the first ``init_window_s``, s.
    reset_after_s : float
        After this long with every compass measurement refused by the gate, the
        filter takes the compass again (it had locked onto a wrong heading), s.
    smooth : bool
        Run the RTS smoother (offline); False gives the causal filter.
    tumble_rate_radps : float
        Body rate about horizontal axes above which the gyroscope no longer tells the tracked
        axis's heading (a phone tumbled through a calibration motion: the axis swings through the
        vertical, where its azimuth jumps), rad/s. Hand sway while walking stays below it.
    tumble_sigma_per_rad : float
        Heading variance added per radian of such tumbling: ``P00 += (k Σ max(|ω_h| − ω_t, 0) Δt)²``
        per node, so that after a calibration motion the compass takes the heading back at once.
    """

    dt_s: float = 0.5
    sigma_compass_deg: float = 25.0
    sigma_heading_deg_per_sqrt_s: float = 0.3
    sigma_bias_deg_s_per_sqrt_s: float = 0.02
    initial_bias_sigma_deg_s: float = 0.3
    max_field_dev_ut: float = 12.0
    max_dip_dev_deg: float = 12.0
    min_accept_fraction: float = 0.3
    gate_sigma: float = 3.0
    init_window_s: float = 30.0
    reset_after_s: float = 10.0
    smooth: bool = True
    tumble_rate_radps: float = 1.0
    tumble_sigma_per_rad: float = 0.0

    def __post_init__(self) -> None:
        for name in ("dt_s", "sigma_compass_deg", "gate_sigma"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"fusion.{name}: expected > 0, found {getattr(self, name)}")
        if not 0 <= self.min_accept_fraction <= 1:
            raise ConfigError(f"fusion.min_accept_fraction: expected 0..1, found {self.min_accept_fraction}")


@dataclass(frozen=True)
class FusionResult:
    """Output of :func:`fuse_heading`.

    Attributes
    ----------
    heading_rad : (N,) float
        Fused heading of the walking axis at every input sample, radians,
        clockwise from the compass's north, unwrapped (continuous).
    accepted : (N,) bool
        Samples whose field passed the strength/dip test.
    node_t_s : (K,) float
        Times of the filter nodes, s.
    node_used : (K,) bool
        Nodes whose compass measurement updated the filter.
    bias_radps : (K,) float
        Estimated gyro yaw bias at the nodes, rad/s.
    sigma_deg : (K,) float
        Posterior heading standard deviation at the nodes, deg.
    """

    heading_rad: np.ndarray
    accepted: np.ndarray
    node_t_s: np.ndarray
    node_used: np.ndarray
    bias_radps: np.ndarray
    sigma_deg: np.ndarray

    @property
    def accept_fraction(self) -> float:
        """Share of samples whose field passed the disturbance test."""
        return float(np.mean(self.accepted)) if self.accepted.size else 0.0


def field_quality(
    mag_ut: np.ndarray,
    up: np.ndarray,
    expected_total_ut: float,
    expected_dip_deg: float,
    config: FusionConfig,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Which samples have an undisturbed field (:func:`pdr.compass.field_disturbance`, absolute bands).

    Returns
    -------
    accepted : (N,) bool
    total_ut : (N,) float, field strength
    dip_deg : (N,) float, dip (down positive) ``asin(−B·û / ‖B‖)``
    """
    bad, total, dip = field_disturbance(
        mag_ut, up, expected_total_ut, expected_dip_deg, config.max_field_dev_ut, config.max_dip_dev_deg
    )
    return ~bad, total, dip


def fuse_heading(
    t_s: np.ndarray,
    rate_radps: np.ndarray,
    compass_rad: np.ndarray,
    accepted: np.ndarray,
    config: FusionConfig | None = None,
) -> FusionResult:
    """Fuse gyro heading rate and compass heading.

    Parameters
    ----------
    t_s : (N,) float, s, increasing (uniform or not).
    rate_radps : (N,) float
        Heading rate, clockwise positive, rad/s (:func:`gyro_heading_rate`).
    compass_rad : (N,) float
        Compass heading of the walking axis, radians clockwise from north
        (NaN where unknown).
    accepted : (N,) bool
        Samples whose compass heading may be used (:func:`field_quality`).
    config : FusionConfig, optional

    Returns
    -------
    FusionResult

    Examples
    --------
    A constant 30° compass with a fixed gyro bias of 0.01 rad/s (0.57°/s, about
    twice the prior bias σ, so the filter needs a couple of minutes to learn it):

    >>> t = np.arange(0, 120, 0.02)
    >>> r = fuse_heading(t, np.full(t.size, 0.01), np.full(t.size, np.radians(30)), np.ones(t.size, bool))
    >>> bool(abs(np.degrees(r.heading_rad[-1]) - 30) < 1)
    True
    """
    cfg = config or FusionConfig()
    t = np.asarray(t_s, dtype=np.float64)
    rate = np.asarray(rate_radps, dtype=np.float64)
    rate = np.where(np.isfinite(rate), rate, 0.0)  # a dropped gyro sample must not poison the integral
    comp = np.asarray(compass_rad, dtype=np.float64)
    acc_ok = np.asarray(accepted, dtype=bool) & np.isfinite(comp)
    # gyro heading integral at every sample (trapezoid)
    dt = np.diff(t)
    gcum = np.r_[0.0, np.cumsum(0.5 * (rate[1:] + rate[:-1]) * dt)]
    # nodes
    k = max(int(np.ceil((t[-1] - t[0]) / cfg.dt_s)), 1)
    edges = t[0] + np.arange(k + 1) * cfg.dt_s
    edges[-1] = max(edges[-1], t[-1])
    node_t = edges[1:]
    g_at = np.interp(edges, t, gcum)
    du = np.diff(g_at)  # gyro heading change per interval
    # compass per interval: circular mean of accepted samples
    seg = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, k - 1)
    w = acc_ok.astype(np.float64)
    # compare the compass with the gyro integral inside the interval (removes the turn within it)
    rel = np.where(acc_ok, comp - gcum, 0.0)
    cr = np.bincount(seg, np.where(acc_ok, np.cos(rel), 0.0), k)
    sr = np.bincount(seg, np.where(acc_ok, np.sin(rel), 0.0), k)
    cnt = np.bincount(seg, minlength=k).astype(np.float64)
    nacc = np.bincount(seg, w, k)
    frac = np.where(cnt > 0, nacc / np.maximum(cnt, 1), 0.0)
    z_rel = np.arctan2(sr, cr)  # compass − gyro integral, per interval
    z = z_rel + g_at[1:]  # compass heading referred to the interval's end
    has = frac >= max(cfg.min_accept_fraction, 1e-9)

    sig_c = np.radians(cfg.sigma_compass_deg)
    q_h = np.radians(cfg.sigma_heading_deg_per_sqrt_s) ** 2
    q_b = np.radians(cfg.sigma_bias_deg_s_per_sqrt_s) ** 2
    first = int(np.argmax(has)) if has.any() else -1
    # initial heading: circular mean of (compass − gyro integral) over the first init_window_s of
    # accepted samples (one bad first second does not lock the filter onto a wrong north)
    early = acc_ok & (t <= t[0] + cfg.init_window_s)
    if not early.any():
        early = acc_ok
    if early.any():
        psi0 = float(np.angle(np.mean(np.exp(1j * (comp[early] - gcum[early]))))) + gcum[0]
    else:
        psi0 = 0.0
    r_all = sig_c**2 / np.maximum(frac, 1e-9)
    out = _kalman_forward(
        du,
        np.diff(edges),
        z,
        r_all,
        has,
        (float(psi0), 0.0),
        (float(np.pi**2 if first < 0 else sig_c**2), float(np.radians(cfg.initial_bias_sigma_deg_s) ** 2)),
        q_h,
        q_b,
        cfg.gate_sigma,
        cfg.reset_after_s,
    )
    xs, ps, xp, pp, used = out
    if cfg.smooth and k > 1:
        xs, ps = _rts(xs, ps, xp, pp, np.diff(edges))
    psi = xs[:, 0]
    bias = xs[:, 1]
    # heading at samples: gyro integral plus a correction interpolated between nodes
    corr_nodes = psi - g_at[1:]
    corr = np.interp(t, node_t, corr_nodes)
    heading = gcum + corr
    return FusionResult(
        heading_rad=heading,
        accepted=np.asarray(accepted, dtype=bool),
        node_t_s=node_t,
        node_used=used,
        bias_radps=bias,
        sigma_deg=np.degrees(np.sqrt(np.maximum(ps[:, 0], 0.0))),
    )


def _kalman_forward(du, dt, z, r, has, x0, p0, q_h, q_b, gate, reset_after_s=np.inf):
    """The forward pass in plain floats (2 states: a few µs per node).

    Per node i (``filterpy.kalman.KalmanFilter`` gives the same numbers, see the tests):

    - predict: ``x = F x + B u`` with ``F = [[1, −dt], [0, 1]]``, ``B u = [du, 0]``;
      ``P = F P F' + Q``, ``Q = diag(q_h dt, q_b dt)``
    - gate: ``ν = wrap(z − ψ)``, ``S = P00 + R``; skip when ``ν² > gate² S``
    - update: ``K = P H' / S``, ``x = x + K ν``, ``P = (I − K H) P``
    - reset: after ``reset_after_s`` of compass measurements all refused by the gate, the
      heading variance is raised by ``ν²`` (a heading jump the filter had missed) and the
      measurement is taken.

    Returns
    -------
    xs (K, 2), ps (K, 3) as (P00, P01, P11), priors xp, pp of the same shapes, used (K,) bool.
    """
    k = du.shape[0]
    xs = np.empty((k, 2))
    ps = np.empty((k, 3))
    xp = np.empty((k, 2))
    pp = np.empty((k, 3))
    used = np.zeros(k, dtype=bool)
    psi, b = x0
    p00, p01, p11 = p0[0], 0.0, p0[1]
    two_pi = 2.0 * np.pi
    g2 = gate * gate
    refused = 0.0
    du_l, dt_l, z_l, r_l, has_l = du.tolist(), dt.tolist(), z.tolist(), r.tolist(), has.tolist()
    for i in range(k):
        d = dt_l[i]
        # x = F x + B u
        psi = psi + du_l[i] - b * d
        # P = F P F' + Q
        p00 = p00 - 2.0 * d * p01 + d * d * p11 + q_h * d
        p01 = p01 - d * p11
        p11 = p11 + q_b * d
        xp[i, 0], xp[i, 1] = psi, b
        pp[i, 0], pp[i, 1], pp[i, 2] = p00, p01, p11
        if has_l[i]:
            nu = (z_l[i] - psi + np.pi) % two_pi - np.pi  # innovation wrapped to [−π, π)
            s_ = p00 + r_l[i]
            if nu * nu > g2 * s_:
                refused += d
                if refused >= reset_after_s:  # locked out: take the compass again
                    p00 += nu * nu
                    s_ = p00 + r_l[i]
                    pp[i, 0] = p00
            if nu * nu <= g2 * s_:
                refused = 0.0
                k0, k1 = p00 / s_, p01 / s_  # K = P H' S⁻¹
                psi, b = psi + k0 * nu, b + k1 * nu  # x = x + K ν
                p00, p01, p11 = (1.0 - k0) * p00, (1.0 - k0) * p01, p11 - k1 * p01  # P = (I − K H) P
                used[i] = True
        xs[i, 0], xs[i, 1] = psi, b
        ps[i, 0], ps[i, 1], ps[i, 2] = p00, p01, p11
    return xs, ps, xp, pp, used


def _rts(xs: np.ndarray, ps: np.ndarray, xp: np.ndarray, pp: np.ndarray, dt: np.ndarray):
    """Rauch–Tung–Striebel smoother with the forward pass's own priors (control input included).

    ``C_k = P_k F_k+1' (P⁻_k+1)⁻¹``; ``x̂_k = x_k + C_k (x̂_k+1 − x⁻_k+1)``;
    ``P̂_k = P_k + C_k (P̂_k+1 − P⁻_k+1) C_k'`` (2 × 2, in plain floats).
    """
    k = xs.shape[0]
    xs_l, ps_l, xp_l, pp_l, dt_l = xs.tolist(), ps.tolist(), xp.tolist(), pp.tolist(), dt.tolist()
    sx = [row[:] for row in xs_l]
    sp = [row[:] for row in ps_l]
    for i in range(k - 2, -1, -1):
        a00, a01, a11 = ps_l[i]
        d = dt_l[i + 1]
        # P_k F' with F' = [[1, 0], [−d, 1]]
        m00, m01 = a00 - d * a01, a01
        m10, m11 = a01 - d * a11, a11
        q00, q01, q11 = pp_l[i + 1]
        det = q00 * q11 - q01 * q01
        i00, i01, i11 = q11 / det, -q01 / det, q00 / det
        c00 = m00 * i00 + m01 * i01
        c01 = m00 * i01 + m01 * i11
        c10 = m10 * i00 + m11 * i01
        c11 = m10 * i01 + m11 * i11
        e0 = sx[i + 1][0] - xp_l[i + 1][0]
        e1 = sx[i + 1][1] - xp_l[i + 1][1]
        sx[i][0] = xs_l[i][0] + c00 * e0 + c01 * e1
        sx[i][1] = xs_l[i][1] + c10 * e0 + c11 * e1
        g00 = sp[i + 1][0] - q00
        g01 = sp[i + 1][1] - q01
        g11 = sp[i + 1][2] - q11
        # C G C'
        h00 = c00 * g00 + c01 * g01
        h01 = c00 * g01 + c01 * g11
        h10 = c10 * g00 + c11 * g01
        h11 = c10 * g01 + c11 * g11
        sp[i][0] = a00 + h00 * c00 + h01 * c01
        sp[i][1] = a01 + h00 * c10 + h01 * c11
        sp[i][2] = a11 + h10 * c10 + h11 * c11
    return np.asarray(sx), np.asarray(sp)


class HeadingFilter:
    """The causal heading Kalman filter over ``x = [ψ, b]``, one node at a time (filterpy style).

    The same two-state model as :func:`fuse_heading`, with its pieces public so a live heading
    provider and the batch replay call the very same code: :meth:`predict` with the gyroscope's
    heading change over a node interval, then :meth:`update` with the compass measurement of that
    interval (or no update when the field was disturbed there). No look-ahead: the filter starts
    uninitialised (heading relative, ``P00 = π²``) and takes its first accepted compass
    measurement as its initial heading, with that measurement's variance.

    Attributes
    ----------
    psi : float
        Heading of the walking axis, rad, clockwise from the compass's north, unwrapped.
    b : float
        Gyro heading-rate bias, rad/s.
    p00, p01, p11 : float
        Covariance ``P`` (rad², rad²/s, rad²/s²).
    initialized : bool
        A compass measurement has fixed the north.
    used : bool
        The last :meth:`update` took its measurement (False: none, or refused by the gate).
    """

    __slots__ = ("q_h", "q_b", "g2", "reset_after_s", "p11_0", "psi", "b", "p00", "p01", "p11",
                 "initialized", "used", "refused_s")

    def __init__(self, config: FusionConfig | None = None) -> None:
        cfg = config or FusionConfig()
        self.q_h = float(np.radians(cfg.sigma_heading_deg_per_sqrt_s) ** 2)
        self.q_b = float(np.radians(cfg.sigma_bias_deg_s_per_sqrt_s) ** 2)
        self.g2 = float(cfg.gate_sigma) ** 2
        self.reset_after_s = float(cfg.reset_after_s)
        self.p11_0 = float(np.radians(cfg.initial_bias_sigma_deg_s) ** 2)
        self.reset()

    def reset(self) -> None:
        """Back to the uninitialised state (no north, bias 0)."""
        self.psi, self.b = 0.0, 0.0
        self.p00, self.p01, self.p11 = float(np.pi**2), 0.0, self.p11_0
        self.initialized, self.used, self.refused_s = False, False, 0.0

    def predict(self, du_rad: float, dt_s: float, extra_var_rad2: float = 0.0) -> None:
        """Propagate over one interval: ``x = F x + B u``, ``P = F P F' + Q``.

        Parameters
        ----------
        du_rad : float
            Gyroscope heading change over the interval, rad (clockwise positive).
        dt_s : float
            Interval length, s.
        extra_var_rad2 : float
            Heading variance added on top of ``Q`` (tumbling: :attr:`FusionConfig.tumble_sigma_per_rad`), rad².
        """
        d = dt_s
        # x = F x + B u,  F = [[1, −dt], [0, 1]],  B u = [du, 0]
        self.psi = self.psi + du_rad - self.b * d
        # P = F P F' + Q,  Q = diag(q_h dt, q_b dt)
        p00, p01, p11 = self.p00, self.p01, self.p11
        self.p00 = p00 - 2.0 * d * p01 + d * d * p11 + self.q_h * d + extra_var_rad2
        self.p01 = p01 - d * p11
        self.p11 = p11 + self.q_b * d

    def update(self, z_rad: float, r_rad2: float, dt_s: float) -> bool:
        """Take one compass measurement ``z`` (rad) of variance ``R`` (rad²); ``dt_s`` = the interval.

        The innovation ``ν = wrap(z − ψ)`` is gated at ``gate_sigma`` standard deviations of
        ``S = P00 + R``; after ``reset_after_s`` of refusals the heading variance is raised by
        ``ν²`` and the measurement taken (the filter had locked onto a wrong north).

        Returns
        -------
        bool
            The measurement was used.
        """
        if not self.initialized:
            # first fix of north: x0 = [z, 0], P0 = diag(R, σ_b0²)
            self.psi, self.b = z_rad, 0.0
            self.p00, self.p01, self.p11 = r_rad2, 0.0, self.p11_0
            self.initialized, self.used, self.refused_s = True, True, 0.0
            return True
        nu = (z_rad - self.psi + np.pi) % (2.0 * np.pi) - np.pi  # ν wrapped to [−π, π)
        s_ = self.p00 + r_rad2  # S = H P H' + R
        if nu * nu > self.g2 * s_:
            self.refused_s += dt_s
            if self.refused_s >= self.reset_after_s:  # locked out: take the compass again
                self.p00 += nu * nu
                s_ = self.p00 + r_rad2
        if nu * nu > self.g2 * s_:
            self.used = False
            return False
        self.refused_s = 0.0
        k0, k1 = self.p00 / s_, self.p01 / s_  # K = P H' S⁻¹
        self.psi, self.b = self.psi + k0 * nu, self.b + k1 * nu  # x = x + K ν
        p00, p01, p11 = self.p00, self.p01, self.p11
        self.p00, self.p01, self.p11 = (1.0 - k0) * p00, (1.0 - k0) * p01, p11 - k1 * p01  # P = (I − K H) P
        self.used = True
        return True

    def no_update(self) -> None:
        """An interval without a usable measurement (disturbed field, no samples)."""
        self.used = False

    def sigma_after_deg(self, tau_s: float) -> float:
        """1-σ heading accuracy ``tau_s`` after the last node, deg (180 before north is known)."""
        if not self.initialized:
            return 180.0
        p = self.p00 - 2.0 * tau_s * self.p01 + tau_s * tau_s * self.p11 + self.q_h * tau_s
        return min(float(np.degrees(np.sqrt(max(p, 0.0)))), 180.0)
