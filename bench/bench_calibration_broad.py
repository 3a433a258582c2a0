"""Real hard iron: BROAD trial 33 (a magnet attached to the IMU board from about 42 to 99 s).

Calibrates on the magnet stretch and scores the device heading (azimuth of the IMU's
+y, our convention) against the optical reference there, before and after; then
checks the calibration against the samples after the magnet's effect goes
(about 100-169 s) with :func:`pdr.calibration.assess_calibration`, and in 5 s windows.

Axes: the optical quaternion (w first) maps IMU -> ENU: the IMU's at-rest accelerometer
turned by it reads (0, 0, +9.82) m/s² (checked below), so the IMU axes are used as
device axes as they are. The optical ENU's north is magnetic north (its field has no
east component; the undisturbed trials give the offset printed below, near 0).
Tilt: from the optical reference (isolates the calibration) and from the gyro-aided
gravity of pdr.motion.attitude.gravity_gyro_aided (what a user would have).

Run: /work/venv/bin/python bench/bench_calibration_broad.py  (needs h5py and ../shared/data/broad)
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from pdr.calibration import Tolerances, assess_calibration, fit_calibration
from pdr.frames import angle_diff_deg
from pdr.heading.compass import tilt_compensated_heading_rad
from pdr.motion.attitude import gravity_gyro_aided

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "broad"


def load(name: str) -> dict[str, np.ndarray]:
    import h5py

    with h5py.File(DATA / f"{name}.hdf5", "r") as f:
        d = {k: f[k][:] for k in ("imu_acc", "imu_gyr", "imu_mag", "opt_quat", "movement")}
        d["rate"] = float(f.attrs["sampling_rate"])
    d["t"] = np.arange(len(d["imu_acc"])) / d["rate"]
    return d


def optical(d: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Optical device heading (deg), optical gravity in the device frame, validity mask."""
    from scipy.spatial.transform import Rotation

    q = d["opt_quat"]
    ok = np.all(np.isfinite(q), axis=1)
    qq = np.where(ok[:, None], q, [1.0, 0, 0, 0])
    rot = Rotation.from_quat(qq[:, [1, 2, 3, 0]])  # w-first -> scipy's x, y, z, w
    y = rot.apply([0.0, 1.0, 0.0])
    head = np.degrees(np.arctan2(y[:, 0], y[:, 1]))
    grav = rot.inv().apply([0.0, 0.0, 9.81])
    ok &= np.abs(y[:, 2]) < 0.9  # heading of +y undefined near vertical
    return head, grav, ok


def rmse(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(e**2)))


