"""The heading provider over a whole recording: :func:`replay_heading` (batch = replay).

The same stages as :class:`pdr.provider.HeadingProvider` (the same ``_Core`` configuration, the
same :class:`~pdr.fusion.HeadingFilter` object node by node), vectorized where that gives the same
numbers: the gyroscope bias and the tilt as prefix scans (:func:`pdr.attitude.gyro_bias_replay`,
:func:`pdr.attitude.tilt_replay`), the compass, the exact axis kinematics and the field check over
samples, the online hard-iron refinement window by window. Without smoothing it equals the
provider fed every sample in order, to 1e-9° (measured ~1e-11°); ``smooth=True`` adds a Rauch–Tung–Striebel pass
over the filter nodes (offline tracks).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pdr.attitude import gyro_bias_replay, tilt_replay
from pdr.calibration.online import HardIronRefiner, refine_replay
from pdr.compass import field_check_replay
from pdr.errors import ConfigError
from pdr.frames import azimuth_from_horizontal_rad, walking_axis_device
from pdr.fusion import rts_smooth
from pdr.provider import (
    _FIRST_GUESS_VAR,
    _SESSION_CONFIRM,
    ACC,
    GYRO,
    MAG,
    MAG_UNCAL,
    HeadingProvider,
    ProviderConfig,
    _meas_var,
)

__all__ = ["BatchHeading", "replay_heading"]


@dataclass(frozen=True)
class BatchHeading:
    """The provider's output over a recording (:func:`replay_heading`), one row per gyroscope sample.

    Attributes
    ----------
    t_s : (N,) float, s
    heading_rad : (N,) float
        Walking direction, rad clockwise from ``reference`` north, unwrapped (continuous).
    device_heading_rad : (N,) float
        Azimuth of device +y, same north, unwrapped.
    accuracy_deg : (N,) float
    disturbed : (N,) bool
    valid : (N,) bool
        An estimate exists (an accelerometer and a magnetometer sample came before).
    reference : str
    up : (N, 3) float
        Unit up direction in the device frame (the tilt), at the gyroscope samples.
    accepted_fraction : float
        Share of magnetometer samples that passed the field check.
    field_source : str
        Reference of the field check at the start: ``wmm``, ``calibration`` or ``running``.
    running_reference_fraction : float
        Share of filter nodes whose field reference was the running median.
    node_used_fraction : float
        Share of filter nodes whose compass measurement updated the filter.
    refiner : HardIronRefiner or None
        The online hard-iron refinement after the recording (None: off or no raw magnetometer).
    sessions : int
        How many sessions the recording was replayed as (a pause over ``max_gap_s`` starts one).
    """

    t_s: np.ndarray
    heading_rad: np.ndarray
    device_heading_rad: np.ndarray
    accuracy_deg: np.ndarray
    disturbed: np.ndarray
    valid: np.ndarray
    reference: str
    up: np.ndarray
    accepted_fraction: float
    field_source: str
    running_reference_fraction: float
    node_used_fraction: float
    refiner: HardIronRefiner | None = None
    sessions: int = 1


def _events(acc, gyro, mag, mag_uncal):  # noqa: ANN001, ANN202
    """Merge (t, xyz) streams into one event list in the provider's order (time, kind, arrival)."""
    ts, ks, vs = [], [], []
    for kind, s in ((ACC, acc), (GYRO, gyro), (MAG, mag), (MAG_UNCAL, mag_uncal)):
        if s is None:
            continue
        t, v = np.asarray(s[0], dtype=np.float64), np.asarray(s[1], dtype=np.float64)[:, :3]
        if kind <= GYRO:  # as the provider: non-finite accelerometer / gyroscope samples are left out
            keep = np.isfinite(v).all(axis=1)
            t, v = t[keep], v[keep]
        ts.append(t)
        ks.append(np.full(t.size, kind, dtype=np.int8))
        vs.append(v)
    t = np.concatenate(ts)
    k = np.concatenate(ks)
    v = np.concatenate(vs)
    # stable sort on time of the streams concatenated in kind order: equal times go by kind, then
    # arrival (each stream is already sorted, so the merge sort only merges runs)
    order = np.argsort(t, kind="stable")
    return t[order], k[order], np.take(v, order, axis=0)


