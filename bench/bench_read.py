"""Read speed of the pdr readers against a plain line-by-line ``csv`` reader, in the same run.

1. All 30 Microsoft Indoor Location walks of ../shared/data/ms-site1-f1:
   ``pdr.io.read_trace`` file after file in one process, and
   ``pdr.io.read_traces`` (the same, in ``--workers`` processes; the target
   figure) (format detection, validation and Trace building included) vs a
   plain ``csv``-module reader that parses every sensor
   line's floats into per-type lists (what a straightforward reader does);
   MB/s = total bytes / median wall time of >= 5 runs; ratio of the two.
2. Peak traced memory (tracemalloc) while reading the biggest walk, vs its size.
3. The own format: a synthetic one-hour 100 Hz trace (accelerometer,
   gyroscope, magnetometer, magnetometer_uncalibrated with bias: 360,000
   rows each) written once, read >= 5 times (median), and the whole
   process ``pdr info`` on it (interpreter start included).

Usage: ``python bench/bench_read.py [--runs 5] [--workers N]``.
"""

from __future__ import annotations

import argparse
import csv
import datetime as dt
import os
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("PDR_SHARED_DATA", ROOT.parent / "shared" / "data"))
WALKS = SHARED / "ms-site1-f1" / "site1" / "F1" / "path_data_files"
SENSOR_TYPES = {
    "TYPE_ACCELEROMETER", "TYPE_GYROSCOPE", "TYPE_MAGNETIC_FIELD", "TYPE_ROTATION_VECTOR",
    "TYPE_ACCELEROMETER_UNCALIBRATED", "TYPE_GYROSCOPE_UNCALIBRATED", "TYPE_MAGNETIC_FIELD_UNCALIBRATED",
    "TYPE_WAYPOINT",
}


def csv_reader(path: Path) -> dict[str, list[list[float]]]:
    """The peer: csv module, line by line, floats per sensor type."""
    out: dict[str, list[list[float]]] = {t: [] for t in SENSOR_TYPES}
    with open(path, newline="", encoding="utf-8") as f:
        for row in csv.reader(f, delimiter="\t"):
            if not row or row[0].startswith("#") or len(row) < 3:
                continue
            lst = out.get(row[1])
            if lst is not None:
                lst.append([float(row[0])] + [float(x) for x in row[2:]])
    return {k: v for k, v in out.items() if v}


def timed(fn, files, runs):
    ts = []
    for _ in range(runs):
        t0 = time.perf_counter()
        for f in files:
            fn(f)
        ts.append(time.perf_counter() - t0)
    return ts


