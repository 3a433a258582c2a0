"""Streaming heading provider on BROAD (issue 8): device heading vs optical motion capture, against two peers.

What it measures
    For every BROAD trial in ``../shared/data/broad`` (IMU + OptiTrack reference, one clock
    ``t = arange(n) / sampling_rate``, 285.7 Hz), the IMU samples are fed one at a time to
    :class:`pdr.HeadingProvider` (acc, gyro and mag in each ``update`` call, magnetic north:
    ``place=None``) and, in the same run and on the same samples, to two peers:

    - ``imufusion.Ahrs`` (x-io Fusion, revised Madgwick AHRS): gain 0.5, gyroscope range
      2000 °/s, acceleration and magnetic rejection 10°, rejection timeout 5 s (the values
      Fusion's README recommends; magnetic rejection on), ENU convention;
    - ``ahrs.filters.Madgwick`` (MARG, its default gain 0.041), started from the tilt-compensated
      compass attitude of the first sample.

    Each estimate's device heading (azimuth of device +y, Android ``getOrientation``) is
    scored against the optical heading of IMU +y in exactly the same way: over the
    ``movement`` samples with a valid optical attitude where device +y is within 45° of
    horizontal (``|y_up| < sin 45°``), one constant offset is removed (the circular mean of
    the error over the scored samples within the first 10 s of movement samples) and the RMSE
    in degrees is taken. The per-sample wall time of each loop is reported too.

    Targets (issue 8): pdr ≤ 2° RMSE on the undisturbed trials (02, 07); on trial 30 (a
    magnet placed beside the path) pdr lower than both peers.

    pdr is fed through ``update`` (then ``flush``); each estimate is placed at its own
    ``t_s`` (the reorder window releases samples late). Per trial a line checks that
    ``replay_heading`` gives the streaming numbers and says how much of the movement pdr
    flagged ``disturbed``; ``--windows S`` prints how each error evolves.

Notes on the data (measured here, for whoever tunes a filter)
    The gyroscope has a constant bias of about (0.2, 0.12, −0.23) °/s (the rest phases); neither
    peer estimates it, which is most of their error on trial 07 (imufusion 6.5° -> 2.5° with the
    rest-phase bias subtracted). The magnetometer lags the gyroscope and the optical reference
    by about 4 samples (~14 ms; the compass-with-optical-tilt RMSE on trial 07 drops from 10.7°
    to 3.5° when it is advanced by 4 samples) and repeats ~29 % of its values.
    The motions are free 3-D rotations (the board turns over, +y passes through vertical), not
    a phone in the hand.

    What limits a filter here (issue 22, ``bench_heading_peers.py --diagnose``): the gyroscope
    integrated alone from the optical attitude, minus its rest bias, drifts in motion by 0.01–0.05 °/s
    on the undisturbed trials (10 −0.030, 15 −0.048, 27 +0.046) and by 0.14–0.18 °/s on 30 and 36
    (fast rotation): the sensor's own error in motion (a scale / misalignment fit against the optical
    rate does not carry from trial to trial), not pdr's integration. And the compass with the optical
    tilt is offset in motion from where it is at rest (its mean error moves by +2.6° on 10, +3.2° on 15,
    +5.4° on 30): an orientation-dependent residual of the field's calibration. Since one offset is
    removed from the first 10 s of movement, a filter's score on a trial is mostly how these two cancel:
    pdr with its yaw-bias state frozen (``--try "sigma_bias=frozen at 0"``) scores 0.31° on 10 and
    0.71° on 15 because the gyroscope's drift and the compass's shift happen to cancel there, and
    3.4° / 3.2° on 30 / 36, where the bias state is what removes the drift. No constant of the filter
    trades these consistently: each choice held out leave-one-trial-out (``--tune``) is no better than
    the defaults.

Conventions (checked by ``--verify``)
    - ``imu_acc`` m/s², specific force (at rest the optical attitude turns it into ENU
      ≈ (0, 0, +9.82)); ``imu_gyr`` rad/s (slope ≈ 1 against the optical body rate, same axes);
      ``imu_mag`` µT (|B| ≈ 44 µT, already calibrated except trial 33's attached magnet). The
      optical quaternion is w-first (w, x, y, z) and maps IMU -> ENU, a proper rotation, so
      the IMU axes are a right-handed frame used as Android device axes (x right, y top,
      z out of the screen) as they are.
    - The optical ENU's north is magnetic north (the at-rest field in ENU has no east
      component), so magnetic headings are compared directly; the 10 s offset removal takes
      out what is left (board-to-marker alignment, a residual declination).
    - imufusion (ENU): quaternion w-first, sensor -> Earth; device +y in ENU ``v``, heading
      ``atan2(v_e, v_n)``. ahrs' Madgwick: its docstring says NED, but its objective function
      takes the accelerometer as ``q* (0, 0, 1) q`` (z along the specific force, i.e. up) and
      the reference field as ``(b_x, 0, b_z)`` (x north), so its Earth frame is NWU; ``q`` is
      w-first, sensor -> Earth; device +y in NWU ``v``, heading ``atan2(−v_w, v_n)``. Both
      readings are confirmed by ``--verify`` (small, constant error on the undisturbed trials).

Run: /work/venv/bin/python bench/bench_provider_broad.py [--trials 02 30] [--markdown] [--verify] [--windows 20]
(needs ``pip install -e .[bench]``: imufusion, ahrs, h5py; and ../shared/data/broad)
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "broad"
OFFSET_WINDOW_S = 10.0
MAX_TILT_OF_Y_DEG = 45.0
UNDISTURBED = ("02", "07")
MAGNET = "30"


@dataclass(frozen=True)
class Trial:
    """One BROAD trial: the IMU streams, the optical reference and the scoring mask."""

    name: str
    rate_hz: float
    t_s: np.ndarray  # (N,) s
    acc_mps2: np.ndarray  # (N, 3)
    gyr_rads: np.ndarray  # (N, 3)
    mag_ut: np.ndarray  # (N, 3)
    quat_wxyz: np.ndarray  # (N, 4) optical IMU -> ENU, NaN where tracking was lost
    movement: np.ndarray  # (N,) bool


@dataclass(frozen=True)
class Score:
    """A heading's score against the optical reference."""

    rmse_deg: float
    offset_deg: float  # the constant removed, signed, estimate − optical
    n_scored: int
    us_per_sample: float
    err_deg: np.ndarray  # (N,) offset-removed error, NaN where not scored
    extra: dict[str, np.ndarray]  # per-sample flags for display: "disturbed" (pdr; imufusion: magnetometer ignored), ...