def replay_heading(
    acc: tuple[np.ndarray, np.ndarray],
    gyro: tuple[np.ndarray, np.ndarray],
    mag: tuple[np.ndarray, np.ndarray] | None = None,
    mag_uncal: tuple[np.ndarray, np.ndarray] | None = None,
    config: ProviderConfig | None = None,
    *,
    place=None,  # noqa: ANN001
    calibration=None,  # noqa: ANN001
    floorplan=None,  # noqa: ANN001
    smooth: bool = False,
) -> BatchHeading:
    """The heading provider over a whole recording: the same stages, vectorized where that gives the same numbers.

    ``smooth=False`` equals :class:`HeadingProvider` fed every sample in order (to 1e-9°; measured ~1e-11°).

    Parameters
    ----------
    acc, gyro, mag, mag_uncal : (t_s (N,), values (N, 3)) or None
        Accelerometer m/s², gyroscope rad/s, OS-calibrated / raw magnetometer µT; each stream's
        times non-decreasing. ``calibration`` applies to ``mag_uncal``.
    config, place, calibration, floorplan
        As :class:`HeadingProvider`.
    smooth : bool
        Add a Rauch–Tung–Striebel pass over the filter nodes (offline): the heading between nodes
        then follows the smoothed corrections (no longer causal).

    Returns
    -------
    BatchHeading
    """
    t_all, k_all, v_all = _events(acc, gyro, mag, mag_uncal)
    cfg0 = config or ProviderConfig()
    # a pause longer than max_gap_s starts a new session, as the provider does
    cut = np.flatnonzero(np.diff(t_all) > cfg0.max_gap_s) + 1
    bounds = np.r_[0, cut, t_all.size]
    parts = []
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        if a > 0 and b - a < _SESSION_CONFIRM:
            continue  # a few samples beyond a long gap: strays, as the provider drops them
        prov = HeadingProvider(config, place=place, calibration=calibration, floorplan=floorplan)
        try:
            parts.append(_replay(prov, t_all[a:b], k_all[a:b], v_all[a:b], calibration, smooth))
        except ConfigError:
            if len(bounds) == 2:
                raise
    if not parts:
        raise ConfigError("heading replay: expected gyroscope samples after an accelerometer sample, found none")
    if len(parts) == 1:
        return parts[0]
    cat = {f: np.concatenate([getattr(p, f) for p in parts]) for f in
           ("t_s", "heading_rad", "device_heading_rad", "accuracy_deg", "disturbed", "valid", "up")}
    w = np.array([p.t_s.size for p in parts], dtype=float)
    return BatchHeading(
        **cat, reference=parts[0].reference,
        accepted_fraction=float(np.average([p.accepted_fraction for p in parts], weights=w)),
        field_source=parts[0].field_source,
        running_reference_fraction=float(np.average([p.running_reference_fraction for p in parts], weights=w)),
        node_used_fraction=float(np.average([p.node_used_fraction for p in parts], weights=w)),
        refiner=parts[-1].refiner, sessions=len(parts),
    )


