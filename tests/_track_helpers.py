"""Synthetic walks with known truth for the track helper's tests (steps, fusion, track, pipeline).

The walker follows straight legs at a constant cadence and stride; the phone's attitude is a
``scipy.spatial.transform.Rotation`` per sample (device -> ENU), so the accelerometer, gyroscope and
magnetometer are consistent by construction:

- specific force (ENU) = linear acceleration + (0, 0, g): vertical ``A_v cos(2π f t)`` (peak at each
  heel strike), forward ``A_f sin(2π f t)`` (leads the vertical peak by a quarter step: inverted
  pendulum), expressed in the device frame;
- gyroscope = body rate from consecutive attitudes;
- magnetometer = the Earth's field (ENU) in the device frame, plus an optional disturbance.
"""

from __future__ import annotations

import datetime as dt

import numpy as np
from scipy.spatial.transform import Rotation

from pdr.trace import ACC, GYRO, MAG, GroundTruth, SensorStream, Trace, TraceMetadata

G = 9.80665
LAT, LON = 48.85, 2.35
WHEN = dt.datetime(2024, 6, 1, 12, 0, tzinfo=dt.timezone.utc)


def earth_enu() -> tuple[np.ndarray, float]:
    from pdr.geomag import earth_field

    f = earth_field(LAT, LON, WHEN)
    return f.enu_ut, f.declination_deg


def legs_path(headings_deg, leg_s, step_hz=1.8, stride_m=0.7, turn_s=1.0, stand_s=2.0, rate_hz=100.0):
    """Time base, heading (deg true, clockwise), speed and moving mask of a walk of straight legs."""
    t_list, h_list, mv = [], [], []
    t = 0.0
    dt_ = 1.0 / rate_hz
    prev = headings_deg[0]
    # standing still at the start
    n0 = int(stand_s * rate_hz)
    t_list.append(np.arange(n0) * dt_)
    h_list.append(np.full(n0, prev))
    mv.append(np.zeros(n0, bool))
    t = n0 * dt_
    for i, h in enumerate(headings_deg):
        if i:
            nt = int(turn_s * rate_hz)
            d = (h - prev + 180) % 360 - 180
            tt = t + np.arange(nt) * dt_
            t_list.append(tt)
            h_list.append(prev + d * (0.5 - 0.5 * np.cos(np.pi * np.arange(nt) / nt)))
            mv.append(np.ones(nt, bool))
            t = tt[-1] + dt_
        n = int(leg_s * rate_hz)
        tt = t + np.arange(n) * dt_
        t_list.append(tt)
        h_list.append(np.full(n, h))
        mv.append(np.ones(n, bool))
        t = tt[-1] + dt_
        prev = h
    n1 = int(stand_s * rate_hz)
    t_list.append(t + np.arange(n1) * dt_)
    h_list.append(np.full(n1, prev))
    mv.append(np.zeros(n1, bool))
    return np.concatenate(t_list), np.concatenate(h_list), np.concatenate(mv)


