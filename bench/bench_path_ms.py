"""Path error on the Microsoft Indoor Location walks (ms-site1-f1, 30 walks), DESIGN evaluation protocol.

No map matching; each walk starts at its first waypoint; the stride profile of each walk is fitted
leave-one-out on the other 29 (``pdr.pipeline.fit_profile_traces``). Prints a per-walk table and the
pooled statistics; ``--json`` writes them as JSON. For scale, the heading sources ``compass`` and
``gyro`` and the stride models can be compared with ``--heading`` / ``--model``.

    python bench/bench_path_ms.py [--model weinberg] [--heading fusion] [--no-offset] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data" / "ms-site1-f1" / "site1" / "F1" / "path_data_files"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="weinberg", choices=["constant", "weinberg", "kim", "frequency"])
    ap.add_argument("--heading", default="fusion", choices=["auto", "fusion", "compass", "gyro"])
    ap.add_argument("--no-offset", action="store_true", help="do not fit the holding (heading) offset")
    ap.add_argument("--calibration-method", help="fit this calibration to each walk itself (online)")
    ap.add_argument("--data", type=Path, default=DATA)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    from pdr.evaluate import evaluate
    from pdr.floorplan import find_microsoft_map, load_floorplan
    from pdr.io import read_trace
    from pdr.pipeline import PipelineConfig, fit_profile_traces, run_pipeline

    files = sorted(a.data.glob("*.txt"))
    if not files:
        print(f"no traces in {a.data}", file=sys.stderr)
        return 2
    t_start = time.perf_counter()
    traces = [read_trace(f) for f in files]
    fp = load_floorplan(find_microsoft_map(files[0]))
    cfg = PipelineConfig(heading_source=a.heading, calibration_method=a.calibration_method)
    if a.heading == "gyro":
        print("gyro-only needs an initial heading: not scored here", file=sys.stderr)
        return 2
    results, profiles = [], []
    for i in range(len(traces)):
        others = traces[:i] + traces[i + 1 :]
        prof = fit_profile_traces(
            others, cfg, a.model, [fp] * len(others), fit_heading_offset=not a.no_offset
        )
        profiles.append(prof)
        results.append(run_pipeline(traces[i], cfg, fp, None, prof))
    ev = evaluate(traces, results, floorplans=[fp] * len(traces))
    elapsed = time.perf_counter() - t_start
    print(ev.table())
    print(
        f"\nms-site1-f1: {len(traces)} walks, model {a.model}, heading {a.heading}, "
        f"calibration {a.calibration_method or 'OS'}, "
        f"holding offset {'off' if a.no_offset else 'fitted LOO'} "
        f"(mean {np.mean([p.heading_offset_deg for p in profiles]):+.1f} deg); {elapsed:.1f} s"
    )
    if a.json:
        out = ev.to_dict()
        out["bench"] = {
            "model": a.model,
            "heading": a.heading,
            "offset": not a.no_offset,
            "elapsed_s": elapsed,
        }
        a.json.write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
