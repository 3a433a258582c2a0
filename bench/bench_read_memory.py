"""Peak memory of ``pdr.io.read_trace`` on a one-hour 100 Hz Sensor Logger export (issue 9's target: < 3x).

Target (issue 9): the whole export's peak < 3x its uncompressed CSV size.

1. A simulated one-hour walk on ``maps/hall.geojson`` (``simulate_walk``, seed 1, 100 Hz; topped
   up to a full hour and cut at 3600 s) written as an Android Sensor Logger export, in the
   app's layout and number format: ``TotalAcceleration.csv``, ``Accelerometer.csv`` (without
   gravity), ``Gravity.csv``, ``Gyroscope.csv``, ``Magnetometer.csv``,
   ``MagnetometerUncalibrated.csv`` (``time,seconds_elapsed,z,y,x``; ``time`` ns since the
   epoch, values ``%.7g``, elapsed ``%.9f``), ``Orientation.csv``
   (``time,seconds_elapsed,qz,qy,qx,qw,roll,pitch,yaw``), ``Location.csv`` (1 Hz) and
   ``Metadata.csv``; once as a folder, once as a ``.zip`` (deflated, one folder inside, like
   the app's).
2. For each input, in a fresh subprocess per measurement (peaks do not mix): the peak resident
   memory while reading (``VmHWM`` of /proc/self/status after the read minus the same after
   ``import pdr`` and a warm-up read of a small fixture) and, in another fresh process, the tracemalloc peak
   (numpy's buffers included) and what the Trace keeps (tracemalloc after the read). Each is
   given as a multiple of the uncompressed CSV size (all members the reader reads).
   For scale, the same hour's ``TotalAcceleration.csv`` alone (an export of one sensor: the
   parser's temporary copies of one file are not spread over several files there).
3. The same for the biggest Microsoft walk of ../shared/data/ms-site1-f1, for scale.

Usage: ``python bench/bench_read_memory.py [--keep DIR]`` (``--keep``: write the export there
and keep it; reused when present).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("PDR_SHARED_DATA", ROOT.parent / "shared" / "data"))
WALKS = SHARED / "ms-site1-f1" / "site1" / "F1" / "path_data_files"
FIXTURE = ROOT / "tests" / "fixtures" / "io" / "sl_android"
T0_NS = 1714557600_000_000_000  # 2024-05-01T10:00:00Z
HOUR_S = 3600.0
TARGET = 3.0


def _fmt(a: np.ndarray, spec: str) -> list[str]:
    return [format(v, spec) for v in a.tolist()]


def sl_csv(path: Path, t_s: np.ndarray, cols: dict[str, np.ndarray]) -> None:
    """One Sensor Logger table: ``time`` (ns since the epoch), ``seconds_elapsed``, then ``cols`` (%.7g)."""
    t_ns = T0_NS + np.round(t_s * 1e9).astype(np.int64)
    el = (t_ns - t_ns[0]) / 1e9
    fields = [[str(v) for v in t_ns.tolist()], _fmt(el, ".9f")] + [_fmt(c, ".7g") for c in cols.values()]
    with open(path, "w", newline="\n") as f:
        f.write(",".join(["time", "seconds_elapsed", *cols]) + "\n")
        f.write("\n".join(map(",".join, zip(*fields, strict=True))))
        f.write("\n")


def _zyx(v: np.ndarray) -> dict[str, np.ndarray]:
    return {"z": v[:, 2], "y": v[:, 1], "x": v[:, 0]}


def hour_walk():
    """The simulated walk, one hour of it (``SimConfig(seed=1)``, 100 Hz)."""
    from pdr.floorplan import load_floorplan
    from pdr.simulate import SimConfig, simulate_walk

    plan = load_floorplan(ROOT / "maps" / "hall.geojson")
    dur = HOUR_S
    while True:
        tr = simulate_walk(plan, SimConfig(seed=1, duration_s=dur))
        if tr.t_end_s - tr.t_start_s >= HOUR_S:
            return tr.slice(tr.t_start_s, tr.t_start_s + HOUR_S)
        dur *= 1.05 * HOUR_S / (tr.t_end_s - tr.t_start_s)


def write_export(d: Path, tr) -> None:
    """``tr`` as an Android Sensor Logger export in folder ``d``."""
    from pdr.trace import ACC, GYRO, MAG, MAG_UNCAL

    d.mkdir(parents=True, exist_ok=True)
    acc = tr[ACC]
    q = {k: np.asarray(tr.truth.series[k]) for k in ("qw", "qx", "qy", "qz")}
    w, x, y, z = q["qw"], q["qx"], q["qy"], q["qz"]
    # gravity in the device frame: 9.81 x the third row of R (device -> ENU)
    g_dev = 9.81 * np.column_stack((2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)))
    g = np.column_stack([np.interp(acc.t_s, tr.truth.t_s, g_dev[:, j]) for j in range(3)])
    sl_csv(d / "TotalAcceleration.csv", acc.t_s, _zyx(acc.values))
    sl_csv(d / "Accelerometer.csv", acc.t_s, _zyx(acc.values - g))
    sl_csv(d / "Gravity.csv", acc.t_s, _zyx(g))
    sl_csv(d / "Gyroscope.csv", tr[GYRO].t_s, _zyx(tr[GYRO].values))
    sl_csv(d / "Magnetometer.csv", tr[MAG].t_s, _zyx(tr[MAG].values))
    sl_csv(d / "MagnetometerUncalibrated.csv", tr[MAG_UNCAL].t_s, _zyx(tr[MAG_UNCAL].values))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    pitch = np.arcsin(np.clip(2 * (w * x - y * z), -1, 1))
    roll = np.arctan2(2 * (w * y + x * z), 1 - 2 * (x * x + y * y))
    sl_csv(d / "Orientation.csv", tr.truth.t_s,
           {"qz": z, "qy": y, "qx": x, "qw": w, "roll": roll, "pitch": pitch, "yaw": yaw})
    lt = acc.t_s[::100]
    one = np.ones(lt.size)
    sl_csv(d / "Location.csv", lt,
           {"bearingAccuracy": 10 * one, "speedAccuracy": 0.5 * one, "verticalAccuracy": 3 * one,
            "horizontalAccuracy": 5 * one, "speed": 1.3 * one, "bearing": 30 * one, "altitude": 71.5 * one,
            "longitude": -1.2544 * one, "latitude": 51.7548 * one})
    (d / "Metadata.csv").write_text(
        "version,device name,recording epoch time,recording time,recording timezone,platform,appVersion,"
        "device id,sensors,sampleRateMs,standardisation\n"
        '3,Pixel 7,1714557600000,2024-05-01_10-00-00,Europe/London,android,1.36.0,abc123,'
        '"Accelerometer|Gyroscope|Magnetometer|Orientation",10,false\n')


def write_zip(d: Path, out: Path) -> None:
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED, compresslevel=6) as z:
        for f in sorted(d.glob("*.csv")):
            z.write(f, f"2024-05-01_10-00-00/{f.name}")


def csv_bytes(path: Path) -> int:
    """Uncompressed size of the CSVs the reader reads (folder, zip) or of the file."""
    from pdr.io.sensorlogger import _FILES

    if path.is_dir():
        return sum(f.stat().st_size for f in path.iterdir() if f.name in _FILES)
    if path.suffix == ".zip":
        with zipfile.ZipFile(path) as z:
            return sum(i.file_size for i in z.infolist() if Path(i.filename).name in _FILES)
    return path.stat().st_size


def hwm_bytes() -> int:
    """This process's peak resident memory so far (``VmHWM``; ``ru_maxrss`` where /proc is absent).

    ``ru_maxrss`` alone would not do: Linux carries it over ``fork`` + ``exec``, so a child would
    start with the peak of the process that wrote the export.
    """
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def child(mode: str, path: str) -> None:
    """One measurement, in this (fresh) process; prints JSON."""
    import tracemalloc

    import pdr.io

    pdr.io.read_trace(FIXTURE)  # imports and numpy's first allocations out of the way
    if mode == "rss":
        base = hwm_bytes()
        t0 = time.perf_counter()
        tr = pdr.io.read_trace(path)
        dt = time.perf_counter() - t0
        out = {"peak": hwm_bytes() - base, "seconds": dt}
    else:
        tracemalloc.start()
        tr = pdr.io.read_trace(path)
        kept, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        out = {"peak": peak, "kept": kept}
    out["samples"] = sum(len(s) for s in tr.sensors.values())
    print(json.dumps(out))


def measure(mode: str, path: Path) -> dict:
    r = subprocess.run([sys.executable, __file__, "--child", mode, str(path)], capture_output=True, text=True,
                       check=False)
    if r.returncode != 0:
        raise RuntimeError(r.stderr.strip()[-400:])
    return json.loads(r.stdout.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--keep", type=Path, help="write the export in this folder and keep it (reused if present)")
    ap.add_argument("--child", nargs=2, metavar=("MODE", "PATH"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        child(*args.child)
        return 0
    tmp = None
    if args.keep:
        base = args.keep
    else:
        tmp = tempfile.TemporaryDirectory()
        base = Path(tmp.name)
    folder, zpath = base / "sl_hour", base / "sl_hour.zip"
    t0 = time.perf_counter()
    if not (folder / "Metadata.csv").is_file():
        write_export(folder, hour_walk())
    if not zpath.is_file():
        write_zip(folder, zpath)
    print(f"export written in {time.perf_counter() - t0:.1f} s: {folder} and {zpath.name} "
          f"({zpath.stat().st_size / 1e6:.1f} MB deflated)")
    one = base / "sl_hour_total_only"
    if not (one / "TotalAcceleration.csv").is_file():
        one.mkdir(exist_ok=True)
        for n in ("TotalAcceleration.csv", "Metadata.csv"):
            (one / n).write_bytes((folder / n).read_bytes())
    inputs = [("Sensor Logger 1 h 100 Hz, folder", folder), ("Sensor Logger 1 h 100 Hz, .zip", zpath),
              ("  the same, TotalAcceleration.csv alone", one)]
    big = max(WALKS.glob("*.txt"), key=lambda f: f.stat().st_size) if WALKS.is_dir() else None
    if big is not None:
        inputs.append((f"Microsoft walk {big.name}", big))
    else:
        print(f"{WALKS} absent: Microsoft walk skipped")
    rows = [("input", "CSV MB", "samples", "read s", "RSS peak MB", "RSS x", "tracemalloc MB", "tm x", "kept MB")]
    worst = 0.0
    for label, p in inputs:
        size = csv_bytes(p)
        r, t = measure("rss", p), measure("trace", p)
        if "Sensor Logger" in label:  # the target: the whole export
            worst = max(worst, r["peak"] / size, t["peak"] / size)
        rows.append((label, f"{size / 1e6:.1f}", f"{r['samples']:,}", f"{r['seconds']:.2f}", f"{r['peak'] / 1e6:.1f}",
                     f"{r['peak'] / size:.2f}", f"{t['peak'] / 1e6:.1f}", f"{t['peak'] / size:.2f}",
                     f"{t['kept'] / 1e6:.1f}"))
    w = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    for row in rows:
        print("  ".join(c.rjust(w[i]) if i else c.ljust(w[i]) for i, c in enumerate(row)))
    print(f"Sensor Logger worst peak: {worst:.2f}x the CSV size (target < {TARGET:g}x): "
          + ("met" if worst < TARGET else "NOT met"))
    if tmp is not None:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