def trial_names(selection: list[str] | None) -> list[str]:
    """Trial stems in DATA; ``selection`` entries match a stem or its number prefix ("30")."""
    names = sorted(p.stem for p in DATA.glob("*.hdf5"))
    if not selection:
        return names
    out = []
    for s in selection:
        hit = [n for n in names if n == s or n.split("_", 1)[0] == s.zfill(2)]
        if not hit:
            raise SystemExit(f"--trials: no trial {s!r} in {DATA}; expected one of {', '.join(names)}")
        out += hit
    return out


def load(name: str) -> Trial:
    import h5py

    with h5py.File(DATA / f"{name}.hdf5", "r") as f:
        d = {k: f[k][:] for k in ("imu_acc", "imu_gyr", "imu_mag", "opt_quat", "movement")}
        rate = float(f.attrs["sampling_rate"])
    n = len(d["imu_acc"])
    return Trial(name, rate, np.arange(n) / rate, d["imu_acc"].astype(float), d["imu_gyr"].astype(float),
                 d["imu_mag"].astype(float), d["opt_quat"].astype(float), d["movement"].astype(bool))


def optical_reference(tr: Trial) -> tuple[np.ndarray, np.ndarray]:
    """Optical device heading (deg, azimuth of IMU +y, clockwise from north) and the scoring mask."""
    from scipy.spatial.transform import Rotation

    q = tr.quat_wxyz
    ok = np.all(np.isfinite(q), axis=1)
    rot = Rotation.from_quat(np.where(ok[:, None], q, [1.0, 0, 0, 0])[:, [1, 2, 3, 0]])  # w-first -> x, y, z, w
    y = rot.apply([0.0, 1.0, 0.0])
    head = np.mod(np.degrees(np.arctan2(y[:, 0], y[:, 1])), 360.0)
    mask = ok & tr.movement & (np.abs(y[:, 2]) < np.sin(np.radians(MAX_TILT_OF_Y_DEG)))
    return head, mask


