"""Speed of pdr.motion.floors.detect_floor_changes on one hour of a 25 Hz barometer, against plain filters.

Run: ``python bench/bench_floors.py`` (no data needed). The record: 90,000 samples over 1 h,
jittered clock, 1 hPa/h drift, 0.05 hPa rms noise, 0.01 hPa steps, 60 door spikes and six floor
changes (stairs and elevators). Peers, in the same run, on the same samples:
- ``medfilt``: ``scipy.signal.medfilt`` over 1 s (25 samples) alone, the despiking step written
  the textbook way;
- ``rolling-python``: a Python loop of the 4 s box average (timed on 1/10 of it, scaled).
The detector must find the six changes.
"""

from __future__ import annotations

import statistics
import time

import numpy as np
from scipy.signal import medfilt

from pdr.motion.floors import detect_floor_changes, pressure_hpa_at

HZ, DURATION_S = 25.0, 3600.0


def record(seed: int = 0) -> tuple[np.ndarray, np.ndarray, list[int]]:
    rng = np.random.default_rng(seed)
    n = int(HZ * DURATION_S)
    t = np.arange(n) / HZ + rng.uniform(-0.004, 0.004, n)
    h = np.zeros(n)
    truth = []
    for t0, dur, dh in [(300, 20, 4), (900, 5, 8), (1500, 40, -8), (2100, 18, 4), (2700, 3, -4), (3300, 20, -4)]:
        h += dh * np.clip((t - t0) / dur, 0, 1)
        truth.append(dh // 4)
    p = pressure_hpa_at(h, 1005.0) + t / 3600.0 + rng.normal(0, 0.05, n)
    for i in rng.integers(0, n - 20, 60):
        p[i:i + 10] += rng.choice([-1.0, 1.0]) * 0.4
    return t, np.round(p, 2), truth


def main() -> None:
    t, p, truth = record()
    times = []
    for _ in range(9):
        t0 = time.perf_counter()
        fc = detect_floor_changes(t, p)
        times.append(time.perf_counter() - t0)
    assert fc.delta_floors.tolist() == truth, (fc.delta_floors, truth)
    med = statistics.median(times)
    mf = []
    for _ in range(5):
        t0 = time.perf_counter()
        medfilt(p, 25)
        mf.append(time.perf_counter() - t0)
    tenth = slice(0, len(t) // 10)
    t0 = time.perf_counter()
    tt, pp = t[tenth], p[tenth]
    _ = [pp[(tt >= x - 2) & (tt <= x + 2)].mean() for x in tt[::6]]
    loop = (time.perf_counter() - t0) * 10
    print(f"{len(t):,} samples ({DURATION_S / 3600:g} h at {HZ:g} Hz), {len(fc)} changes {fc.delta_floors.tolist()}")
    print(f"detect_floor_changes: median {med * 1000:.1f} ms of 9 runs (min {min(times) * 1000:.1f}, "
          f"max {max(times) * 1000:.1f}); {len(t) / med / 1e6:.1f} M samples/s")
    print(f"peer medfilt (1 s window) alone: median {statistics.median(mf) * 1000:.1f} ms")
    print(f"peer rolling-python (4 s box on a 4 Hz grid): {loop * 1000:.0f} ms (scaled from 1/10)")


if __name__ == "__main__":
    main()
