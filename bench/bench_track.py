"""Speed of the track pipeline on a one-hour 100 Hz walk in the project's own format (.pdr.zip).

Builds the trace here (a walker circling a 40 m x 20 m block for an hour, phone flat in the hand,
accelerometer + gyroscope + magnetometer at 100 Hz, truth every 5 s), writes it with
``pdr.io.native.write_trace``, then measures

1. ``pdr track TRACE.pdr.zip --output-format json`` as a whole process (read + pipeline + JSON out),
   best and median of ``--repeat`` runs (target: under 3 s);
2. in-process throughput of steps + stride + track (step detection, stride model, per-step heading
   lookup and dead reckoning) in accelerometer samples per second (target: >= 1 million/s), and of
   the whole ``run_pipeline`` (gravity, compass, Kalman filter + smoother included).

Peer in the same run: ``python -c "import numpy, scipy.signal"`` (the floor any numpy/scipy tool pays
for starting) and a plain ``scipy.signal.find_peaks`` on |a| (the simplest step counter).

    python bench/bench_track.py [--hours 1] [--repeat 3] [--keep DIR]
"""

from __future__ import annotations

import argparse
import datetime as dt
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

PDR = Path(sys.executable).with_name("pdr")


def build_trace(hours: float = 1.0, rate_hz: float = 100.0, seed: int = 0):
    """A long synthetic walk (phone flat in the hand) as a Trace with map-metre truth."""
    from pdr.geomag import earth_field
    from pdr.trace import ACC, GYRO, MAG, GroundTruth, SensorStream, Trace, TraceMetadata

    rng = np.random.default_rng(seed)
    n = int(hours * 3600 * rate_hz)
    t = np.arange(n) / rate_hz
    step_hz, stride = 1.8, 0.7
    speed = step_hz * stride
    # heading: legs of 40, 20, 40, 20 m with 1.5-s smooth turns, repeated
    leg_s = np.array([40, 20, 40, 20]) / speed
    period = leg_s.sum() + 4 * 1.5
    tp = np.mod(t, period)
    bounds = np.cumsum(np.r_[0, np.ravel(np.column_stack([leg_s, np.full(4, 1.5)]))])
    seg = np.searchsorted(bounds, tp, side="right") - 1
    k = seg // 2
    frac = np.where(seg % 2 == 1, (tp - bounds[seg]) / 1.5, 0.0)
    laps = np.floor(t / period)
    head = 90.0 * (k + 0.5 - 0.5 * np.cos(np.pi * frac)) + 360.0 * laps
    psi = np.radians(head)
    x = np.r_[0.0, np.cumsum(speed * np.sin(psi[1:]) / rate_hz)]
    y = np.r_[0.0, np.cumsum(speed * np.cos(psi[1:]) / rate_hz)]
    ph = 2 * np.pi * step_hz * t
    a_v = 2.5 * np.cos(ph) + 0.8 * np.cos(2 * ph)
    a_f = -1.2 * np.sin(ph)
    f_enu = np.column_stack([a_f * np.sin(psi), a_f * np.cos(psi), 9.80665 + a_v])
    when = dt.datetime(2025, 5, 1, 8, tzinfo=dt.timezone.utc)
    b = earth_field(45.0, 7.0, when).enu_ut
    c, s = np.cos(psi), np.sin(psi)

    def to_dev(v):  # device x = (cos, -sin, 0), y = (sin, cos, 0), z = up
        v = np.broadcast_to(v, (n, 3))
        return np.column_stack([v[:, 0] * c - v[:, 1] * s, v[:, 0] * s + v[:, 1] * c, v[:, 2]])

    acc = to_dev(f_enu) + rng.normal(0, 0.05, (n, 3))
    mag = to_dev(b) + rng.normal(0, 0.3, (n, 3))
    gyro = np.zeros((n, 3))
    gyro[:, 2] = -np.gradient(psi, t)
    gyro += rng.normal(0, 0.003, (n, 3)) + 0.004
    kk = np.arange(0, n, int(5 * rate_hz))
    truth = GroundTruth(t_s=t[kk], x_m=x[kk], y_m=y[kk])
    md = TraceMetadata(source_format="pdr", device="bench", start_utc=when, lat_deg=45.0, lon_deg=7.0)
    return Trace(
        {ACC: SensorStream(ACC, t, acc), GYRO: SensorStream(GYRO, t, gyro), MAG: SensorStream(MAG, t, mag)},
        md,
        truth,
    )