def score(est_deg: np.ndarray, ref_deg: np.ndarray, mask: np.ndarray, tr: Trial, us: float,
          extra: dict[str, np.ndarray] | None = None) -> Score:
    """Offset-removed RMSE of ``est_deg`` against ``ref_deg`` over ``mask`` (NaN estimates count as scored misses)."""
    err = np.mod(est_deg - ref_deg + 180.0, 360.0) - 180.0
    mv = np.flatnonzero(tr.movement)
    first = np.zeros_like(mask)
    first[mv[: int(round(OFFSET_WINDOW_S * tr.rate_hz))]] = True
    sel0 = mask & first & np.isfinite(err)
    a = np.radians(err[sel0])
    off = float(np.degrees(np.arctan2(np.sin(a).mean(), np.cos(a).mean()))) if a.size else 0.0
    e = np.mod(err - off + 180.0, 360.0) - 180.0
    scored = np.where(mask, e, np.nan)
    vals = scored[mask]
    rmse = float(np.sqrt(np.mean(vals**2))) if vals.size and np.all(np.isfinite(vals)) else float("nan")
    return Score(rmse, off, int(mask.sum()), us, scored, extra or {})


# --- device heading from each estimator, one sample at a time ------------------------------------------


def run_pdr(tr: Trial) -> tuple[np.ndarray, float, dict[str, np.ndarray]]:
    from pdr import HeadingProvider

    p = HeadingProvider()
    out = np.full(len(tr.t_s), np.nan)
    disturbed = np.zeros(len(tr.t_s), bool)
    accuracy = np.full(len(tr.t_s), np.nan)
    t, acc, gyr, mag = tr.t_s.tolist(), tr.acc_mps2.tolist(), tr.gyr_rads.tolist(), tr.mag_ut.tolist()
    ests = []
    upd = p.update
    t0 = time.perf_counter()
    for i in range(len(t)):
        est = upd(t[i], acc=tuple(acc[i]), gyro=tuple(gyr[i]), mag=tuple(mag[i]))
        if est is not None:
            ests.append(est)
    us = (time.perf_counter() - t0) / len(t) * 1e6
    ests += p.flush()  # the reorder buffer's last samples
    # an estimate is for the gyroscope sample at est.t_s (the reorder window holds samples back): place it there
    for est in ests:
        i = int(round(est.t_s * tr.rate_hz))
        out[i] = est.device_heading_deg
        disturbed[i] = est.disturbed
        accuracy[i] = est.accuracy_deg
    # the batch path over the same samples: it should give the same numbers (DESIGN.md: batch = streaming)
    from pdr.heading.batch import replay_heading

    bh = replay_heading((tr.t_s, tr.acc_mps2), (tr.t_s, tr.gyr_rads), (tr.t_s, tr.mag_ut))
    j = np.round(np.asarray(bh.t_s) * tr.rate_hz).astype(int)
    batch = np.full(len(tr.t_s), np.nan)
    batch[j[bh.valid]] = np.degrees(np.asarray(bh.device_heading_rad)[bh.valid])
    return out, us, {"disturbed": disturbed, "accuracy_deg": accuracy, "batch_deg": batch}


