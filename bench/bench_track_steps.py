"""Step counts on the Oxford Step Counter validation set (12 walks, 6 carrying positions, 2 users).

Ground truth = the final cumulative ground-truth count. Our detector runs on the recorded samples
(``ours_native``: what ``pdr track`` / ``pdr evaluate`` count), and on the same signals put on an
exact 100 Hz base and resampled (anti-aliased, ``scipy.signal.resample_poly``) to 25, 50 and 200 Hz.
Peers in the same run: the dataset's own app algorithm (column 5) and the phone's hardware step
counter (column 7; zero for user1, so only user2 is scored).

    python bench/bench_track_steps.py [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data" / "oxford-step-counter" / "validation"
RATES = {25: (1, 4), 50: (1, 2), 100: (1, 1), 200: (2, 1)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DATA)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    from scipy.signal import resample_poly

    from pdr.io import read_trace
    from pdr.motion.filters import uniform_resample
    from pdr.motion.steps import detect_steps
    from pdr.trace import ACC

    files = sorted(a.data.glob("*.csv"))
    if not files:
        print(f"no Oxford traces in {a.data}", file=sys.stderr)
        return 2
    rows = []
    t_det = 0.0
    n_samples = 0
    for f in files:
        tr = read_trace(f)
        gt = int(tr.metadata.extra["gt_steps"])
        acc = tr[ACC]
        tu, au = uniform_resample(acc.t_s, acc.values, 100.0)
        row = {"file": f.name, "carry": tr.metadata.extra.get("carry"), "gt": gt}
        row["ours_native"] = len(detect_steps(acc.t_s, acc.values))  # what pdr track / evaluate count
        for rate, (up, down) in RATES.items():
            ar = au if rate == 100 else resample_poly(au, up, down, axis=0)
            tr_ = tu[0] + np.arange(ar.shape[0]) / rate
            t0 = time.perf_counter()
            n = len(detect_steps(tr_, ar))
            t_det += time.perf_counter() - t0
            n_samples += ar.shape[0]
            row[f"ours_{rate}hz"] = n
        row["app"] = int(tr.metadata.extra.get("app_steps", 0))
        row["hw"] = int(tr.metadata.extra.get("hw_steps", 0))
        rows.append(row)

    def err(key: str, only_nonzero: bool = False) -> np.ndarray:
        e = [100.0 * (r[key] - r["gt"]) / r["gt"] for r in rows if not (only_nonzero and r[key] == 0)]
        return np.asarray(e)

    keys = ["ours_native"] + [f"ours_{r}hz" for r in RATES] + ["app", "hw"]
    head = f"{'file':<38}{'gt':>5}" + "".join(f"{k:>12}" for k in keys)
    print(head)
    print("-" * len(head))
    for r in rows:
        print(f"{r['file']:<38}{r['gt']:>5}" + "".join(f"{r[k]:>12}" for k in keys))
    print("-" * len(head))
    summary = {}
    for k in keys:
        e = np.abs(err(k, only_nonzero=(k == "hw")))
        summary[k] = {"n": int(e.size), "median_abs_pct": float(np.median(e)), "max_abs_pct": float(e.max())}
    print(f"{'|count error| median %':<43}" + "".join(f"{summary[k]['median_abs_pct']:>12.2f}" for k in keys))
    print(f"{'|count error| worst %':<43}" + "".join(f"{summary[k]['max_abs_pct']:>12.2f}" for k in keys))
    print(
        f"\n(hw: user2 only, {summary['hw']['n']} files)  detector speed: {n_samples / t_det / 1e6:.2f} M samples/s"
    )
    if a.json:
        a.json.write_text(json.dumps({"rows": rows, "summary": summary}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