def hour_trace(seed: int = 0):
    from pdr.trace import ACC, GYRO, MAG, MAG_UNCAL, GroundTruth, SensorStream, Trace, TraceMetadata

    rng = np.random.default_rng(seed)
    n = 360_000
    t = 1.7e9 + np.cumsum(rng.normal(0.01, 2e-5, n))
    # values like a phone's (float32 text from the OS), not full-precision noise
    f32 = lambda a: a.astype(np.float32).astype(np.float64)  # noqa: E731
    s = {
        ACC: SensorStream(ACC, t, f32(rng.normal([0, 0, 9.81], 1.0, (n, 3))), accuracy=np.full(n, 3.0)),
        GYRO: SensorStream(GYRO, t, f32(rng.normal(0, 0.3, (n, 3)))),
        MAG: SensorStream(MAG, t, f32(rng.normal([20, 0, -40], 1.0, (n, 3)))),
        MAG_UNCAL: SensorStream(MAG_UNCAL, t, f32(rng.normal([60, -50, -300], 1.0, (n, 3))),
                                bias=np.tile([40.0, -50.0, -260.0], (n, 1))),
    }
    tt = t[::100]
    truth = GroundTruth(t_s=tt, x_m=rng.normal(0, 10, tt.size), y_m=rng.normal(0, 10, tt.size))
    md = TraceMetadata("simulated", "", start_utc=dt.datetime(2026, 1, 1, tzinfo=dt.timezone.utc))
    return Trace(s, md, truth)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="processes of read_traces")
    args = ap.parse_args()
    from pdr.io import read_trace, read_traces, write_trace

    rows = []
    files = sorted(WALKS.glob("*.txt")) if WALKS.is_dir() else []
    if files:
        total = sum(f.stat().st_size for f in files)
        read_trace(files[0])  # warm imports
        tp = timed(read_trace, files, args.runs)
        tq = timed(lambda _f: read_traces(files, workers=args.workers), [None], args.runs)
        tc = timed(csv_reader, files, args.runs)
        mp, mq, mc = statistics.median(tp), statistics.median(tq), statistics.median(tc)
        rows.append((f"pdr read_trace, one process, {len(files)} walks ({total / 1e6:.1f} MB)", f"{mp:.3f} s",
                     f"{total / mp / 1e6:.1f} MB/s", f"min {min(tp):.3f} s / max {max(tp):.3f} s"))
        rows.append((f"pdr read_traces(workers={args.workers}), same files (TARGET >= 100 MB/s)", f"{mq:.3f} s",
                     f"{total / mq / 1e6:.1f} MB/s", f"min {min(tq):.3f} s / max {max(tq):.3f} s"))
        rows.append(("plain csv-module reader, same files, one process", f"{mc:.3f} s", f"{total / mc / 1e6:.1f} MB/s",
                     f"min {min(tc):.3f} s / max {max(tc):.3f} s"))
        rows.append(("ratio pdr one process / csv (speed)", "", f"{mc / mp:.2f}x", ""))
        rows.append((f"ratio pdr read_traces(workers={args.workers}) / csv (speed)", "", f"{mc / mq:.2f}x", ""))
        big = max(files, key=lambda f: f.stat().st_size)
        tracemalloc.start()
        read_trace(big)
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        size = big.stat().st_size
        rows.append((f"tracemalloc peak, biggest walk {big.name} ({size / 1e6:.2f} MB)", f"{peak / 1e6:.2f} MB",
                     f"{peak / size:.2f}x file size", "target < 10x"))
    else:
        print(f"{WALKS} absent: Microsoft part skipped")
    with tempfile.TemporaryDirectory() as d:
        tr = hour_trace()
        t0 = time.perf_counter()
        p = write_trace(tr, Path(d) / "hour.pdr.zip")
        tw = time.perf_counter() - t0
        read_trace(p)
        tn = timed(read_trace, [p], args.runs)
        t0 = time.perf_counter()
        out = subprocess.run([sys.executable, "-m", "pdr", "info", str(p)], capture_output=True, text=True)
        tproc = time.perf_counter() - t0
        ok = out.returncode == 0
        back = read_trace(p)
        exact = all(np.array_equal(back[k].values, tr[k].values) and np.array_equal(back[k].t_s, tr[k].t_s)
                    for k in tr.sensors)
        rows.append((f"own format: write 1 h, 100 Hz, 4 streams x 360k rows ({p.stat().st_size / 1e6:.1f} MB)",
                     f"{tw:.2f} s", "", ""))
        rows.append(("own format: read_trace (binary cache)", f"{statistics.median(tn):.3f} s",
                     f"{360_000 * 4 / statistics.median(tn) / 1e6:.2f} M rows/s", f"bit-exact: {exact}"))
        rows.append(("own format: whole process `python -m pdr info`", f"{tproc:.2f} s", f"exit {out.returncode}",
                     "" if ok else out.stderr.strip()[:60]))
        # the CSV-only path (cache=False), once
        p2 = write_trace(tr.slice(tr.t_start_s, tr.t_start_s + 600.0), Path(d) / "ten.pdr.zip", cache=False)
        t0 = time.perf_counter()
        read_trace(p2)
        rows.append(("own format, CSV only (no cache): read 10 min (4 x 60k rows)", f"{time.perf_counter() - t0:.3f} s",
                     "", ""))
    w = [max(len(r[i]) for r in rows) for i in range(4)]
    print(f"runs per figure: {args.runs} (median)")
    for r in rows:
        print("  ".join(c.ljust(w[i]) for i, c in enumerate(r)).rstrip())
    return 0


if __name__ == "__main__":
    sys.exit(main())
