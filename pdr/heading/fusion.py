"""The heading filter: a Kalman filter over heading and gyro bias, with disturbance rejection.

Indoors the magnetic field is bent by steel: the compass heading is right on
average but wrong by tens of degrees in places. The gyroscope turns the
heading accurately over a minute but knows no north. This filter takes the
turns from the gyroscope and the north from the compass, and ignores the
compass where the field is visibly disturbed (:func:`pdr.heading_step.check_update`).

State (per filter node, every ``dt_s``): ``x = [ψ, b, s]``, the heading of the
tracked axis (radians, clockwise from the compass's north, unwrapped), the
bias of its gyroscope heading rate (rad/s) and the heading's drift per radian
the phone turns about any axis (rad/rad: a gyroscope's scale and misalignment
errors, rectified by a fast rotation; :attr:`FusionConfig.initial_turn_drift_sigma_deg_per_rad`,
with prior σ 0 the filter is the two-state one exactly).

- Predict: ``ψ ← ψ + Δu − b·dt − s·Δρ`` with ``Δu`` the axis's azimuth change from the
  gyroscope over the interval (:class:`pdr.heading.provider` computes it by exact
  kinematics) and ``Δρ = ∫|ω| dt``; ``F = [[1, −dt, −Δρ], [0, 1, 0], [0, 0, 1]]``,
  ``Q = diag(σ_ψ² dt, σ_b² dt, σ_s² dt)``.
- Rest: when the gyroscope's rest stage moves its bias, ``b`` (what the corrected gyroscope
  still has) moves by as much about up and is measured 0 (``H = [0, 1, 0]``,
  :attr:`FusionConfig.rest_bias_sigma_deg_s`), so a bias learnt at rest is not unlearnt by a
  compass that drifts in motion, and a fast rotation's drift goes to ``s``, not to ``b``.
- Update: ``z`` = circular mean of (compass − gyro integral) over the accepted
  samples of the interval, referred to its end; ``H = [1, 0, 0]``,
  ``R = σ_c² / (f R̄²)`` with ``f`` the accepted fraction and ``R̄`` the mean
  resultant length (how well the samples agree). The innovation is wrapped to
  [−π, π) and gated at ``gate_sigma`` standard deviations; after
  ``reset_after_s`` of refusals the filter takes the compass again.
- No look-ahead: the first accepted measurement fixes the north
  (:class:`HeadingFilter`); before it the heading is relative, accuracy 180°.
- Offline, :func:`rts_smooth` (Rauch–Tung–Striebel) runs backwards over the
  nodes, so the north found later in the walk also corrects its start.

The filter is written out in plain floats, equation by equation, in the compiled heading step
(:func:`pdr.heading_step.kf_predict`, :func:`~pdr.heading_step.kf_update`, :func:`~pdr.heading_step.kf_rest`);
``tests/test_provider.py`` checks it step by step against ``filterpy.kalman.KalmanFilter`` and
``tests/test_fusion.py`` the smoother against the matrix RTS.

References
----------
Rauch, H. E., Tung, F., Striebel, C. T. (1965). Maximum likelihood estimates
of linear dynamic systems. AIAA J. 3(8).
Afzal, M. H., Renaudin, V., Lachapelle, G. (2011). Magnetic field based
heading estimation for pedestrian navigation environments. IPIN 2011.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from pdr.errors import ConfigError
from pdr.motion.stride_limits import check_gyro_bias, check_gyro_scale, finite_within

__all__ = ["DIP_BAND_CAUSAL_DEG", "DIP_BAND_SMOOTHED_DEG", "START_WIDE_CAUSAL_S", "START_WIDE_SMOOTHED_S",
           "FusionConfig", "HeadingFilter", "rts_smooth", "set_filter_parameters", "with_phone_gyro"]

#: The field check's dip band about the model's dip by default, deg (:attr:`FusionConfig.model_dip_band_deg`)
DIP_BAND_SMOOTHED_DEG = 12.0
DIP_BAND_CAUSAL_DEG = 25.0
#: How long after the first north the strength and dip bands are wider by default, s
#: (:attr:`FusionConfig.start_wide_bands`)
START_WIDE_SMOOTHED_S = 20.0
START_WIDE_CAUSAL_S = 0.0


@dataclass(frozen=True)
class FusionConfig:
    """Options of the heading filter (:class:`HeadingFilter`, :func:`pdr.heading.batch.replay_heading`).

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
    gyro_bias_deg_s : float or None
        Prior mean of the gyro yaw bias (of the heading rate: the heading turns by the gyroscope's
        turn less this), deg/s. None (the default): a walker's profile's, learnt from walks with
        truth (:attr:`pdr.motion.stride.StrideProfile.gyro_bias_deg_s`), else 0; a number (0 too)
        overrides the profile's. Once the gyroscope's rest stage learns a bias, that much of the
        prior is taken as learnt (the rest stage corrects the gyroscope itself).
    gyro_scale : float or None
        The gyroscope's turn about the vertical is multiplied by this (its scale error: 1.01 where the
        gyroscope reads 1 % short). None (the default): a walker's profile's, learnt from walks with
        truth (:attr:`pdr.motion.stride.StrideProfile.gyro_scale`), else 1; a number overrides it.
    max_field_dev_ut : float
        Largest accepted |‖B‖ − expected total field|, µT.
    max_dip_dev_deg : float
        Largest accepted |dip − expected inclination|, deg, where the reference is the recording's
        own (a 3-D calibration's fitted dip, or the running median).
    model_dip_dev_deg : float or None
        The same band where the reference is the World Magnetic Model's dip, deg. None (the
        default): :attr:`model_dip_band_deg`, 12° for the smoothed batch and 25° for the causal filter.
    min_accept_fraction : float
        Fewest accepted samples in an interval for it to update the filter.
    gate_sigma : float
        Innovation gate, in standard deviations of the innovation.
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
    field_turn_max_deg : float
        A calibrated field sample is also refused when its direction is more than this far from where
        the gyroscope turned the field (tracked over ``field_turn_tau_s``), deg: a magnet carried with
        the phone, steel walked past. 0: the strength and dip bands alone.
    field_turn_tau_s : float
        How fast the tracked field follows the samples, s.
    start_wide_bands_s : float or None
        For this long after the first north (and before it), the strength and dip bands are 3 times
        wider (:data:`pdr.heading_step.START_BAND_SCALE`), s: at the start of a recording their
        references are the model's (or a few seconds' running medians), not yet the building's. The
        field-turn check is as always; a magnet beside the phone still fails the wide bands. 0: the
        bands as they are from the start. None (the default): :attr:`start_wide_bands`, 20 s for the
        smoothed batch and 0 for the causal filter.
    rest_bias_sigma_deg_s : float
        When the gyroscope's rest stage moves its bias, the filter's residual bias moves by as much
        (about up), and is then measured 0 with this standard deviation, deg/s, at each of the rest
        stage's commits (:func:`pdr.heading_step.kf_rest`; they are correlated, so this is a fitted
        constant, not the rest stage's accuracy: after n commits of a rest ``σ_b ≈ σ / √n``, down to
        0.01 °/s in a long rest, where the bias's random walk balances it). Default 0.03 (chosen leave-one-trial-out on BROAD with
        ``initial_turn_drift_sigma_deg_per_rad``: ``bench/bench_heading_peers.py --no-ms --tune
        --groups "rest bias/turn drift"``). 0: not taken (the residual keeps its own uncertainty).
        Skipped while a walker's profile's prior is in force.
    initial_turn_drift_sigma_deg_per_rad : float
        Prior standard deviation of the heading's drift per radian the phone turns (about any axis),
        deg/rad: a third state of the filter, told apart from the bias by how fast the phone turns
        (a gyroscope's scale and misalignment errors, rectified by a fast rotation, drift the heading
        while it turns and not at rest). Default 0.02 (chosen with ``rest_bias_sigma_deg_s``). 0: no
        such state.
    sigma_turn_drift_deg_per_rad_per_sqrt_s : float
        That drift's random walk, (deg/rad)/√s: without it the drift's variance only shrinks, and a long
        session (a provider that runs all day) keeps the drift it learnt first however the phone's
        gyroscope, or its hold, changes. Default 0.0003: the prior's σ comes back over an hour
        (0.02² / 3600 s); not fitted: the shared recordings are 0.5–6 minutes long, and it moves their
        figures by at most hundredths (``bench/bench_heading_peers.py --try "turn drift walk=0"``).
    accuracy_scale : float
        ``accuracy_deg`` = this × the filter's own 1-σ. The filter's σ (its process and compass
        noises are set for robustness, not to be believed) overstates the error: on the 13 BROAD
        trials (optical truth) the factor that puts 68 % of the device-heading errors within ±1σ,
        fitted on the other twelve trials, is 0.29–0.35 on every fold (median 0.32); with it the
        held-out coverage pooled over the trials is 67.7 % (``bench/bench_heading_peers.py
        --tune-accuracy``; 0.38 before the rest stage's bias was handed to the filter, which then
        read 76 %). The filter itself (its gate, its resets) keeps its own σ.
    """

    dt_s: float = 0.5
    sigma_compass_deg: float = 40.0
    sigma_heading_deg_per_sqrt_s: float = 0.3
    sigma_bias_deg_s_per_sqrt_s: float = 0.005
    initial_bias_sigma_deg_s: float = 0.1
    gyro_bias_deg_s: float | None = None
    gyro_scale: float | None = None
    max_field_dev_ut: float = 12.0
    max_dip_dev_deg: float = 12.0
    model_dip_dev_deg: float | None = None
    min_accept_fraction: float = 0.3
    gate_sigma: float = 3.0
    reset_after_s: float = 10.0
    smooth: bool = True
    tumble_rate_radps: float = 1.0
    tumble_sigma_per_rad: float = 0.0
    field_turn_max_deg: float = 10.0
    field_turn_tau_s: float = 1.0
    start_wide_bands_s: float | None = None
    rest_bias_sigma_deg_s: float = 0.03
    initial_turn_drift_sigma_deg_per_rad: float = 0.02
    sigma_turn_drift_deg_per_rad_per_sqrt_s: float = 0.0003
    accuracy_scale: float = 0.32

    def __post_init__(self) -> None:
        if self.gyro_bias_deg_s is not None:  # the profile's own check: a finite number within ±5 deg/s
            object.__setattr__(self, "gyro_bias_deg_s", check_gyro_bias(self.gyro_bias_deg_s, "fusion"))
        if self.gyro_scale is not None:
            object.__setattr__(self, "gyro_scale", check_gyro_scale(self.gyro_scale, "fusion"))
        if not (math.isfinite(self.field_turn_max_deg) and 0 <= self.field_turn_max_deg <= 180):
            raise ConfigError(f"fusion.field_turn_max_deg: expected 0 (off) to 180 deg, found {self.field_turn_max_deg}")
        if not (math.isfinite(self.field_turn_tau_s) and 0 < self.field_turn_tau_s <= 60):
            raise ConfigError(f"fusion.field_turn_tau_s: expected 0 to 60 s, found {self.field_turn_tau_s}")
        if self.start_wide_bands_s is not None:
            object.__setattr__(self, "start_wide_bands_s",
                               finite_within(self.start_wide_bands_s, "start_wide_bands_s", "fusion", 0.0, 3600.0, " s"))
        for name, unit in (("rest_bias_sigma_deg_s", " deg/s"), ("initial_turn_drift_sigma_deg_per_rad", " deg/rad"),
                           ("sigma_turn_drift_deg_per_rad_per_sqrt_s", " (deg/rad)/sqrt(s)")):
            object.__setattr__(self, name, finite_within(getattr(self, name), name, "fusion", 0.0, 10.0, unit))
        for name in ("dt_s", "sigma_compass_deg", "gate_sigma", "accuracy_scale"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"fusion.{name}: expected > 0, found {getattr(self, name)}")
        if not 0 <= self.min_accept_fraction <= 1:
            raise ConfigError(f"fusion.min_accept_fraction: expected 0..1, found {self.min_accept_fraction}")
        bands = {"max_dip_dev_deg": self.max_dip_dev_deg, "model_dip_dev_deg": self.model_dip_dev_deg}
        for name, d in bands.items():
            if d is not None or name == "max_dip_dev_deg":  # model_dip_dev_deg None: model_dip_band_deg
                if not (isinstance(d, (int, float)) and math.isfinite(d) and 0 < d <= 180):
                    raise ConfigError(f"fusion.{name}: expected 0 to 180 deg, found {d!r}")

    @property
    def model_dip_band_deg(self) -> float:
        """The dip band about the World Magnetic Model's dip, deg: ``model_dip_dev_deg``, else 12° smoothed and 25° causal.

        Indoors the dip often sits outside a 12° band of the model's for tens of seconds (steel);
        a causal filter that refuses the compass that long has only the gyroscope, while the
        smoother bridges the gap with the compass after it. Each default was chosen
        leave-one-floor-out on the five MS site1 floors for its own column
        (``bench/bench_heading_peers.py --no-broad --tune --groups model_dip_dev_deg``, and with
        ``--tune-column "pdr causal"``); the figures are in ``docs/heading-provider.md``. A reference
        the recording gave itself keeps ``max_dip_dev_deg``.
        """
        return self._own_or_default(self.model_dip_dev_deg, DIP_BAND_SMOOTHED_DEG, DIP_BAND_CAUSAL_DEG)

    @property
    def start_wide_bands(self) -> float:
        """How long after the first north the strength and dip bands are 3× wider, s: ``start_wide_bands_s``, else 20 smoothed and 0 causal.

        Indoors the strength and dip at the start often sit outside the model's bands (steel) where
        the compass is as good as later; refused, the smoothed heading's start rests on the gyroscope
        carried back from the first accepted node. The smoother then weighs those early nodes against
        the checked ones after them; a causal filter has nothing after them, and a wrong start stays
        (on MS site1 every floor's causal P75 is worse with a window). The field-turn check still
        refuses a magnet carried with a turning phone and steel walked past; the wide bands, a magnet
        beside the phone. Each default was chosen leave-one-floor-out on the five MS site1 floors for
        its own column (``bench/bench_heading_peers.py --no-broad --tune --groups start_wide_bands_s``,
        and with ``--tune-column "pdr causal"``); the figures are in ``docs/heading-provider.md``.
        """
        return self._own_or_default(self.start_wide_bands_s, START_WIDE_SMOOTHED_S, START_WIDE_CAUSAL_S)

    def _own_or_default(self, value: float | None, smoothed: float, causal: float) -> float:
        """``value`` where it is set, else the default of this filter (smoothed or causal)."""
        return float(value) if value is not None else (smoothed if self.smooth else causal)

    @property
    def prior_bias_deg_s(self) -> float:
        """The gyro yaw bias the filter starts from, deg/s: :attr:`gyro_bias_deg_s`, None read as 0."""
        return self.gyro_bias_deg_s or 0.0

    @property
    def turn_scale(self) -> float:
        """The factor on the gyroscope's turn: :attr:`gyro_scale`, None read as 1."""
        return 1.0 if self.gyro_scale is None else float(self.gyro_scale)


def with_phone_gyro(config: FusionConfig, gyro_bias_deg_s: float, gyro_scale: float) -> FusionConfig:
    """``config`` with a walker's profile's gyro yaw bias (the prior mean) and gyro scale, each unless it states its own."""
    changes = {}
    if config.gyro_bias_deg_s is None and gyro_bias_deg_s:
        changes["gyro_bias_deg_s"] = float(gyro_bias_deg_s)
    if config.gyro_scale is None and gyro_scale != 1.0:
        changes["gyro_scale"] = float(gyro_scale)
    return dataclasses.replace(config, **changes) if changes else config


def rts_smooth(xs: np.ndarray, ps: np.ndarray, xp: np.ndarray, pp: np.ndarray, dt: np.ndarray,
               turned_rad: np.ndarray | None = None):
    """Rauch–Tung–Striebel smoother over filter nodes, with the forward pass's own priors.

    Parameters
    ----------
    xs, ps : (K, 2), (K, 3) or (K, 3), (K, 6)
        Posterior states ``[ψ, b]`` and covariances ``(P00, P01, P11)`` per node; with the drift
        per radian turned, ``[ψ, b, s]`` and ``(P00, P01, P02, P11, P12, P22)``.
    xp, pp : the same shapes
        Priors (after predict, before update) per node.
    dt : (K,) float
        Node intervals, s.
    turned_rad : (K,) float, optional
        Radians the phone turned in each node (the drift state's input); None: 0.

    Returns
    -------
    Smoothed states and covariances, in the shapes given.

    Notes
    -----
    ``C_k = P_k F_k+1' (P⁻_k+1)⁻¹``; ``x̂_k = x_k + C_k (x̂_k+1 − x⁻_k+1)``;
    ``P̂_k = P_k + C_k (P̂_k+1 − P⁻_k+1) C_k'``, ``F = [[1, −dt, −Δρ], [0, 1, 0], [0, 0, 1]]``
    (compiled: :func:`pdr.heading_step.rts_run`; two states are the three with no drift state).
    """
    from pdr import heading_step as step  # the compiled backward pass

    f = [np.ascontiguousarray(a, dtype=np.float64) for a in (xs, ps, xp, pp)]
    two = f[0].shape[1] == 2
    if two:  # [ψ, b] as [ψ, b, 0]; (P00, P01, P11) as (P00, P01, 0, P11, 0, 0)
        f = [np.column_stack([a, np.zeros(len(a))]) if i % 2 == 0 else
             np.column_stack([a[:, 0], a[:, 1], np.zeros(len(a)), a[:, 2], np.zeros((len(a), 2))]) for i, a in enumerate(f)]
    k = f[0].shape[0]
    dt = np.ascontiguousarray(np.broadcast_to(np.asarray(dt, dtype=np.float64), (k,)))
    rho = np.zeros(k) if turned_rad is None else np.ascontiguousarray(np.broadcast_to(np.asarray(turned_rad, dtype=np.float64), (k,)))
    sx, sp = np.empty_like(f[0]), np.empty_like(f[1])
    step.rts_run(*f, dt, rho, sx, sp)
    return (sx[:, :2], sp[:, [0, 1, 3]]) if two else (sx, sp)


def set_filter_parameters(step, par: np.ndarray, cfg: FusionConfig) -> np.ndarray:  # noqa: ANN001
    """The filter's options of ``cfg`` into the heading step's parameters ``par`` (:func:`pdr.heading_step.set_filter`).

    The one place a :class:`FusionConfig` becomes the compiled filter's noises and priors: the provider
    (:func:`pdr.heading.provider_step.pack_parameters`) and :class:`HeadingFilter` both call it.
    """
    return step.set_filter(par, cfg.sigma_heading_deg_per_sqrt_s, cfg.sigma_bias_deg_s_per_sqrt_s, cfg.gate_sigma,
                           cfg.reset_after_s, cfg.initial_bias_sigma_deg_s, cfg.prior_bias_deg_s,
                           cfg.rest_bias_sigma_deg_s, cfg.initial_turn_drift_sigma_deg_per_rad,
                           cfg.sigma_turn_drift_deg_per_rad_per_sqrt_s)


class HeadingFilter:
    """The causal heading Kalman filter over ``x = [ψ, b, s]``, one node at a time (filterpy style).

    The model of the module docstring; the maths is the heading step's (:func:`pdr.heading_step.kf_predict`,
    :func:`~pdr.heading_step.kf_update`, :func:`~pdr.heading_step.kf_rest`, compiled), which the
    provider and the batch replay run at every node: :meth:`predict` with the gyroscope's heading
    change over a node interval, then :meth:`update` with the compass measurement of that
    interval (or no update when the field was disturbed there). No look-ahead: the filter starts
    uninitialised (heading relative, ``P00 = π²``) and takes its first accepted compass
    measurement as its initial heading, with that measurement's variance.

    Attributes
    ----------
    psi : float
        Heading of the walking axis, rad, clockwise from the compass's north, unwrapped.
    b : float
        Gyro heading-rate bias, rad/s.
    s : float
        Heading drift per radian turned, rad/rad.
    p00, p01, p11, p02, p12, p22 : float
        Covariance ``P`` (rad², rad²/s, rad²/s², rad·rad/rad, rad/s·rad/rad, (rad/rad)²).
    initialized : bool
        A compass measurement has fixed the north.
    used : bool
        The last :meth:`update` took its measurement (False: none, or refused by the gate).
    """

    __slots__ = ("q_h", "q_b", "q_s", "g2", "reset_after_s", "p11_0", "_step", "_par", "state")

    def __init__(self, config: FusionConfig | None = None) -> None:
        from pdr import heading_step as step

        cfg = config or FusionConfig()
        self._step = step
        self._par = set_filter_parameters(step, step.new_par(), cfg)
        self.q_h, self.q_b = float(self._par[step.P_KF_QH]), float(self._par[step.P_KF_QB])
        self.q_s = float(self._par[step.P_KF_QS])  # the drift's random walk, (rad/rad)²/s
        self.g2, self.reset_after_s = float(self._par[step.P_KF_G2]), float(self._par[step.P_KF_RESET])
        self.p11_0 = float(self._par[step.P_KF_P11_0])
        self.state = np.zeros(step.N_KF)
        self.reset()

    def reset(self) -> None:
        """Back to the uninitialised state (no north, bias 0)."""
        self._step.kf_reset(self._par, self.state, 0)

    def _get(self, i: int) -> float:
        return float(self.state[i])

    psi = property(lambda self: self._get(self._step.KF_PSI), doc="Heading, rad (unwrapped).")
    b = property(lambda self: self._get(self._step.KF_B), doc="Gyro heading-rate bias, rad/s.")
    p00 = property(lambda self: self._get(self._step.KF_P00), doc="P00, rad².")
    p01 = property(lambda self: self._get(self._step.KF_P01), doc="P01, rad²/s.")
    p11 = property(lambda self: self._get(self._step.KF_P11), doc="P11, rad²/s².")
    s = property(lambda self: self._get(self._step.KF_S), doc="Heading drift per radian turned, rad/rad.")
    p02 = property(lambda self: self._get(self._step.KF_P02), doc="P02, rad (rad/rad).")
    p12 = property(lambda self: self._get(self._step.KF_P12), doc="P12, rad/s (rad/rad).")
    p22 = property(lambda self: self._get(self._step.KF_P22), doc="P22 (rad/rad)².")
    initialized = property(lambda self: bool(self.state[self._step.KF_INIT]), doc="North fixed.")
    used = property(lambda self: bool(self.state[self._step.KF_USED]), doc="The last update took its measurement.")

    def predict(self, du_rad: float, dt_s: float, extra_var_rad2: float = 0.0, turned_rad: float = 0.0) -> None:
        """Propagate over one interval: ``x = F x + B u``, ``P = F P F' + Q``.

        Parameters
        ----------
        du_rad : float
            Gyroscope heading change over the interval, rad (clockwise positive).
        dt_s : float
            Interval length, s.
        extra_var_rad2 : float
            Heading variance added on top of ``Q`` (tumbling: :attr:`FusionConfig.tumble_sigma_per_rad`), rad².
        turned_rad : float
            Radians the phone turned over the interval (about any axis), for the drift per radian turned.
        """
        self._step.kf_predict(self._par, self.state, 0, float(du_rad), float(dt_s), float(extra_var_rad2),
                              float(turned_rad))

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
        return bool(self._step.kf_update(self._par, self.state, 0, float(z_rad), float(r_rad2), float(dt_s)))

    def rest(self, shift_rad_s: float) -> None:
        """The rest stage moved the gyroscope's bias (the heading rate changed by ``shift_rad_s``): ``b`` too, then measured 0.

        ``b`` moves by ``shift_rad_s``, then is measured 0 with variance
        :attr:`FusionConfig.rest_bias_sigma_deg_s` squared (``H = [0, 1, 0]``,
        :func:`pdr.heading_step.kf_rest_shift`, :func:`~pdr.heading_step.kf_rest`). The provider applies the shift before the node's predict
        (an input of the interval, so the smoother's prior has it) and the measurement after its
        compass update.
        """
        self._step.kf_rest_shift(self.state, 0, float(shift_rad_s))
        self._step.kf_rest(self._par, self.state, 0)

    def no_update(self) -> None:
        """An interval without a usable measurement (disturbed field, no samples)."""
        self.state[self._step.KF_USED] = 0.0

    def sigma_after_deg(self, tau_s: float, turned_rad: float = 0.0) -> float:
        """1-σ heading accuracy ``tau_s`` after the last node, the phone turned by ``turned_rad`` since, deg (180 before north)."""
        if not self.initialized:
            return 180.0
        p = self._step.kf_var_after(self._par, self.state, 0, float(tau_s), float(turned_rad))
        d = math.degrees(math.sqrt(p)) if p > 0.0 else 0.0
        return d if d < 180.0 else 180.0