def _replay(prov: HeadingProvider, t: np.ndarray, k: np.ndarray, v: np.ndarray, calibration, smooth: bool):  # noqa: ANN001, ANN202
    """One session of :func:`replay_heading` (events in the provider's order)."""
    core = prov._core
    cfg = prov.config
    if cfg.gyro_bias is not None:
        v = gyro_bias_replay(k, t, v, cfg.gyro_bias)
    g, ready, gdt = tilt_replay(k, t, v, cfg.tilt)
    with np.errstate(invalid="ignore", divide="ignore"):
        up = g / np.linalg.norm(g, axis=1, keepdims=True)
    is_g = (k == GYRO) & ready
    gi = np.flatnonzero(is_g)
    if gi.size == 0:
        raise ConfigError("heading replay: expected gyroscope samples after an accelerometer sample, found none")
    t0 = float(t[gi[0]])
    # gyro heading integral after each event (constant between gyroscope events)
    du = np.zeros(t.size)
    g1 = gi[1:]
    u_pre, u_post, wv_ = np.take(up, g1 - 1, axis=0), np.take(up, g1, axis=0), np.take(v, g1, axis=0)
    ax_gyro = _axes(np.take(up, gi, axis=0), cfg)  # the tracked axis at every gyroscope event
    du[g1] = _axis_turned_vec(u_pre, u_post, wv_, gdt[g1], cfg, a1=ax_gyro[1:])
    gcum = np.cumsum(du)
    gv = np.einsum("ij,ij->i", wv_, u_pre)
    wh = np.sqrt(np.maximum(np.einsum("ij,ij->i", wv_, wv_) - gv * gv, 0.0))
    tumble_ev = np.where(wh > core.tumble_w, (wh - core.tumble_w) * gdt[g1], 0.0)
    dt = core.dt
    # node of each event: node j covers (t0 + j dt, t0 + (j + 1) dt]; events at or before t0 → 0
    # (the ends computed as the provider does, t0 + (j + 1)·dt, so boundary samples agree)
    n_end = int(np.ceil((t[-1] - t0) / dt)) + 2
    ends = t0 + (np.arange(n_end) + 1) * dt
    node = np.searchsorted(ends, t, side="left")
    after0 = np.arange(t.size) >= gi[0]
    # magnetometer events that count (after the node origin; one stream, as the provider chooses)
    if core.use_raw:
        is_m = (k == MAG_UNCAL) & after0
    elif cfg.magnetometer == "os":
        is_m = (k == MAG) & after0
    else:  # auto without a calibration: mag, and mag_uncal only until the first mag
        os_m = (k == MAG) & after0
        seen_os = np.cumsum(os_m) > 0
        is_m = os_m | ((k == MAG_UNCAL) & after0 & ~seen_os)
    mi = np.flatnonzero(is_m)
    m = np.take(v, mi, axis=0)
    um = np.take(up, mi, axis=0)
    two_d = core.two_d
    raw = k[mi] == MAG_UNCAL
    if two_d:
        hv = calibration.horizontal_ut(m[raw], um[raw])
        m[raw] = calibration.apply(m[raw])
    elif raw.any() and (calibration is not None or core.refiner is not None):
        h_raw = np.tile(np.asarray(core.h0), (int(raw.sum()), 1))
        if core.refiner is not None:
            # the refiner sees each raw sample with the latest (bias-corrected) gyroscope rate
            ri = mi[raw]
            fin_r = np.isfinite(v[ri]).all(axis=1)  # the refiner never sees a broken sample (as streaming)
            lg = np.maximum.accumulate(np.where(k == GYRO, np.arange(t.size), -1))[ri[fin_r]]
            w_last = np.where(lg[:, None] >= 0, v[np.maximum(lg, 0)], 0.0)
            h_ref, _ = refine_replay(t[ri[fin_r]], v[ri[fin_r]], w_last, core.refiner)
            h_all = np.full((ri.size, 3), np.nan)
            h_all[fin_r] = h_ref
            # a broken sample keeps the hard iron in force before it (it is refused anyway)
            have = np.isfinite(h_all[:, 0])
            h_raw[have] = h_all[have]
        m[raw] = (m[raw] - h_raw) @ np.asarray(core.s).T
    total = np.linalg.norm(m, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        dip = np.degrees(np.arcsin(np.clip(-np.einsum("ij,ij->i", m, um) / total, -1.0, 1.0)))
        ax = _axes(um, cfg)
        ex = _cross(m, um)
        nx = _cross(um, ex)
        comp = np.arctan2(_dot(ex, ax), _dot(nx, ax))
    finite = (total > 0) & np.isfinite(total)
    if two_d:
        total[raw] = np.hypot(hv[:, 0], hv[:, 1])
        dip[raw] = np.nan
        turn = _axis_turn_vec(um[raw], ax[raw])
        comp[raw] = azimuth_from_horizontal_rad(hv) + turn
        finite[raw] = np.isfinite(total[raw]) & np.isfinite(comp[raw])
    usable = np.isfinite(comp)
    # the field check sees only the finite samples (the provider returns before it otherwise)
    ok = np.zeros(mi.size, dtype=bool)
    fi = np.flatnonzero(finite)
    n_nodes = int(node[-1]) + 1
    if fi.size:
        okf, run = field_check_replay(total[fi], dip[fi], node[mi][fi], core.check)
        ok[fi] = okf & usable[fi]
    else:
        run = np.zeros(0, dtype=bool)
    # per node: compass sums of accepted samples
    nm = node[mi]
    rel = comp - gcum[mi]
    cos_r, sin_r = np.cos(rel), np.sin(rel)
    cs = np.bincount(nm[ok], cos_r[ok], n_nodes)
    sn = np.bincount(nm[ok], sin_r[ok], n_nodes)
    fin = finite & np.isfinite(rel)
    cs_all = np.bincount(nm[fin], cos_r[fin], n_nodes).tolist()
    sn_all = np.bincount(nm[fin], sin_r[fin], n_nodes).tolist()
    n_fin = np.bincount(nm[fin], minlength=n_nodes).tolist()
    n_mag = np.bincount(nm, minlength=n_nodes)
    n_ok = np.bincount(nm[ok], minlength=n_nodes)
    tumble = np.bincount(node[gi[1:]], tumble_ev, n_nodes)
    # G at each node's end: after the last event of that node (events are in node order)
    last_ev = np.searchsorted(node, np.arange(n_nodes), side="right") - 1
    g_end = np.where(last_ev >= 0, gcum[np.maximum(last_ev, 0)], 0.0)
    # nodes closed: those whose end lies before the last event
    n_closed = int(node[-1])
    kf = core.kf
    psi_n = np.empty(n_closed)
    b_n = np.empty(n_closed)
    p_n = np.empty((n_closed, 3))
    xp = np.empty((n_closed, 2))
    pp = np.empty((n_closed, 3))
    init_n = np.empty(n_closed, dtype=bool)
    used_n = np.empty(n_closed, dtype=bool)
    g_prev = 0.0
    min_frac, sig_c2 = core.min_frac, core.sig_c2
    cs_l, sn_l, nm_l, nok_l, ge_l = cs.tolist(), sn.tolist(), n_mag.tolist(), n_ok.tolist(), g_end.tolist()
    tv_l = (core.tumble_k2 * tumble * tumble).tolist()
    for j in range(n_closed):  # the same HeadingFilter, node by node
        kf.predict(ge_l[j] - g_prev, dt, tv_l[j])
        xp[j] = kf.psi, kf.b
        pp[j] = kf.p00, kf.p01, kf.p11
        frac = nok_l[j] / nm_l[j] if nm_l[j] else 0.0
        if nok_l[j] and frac >= min_frac:
            kf.update(math.atan2(sn_l[j], cs_l[j]) + ge_l[j], _meas_var(sig_c2, frac, cs_l[j], sn_l[j], nok_l[j]), dt)
        elif not kf.initialized and n_fin[j]:
            kf.update(math.atan2(sn_all[j], cs_all[j]) + ge_l[j], _FIRST_GUESS_VAR, dt)
            kf.no_update()
        else:
            kf.no_update()
        psi_n[j], b_n[j] = kf.psi, kf.b
        p_n[j] = kf.p00, kf.p01, kf.p11
        init_n[j], used_n[j] = kf.initialized, kf.used
        g_prev = ge_l[j]
    # per gyroscope sample: the last closed node before it
    tg = t[gi]
    jn = node[gi] - 1  # node index closed before this event (−1: none yet)
    has_n = jn >= 0
    jj = np.maximum(jn, 0)
    t_node = np.where(has_n, ends[jj], t0)
    g_node = np.where(has_n, g_end[jj] if n_closed else 0.0, 0.0)
    if n_closed:
        psi_at = np.where(has_n, psi_n[jj], 0.0)
        b_at = np.where(has_n, b_n[jj], 0.0)
        p_at = np.where(has_n[:, None], p_n[jj], [np.pi**2, 0.0, kf.p11_0])
        init_at = has_n & init_n[jj]
        used_at = has_n & used_n[jj]
    else:
        psi_at = b_at = np.zeros(gi.size)
        p_at = np.tile([np.pi**2, 0.0, kf.p11_0], (gi.size, 1))
        init_at = used_at = np.zeros(gi.size, dtype=bool)
    tau = tg - t_node
    if smooth and n_closed > 1:
        xs_s, _ = rts_smooth(np.column_stack([psi_n, b_n]), p_n, xp, pp, np.full(n_closed, dt))
        corr_nodes = xs_s[:, 0] - g_end[:n_closed]
        first_init = int(np.argmax(init_n)) if init_n.any() else n_closed
        corr_nodes[:first_init] = corr_nodes[first_init] if first_init < n_closed else 0.0
        heading = gcum[gi] + np.interp(tg, ends[:n_closed], corr_nodes)
    else:
        heading = psi_at + (gcum[gi] - g_node) - b_at * tau
    heading = heading + core.off
    p = p_at[:, 0] - 2.0 * tau * p_at[:, 1] + tau * tau * p_at[:, 2] + kf.q_h * tau
    acc_deg = np.where(init_at, np.minimum(np.degrees(np.sqrt(np.maximum(p, 0.0))), 180.0), 180.0)
    # disturbed: the latest magnetometer sample (that reached the check) before each gyro event failed
    mag_seen = np.zeros(t.size, dtype=np.int64)
    mag_seen[mi] = np.arange(1, mi.size + 1)
    last_m = np.maximum.accumulate(mag_seen)[gi]
    bad_m = np.r_[False, ~ok][last_m]
    disturbed = bad_m | (init_at & ~used_at)
    valid = last_m > 0
    ug = np.take(up, gi, axis=0)
    axg = ax_gyro
    dev = heading - _axis_turn_vec(ug, axg)
    return BatchHeading(
        t_s=tg, heading_rad=heading, device_heading_rad=dev, accuracy_deg=acc_deg, disturbed=disturbed,
        valid=valid, reference=core.label, up=ug,
        accepted_fraction=float(ok.mean()) if ok.size else 0.0, field_source=prov.field_source,
        running_reference_fraction=float(run.mean()) if run.size else 0.0,
        node_used_fraction=float(used_n.mean()) if n_closed else 0.0,
        refiner=core.refiner if bool(raw.any()) else None,
    )


def _axis_turn_vec(u: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Vectorized :func:`_axis_turn` for unit up (N, 3) and axes (N, 3)."""
    ax, ay, az = a[:, 0], a[:, 1], a[:, 2]
    with np.errstate(invalid="ignore"):
        t = -np.arctan2(u[:, 0] * az - u[:, 2] * ax, ay - u[:, 1] * np.einsum("ij,ij->i", u, a))
    return np.where((az == 0.0) & (ax == 0.0), 0.0, t)


def _axes(u: np.ndarray, cfg: ProviderConfig) -> np.ndarray:
    """The tracked device axis per sample: the walking axis, or the configured fixed one."""
    if cfg.axis_device is not None:
        return np.broadcast_to(np.asarray(cfg.axis_device), u.shape)
    return walking_axis_device(u)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (N, 3) arrays (faster than ``np.cross`` for long inputs)."""
    out = np.empty(a.shape)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1] + a[:, 2] * b[:, 2]


def _axis_turned_vec(p: np.ndarray, u: np.ndarray, w: np.ndarray, dt: np.ndarray, cfg: ProviderConfig,
                     a0: np.ndarray | None = None, a1: np.ndarray | None = None) -> np.ndarray:
    """Vectorized ``_Core._axis_turned``.

    p, u (N, 3) unit up before / after, w (N, 3) rad/s, dt (N,) s; a0, a1: the tracked axes at p
    and u when already known.
    """
    a0 = _axes(p, cfg) if a0 is None else a0
    a1 = _axes(u, cfg) if a1 is None else a1
    wn = np.sqrt(_dot(w, w))
    moving = (wn > 0.0) & (dt > 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.where(moving[:, None], w / wn[:, None], 0.0)
    th = np.where(moving, wn * dt, 0.0)
    c, sn = np.cos(th), np.sin(th)
    ka = _dot(k, a1) * (1.0 - c)
    b = a1 * c[:, None] + _cross(k, a1) * sn[:, None] + k * ka[:, None]
    h0 = a0 - _dot(a0, p)[:, None] * p
    h1 = b - _dot(b, p)[:, None] * p
    cr = _dot(p, _cross(h0, h1))
    return -np.arctan2(cr, _dot(h0, h1))