def synth_walk(
    headings_deg=(0.0, 90.0, 180.0, 270.0),
    leg_s=12.0,
    step_hz=1.8,
    stride_m=0.7,
    rate_hz=100.0,
    carry="hand",
    mount_deg=(0.0, 0.0, 0.0),
    swing_deg=0.0,
    disturbance=None,
    seed=0,
    noise=0.05,
    gyro_bias_radps=0.0,
    stand_s=2.0,
    gyro_scale=1.0,
) -> Trace:
    """A synthetic walk as a :class:`Trace` with map-metre truth (ENU, true north) and dense heading truth.

    carry "hand": device +y along the walk, flat (``mount_deg`` = extra (yaw, pitch, roll) in degrees).
    carry "pocket": device y down, z facing backwards, then ``mount_deg`` (yaw about up, ...), plus a
    thigh swing of ``swing_deg`` about the lateral axis at half the step rate.
    disturbance: (x0, x1, y0, y1, enu_ut (3,)) adds a field inside that box.
    """
    rng = np.random.default_rng(seed)
    t, head, moving = legs_path(headings_deg, leg_s, step_hz, stride_m, stand_s=stand_s, rate_hz=rate_hz)
    n = t.size
    speed = np.where(moving, step_hz * stride_m, 0.0)
    psi = np.radians(head)
    vx, vy = speed * np.sin(psi), speed * np.cos(psi)
    x = np.r_[0.0, np.cumsum(0.5 * (vx[1:] + vx[:-1]) * np.diff(t))]
    y = np.r_[0.0, np.cumsum(0.5 * (vy[1:] + vy[:-1]) * np.diff(t))]
    ph = 2 * np.pi * step_hz * t
    a_v = np.where(moving, 2.5 * np.cos(ph), 0.0)
    a_f = np.where(moving, -1.2 * np.sin(ph), 0.0)
    lin = np.column_stack([a_f * np.sin(psi), a_f * np.cos(psi), a_v])
    f_enu = lin + np.array([0.0, 0.0, G])
    # attitude: yaw so that the walking axis points along psi (ENU yaw is counter-clockwise from east)
    yaw = Rotation.from_euler("z", -psi[:, None])  # device y -> (sin psi, cos psi)
    if carry == "hand":
        mount = Rotation.from_euler("zxy", np.radians(mount_deg))
        rot = yaw * mount
    else:
        # pocket: device y points down, z backwards (screen against the thigh, facing back)
        # columns: device x, y, z in the walker's frame (x right, y forward, z up): y down, z back
        base = Rotation.from_matrix(np.array([[-1.0, 0, 0], [0, 0, -1.0], [0, -1.0, 0]]))
        mount = Rotation.from_euler("zxy", np.radians(mount_deg))
        swing = Rotation.from_euler(
            "x", (np.radians(swing_deg) * np.sin(np.pi * step_hz * t) * moving)[:, None]
        )
        rot = yaw * swing * mount * base
    acc = rot.inv().apply(f_enu)
    b_enu, decl = earth_enu()
    field = np.tile(b_enu, (n, 1))
    if disturbance is not None:
        x0, x1, y0, y1, d = disturbance
        inside = (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)
        field[inside] += np.asarray(d)
    mag = rot.inv().apply(field)
    # body rates from consecutive attitudes: R_k+1 = R_k * exp(w dt)
    drot = rot[:-1].inv() * rot[1:]
    w = drot.as_rotvec() / np.diff(t)[:, None]
    gyro = np.vstack([w, w[-1:]]) * gyro_scale + gyro_bias_radps
    acc = acc + rng.normal(0, noise, acc.shape)
    gyro = gyro + rng.normal(0, 0.002, gyro.shape)
    mag = mag + rng.normal(0, 0.3, mag.shape)
    step_t = t[moving][np.r_[False, np.diff(np.floor(ph[moving] / (2 * np.pi))) > 0]]
    # truth: every 0.5 s
    k = np.arange(0, n, max(int(0.5 * rate_hz), 1))
    truth = GroundTruth(
        t_s=t[k],
        x_m=x[k],
        y_m=y[k],
        series={"walk_heading_true_deg": np.mod(head[k], 360.0)},
        events={"step_t_s": step_t},
    )
    md = TraceMetadata(source_format="synthetic", path="synthetic", start_utc=WHEN, lat_deg=LAT, lon_deg=LON)
    return Trace(
        {ACC: SensorStream(ACC, t, acc), GYRO: SensorStream(GYRO, t, gyro), MAG: SensorStream(MAG, t, mag)},
        md,
        truth,
    )


def run_cli(argv, capsys):
    """``pdr.cli.main`` on ``argv`` (paths allowed): (exit code, stdout, stderr)."""
    from pdr.cli import main

    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err
