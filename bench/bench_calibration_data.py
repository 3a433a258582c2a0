"""Each calibration method fitted on the data made for it: what each recording holds, and what became of each method.

Three sets, each method through `pdr.calibration.fit_method` (the rule of `pdr study`, `track`, `calibrate`):

- ``sim-both``: 20 simulated two-minute walks on the office plan that begin with a 20 s figure-eight and
  two turns in place, with a hard iron from the seed and a soft iron of a few per cent
  (the paper's turn and the competitions' figure-eight in one recording);
- ``sim-eight``: 20 such walks with the figure-eight only (as the IPIN 2023 logfiles begin);
- ``ms-site1``: the five shared floors of the Microsoft mall (110 walks, phone flat, no calibration motion).

Printed per set and method: accepted / refused / not applicable / failed, the most frequent refusal
reasons, and the fitted hard iron against the truth (simulated: its vector error) or against the
phone's own estimate (Microsoft: per axis and vector, medians, per floor). The constants of the
gates (30 % turning residual, 6° turning error, 330° flat turn, 40° level) were set from the maths
(module docstrings) and the simulated walks; the Microsoft floors were not used to choose them.

    python bench/bench_calibration_data.py [--work /tmp/pdr-bench-caldata] [--sets sim-both,sim-eight,ms-site1]
"""

from __future__ import annotations

import argparse
import collections
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"
PDR = [sys.executable, "-m", "pdr"]
METHODS = ("none", "paper-hard-iron", "paper-hv", "paper-sensor", "sphere", "ellipsoid", "gyro-hard-iron", "auto",
           "os")


def simulated(work: Path, name: str, extra: list[str], n: int = 20) -> list[Path]:
    """``n`` walks on the office plan (``extra``: the calibration motions), hard iron from the seed, soft iron a few %."""
    d = work / name
    d.mkdir(parents=True, exist_ok=True)
    out = []
    for seed in range(1, n + 1):
        f = d / f"walk{seed:02d}.pdr.zip"
        out.append(f)
        if f.exists():
            continue
        a = 0.04 * ((seed % 5) - 2)
        w = f"{1 + a:.3f},0.05,0,0.05,{1 - a:.3f},0.02,0,0.02,1.0"
        subprocess.run([*PDR, "simulate", "--map", str(ROOT / "maps" / "office.geojson"), "--duration-s", "120",
                        "--seed", str(seed), "--soft-iron", w, *extra, "--out", str(f)], check=True,
                       stderr=subprocess.DEVNULL)
    return out


def ms_walks() -> list[Path]:
    files = sorted((SHARED / "ms-site1-f1" / "site1").glob("*/path_data_files/*.txt"))
    files += sorted((SHARED / "ms-site1-floors" / "site1").glob("*/path_data_files/*.txt"))
    return files


def _kind(reason: str) -> list[str]:
    bare = re.sub(r"\([^()]*\)", "", reason)
    return [re.sub(r"[-+]?\d+(\.\d+)?", "N", p.strip()).split(":")[0][:70] for p in bare.split(";") if p.strip()]


def run_set(name: str, files: list[Path]) -> None:
    from pdr.calibration import fit_method
    from pdr.calibration.data import find_calibration_data
    from pdr.calibration.from_trace import os_bias_ut
    from pdr.io import read_trace

    status: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    reasons: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    err: dict[str, list] = collections.defaultdict(list)
    floor_of: dict[str, list] = collections.defaultdict(list)
    found = collections.Counter()
    t0 = time.perf_counter()
    truth_ref = None
    for p in files:
        tr = read_trace(str(p))
        data = find_calibration_data(tr)
        for kind, has in (("tumble", data.tumbles), ("flat turn", data.flat_turns), ("corners", data.corners)):
            found[kind] += bool(has)
        found["none"] += not (data.tumbles or data.flat_turns or data.corners)
        h_true = (tr.metadata.extra or {}).get("hard_iron_ut")
        ref = np.asarray(h_true) if h_true is not None else os_bias_ut(tr)
        truth_ref = "truth" if h_true is not None else "the phone's own estimate"
        floor = p.parent.parent.name if name == "ms-site1" else ""
        for m in METHODS:
            r = fit_method(tr, m, data)
            status[m][r.status] += 1
            if r.status == "refused":
                for k in _kind(r.reason):
                    reasons[m][k] += 1
            if r.calibration is not None and ref is not None and m not in ("none", "os") and r.calibration.azimuth_input == "tilt":
                err[m].append(np.asarray(r.calibration.hard_iron_ut) - ref)
                floor_of[m].append(floor)
    dt = time.perf_counter() - t0
    print(f"\n== {name}: {len(files)} recordings ({dt:.1f} s); calibration data found: "
          + ", ".join(f"{k} {v}" for k, v in found.most_common()))
    print(f"{'method':16s} {'accepted':>8s} {'refused':>8s} {'n/a':>5s} {'failed':>6s}  hard iron − {truth_ref} "
          "(3-D fits, all fitted walks): median |x|,|y|,|z| / vector µT; top refusal reasons")
    for m in METHODS:
        s = status[m]
        e = np.asarray(err[m]) if err[m] else np.zeros((0, 3))
        hv = (f"{' / '.join(f'{v:.2f}' for v in np.median(np.abs(e), axis=0))} | {np.median(np.linalg.norm(e, axis=1)):.2f}"
              if len(e) else "–")
        why = "; ".join(f"{k} ×{v}" for k, v in reasons[m].most_common(2))
        print(f"{m:16s} {s['accepted']:8d} {s['refused']:8d} {s['not-applicable']:5d} {s['failed']:6d}  {hv:28s} {why}")
    if name == "ms-site1" and err["gyro-hard-iron"]:
        e = np.asarray(err["gyro-hard-iron"])
        fl = np.asarray(floor_of["gyro-hard-iron"])
        print("gyro-hard-iron vs the phone's estimate per floor (vector median µT): " + ", ".join(
            f"{f} {np.median(np.linalg.norm(e[fl == f], axis=1)):.2f}" for f in sorted(set(fl))))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", default="/tmp/pdr-bench-caldata")
    ap.add_argument("--sets", default="sim-both,sim-eight,ms-site1")
    a = ap.parse_args(argv)
    work = Path(a.work)
    for name in a.sets.split(","):
        if name == "sim-both":
            run_set(name, simulated(work, name, ["--calibration-motion", "20", "--turn-in-place", "2"]))
        elif name == "sim-eight":
            run_set(name, simulated(work, name, ["--calibration-motion", "20"]))
        elif name == "ms-site1":
            files = ms_walks()
            if not files:
                print(f"skip ms-site1: {SHARED} is absent")
                continue
            run_set(name, files)
        else:
            raise SystemExit(f"--sets: unknown set {name!r}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
