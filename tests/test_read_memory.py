"""Peak memory of the Sensor Logger reader (issue 9: under 3x the export's CSV size).

The full figure is bench/bench_read_memory.py (a one-hour 100 Hz export, 164 MB of CSV,
1.7-1.9x); here a small export of the same layout (about 5 MB) is read under tracemalloc so
that the target cannot regress silently. tracemalloc counts numpy's buffers and is exact, so
the figure does not depend on the machine; a small file carries relatively more fixed overhead
than an hour's, which the bench's 1.7x leaves room for under the 3x asserted here.
"""

from __future__ import annotations

import tracemalloc
import zipfile
from pathlib import Path

import numpy as np
import pytest

from pdr.io import read_trace

FIXTURE = Path(__file__).parent / "fixtures" / "io" / "sl_android"
TARGET = 3.0
N = 12_000  # rows per table, 2 minutes at 100 Hz


def _table(path: Path, t_ns: np.ndarray, cols: dict[str, np.ndarray]) -> None:
    el = (t_ns - t_ns[0]) / 1e9
    fields = [[str(v) for v in t_ns.tolist()], [f"{v:.9f}" for v in el.tolist()]]
    fields += [[f"{v:.7g}" for v in c.tolist()] for c in cols.values()]
    path.write_text(",".join(["time", "seconds_elapsed", *cols]) + "\n"
                    + "\n".join(map(",".join, zip(*fields, strict=True))) + "\n")


def _export(d: Path) -> int:
    """An Android export of N rows per sensor in ``d``; returns its CSV bytes."""
    rng = np.random.default_rng(9)
    d.mkdir()
    t_ns = 1714557600_000_000_000 + np.cumsum(rng.normal(10_000_000, 20_000, N)).astype(np.int64)
    g = np.column_stack((rng.normal(0, 0.3, N), rng.normal(0, 0.3, N), rng.normal(9.8, 0.02, N)))
    lin = rng.normal(0, 1.0, (N, 3))

    def zyx(v: np.ndarray) -> dict[str, np.ndarray]:
        return {"z": v[:, 2], "y": v[:, 1], "x": v[:, 0]}

    _table(d / "TotalAcceleration.csv", t_ns, zyx(g + lin))
    _table(d / "Accelerometer.csv", t_ns, zyx(lin))
    _table(d / "Gravity.csv", t_ns, zyx(g))
    _table(d / "Gyroscope.csv", t_ns, zyx(rng.normal(0, 0.5, (N, 3))))
    _table(d / "Magnetometer.csv", t_ns, zyx(rng.normal([20, 0, -40], 1.0, (N, 3))))
    _table(d / "MagnetometerUncalibrated.csv", t_ns, zyx(rng.normal([45, -12, 0], 1.0, (N, 3))))
    q = rng.normal(0, 1, (N, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    _table(d / "Orientation.csv", t_ns, {"qz": q[:, 3], "qy": q[:, 2], "qx": q[:, 1], "qw": q[:, 0],
                                         "roll": rng.normal(0, 0.1, N), "pitch": rng.normal(0, 0.1, N),
                                         "yaw": rng.uniform(-3, 3, N)})
    (d / "Metadata.csv").write_text("version,device name,platform,standardisation\n3,Pixel 7,android,false\n")
    return sum(f.stat().st_size for f in d.iterdir())


def _peak(path: Path) -> tuple[int, int]:
    """(tracemalloc peak while reading, number of samples read)."""
    read_trace(FIXTURE)  # imports and first allocations out of the measurement
    was = tracemalloc.is_tracing()
    if not was:
        tracemalloc.start()
    try:
        tracemalloc.reset_peak()
        base = tracemalloc.get_traced_memory()[0]
        tr = read_trace(path)
        peak = tracemalloc.get_traced_memory()[1] - base
    finally:
        if not was:
            tracemalloc.stop()
    return peak, sum(len(s) for s in tr.sensors.values())


@pytest.mark.parametrize("as_zip", [False, True], ids=["folder", "zip"])
def test_sensorlogger_peak_memory_under_3x_csv_size(tmp_path, as_zip):
    d = tmp_path / "export"
    size = _export(d)
    assert size > 4e6
    path = d
    if as_zip:
        path = tmp_path / "export.zip"
        with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
            for f in sorted(d.iterdir()):
                z.write(f, f"2024-05-01_10-00-00/{f.name}")
    peak, samples = _peak(path)
    assert samples == 8 * N  # the seven tables' streams and the accelerometer
    assert peak < TARGET * size, f"peak {peak / 1e6:.1f} MB = {peak / size:.2f}x the {size / 1e6:.1f} MB of CSV"