def _time_process(cmd: list[str], repeat: int) -> list[float]:
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        r = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        out.append(time.perf_counter() - t0)
        if r.returncode != 0:
            raise SystemExit(f"{' '.join(cmd)} failed ({r.returncode}): {r.stderr.strip()}")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--keep", type=Path, help="write the trace into this folder and keep it")
    a = ap.parse_args(argv)
    from scipy.signal import find_peaks

    from pdr.io import read_trace
    from pdr.io.native import write_trace
    from pdr.motion.steps import detect_steps
    from pdr.motion.stride import StrideProfile, stride_lengths
    from pdr.pipeline.run import PipelineConfig, run_pipeline
    from pdr.position.track import dead_reckon
    from pdr.trace import ACC

    tmp = tempfile.TemporaryDirectory()
    folder = a.keep or Path(tmp.name)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"walk_{a.hours:g}h_100hz.pdr.zip"
    t0 = time.perf_counter()
    trace = build_trace(a.hours)
    write_trace(trace, path)
    n = len(trace[ACC])
    print(
        f"built {path.name}: {n} samples per sensor ({n / 100 / 3600:.2f} h at 100 Hz), "
        f"{path.stat().st_size / 1e6:.1f} MB, {time.perf_counter() - t0:.1f} s"
    )

    # 1. whole process
    base = _time_process([sys.executable, "-c", "import numpy, scipy.signal"], a.repeat)
    runs = _time_process([str(PDR), "track", str(path), "--output-format", "json"], a.repeat)
    print(
        f"pdr track (whole process): best {min(runs):.2f} s, median {statistics.median(runs):.2f} s "
        f"[target < 3 s]; peer 'import numpy, scipy.signal': {min(base):.2f} s"
    )

    # 2. in-process throughput
    tr = read_trace(path)
    acc = tr[ACC]
    t, v = acc.t_s, acc.values
    prof = StrideProfile.default("weinberg")
    h = np.zeros(t.size)
    best = np.inf
    for _ in range(a.repeat):
        t0 = time.perf_counter()
        ev = detect_steps(t, v)
        L = stride_lengths(ev, prof)
        hs = np.interp(ev.t_s - 0.5 * ev.period_s, t, h)
        dead_reckon(hs, L, (0.0, 0.0))
        best = min(best, time.perf_counter() - t0)
    t0 = time.perf_counter()
    pk, _ = find_peaks(np.linalg.norm(v, axis=1), distance=30, prominence=1.0)
    peer = time.perf_counter() - t0
    print(
        f"steps + stride + track: {n / best / 1e6:.2f} M samples/s ({best:.3f} s, {len(ev)} steps) "
        f"[target >= 1 M/s]; peer find_peaks on |a|: {n / peer / 1e6:.2f} M samples/s ({len(pk)} peaks)"
    )
    t0 = time.perf_counter()
    res = run_pipeline(tr, PipelineConfig())
    full = time.perf_counter() - t0
    e = np.hypot(*(res.position_at(tr.truth.t_s) - np.column_stack([tr.truth.x_m, tr.truth.y_m])).T)
    print(
        f"run_pipeline (gravity, compass, Kalman + RTS, steps, stride, track): {n / full / 1e6:.2f} M samples/s "
        f"({full:.2f} s); path error after 1 h: mean {e.mean():.2f} m, final {e[-1]:.2f} m"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