def run_imufusion(tr: Trial) -> tuple[np.ndarray, float, dict[str, np.ndarray]]:
    from _heading_eval import imufusion_ahrs  # the settings shared with bench_heading_peers.py

    ahrs = imufusion_ahrs(tr.rate_hz)
    gyr_dps = np.degrees(tr.gyr_rads)  # Fusion: gyroscope °/s, accelerometer g, magnetometer any unit
    acc_g = tr.acc_mps2 / 9.80665
    mag = tr.mag_ut
    n = len(tr.t_s)
    q = np.empty((n, 4))
    ignored = np.zeros(n, bool)
    upd, getq, states = ahrs.update, ahrs.get_quaternion, ahrs.get_internal_states
    t0 = time.perf_counter()
    for i in range(n):
        upd(gyr_dps[i], acc_g[i], mag[i])
        q[i] = getq()
        ignored[i] = states().magnetometer_ignored
    us = (time.perf_counter() - t0) / n * 1e6
    w, x, y, z = q.T  # sensor -> ENU; device +y in ENU = second column of R(q)
    v_e, v_n = 2 * (x * y - w * z), 1 - 2 * (x * x + z * z)
    return np.mod(np.degrees(np.arctan2(v_e, v_n)), 360.0), us, {"disturbed": ignored}


def _nwu_quaternion(acc: np.ndarray, mag: np.ndarray) -> np.ndarray:
    """w-first quaternion sensor -> NWU from one accelerometer and magnetometer sample (compass attitude)."""
    from scipy.spatial.transform import Rotation

    from pdr.frames import world_from_device

    east, north, up = world_from_device(acc, mag)  # rows: ENU axes in the device frame
    r = np.stack([north, -east, up])  # rows: N, W, U axes in the device frame: v_nwu = r @ v_device
    x, y, z, w = Rotation.from_matrix(r).as_quat()
    return np.array([w, x, y, z])


def run_madgwick(tr: Trial) -> tuple[np.ndarray, float, dict[str, np.ndarray]]:
    from ahrs.filters import Madgwick

    f = Madgwick(frequency=tr.rate_hz, gain=0.041)  # gain: ahrs' default for MARG
    n = len(tr.t_s)
    q = np.empty((n, 4))
    qi = _nwu_quaternion(tr.acc_mps2[0], tr.mag_ut[0])
    gyr, acc, mag = tr.gyr_rads, tr.acc_mps2, tr.mag_ut
    upd = f.updateMARG
    t0 = time.perf_counter()
    for i in range(n):
        qi = upd(qi, gyr[i], acc[i], mag[i])
        q[i] = qi
    us = (time.perf_counter() - t0) / n * 1e6
    w, x, y, z = q.T  # sensor -> NWU; device +y in NWU = second column of R(q)
    v_n, v_w = 2 * (x * y - w * z), 1 - 2 * (x * x + z * z)
    return np.mod(np.degrees(np.arctan2(-v_w, v_n)), 360.0), us, {}


METHODS: dict[str, Callable[[Trial], tuple[np.ndarray, float, dict[str, np.ndarray]]]] = {
    "pdr": run_pdr,
    "imufusion": run_imufusion,
    "ahrs Madgwick": run_madgwick,
}


METHOD_OUT: dict[str, np.ndarray] = {}  # the latest trial's device heading of each method, deg