def main() -> None:
    if not DATA.is_dir():
        print(f"skip: {DATA} absent")
        return
    # axes and north check on the undisturbed trials
    for name in ("02_undisturbed_slow_rotation_B", "07_undisturbed_fast_rotation_B"):
        d = load(name)
        head, grav_opt, ok = optical(d)
        from scipy.spatial.transform import Rotation

        qv = d["opt_quat"][ok]
        up = Rotation.from_quat(qv[:, [1, 2, 3, 0]]).apply(d["imu_acc"][ok]).mean(axis=0)
        e = angle_diff_deg(np.degrees(tilt_compensated_heading_rad(d["imu_mag"][ok], grav_opt[ok])), head[ok])
        from pdr.heading.compass import dip_angle_deg, field_strength_ut

        print(f"{name}: mean IMU acc in ENU {np.round(up, 3)} m/s²; mag heading − optical: median "
              f"{np.median(e):+.2f}°, RMSE {rmse(e):.2f}° (optical tilt); |B| {np.median(field_strength_ut(d['imu_mag'])):.1f} µT, "
              f"dip {np.median(dip_angle_deg(d['imu_mag'][ok], grav_opt[ok])):.1f}°")
    d = load("33_disturbed_attached_magnet_2cm")
    t, mag = d["t"], d["imu_mag"]
    head, grav_opt, ok = optical(d)
    grav_imu = gravity_gyro_aided(d["t"], d["imu_acc"], d["t"], d["imu_gyr"])
    magnet = (t >= 42.0) & (t <= 99.0)
    after = (t >= 101.0) & (t <= 169.0)
    print(f"\ntrial 33: {len(t)} samples at {d['rate']:.1f} Hz; |B| median on the magnet stretch "
          f"{np.median(np.linalg.norm(mag[magnet], axis=1)):.1f} µT, after {np.median(np.linalg.norm(mag[after], axis=1)):.1f}")
    for tilt_name, grav in (("optical tilt", grav_opt), ("gyro-aided gravity", grav_imu)):
        print(f"\n-- {tilt_name} --")
        for method in ("sphere", "ellipsoid", "auto"):
            try:
                cal = fit_calibration(mag[magnet], grav[magnet], method=method)
            except Exception as ex:  # noqa: BLE001 - report and go on
                print(f"{method}: {ex}")
                continue
            q = cal.quality
            sel = magnet & ok
            e0 = angle_diff_deg(np.degrees(tilt_compensated_heading_rad(mag[sel], grav[sel])), head[sel])
            e1 = angle_diff_deg(cal.heading_deg(mag[sel], grav[sel]), head[sel])
            print(f"{method:9s} h={np.round(cal.hard_iron_ut, 1)} µT field {q.field_ut:.1f} µT dip {q.dip_deg:.1f}° "
                  f"coverage {q.coverage * 100:.0f} % residual {q.residual_pct:.1f} % accepted {q.accepted}")
            print(f"          heading error 42-99 s vs optical: before RMSE {rmse(e0):.2f}° (median |e| "
                  f"{np.median(np.abs(e0)):.2f}°) -> after RMSE {rmse(e1):.2f}° (median |e| {np.median(np.abs(e1)):.2f}°)")
            st = (t >= 45.0) & (t <= 96.0) & ok  # without the attach / detach transitions
            s0 = angle_diff_deg(np.degrees(tilt_compensated_heading_rad(mag[st], grav[st])), head[st])
            s1 = angle_diff_deg(cal.heading_deg(mag[st], grav[st]), head[st])
            print(f"          45-96 s (magnet steady): before RMSE {rmse(s0):.2f}° -> after RMSE {rmse(s1):.2f}° "
                  f"(median |e| {np.median(np.abs(s1)):.2f}°)")
            sel2 = after & ok
            e2 = angle_diff_deg(cal.heading_deg(mag[sel2], grav[sel2]), head[sel2])
            e2raw = angle_diff_deg(np.degrees(tilt_compensated_heading_rad(mag[sel2], grav[sel2])), head[sel2])
            qa = assess_calibration(cal, mag[after], grav[after])
            print(f"          101-169 s (magnet effect gone): calibrated RMSE {rmse(e2):.2f}° vs raw {rmse(e2raw):.2f}°; "
                  f"assess: accepted={qa.accepted} field {qa.field_ut:.1f} µT dip {qa.dip_deg:.1f}°")
            for r in qa.reasons:
                print(f"            - {r}")
            # 5 s windows: where does the check start to flag?
            flags = []
            for w0 in np.arange(40.0, 165.0, 5.0):
                w = (t >= w0) & (t < w0 + 5.0)
                flags.append((w0, assess_calibration(cal, mag[w], grav[w], tolerances=Tolerances()).accepted))
            first_bad = next((w0 for w0, a in flags if w0 >= 95 and not a), None)
            ok_in = sum(a for w0, a in flags if 42 <= w0 and w0 + 5 <= 99)
            n_in = sum(1 for w0, _ in flags if 42 <= w0 and w0 + 5 <= 99)
            n_out = sum(1 for w0, a in flags if w0 >= 100 and not a)
            m_out = sum(1 for w0, _ in flags if w0 >= 100)
            print(f"          5 s windows: accepted {ok_in}/{n_in} inside the magnet stretch; flagged "
                  f"{n_out}/{m_out} after 100 s; first flagged window after 95 s starts at {first_bad} s")


if __name__ == "__main__":
    sys.exit(main())
