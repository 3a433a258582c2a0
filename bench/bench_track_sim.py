"""Heading and path error on simulated walks (pdr.simulate), where the heading truth is known.

For each carry (hand, pocket, swinging hand) and seed, a two-minute walk on a shipped floor plan,
dead-reckoned with a constant 0.7 m stride (the simulator's mean) so that the heading is what is
compared. Pipelines in the same run: the compass alone (OS-calibrated field, no fusion), the
default fusion on the OS-calibrated field, and the fusion on a calibration fitted to the walk itself
(``calibration_method="auto"``). Heading error = track heading − truth walking direction, on the
map's grid, at every step.

    python bench/bench_track_sim.py [--seeds 5] [--map office.geojson]
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--map", default="office.geojson")
    ap.add_argument("--duration", type=float, default=120.0)
    a = ap.parse_args(argv)
    from pdr.errors import ConfigError
    from pdr.floorplan import load_floorplan
    from pdr.motion.stride import StrideProfile
    from pdr.pipeline.evaluate import evaluate
    from pdr.pipeline.run import PipelineConfig
    from pdr.pipeline.run import run_pipeline as run
    from pdr.resources import maps_dir
    from pdr.simulate import SimConfig, simulate_walk

    fp = load_floorplan(maps_dir() / a.map)
    prof = StrideProfile(model="constant", params={"c_m": 0.7})
    pipes = {
        "compass (OS)": PipelineConfig(heading_source="compass"),
        "fusion (OS)": PipelineConfig(),
        "fusion + online cal": PipelineConfig(calibration_method="auto"),
    }
    print(
        f"{'carry':<7}{'pipeline':<22}{'mean m':>8}{'P75 m':>8}{'hdg bias':>9}{'hdg RMS':>9}{'hdg P95':>9}"
        f"{'stepErr%':>9}{'detected':>10}"
    )
    t0 = time.perf_counter()
    for carry in ("hand", "pocket", "swing"):
        traces, seed, skipped = [], 0, []
        while len(traces) < a.seeds and seed < 10 * a.seeds:
            try:
                traces.append(
                    simulate_walk(
                        fp, SimConfig(seed=seed, carry=carry, duration_s=a.duration), map_file=a.map
                    )
                )
            except ConfigError:  # the simulator refused that random route
                skipped.append(seed)
            seed += 1
        if skipped:
            print(f"({carry}: simulator refused seeds {skipped}; used the next ones)")
        for name, cfg in pipes.items():
            res = [run(tr, cfg, fp, profile=prof) for tr in traces]
            ev = evaluate(traces, res, [fp] * len(traces))
            p = ev.pooled
            p95 = np.mean([r.extra.get("heading_p95_deg", np.nan) for r in ev.rows])
            se = np.mean([abs(r.extra.get("step_count_error_pct", np.nan)) for r in ev.rows])
            det = ",".join(sorted({r.carry for r in res}))
            print(
                f"{carry:<7}{name:<22}{p['mean_m']:>8.2f}{p['p75_m']:>8.2f}{p['heading_mean_deg']:>+9.1f}"
                f"{p['heading_rms_deg']:>9.1f}{p95:>9.1f}{se:>9.1f}{det:>10}"
            )
    print(f"\n{a.seeds} seeds x {a.duration:g} s per carry on {a.map}; {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