def verify(tr: Trial) -> str:
    """One line: the axes and units checks of the module docstring, on this trial."""
    from scipy.spatial.transform import Rotation

    q = tr.quat_wxyz
    ok = np.all(np.isfinite(q), axis=1)
    rot = Rotation.from_quat(np.where(ok[:, None], q, [1.0, 0, 0, 0])[:, [1, 2, 3, 0]])
    rest = ok & ~tr.movement
    acc_enu = rot[rest].apply(tr.acc_mps2[rest]).mean(axis=0)
    mag_enu = np.median(rot[rest].apply(tr.mag_ut[rest]), axis=0)
    i = np.flatnonzero(ok[:-1] & ok[1:] & tr.movement[:-1])
    w = (rot[i].inv() * rot[i + 1]).as_rotvec() * tr.rate_hz  # optical body rate, rad/s
    fast = np.linalg.norm(w, axis=1) > 0.5
    slope = [np.polyfit(w[fast, k], tr.gyr_rads[i][fast, k], 1)[0] for k in range(3)]
    det = np.median(np.linalg.det(rot[ok].as_matrix()))
    return (f"{tr.name}: at-rest acc in ENU {np.round(acc_enu, 2)} m/s², field in ENU {np.round(mag_enu, 1)} µT "
            f"(|B| {np.median(np.linalg.norm(tr.mag_ut, axis=1)):.1f}), gyro/optical-rate slope {np.round(slope, 3)}, "
            f"det R {det:+.3f}")


def windows(name: str, t_s: np.ndarray, movement: np.ndarray, scores: dict[str, Score], width_s: float) -> str:
    """How the error evolves: per window, each method's offset-removed error (mean / RMSE, deg).

    Also, where a method reports it, the share of the window's samples flagged ``disturbed``
    (pdr's ``HeadingEstimate.disturbed``; imufusion's ``magnetometer_ignored``) and pdr's median
    ``accuracy_deg``. ``n`` = scored samples, ``mv`` = share of movement samples.
    """
    lines = [f"\n{name}: offset-removed error per {width_s:g} s window, mean / RMSE (deg); offsets "
             + ", ".join(f"{k} {s.offset_deg:+.1f}°" for k, s in scores.items())]
    extra_cols = [(k, c) for k, s in scores.items() for c in ("disturbed", "accuracy_deg") if c in s.extra]
    lines.append(f"  {'window s':>9s} {'mv':>4s} {'n':>5s}" + "".join(f"{k:>17s}" for k in scores)
                 + "".join(f"{k[:9] + ' ' + ('dist' if c == 'disturbed' else 'acc°'):>15s}" for k, c in extra_cols))
    for w0 in np.arange(0.0, t_s[-1], width_s):
        sel = (t_s >= w0) & (t_s < w0 + width_s)
        cells, n = [], 0
        for s in scores.values():
            e = s.err_deg[sel]
            e = e[np.isfinite(e)]
            n = max(n, e.size)
            cells.append(f"{e.mean():+7.2f} / {np.sqrt(np.mean(e**2)):6.2f}" if e.size else "-")
        for k, c in extra_cols:
            v = scores[k].extra[c][sel]
            cells.append(f"{v.mean() * 100:.0f} %" if c == "disturbed" else
                         (f"{np.nanmedian(v):.1f}" if np.any(np.isfinite(v)) else "-"))
        lines.append(f"  {w0:4.0f}-{w0 + width_s:<4.0f} {movement[sel].mean() * 100:3.0f}% {n:5d}"
                     + "".join(f"{c:>17s}" for c in cells[: len(scores)])
                     + "".join(f"{c:>15s}" for c in cells[len(scores):]))
    return "\n".join(lines)


def table(rows: list[tuple[str, int, dict[str, Score]]], markdown: bool) -> str:
    head = ["trial", "samples", *(f"{k} RMSE (deg)" for k in METHODS), *(f"{k} (µs/sample)" for k in METHODS)]

    def cells(name: str, n: int, sc: dict[str, Score]) -> list[str]:
        r = [f"{sc[k].rmse_deg:.2f}" if k in sc else "n/a" for k in METHODS]
        u = [f"{sc[k].us_per_sample:.1f}" if k in sc else "n/a" for k in METHODS]
        return [name, f"{n}", *r, *u]

    body = [cells(*r) for r in rows]
    if markdown:
        out = ["| " + " | ".join(head) + " |", "|" + "|".join("---" if i == 0 else "---:" for i in range(len(head))) + "|"]
        out += ["| " + " | ".join(b) + " |" for b in body]
        return "\n".join(out)
    wid = [max(len(h), *(len(b[i]) for b in body)) for i, h in enumerate(head)]
    return "\n".join("  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(r, wid, strict=True)))
                     for r in [head, *body])


