"""The heading provider over a whole recording: :func:`replay_heading` (batch = replay).

The very step of :class:`pdr.heading.provider.HeadingProvider` (:mod:`pdr.heading_step`, compiled), called
for every event of the recording in one compiled loop (:func:`pdr.heading_step.batch_run`): the
streams merged as it goes, in the provider's order (time, then gyroscope, accelerometer, magnetometer, then
arrival), through the same intake (long pauses start sessions, strays are dropped), so without
smoothing it equals the provider fed every sample in order, exactly. ``smooth=True`` adds a
Rauch–Tung–Striebel pass over the filter nodes of each session (offline tracks).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pdr.calibration.online import HardIronRefiner
from pdr.errors import ConfigError
from pdr.heading.fusion import rts_smooth
from pdr.heading.provider import GYRO, HeadingProvider, ProviderConfig

__all__ = ["BatchHeading", "axis_turn_rad", "replay_heading"]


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
        Share of the magnetometer samples used (after the tilt starts, the one stream chosen) that
        passed the field check, over all sessions.
    field_source : str
        Reference of the field check at the start: ``wmm``, ``calibration`` or ``running``.
    running_reference_fraction : float
        Share of the closed filter nodes whose field-strength (or dip) reference was the running median.
    node_used_fraction : float
        Share of the closed filter nodes whose compass measurement updated the filter.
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


def _streams(acc, gyro, mag, mag_uncal) -> list[tuple[np.ndarray, np.ndarray]]:  # noqa: ANN001
    """The four streams as float64 (t (N,), values (N, 3)), each in time order (empty when absent).

    Samples without a finite time are left out (the provider refuses them); a stream out of
    order is put in order, equal times in their arrival order (a stable sort), as the provider's
    reorder buffer would. Every array is handed over read-only: numba compiles :func:`batch_run`
    once for each mix of writable and read-only arguments it meets (~15 s each, cold), and a
    recording's arrays come either way (a reader's are read-only, a caller's usually not).
    """
    out = []
    for s in (acc, gyro, mag, mag_uncal):
        if s is None:
            out.append((_read_only(np.empty(0)), _read_only(np.empty((0, 3)))))
            continue
        t, v = np.asarray(s[0], dtype=np.float64).reshape(-1), np.asarray(s[1], dtype=np.float64)[:, :3]
        if t.shape[0] != v.shape[0]:
            raise ConfigError(f"heading replay: expected as many times as samples, found {t.shape[0]} and {v.shape[0]}")
        keep = np.isfinite(t)
        if not keep.all():
            t, v = t[keep], v[keep]
        if t.size > 1 and np.any(t[1:] < t[:-1]):
            order = np.argsort(t, kind="stable")
            t, v = t[order], v[order]
        out.append((_read_only(t), _read_only(v)))
    return out


def _read_only(a: np.ndarray) -> np.ndarray:
    """A C-contiguous read-only view of ``a`` (a copy only where ``a`` is not contiguous)."""
    v = np.ascontiguousarray(a).view()
    v.flags.writeable = False
    return v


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
    """The heading provider over a whole recording: the same step, in one compiled loop.

    ``smooth=False`` equals :class:`HeadingProvider` fed every sample in order (exactly: the same
    compiled step, :func:`pdr.heading_step.batch_run`).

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

    Raises
    ------
    ConfigError
        No gyroscope sample after an accelerometer sample (nothing to give a heading for).
    """
    from pdr import heading_step as step

    streams = _streams(acc, gyro, mag, mag_uncal)
    prov = HeadingProvider(config, place=place, calibration=calibration, floorplan=floorplan)
    par = prov.step_parameters()
    par[step.P_WINDOW] = 0.0  # in order already: straight through
    par[step.P_ALL_ROWS] = 1.0  # a row for every gyroscope sample once the tilt is ready
    st = prov.step_state()
    dt = float(par[step.P_DT])
    n_gyro = streams[GYRO][0].size
    # filter nodes: one per dt over the span, two more per session (a long gap starts one)
    ends = [(t[0], t[-1]) for t, _ in streams if t.size]
    span = max(e[1] for e in ends) - min(e[0] for e in ends) if ends else 0.0
    n_gaps = sum(int(np.count_nonzero(np.diff(t) > prov.config.max_gap_s)) for t, _ in streams)
    cap = int(span / dt) + 2 * (n_gaps + 2) + 8
    # the refinement off: its code is compiled out of the loop (rf None). On, it is compiled in whether or not
    # the recording has a raw magnetometer (nothing reaches it without one, at no measured cost: 0.304 µs a sample
    # either way), so that recordings with and without one share one compile (a second took 3.6 s)
    rf = par if par[step.P_REF_ON] != 0.0 else None
    while True:
        ps = np.concatenate([par, st])  # one array (batch_run's docstring says why)
        rows = np.empty((n_gyro + step.OUT_SLACK, step.N_ROW))  # a row per gyroscope sample at most
        nodes = np.empty((cap, step.N_NODE))
        n_rows, n_nodes = step.batch_run(ps, *(a for ts in streams for a in ts), rows, nodes, rf)
        if n_nodes <= cap:
            break
        cap = n_nodes + 8  # more nodes than the bound (should not happen): again with room
    st[:] = ps[step.N_PAR:]  # the provider's state (its refiner, its counts) after the recording
    rows, nodes = rows[:n_rows], nodes[:n_nodes]
    if n_rows == 0:
        raise ConfigError("heading replay: expected gyroscope samples after an accelerometer sample, found none")
    co = step.O_CO
    tg = rows[:, step.R_T].copy()
    heading = rows[:, step.R_HEAD_RAD].copy()
    dev = rows[:, step.R_DEV_RAD].copy()
    if smooth:
        _smooth_sessions(step, rows, nodes, heading, dev, float(par[step.P_OFF]), dt)
    tot_mag, tot_ok = st[co + step.CO_TOT_MAG], st[co + step.CO_TOT_OK]
    used = nodes[:, step.N_USED] != 0.0
    refiner = prov.refiner if st[co + step.CO_HAD_RAW] != 0.0 else None
    return BatchHeading(
        t_s=tg, heading_rad=heading, device_heading_rad=dev, accuracy_deg=rows[:, step.R_ACC_DEG].copy(),
        disturbed=rows[:, step.R_DISTURBED] != 0.0, valid=rows[:, step.R_VALID] != 0.0, reference=prov.heading_reference,
        up=np.ascontiguousarray(rows[:, step.R_UX:step.R_UZ + 1]),
        accepted_fraction=float(tot_ok / tot_mag) if tot_mag else 0.0, field_source=prov.field_source,
        running_reference_fraction=float(np.mean(nodes[:, step.N_RUNNING] != 0.0)) if n_nodes else 0.0,
        node_used_fraction=float(used.mean()) if n_nodes else 0.0,
        refiner=refiner, sessions=prov.sessions,
    )


def _smooth_sessions(step, rows: np.ndarray, nodes: np.ndarray, heading: np.ndarray, dev: np.ndarray,  # noqa: ANN001
                     off: float, dt: float) -> None:
    """Rauch–Tung–Striebel over each session's nodes; the rows' headings follow the smoothed corrections.

    Rows and nodes come in session order (the session count only grows): each session is a slice.
    """
    r_sess, n_sess = rows[:, step.R_SESSION], nodes[:, step.N_SESSION]
    for s in np.unique(r_sess):
        nd = nodes[np.searchsorted(n_sess, s, "left"):np.searchsorted(n_sess, s, "right")]
        sel = slice(np.searchsorted(r_sess, s, "left"), np.searchsorted(r_sess, s, "right"))
        n_closed = nd.shape[0]
        if n_closed <= 1:
            continue
        xs = nd[:, [step.N_PSI, step.N_B, step.N_S]]
        ps = nd[:, [step.N_P00, step.N_P01, step.N_P02, step.N_P11, step.N_P12, step.N_P22]]
        xp = nd[:, [step.N_PSI_P, step.N_B_P, step.N_S_P]]
        pp = nd[:, [step.N_P00_P, step.N_P01_P, step.N_P02_P, step.N_P11_P, step.N_P12_P, step.N_P22_P]]
        xs_s, _ = rts_smooth(xs, ps, xp, pp, np.full(n_closed, dt), nd[:, step.N_RHO])
        g_end = nd[:, step.N_G_END]
        corr = xs_s[:, 0] - g_end
        init = nd[:, step.N_INIT] != 0.0
        first = int(np.argmax(init)) if init.any() else n_closed
        corr[:first] = corr[first] if first < n_closed else 0.0
        g = rows[sel, step.R_G]
        h = g + np.interp(rows[sel, step.R_T], nd[:, step.N_T_END], corr) + off
        dev[sel] = dev[sel] + (h - heading[sel])
        heading[sel] = h


def axis_turn_rad(up: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Clockwise angle about up from device +y's horizontal direction to ``axis``'s, rad (per row).

    The heading step's :func:`pdr.heading_step.axis_turn` over rows: ``up`` (N, 3) unit up
    directions, ``axis`` (N, 3) or (3,) device axes; 0 where the axis has no x and z part.
    """
    from pdr import heading_step as step

    u = np.ascontiguousarray(up, dtype=np.float64).reshape(-1, 3)
    a = np.ascontiguousarray(np.broadcast_to(np.asarray(axis, dtype=np.float64), u.shape))
    out = np.empty(u.shape[0])
    step.axis_turn_rows(u, a, out)
    return out
