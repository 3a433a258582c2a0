"""Gait initiation: how many first steps of a walking bout, at what share of their length (issue 22, item 1).

On the 110 MS site1 walks the steps up to the first waypoint add up to more than the distance
walked (``--segments``: the median ratio over the walks' first waypoint segments, against the
later ones). :func:`pdr.motion.stride.gait_start_factor` scales the first ``GAIT_START_STEPS``
steps of every bout by ``GAIT_START_SCALE``. This probe chooses the pair leave-one-floor-out: for
every candidate and every floor, the stride profile and holding offset are fitted on the other
four floors with that candidate (as ``bench_heading_peers.py`` fits them) and the floor is scored;
each floor's pair is the one with the lowest mean P75 over the other four floors' scores (which
never look at the held-out floor's errors), and its held-out P75 is reported.

    PYTHONPATH=$PWD python bench/probe_gait_start.py --jobs 2      (~2 min)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_heading_peers as bhp  # noqa: E402

#: (steps, scale): (0, 1) is no gait-initiation scaling
CANDIDATES = [(0, 1.0)] + [(k, f) for k in (1, 2, 3, 4) for f in (0.0, 0.25, 0.5, 0.7)]


def floor_task(args: tuple) -> tuple:
    """One candidate on one held-out floor: its walks' waypoint errors (profile fitted on the other four)."""
    import pdr.motion.stride as stride

    (k, f), held = args
    before = stride.GAIT_START_STEPS, stride.GAIT_START_SCALE
    stride.GAIT_START_STEPS, stride.GAIT_START_SCALE = k, f  # read at each call
    try:
        return (k, f), held, np.concatenate(bhp.held_out_floor_errors(bhp.pipeline_config("pdr", None), held))
    finally:
        stride.GAIT_START_STEPS, stride.GAIT_START_SCALE = before


def first_segment_ratio() -> tuple[np.ndarray, np.ndarray]:
    """Steps' length / truth distance per waypoint segment (≥ 2 m): the walks' first segments, the later ones."""
    from pdr.pipeline.run import run_pipeline
    from pdr.position.track import truth_xy

    first, later = [], []
    cfg = bhp.pipeline_config("pdr", None)
    for trs, fps, _ in bhp.MS.values():
        for tr, fp in zip(trs, fps, strict=True):
            r = run_pipeline(tr, cfg, fp, None, None)
            tt, txy, _, _ = truth_xy(tr, fp)
            st, L = np.asarray(r.t_s), np.asarray(r.stride_m)
            seg = np.hypot(*np.diff(txy, axis=0).T)
            for i in np.flatnonzero(seg >= 2.0):
                d = L[(st > tt[i]) & (st <= tt[i + 1])].sum() / seg[i]
                (first if i == 0 else later).append(d)
    return np.array(first), np.array(later)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--segments", action="store_true", help="also the first-segment distance ratio (current constants)")
    a = ap.parse_args()
    floors = list(bhp.FLOOR_DIRS)
    errs = bhp.floors_by_candidate(floor_task, CANDIDATES, a.jobs)
    p75 = {key: float(np.percentile(e, 75)) for key, e in errs.items()}
    print("steps  scale  " + " ".join(f"{f:>6}" for f in floors) + "  mean P75  pooled mean m")
    for c in CANDIDATES:
        allc = np.concatenate([errs[(c, f)] for f in floors])
        print(f"{c[0]:5}  {c[1]:5.2f}  " + " ".join(f"{p75[(c, f)]:6.2f}" for f in floors)
              + f"  {np.mean([p75[(c, f)] for f in floors]):8.3f}  {allc.mean():.3f}")
    held = []
    print("\nleave-one-floor-out:")
    for fl in floors:
        best = min(CANDIDATES, key=lambda c, fl=fl: np.mean([p75[(c, g)] for g in floors if g != fl]))
        held.append(errs[(best, fl)])
        print(f"  {fl}: chosen {best[0]} steps × {best[1]:.2f} -> P75 {p75[(best, fl)]:.2f} m "
              f"(without: {p75[((0, 1.0), fl)]:.2f})")
    print(f"  held-out mean of the floors' P75 {np.mean([np.percentile(e, 75) for e in held]):.3f} m, "
          f"pooled mean {np.concatenate(held).mean():.3f} m (without: "
          f"{np.mean([p75[((0, 1.0), f)] for f in floors]):.3f}, "
          f"{np.concatenate([errs[((0, 1.0), f)] for f in floors]).mean():.3f})")
    if a.segments:
        first, later = first_segment_ratio()
        print(f"\nsteps' length / distance walked per waypoint segment: first {np.median(first):.2f} "
              f"(IQR {np.percentile(first, 25):.2f}–{np.percentile(first, 75):.2f}, {first.size}), "
              f"later {np.median(later):.2f} ({np.percentile(later, 25):.2f}–{np.percentile(later, 75):.2f}, {later.size})")


if __name__ == "__main__":
    main()
