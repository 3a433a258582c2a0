"""Path error on the Microsoft Indoor Location walks (ms-site1-f1, 30 walks), DESIGN evaluation protocol.

No map matching; each walk starts at its first waypoint; the stride profile of each walk is fitted
leave-one-out on the other 29 (``pdr.pipeline.profile.fit_profile_traces``), with the same heading as the
track (so the holding offset is fitted per heading). Prints a per-walk table and the pooled
statistics; ``--json`` writes them as JSON. For scale, the heading sources ``compass`` and
``gyro`` and the stride models can be compared with ``--heading`` / ``--model``.

``--causal``: the fused heading without the RTS smoothing pass (``FusionConfig(smooth=False)``),
i.e. exactly what the streaming heading provider gives. ``--compare``: smoothed fusion, causal
fusion and the compass alone in the same run, a per-walk mean error table side by side, one
pooled line each (mean / median / P75 m) and the ratios causal/smoothed and causal/compass
(issue 8 targets: causal within 10 % of smoothed and below the compass).

    python bench/bench_path_ms.py [--model weinberg] [--heading fusion] [--causal] [--compare]
                                  [--no-offset] [--json OUT]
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


def _score(traces, fp, cfg, model: str, fit_offset: bool):  # noqa: ANN001, ANN202
    """(Evaluation, profiles): every walk tracked with a stride profile fitted on the other walks."""
    from pdr.pipeline.evaluate import evaluate
    from pdr.pipeline.profile import fit_profile_traces
    from pdr.pipeline.run import run_pipeline

    results, profiles = [], []
    for i in range(len(traces)):
        others = traces[:i] + traces[i + 1 :]
        prof = fit_profile_traces(others, cfg, model, [fp] * len(others), fit_heading_offset=fit_offset)
        profiles.append(prof)
        results.append(run_pipeline(traces[i], cfg, fp, None, prof))
    return evaluate(traces, results, floorplans=[fp] * len(traces)), profiles


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="weinberg", choices=["constant", "weinberg", "kim", "frequency"])
    ap.add_argument("--heading", default="fusion", choices=["auto", "fusion", "compass", "gyro"])
    ap.add_argument("--causal", action="store_true", help="fusion without smoothing (the streaming provider's heading)")
    ap.add_argument("--compare", action="store_true", help="smoothed fusion, causal fusion and compass in one run")
    ap.add_argument("--no-offset", action="store_true", help="do not fit the holding (heading) offset")
    ap.add_argument("--calibration-method", help="fit this calibration to each walk itself (online)")
    ap.add_argument("--data", type=Path, default=DATA)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    from pdr.floorplan import find_microsoft_map, load_floorplan
    from pdr.heading.fusion import FusionConfig
    from pdr.io import read_trace
    from pdr.pipeline.run import PipelineConfig

    if a.heading == "gyro":
        print("gyro-only needs an initial heading: not scored here", file=sys.stderr)
        return 2
    if a.causal and (a.compare or a.heading not in ("fusion", "auto")):
        print("--causal: expected the fused heading alone (--heading fusion, no --compare)", file=sys.stderr)
        return 2
    files = sorted(a.data.glob("*.txt"))
    if not files:
        print(f"no traces in {a.data}", file=sys.stderr)
        return 2
    t_start = time.perf_counter()
    traces = [read_trace(f) for f in files]
    fp = load_floorplan(find_microsoft_map(files[0]))
    base = PipelineConfig(calibration_method=a.calibration_method)
    if a.compare:
        configs = {
            "fusion smoothed": base.replace(heading_source="fusion").with_heading(fusion=FusionConfig(smooth=True)),
            "fusion causal": base.replace(heading_source="fusion").with_heading(fusion=FusionConfig(smooth=False)),
            "compass": base.replace(heading_source="compass"),
        }
    else:
        fusion = FusionConfig(smooth=not a.causal)
        label = f"{a.heading}{' causal' if a.causal else ''}"
        configs = {label: base.replace(heading_source=a.heading).with_heading(fusion=fusion)}
    evs, offs, times = {}, {}, {}
    for name, cfg in configs.items():
        t0 = time.perf_counter()
        evs[name], profiles = _score(traces, fp, cfg, a.model, not a.no_offset)
        offs[name] = float(np.mean([p.heading_offset_deg for p in profiles]))
        times[name] = time.perf_counter() - t0
    elapsed = time.perf_counter() - t_start
    setup = (
        f"model {a.model}, calibration {a.calibration_method or 'OS'}, "
        f"holding offset {'off' if a.no_offset else 'fitted LOO'}"
    )
    if not a.compare:
        (name, ev), = evs.items()
        print(ev.table())
        print(
            f"\nms-site1-f1: {len(traces)} walks, {setup}, heading {name} "
            f"(mean offset {offs[name]:+.1f} deg); {elapsed:.1f} s"
        )
    else:
        names = list(evs)
        width = max(len(Path(r.name).name) for r in evs[names[0]].rows)
        print(f"mean error per walk, m\n{'walk':<{width}}" + "".join(f"{n:>17}" for n in names) + f"{'causal/smoothed':>17}")
        for i, r in enumerate(evs[names[0]].rows):
            m = [evs[n].rows[i].stats["mean_m"] for n in names]
            print(f"{Path(r.name).name:<{width}}" + "".join(f"{v:>17.2f}" for v in m) + f"{m[1] / m[0]:>17.2f}")
        print(f"\n{'heading':<17}{'mean m':>8}{'median m':>10}{'P75 m':>8}{'P95 m':>8}{'offset deg':>12}{'time s':>8}")
        for n in names:
            p = evs[n].pooled
            print(f"{n:<17}{p['mean_m']:>8.2f}{p['median_m']:>10.2f}{p['p75_m']:>8.2f}{p['p95_m']:>8.2f}"
                  f"{offs[n]:>+12.1f}{times[n]:>8.1f}")
        sm, ca, co = (evs[n].pooled for n in names)
        for what, other in (("causal/smoothed", sm), ("causal/compass", co)):
            print(f"{what:<17}" + "".join(
                f"{ca[k] / other[k]:>{w}.2f}" for k, w in (("mean_m", 8), ("median_m", 10), ("p75_m", 8), ("p95_m", 8))
            ))
        ok1 = all(ca[k] <= 1.10 * sm[k] for k in ("mean_m", "median_m", "p75_m"))
        ok2 = all(ca[k] < co[k] for k in ("mean_m", "median_m", "p75_m"))
        print(f"\ncausal within 10 % of smoothed (mean, median, P75): {'yes' if ok1 else 'no'}; "
              f"causal below compass: {'yes' if ok2 else 'no'}")
        print(f"ms-site1-f1: {len(traces)} walks, {setup}; {elapsed:.1f} s")
    if a.json:
        out = {n: ev.to_dict() for n, ev in evs.items()} if a.compare else next(iter(evs.values())).to_dict()
        bench = {"model": a.model, "headings": list(evs), "offset": not a.no_offset, "elapsed_s": elapsed,
                 "heading_offset_mean_deg": offs}
        if a.compare:
            out = {"headings": out, "bench": bench}
        else:
            out["bench"] = {**bench, "heading": a.heading, "causal": a.causal}
        a.json.write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
