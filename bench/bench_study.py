"""The whole study (every choice) over the 30 ms-site1-f1 walks + 20 simulated two-minute walks.

The simulated walks begin with a 20 s figure-eight and two turns in place (the competitions' and the
paper's calibration motions), so every method has the data made for it; hard iron from the seed, soft
iron of a few per cent.

Each run is ``pdr study`` as a whole process, timed from the outside: ``--jobs 2`` (target < 3 min
on the 2-core machine), ``--jobs 1`` (the speed-up of 2 processes) and ``--scheduler`` on a Dask
``LocalCluster`` with 2 worker processes started here beforehand (its overhead against
``--jobs 2``; the cluster's own start-up is quoted apart). The three results.json must hold the same
numbers. Then the ranking of the calibrations per group, from the ``--jobs 2`` run.

    python bench/bench_study.py [--work /tmp/pdr-bench-study] [--repeat 1] [--skip-jobs1] [--skip-cluster]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MS = ROOT.parent / "shared" / "data" / "ms-site1-f1"
PDR = [sys.executable, "-m", "pdr"]


def simulated(work: Path, n: int = 20) -> Path:
    """``n`` two-minute walks on the office plan, each with its own hard iron (from its seed) and a soft iron."""
    d = work / "simulated-motions"
    d.mkdir(parents=True, exist_ok=True)
    for seed in range(1, n + 1):
        out = d / f"walk{seed:02d}.pdr.zip"
        if out.exists():
            continue
        # a soft iron of a few per cent, different per walk; the hard iron is drawn from the seed
        a = 0.04 * ((seed % 5) - 2)
        w = f"{1 + a:.3f},0.05,0,0.05,{1 - a:.3f},0.02,0,0.02,1.0"
        subprocess.run([*PDR, "simulate", "--map", str(ROOT / "maps" / "office.geojson"), "--duration-s", "120",
                        "--seed", str(seed), "--soft-iron", w, "--calibration-motion", "20", "--turn-in-place", "2",
                        "--out", str(out)], check=True,
                       stderr=subprocess.DEVNULL)
    return d


def study(inputs: list[Path], out: Path, extra: list[str]) -> tuple[float, dict]:
    t0 = time.perf_counter()
    p = subprocess.run([*PDR, "study", *map(str, inputs), "--out", str(out), *extra], capture_output=True, text=True)
    dt = time.perf_counter() - t0
    if p.returncode not in (0, 2):
        sys.stderr.write(p.stderr[-3000:])
        raise SystemExit(f"pdr study failed: exit {p.returncode}")
    res = json.loads((out / "results.json").read_text())
    return dt, res


def numbers(res: dict) -> str:
    keep = {k: res[k] for k in ("choices", "ranking", "refusals", "sensitivity", "traces", "failures")}
    return json.dumps(keep, sort_keys=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", default="/tmp/pdr-bench-study")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--skip-jobs1", action="store_true")
    ap.add_argument("--skip-cluster", action="store_true")
    a = ap.parse_args(argv)
    if not MS.is_dir():
        print(f"skip: {MS} is absent")
        return 0
    work = Path(a.work)
    sim = simulated(work)
    inputs = [MS, sim]
    times: dict[str, list[float]] = {}
    results: dict[str, dict] = {}

    def run(name: str, extra: list[str]) -> None:
        for k in range(a.repeat):
            dt, res = study(inputs, work / f"report-{name}", extra)
            times.setdefault(name, []).append(dt)
            results[name] = res
            print(f"{name}: run {k + 1}: {dt:.1f} s (in-process study {res['elapsed_s']:.1f} s)", flush=True)

    run("jobs2", ["--jobs", "2"])
    if not a.skip_jobs1:
        run("jobs1", ["--jobs", "1"])
    if not a.skip_cluster:
        from dask.distributed import LocalCluster

        t0 = time.perf_counter()
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as lc:
            start = time.perf_counter() - t0
            print(f"LocalCluster (2 workers) started in {start:.1f} s", flush=True)
            run("cluster", ["--scheduler", lc.scheduler_address])
    med = {k: statistics.median(v) for k, v in times.items()}
    print()
    r = results["jobs2"]
    n_tr = len(r["traces"])
    print(f"study of {n_tr} walks x {len(r['choices'])} choices ({len(r['failures'])} failed), whole process, "
          f"median of {a.repeat}: --jobs 2 {med['jobs2']:.1f} s (target < 180 s)")
    if "jobs1" in med:
        print(f"  --jobs 1 {med['jobs1']:.1f} s: speed-up of --jobs 2 = {med['jobs1'] / med['jobs2']:.2f}x")
    if "cluster" in med:
        print(f"  LocalCluster 2 workers {med['cluster']:.1f} s: overhead against --jobs 2 = "
              f"{100 * (med['cluster'] / med['jobs2'] - 1):+.0f} %")
    same = {k: numbers(v) == numbers(r) for k, v in results.items()}
    print("  identical numbers in results.json: " + ", ".join(f"{k} {v}" for k, v in same.items()))
    print()
    def f(v: object, nd: int = 2) -> str:
        return "–" if v is None else f"{v:.{nd}f}"

    for g, heads in r["ranking"].items():
        for h, rows in heads.items():
            print(f"ranking {g}, heading {h} (declination on, dead reckoning), as fitted [as a user gets it] "
                  "median/P75 m, accepted/refused/n.a./failed, heading error: ")
            for x in rows:
                vo = x.get("vs_os") or {}
                print(f"  {x['rank_label']:>3s} {x['calibration']:16s} {f(x['median_m'])}/{f(x['p75_m'])} "
                      f"[{f(x['user_median_m'])}/{f(x['user_p75_m'])}] {x['accepted']}/{x['refused']}/"
                      f"{x['not_applicable']}/{x['failed']} hdg {f(x.get('heading_err_deg'), 1)}° "
                      f"vs os {f(vo.get('median_diff_m'))} m p {f(vo.get('p'), 3)}")
            t = r["ties"][g][h]
            if t.get("note"):
                print("  " + t["note"])
    for g, rows in r.get("hard_iron_vs_os", {}).items():
        print(f"hard iron - the phone's estimate, {g}: " + "; ".join(
            f"{x['calibration']} {f(x['median_ut'])} µT ({x['walks']} walks)" for x in rows))
    for g, s in r["sensitivity"]["groups"].items():
        if s.get("traces"):
            print(f"sensitivity {g} ({s['traces']} walks, {r['sensitivity']['pipeline']}): final point "
                  f"{f(s['final_pct_per_deg'], 3)} %/deg of length ({f(s['final_pct_per_deg_of_displacement'], 3)} "
                  f"of the start-end distance), mean {f(s['mean_pct_per_deg'], 3)} %/deg "
                  f"(mean/final {f(s['mean_over_final'])})")
    print(f"\nreport: {work / 'report-jobs2' / 'report.html'}")
    return 0 if all(same.values()) else 1


if __name__ == "__main__":
    os.environ.setdefault("PYTHONWARNINGS", "ignore")
    raise SystemExit(main())
