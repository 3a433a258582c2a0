"""Speed: calibration + tilt compensation + azimuth per sample, and the ellipsoid fit, beside imufusion.

- apply ``S (m − h)``, eq. 5 (trig-free) and the azimuth on N samples at once
  (:meth:`MagCalibration.heading_rad`), against imufusion (``pip install imufusion``,
  bench only): ``imufusion.model_magnetic`` (the same m_c = S (m_u − h)) then
  ``imufusion.compass`` (ENU convention) per sample, on the same samples. The
  answers are checked to agree: imufusion gives the azimuth of the device x axis
  counter-clockwise from east, ours the device +y clockwise from north; they are
  90° apart only when the device is level, so the check compares imufusion with
  our construction for the x axis (``90° − yaw``) on the same calibrated field.
- the ellipsoid fit (Li & Griffiths) of 10,000 points; imufusion has no fit, so
  only its time is given (and fit_calibration's with the quality checks).

Run: /work/venv/bin/python bench/bench_calibration_speed.py [--n 5000000]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from pdr.calibration import fit_calibration, fit_ellipsoid, simulate_turn_in_place
from pdr.frames import angle_diff_deg, azimuth_of_world_rad, world_from_device


def best_of(fn, repeat: int) -> float:
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return min(ts)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=5_000_000)
    ap.add_argument("--n-peer", type=int, default=200_000)
    args = ap.parse_args()
    sim = simulate_turn_in_place(seed=3, tumble=True, duration_s=60.0)
    cal = fit_calibration(sim.mag_ut, sim.acc_mps2, method="ellipsoid", expected=sim.expected)
    reps = int(np.ceil(args.n / len(sim.t_s)))
    mag = np.ascontiguousarray(np.tile(sim.mag_ut, (reps, 1))[: args.n])
    acc = np.ascontiguousarray(np.tile(sim.acc_mps2, (reps, 1))[: args.n])
    cal.heading_rad(mag[:1000], acc[:1000])
    t = best_of(lambda: cal.heading_rad(mag, acc), 3)
    ours_rate = args.n / t
    print(f"pdr apply + tilt + azimuth: {args.n:,} samples in {t * 1e3:.0f} ms = {ours_rate / 1e6:.2f} M samples/s "
          f"(target >= 5)")
    try:
        import imufusion
    except ImportError:
        print("imufusion not installed (pip install imufusion into /work/venv for this bench)")
        return
    n = args.n_peer
    s_mat, h = cal.soft_iron, cal.hard_iron_ut
    mp, ap_ = mag[:n], acc[:n]
    out = np.empty(n)

    def peer() -> None:
        for i in range(n):
            mc = imufusion.model_magnetic(mp[i], s_mat, h)
            out[i] = imufusion.compass(ap_[i], mc, imufusion.CONVENTION_ENU)

    tp = best_of(peer, 2)
    peer_rate = n / tp
    r = world_from_device(ap_, cal.apply(mp))  # rows E, N, U in the device frame
    ours_x = np.degrees(azimuth_of_world_rad(r[:, :, 0]))  # azimuth of device +x
    diff = np.abs(angle_diff_deg(ours_x, np.mod(90.0 - out, 360.0)))
    print(f"imufusion model_magnetic + compass (per sample): {n:,} samples in {tp * 1e3:.0f} ms = "
          f"{peer_rate / 1e6:.3f} M samples/s; pdr/imufusion = {ours_rate / peer_rate:.0f}x; "
          f"max heading difference {diff.max():.2e}° (median {np.median(diff):.1e}°)")
    # ellipsoid fit of 10,000 points
    pts = sim.mag_ut[:10_000]
    fit_ellipsoid(pts)
    tf = np.median([best_of(lambda: fit_ellipsoid(pts), 1) for _ in range(50)])
    tq = np.median([best_of(lambda: fit_calibration(pts, sim.acc_mps2[:10_000], method="ellipsoid",
                                                    expected=sim.expected), 1) for _ in range(10)])
    print(f"ellipsoid fit of 10,000 points: {tf * 1e3:.2f} ms (target < 20); fit_calibration (robust refit + "
          f"quality + acceptance): {tq * 1e3:.1f} ms; imufusion offers no fit to compare")


if __name__ == "__main__":
    main()