def targets(rows: list[tuple[str, int, dict[str, Score]]]) -> list[str]:
    """The issue-8 targets, each marked met / missed / not measured."""
    by = {name.split("_", 1)[0]: sc for name, _, sc in rows}
    out = []
    for num in UNDISTURBED:
        if num in by and "pdr" in by[num]:
            r = by[num]["pdr"].rmse_deg
            out.append(f"- trial {num} (undisturbed): pdr {r:.2f}° ≤ 2° -> {'met' if r <= 2.0 else 'MISSED'}")
    if MAGNET in by and "pdr" in by[MAGNET]:
        sc = by[MAGNET]
        peers = {k: v.rmse_deg for k, v in sc.items() if k != "pdr"}
        ok = len(peers) == len(METHODS) - 1 and all(sc["pdr"].rmse_deg < v for v in peers.values())
        out.append(f"- trial {MAGNET} (stationary magnet): pdr {sc['pdr'].rmse_deg:.2f}° vs "
                   + ", ".join(f"{k} {v:.2f}°" for k, v in peers.items()) + f" -> {'met' if ok else 'MISSED'}")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", nargs="+", help="trial stems or numbers (e.g. 02 30); default: all in the folder")
    ap.add_argument("--markdown", action="store_true", help="print the table as markdown")
    ap.add_argument("--verify", action="store_true", help="print the axes / units checks per trial")
    ap.add_argument("--windows", type=float, metavar="S", help="also print the error per S-second window")
    ap.add_argument("--methods", nargs="+", choices=list(METHODS), default=list(METHODS))
    args = ap.parse_args(argv)
    if not DATA.is_dir():
        print(f"skip: {DATA} absent", file=sys.stderr)
        return 0
    try:
        from pdr import HeadingProvider  # noqa: F401
    except ImportError:
        if "pdr" in args.methods:
            print("warning: pdr.HeadingProvider not importable; scoring the peers only", file=sys.stderr)
            args.methods = [m for m in args.methods if m != "pdr"]
    rows = []
    for name in trial_names(args.trials):
        tr = load(name)
        if args.verify:
            print(verify(tr))
        ref, mask = optical_reference(tr)
        scores = {}
        for m in args.methods:
            est, us, extra = METHODS[m](tr)
            METHOD_OUT[m] = est
            scores[m] = score(est, ref, mask, tr, us, extra)
        rows.append((name, len(tr.t_s), scores))
        if "pdr" in scores:
            x = scores["pdr"].extra
            stream = np.where(np.isfinite(x["batch_deg"]), METHOD_OUT["pdr"], np.nan)
            d = np.abs(np.mod(x["batch_deg"] - stream + 180.0, 360.0) - 180.0)
            missing = int(np.sum(~np.isfinite(METHOD_OUT["pdr"][mask])))
            print(f"{name}: pdr streaming vs replay_heading max |Δ| {np.nanmax(d):.2e}° over "
                  f"{int(np.isfinite(d).sum())} samples; scored samples without an estimate: {missing}; "
                  f"flagged disturbed {x['disturbed'][tr.movement].mean() * 100:.0f} % of movement samples")
        if args.windows:
            print(windows(name, tr.t_s, tr.movement, scores, args.windows))
    print(f"\nDevice heading vs optical, offset-removed RMSE over movement samples with +y within "
          f"{MAX_TILT_OF_Y_DEG:g}° of horizontal (offset: circular mean over the first {OFFSET_WINDOW_S:g} s "
          f"of movement); per-sample time of the Python loop\n")
    print(table(rows, args.markdown))
    t = targets(rows)
    if t:
        print("\nTargets (issue 8):\n" + "\n".join(t))
    return 0


if __name__ == "__main__":
    sys.exit(main())
