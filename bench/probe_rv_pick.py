"""Can a recording say which walk the phone's rotation vector serves better? (issue 22, item 3: a per-walk pick)

On the five MS site1 floors, ``os-fused`` (the rotation vector's turns, its north learned against
``fusion``) and the default ``fusion`` tie overall, but each wins walks the other loses. This probe
asks whether a statistic of the recording alone predicts which, and whether a pick by it helps
held out:

- **statistic**: how far the rotation vector's turns depart from the gyroscope's (pdr's ``gyro``
  source: the gyroscope about pdr's tilt, its bias learnt at rest): the median over every pair of
  1 Hz samples 5–30 s apart of | Δ(rotation vector) − Δ(gyro) |, degrees. A rotation vector that
  its own magnetometer pulls departs from the gyroscope; one that only integrates does not;
- **pick**: ``os-fused`` where the statistic is below a threshold, else ``fusion``; the threshold
  (quantiles 5–95 % of all walks', or never / always) chosen on the other four floors (their
  pooled P75 of the waypoint errors), scored on the held-out one.

Both columns are run as ``bench_heading_peers.py`` runs them: stride profile and holding offset
fitted on the other four floors. (The choice of threshold looks at the other floors' errors, each
with its own held-out profile, fitted on four floors that include the scored one: the threshold
itself never sees the scored floor.)

    PYTHONPATH=$PWD python bench/probe_rv_pick.py [--jobs 2]     (~2 min with --jobs 2)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_heading_peers as bhp  # noqa: E402

COLUMNS = ("pdr", "os-fused")


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def rv_gyro_departure_deg(trace) -> float:  # noqa: ANN001
    """Median | Δ(rotation vector heading) − Δ(gyro heading) | over 1 Hz sample pairs 5–30 s apart, deg."""
    from pdr.heading.estimate import estimate_heading
    from pdr.motion.prepare import prepare_motion
    from pdr.pipeline.config import PipelineConfig

    motion = prepare_motion(trace, PipelineConfig())
    h = {s: estimate_heading(trace, motion, PipelineConfig(heading_source=s)) for s in ("os", "gyro")}
    t = np.arange(h["gyro"].t_s[0], h["gyro"].t_s[-1], 1.0)
    d = np.interp(t, h["os"].t_s, np.unwrap(h["os"].heading_rad)) - np.interp(
        t, h["gyro"].t_s, np.unwrap(h["gyro"].heading_rad))
    pairs = [np.abs(_wrap(d[k:] - d[:-k])) for k in range(5, 31) if k < d.size]
    return float(np.degrees(np.median(np.concatenate(pairs)))) if pairs else float("nan")


def floor_task(args: tuple[str, str]) -> tuple[str, str, list[np.ndarray]]:
    """One column on one held-out floor: each walk's waypoint errors, m (profile fitted on the other four)."""
    column, held = args
    return column, held, bhp.held_out_floor_errors(bhp.pipeline_config(column, None), held)


def p75(errs: list[np.ndarray]) -> float:
    return float(np.percentile(np.concatenate(errs), 75))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--jobs", type=int, default=1)
    a = ap.parse_args()
    floors = list(bhp.FLOOR_DIRS)
    errs: dict = {}
    for (column, held), e in bhp.floors_by_candidate(floor_task, list(COLUMNS), a.jobs).items():
        errs.setdefault(column, {})[held] = e
    stat = dict(zip(floors, bhp.pool_map(_floor_stats, floors, a.jobs), strict=True))
    allv = np.concatenate([stat[f] for f in floors])
    cands = [-np.inf, *np.nanpercentile(allv, np.arange(5, 100, 5)), np.inf]

    def picked(fl: str, th: float) -> list[np.ndarray]:
        return [o if s < th else p for s, p, o in zip(stat[fl], errs["pdr"][fl], errs["os-fused"][fl], strict=True)]

    def inner(held: str, th: float) -> float:
        return float(np.mean([p75(picked(f, th)) for f in floors if f != held]))

    pdr_err = [e for k, v in errs["pdr"].items() for e in v]
    osf_err = [e for k, v in errs["os-fused"].items() for e in v]
    rv_gain = np.array([np.mean(o) - np.mean(p) for f in floors for p, o in
                        zip(errs["pdr"][f], errs["os-fused"][f], strict=True)])
    print(f"statistic: rotation vector's departure from the gyroscope, median {np.nanmedian(allv):.2f}° "
          f"(P10 {np.nanpercentile(allv, 10):.2f}, P90 {np.nanpercentile(allv, 90):.2f}); correlation with "
          f"(os-fused − fusion) mean error per walk: {np.corrcoef(allv, rv_gain)[0, 1]:+.2f} ({allv.size} walks)")
    print(f"\n{'floor':6} {'threshold °':>11} {'pick P75 m':>10} {'fusion':>7} {'os-fused':>8}  os-fused picked")
    held_pick = []
    for fl in floors:
        th = min(cands, key=lambda c, fl=fl: inner(fl, c))
        pk = picked(fl, th)
        held_pick += pk
        n = int(np.sum(stat[fl] < th))
        print(f"{fl:6} {th:11.2f} {p75(pk):10.2f} {p75(errs['pdr'][fl]):7.2f} {p75(errs['os-fused'][fl]):8.2f}"
              f"  {n}/{len(stat[fl])}")
    print(f"{'pooled':6} {'':11} {p75(held_pick):10.2f} {p75(pdr_err):7.2f} {p75(osf_err):8.2f}")


def _floor_stats(fl: str) -> np.ndarray:
    return np.array([rv_gyro_departure_deg(tr) for tr in bhp.MS[fl][0]])


if __name__ == "__main__":
    main()
