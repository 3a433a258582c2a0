"""What the heading benches share: the peers' settings, a quaternion's heading, ``accuracy_deg``
coverage and the leave-one-out choice of a constant.

- :func:`imufusion_ahrs`: x-io Fusion's ``Ahrs`` with the settings its README recommends (gain 0.5,
  gyroscope range 2000 °/s, acceleration and magnetic rejection 10°, rejection timeout 5 s), ENU;
- :func:`run_imufusion` / :func:`run_vqf`: each peer over arrays on one sample clock, causal;
- :func:`axis_heading_rad`: the azimuth of a device axis (default: the walking direction of a phone
  held in front, :func:`pdr.frames.walking_axis_device`) under a w-first sensor -> ENU quaternion;
- :func:`coverage`: the share of samples whose error lies within ±1 ``accuracy_deg``;
- :func:`leave_one_out`: per held-out unit, the candidate best on the other units.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np

G0_MPS2 = 9.80665


def imufusion_ahrs(rate_hz: float):  # noqa: ANN201
    """x-io Fusion's ``Ahrs`` (ENU, magnetic rejection on) for samples at ``rate_hz``."""
    import imufusion

    s = imufusion.AhrsSettings()
    # set by attribute: imufusion 1.3.3's constructor drops a `convention` argument (reads back NWU)
    s.sample_rate = rate_hz
    s.convention = imufusion.CONVENTION_ENU
    s.gain = 0.5
    s.gyroscope_range = 2000.0  # °/s; BROAD's fastest trial peaks at ~1450 °/s
    s.acceleration_rejection = 10.0  # °
    s.magnetic_rejection = 10.0  # °
    s.rejection_timeout = 5.0  # s
    assert s.convention == imufusion.CONVENTION_ENU and s.magnetic_rejection > 0
    ahrs = imufusion.Ahrs()
    ahrs.set_settings(s)
    ahrs.set_sample_period(1.0 / rate_hz)
    return ahrs


def run_imufusion(gyr_rads: np.ndarray, acc_mps2: np.ndarray, mag_ut: np.ndarray, rate_hz: float
                  ) -> tuple[np.ndarray, np.ndarray]:
    """(quaternion (N, 4) w-first sensor -> ENU, magnetometer ignored (N,) bool), one sample at a time."""
    ahrs = imufusion_ahrs(rate_hz)
    gyr_dps = np.degrees(gyr_rads)  # Fusion: gyroscope °/s, accelerometer g, magnetometer any unit
    acc_g = acc_mps2 / G0_MPS2
    n = len(gyr_rads)
    q = np.empty((n, 4))
    ignored = np.zeros(n, bool)
    upd, getq, states = ahrs.update, ahrs.get_quaternion, ahrs.get_internal_states
    for i in range(n):
        upd(gyr_dps[i], acc_g[i], mag_ut[i])
        q[i] = getq()
        ignored[i] = states().magnetometer_ignored
    return q, ignored


