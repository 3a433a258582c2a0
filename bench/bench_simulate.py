"""Speed of the simulator: one hour of walking at 100 Hz (target: under 5 s).

Run: ``python bench/bench_simulate.py [--minutes 60] [--rate-hz 100] [--map maps/X]``

Without ``--map`` the walk is a rectangular loop route in open space (no plan,
4 steel-column dipoles beside it); with ``--map`` it is a random route on that
plan (route planning included in the time). Prints samples simulated and
the wall-clock time of :func:`pdr.simulate.simulate_walk` (best of 3 runs).
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--rate-hz", type=float, default=100.0)
    ap.add_argument("--map", default=None)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    from pdr.simulate import SimConfig, simulate_walk

    fp = None
    if a.map:
        from pdr.floorplan import load_floorplan

        fp = load_floorplan(a.map)
        cfg = SimConfig(duration_s=a.minutes * 60.0, rate_hz=a.rate_hz, seed=1, stops=10, anomalies=20)
    else:
        speed = 1.85 * 0.70
        laps = int(np.ceil(a.minutes * 60.0 * speed / 140.0))
        lap = [(0.0, 0.0), (40.0, 0.0), (40.0, 30.0), (0.0, 30.0)]
        route = tuple(lap * laps + [lap[0]])
        cfg = SimConfig(route=route, rate_hz=a.rate_hz, seed=1, stops=10, anomalies=4)
    best = np.inf
    for _ in range(a.repeat):
        t0 = time.perf_counter()
        tr = simulate_walk(fp, cfg)
        best = min(best, time.perf_counter() - t0)
    n = sum(len(s) for s in tr.sensors.values())
    print(
        f"simulated {tr.duration_s / 60:.1f} min at {a.rate_hz:g} Hz: {n} sensor samples, "
        f"{len(tr.truth)} truth rows, {tr.truth.events['step_t_s'].size} steps, "
        f"{tr.metadata.extra['distance_m']:.0f} m in {best:.2f} s (best of {a.repeat}; target < 5 s)"
    )


if __name__ == "__main__":
    main()