def run_vqf(gyr_rads: np.ndarray, acc_mps2: np.ndarray, mag_ut: np.ndarray, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """(9-D quaternion (N, 4) w-first sensor -> ENU, magnetic disturbance detected (N,) bool): ``vqf.VQF``, defaults."""
    from vqf import VQF

    f = VQF(1.0 / rate_hz)
    c = np.ascontiguousarray
    out = f.updateBatch(c(gyr_rads, dtype=np.float64), c(acc_mps2, dtype=np.float64), c(mag_ut, dtype=np.float64))
    return out["quat9D"], out["magDistDetected"].astype(bool)


def rotation_rows(q_wxyz: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotation matrices (sensor -> world) of w-first unit quaternions."""
    w, x, y, z = np.asarray(q_wxyz, dtype=np.float64).T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def axis_heading_rad(q_wxyz: np.ndarray, axis_device: Sequence[float] | None = None) -> np.ndarray:
    """Azimuth (rad, clockwise from the frame's north, unwrapped) of a device axis under sensor -> ENU quaternions.

    ``axis_device`` None: the walking direction of a phone held in front
    (:func:`pdr.frames.walking_axis_device` of the quaternion's own up); (0, 1, 0): the device heading.
    """
    from pdr.frames import walking_axis_device

    r = rotation_rows(q_wxyz)
    up_dev = r[:, 2, :]  # world up in the device frame = third row of R
    axis = (walking_axis_device(up_dev) if axis_device is None
            else np.broadcast_to(np.asarray(axis_device, dtype=np.float64), up_dev.shape))
    v = np.einsum("nij,nj->ni", r, axis)
    return np.unwrap(np.arctan2(v[:, 0], v[:, 1]))


def hold_at(t_s: np.ndarray, src_t_s: np.ndarray, src_values: np.ndarray) -> np.ndarray:
    """The latest ``src`` sample at or before each of ``t_s`` (the first one before it starts): causal resampling."""
    i = np.clip(np.searchsorted(src_t_s, t_s, side="right") - 1, 0, len(src_t_s) - 1)
    return np.asarray(src_values)[i]


def block_means(x: np.ndarray, n: int) -> np.ndarray:
    """Means of ``x`` (along its first axis) over consecutive blocks of ``n`` samples, a partial last block dropped.

    A sensor sampled ``n`` times slower with its own low-pass (a rate's block mean keeps the turn it integrates).
    """
    k = len(x) // n
    return np.asarray(x[: k * n], dtype=float).reshape(k, n, *np.shape(x)[1:]).mean(axis=1)


def coverage(err_deg: np.ndarray, sigma_deg: np.ndarray) -> tuple[float, int]:
    """(share of the samples with ``|err| <= sigma``, samples counted): where both are finite.

    >>> coverage(np.array([1.0, -3.0, 0.5, np.nan]), np.array([2.0, 2.0, 0.4, 1.0]))
    (0.3333333333333333, 3)
    """
    e, s = np.asarray(err_deg, dtype=np.float64), np.asarray(sigma_deg, dtype=np.float64)
    ok = np.isfinite(e) & np.isfinite(s)
    n = int(ok.sum())
    return (float(np.mean(np.abs(e[ok]) <= s[ok])) if n else float("nan")), n


def leave_one_out(scores: Mapping[str, Mapping[str, float]], better: Callable[[float, float], bool] | None = None
                  ) -> dict[str, str]:
    """Per unit, the candidate whose mean score over the *other* units is lowest (ties: the first listed).

    ``scores[candidate][unit]``; every candidate must score every unit. The held-out unit's own
    score never takes part in its choice.

    >>> leave_one_out({"a": {"u": 1.0, "v": 5.0, "w": 1.0}, "b": {"u": 2.0, "v": 2.0, "w": 2.0}})
    {'u': 'b', 'v': 'a', 'w': 'b'}
    """
    cands = list(scores)
    units = list(scores[cands[0]])
    out = {}
    for u in units:
        best, best_v = None, float("inf")
        for c in cands:
            v = float(np.mean([scores[c][o] for o in units if o != u]))
            if v < best_v:
                best, best_v = c, v
        out[u] = best
    return out


def paired_p75_difference(errs_a: Sequence[np.ndarray], errs_b: Sequence[np.ndarray], n_boot: int = 2000,
                          seed: int = 0, level: float = 0.95) -> tuple[float, float, float]:
    """(P75 of a − P75 of b, and its ``level`` interval): a paired bootstrap over the walks.

    ``errs_a[i]`` and ``errs_b[i]`` are the errors of walk ``i`` at the same truth points under two
    headings. Walks (not points: the points of a walk share its errors) are drawn with replacement,
    the same draw for both, and each draw's pooled P75s are differenced.

    >>> a = [np.full(4, 2.0), np.full(4, 3.0)]
    >>> paired_p75_difference(a, a)
    (0.0, 0.0, 0.0)
    """
    if len(errs_a) != len(errs_b) or not errs_a:
        raise ValueError("paired_p75_difference: expected the same walks, at least one, under both headings")
    diff = float(np.percentile(np.concatenate(errs_a), 75) - np.percentile(np.concatenate(errs_b), 75))
    rng = np.random.default_rng(seed)
    k = len(errs_a)
    d = np.empty(n_boot)
    for j in range(n_boot):
        pick = rng.integers(0, k, k)
        d[j] = (np.percentile(np.concatenate([errs_a[i] for i in pick]), 75)
                - np.percentile(np.concatenate([errs_b[i] for i in pick]), 75))
    lo, hi = np.percentile(d, [50 * (1 - level), 50 * (1 + level)])
    return diff, float(lo), float(hi)


def ratio(value: float, peers: Mapping[str, float]) -> tuple[float, str]:
    """(value / the lowest finite peer, that peer's name); NaN and "" when no peer is finite."""
    fin = {k: v for k, v in peers.items() if np.isfinite(v)}
    if not fin:
        return float("nan"), ""
    k = min(fin, key=fin.get)
    return value / fin[k], k


def vqf_tilt_and_bias(gyr_rads: np.ndarray, acc_mps2: np.ndarray, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """VQF's causal 6-D estimate (defaults): (unit up in the device frame (N, 3), gyroscope bias rad/s (N, 3))."""
    from vqf import VQF

    c = np.ascontiguousarray
    out = VQF(1.0 / rate_hz).updateBatch(c(gyr_rads, dtype=np.float64), c(acc_mps2, dtype=np.float64))
    return rotation_rows(out["quat6D"])[:, 2, :], out["bias"]


def fed_inputs(feed: str, gyr_rads: np.ndarray, acc_mps2: np.ndarray, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """(gyro, acc) as a prototype feeds them to pdr's provider (on one sample clock).

    ``vqf-tilt``: the accelerometer replaced by ``g0 · up`` of VQF's 6-D tilt (a tilt that linear
    acceleration does not pull, with pdr's own filter on top); ``vqf-bias``: the gyroscope minus
    VQF's online bias (estimated in motion too); ``vqf-both``: the two.
    """
    if feed not in ("vqf-tilt", "vqf-bias", "vqf-both"):
        raise ValueError(f"feed: expected vqf-tilt, vqf-bias or vqf-both, found {feed!r}")
    up, bias = vqf_tilt_and_bias(gyr_rads, acc_mps2, rate_hz)
    acc = G0_MPS2 * up if feed in ("vqf-tilt", "vqf-both") else acc_mps2
    gyr = gyr_rads - bias if feed in ("vqf-bias", "vqf-both") else gyr_rads
    return gyr, acc


def coverage_scale(err_deg: np.ndarray, sigma_deg: np.ndarray, target: float = 0.6827) -> float:
    """The factor k for which ``|err| <= k sigma`` holds on ``target`` of the samples (where both are finite).

    >>> coverage_scale(np.array([1.0, 2.0, 3.0, 4.0]), np.ones(4), target=0.5)
    2.5
    """
    e, s = np.asarray(err_deg, dtype=np.float64), np.asarray(sigma_deg, dtype=np.float64)
    ok = np.isfinite(e) & np.isfinite(s) & (s > 0)
    return float(np.quantile(np.abs(e[ok]) / s[ok], target)) if ok.any() else float("nan")


def held_out_coverage(units: Mapping[str, tuple[np.ndarray, np.ndarray]], target: float = 0.6827
                      ) -> dict[str, tuple[float, float]]:
    """Per unit: (k fitted on the other units pooled, the unit's coverage with ``k sigma``); units map to (err, sigma)."""
    out = {}
    for u in units:
        e = np.concatenate([units[o][0] for o in units if o != u])
        s = np.concatenate([units[o][1] for o in units if o != u])
        k = coverage_scale(e, s, target)
        out[u] = (k, coverage(units[u][0], k * units[u][1])[0])
    return out
