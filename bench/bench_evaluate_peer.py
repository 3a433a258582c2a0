"""`pdr evaluate` of the 30 Microsoft walks against the competition's own PDR code, as whole processes.

Issue 11 target: ``pdr evaluate`` of the 30 walks of ms-site1-f1, as a whole process, at least 5x
faster than the Indoor Location Competition 2.0's published PDR code (``io_f.py`` +
``compute_f.py``, ``../shared/peers/indoor-location-competition-20``) run on the same files as a
whole process (``bench/_competition_pdr.py``: its ``read_data_file`` and step / heading / stride
chain, positions = first waypoint + cumulative sum, no ``correct_positions``, scored like pdr).

The two commands are

    pdr evaluate WALK.txt ...                              (exactly the CLI, default options)
    python bench/_competition_pdr.py WALK.txt ...          (the peer process)

run in turn (pdr, peer, pdr, peer ...) after one warm-up of each, each a fresh process timed from
its start to its exit (wall clock, and user + system CPU from the OS's accounting of the child).
Prints each command's median / min / max, the median of the pair-by-pair ratios peer/pdr (target
>= 5), and both tracks' pooled accuracy (mean / P75 m, DESIGN.md evaluation protocol) parsed from
the timed runs' own output (the runs must agree). Before timing, the peer's scoring is checked
against pdr's own evaluator on one walk (``--check-all``: all walks): the peer's positions are
handed to :func:`pdr.pipeline.evaluate.evaluate_one` as a :class:`pdr.position.track.TrackResult`, and the errors
must agree. Skips (exit 0) with a message when ``../shared/data`` or the peer folder is absent.

    python bench/bench_evaluate_peer.py [-n RUNS] [--warmup N] [--check-all] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data" / "ms-site1-f1" / "site1" / "F1" / "path_data_files"
PEER = ROOT.parent / "shared" / "peers" / "indoor-location-competition-20"
HELPER = Path(__file__).resolve().parent / "_competition_pdr.py"
TARGET = 5.0


def _pdr_exe() -> str | None:
    cand = Path(sys.executable).parent / "pdr"
    return str(cand) if cand.is_file() else shutil.which("pdr")


def _run(cmd: list[str], out: Path) -> tuple[float, float, int]:
    """(wall s, user+sys s, exit code) of one whole-process run, its output into ``out``."""
    with open(out, "wb") as fh:
        t0 = time.perf_counter()
        p = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=fh, stderr=subprocess.STDOUT)
        _, status, ru = os.wait4(p.pid, 0)
        wall = time.perf_counter() - t0
    p.returncode = os.waitstatus_to_exitcode(status)
    return wall, ru.ru_utime + ru.ru_stime, p.returncode


def _pooled(text: str, label: str) -> dict[str, float]:
    """mean / P75 (m) of the ``pooled (N <label>)`` row, by the column heads of the table's first line."""
    lines = text.splitlines()
    head = lines[0].split()[1:]
    for ln in lines:
        m = re.match(rf"pooled \((\d+) {label}\)\s+(.*)$", ln)
        if m:
            vals = dict(zip(head, m.group(2).split(), strict=False))
            return {"walks": int(m.group(1)), "mean_m": float(vals["mean"]), "p75_m": float(vals["P75"])}
    raise ValueError(f"no 'pooled (N {label})' row in the output:\n{text[-2000:]}")


def _check(files: list[Path]) -> float:
    """Largest |peer score − pdr evaluator score| (m) over the waypoints of ``files``."""
    sys.path.insert(0, str(HELPER.parent))
    import _competition_pdr as cp

    from pdr.io import read_trace
    from pdr.pipeline.evaluate import evaluate_one
    from pdr.position.track import TrackResult

    io_f, compute_f = cp.load_peer(PEER)
    worst = 0.0
    for f in files:
        st, xy, wp = cp.peer_track(f, io_f, compute_f)
        e_peer = cp.score(st, xy, wp)
        d = np.diff(np.vstack([wp[0, 1:3], xy]), axis=0)
        res = TrackResult(
            t_s=st / 1000.0,
            x_m=xy[:, 0],
            y_m=xy[:, 1],
            heading_deg=np.degrees(np.arctan2(d[:, 0], d[:, 1])) % 360.0,
            stride_m=np.hypot(d[:, 0], d[:, 1]),
            heading_reference="grid",
            start_t_s=float(wp[0, 0]) / 1000.0,
            start_xy_m=(float(wp[0, 1]), float(wp[0, 2])),
        )
        trace = read_trace(f)
        m = evaluate_one(trace, res, None, f.name)
        if m.err_m.shape != e_peer.shape:
            raise SystemExit(f"check {f.name}: pdr scores {m.err_m.size} waypoints, the peer script {e_peer.size}")
        dev = float(np.max(np.abs(m.err_m - e_peer))) if e_peer.size else 0.0
        print(
            f"check {f.name}: peer script mean {e_peer.mean():.4f} P75 {np.percentile(e_peer, 75):.4f} m; "
            f"pdr evaluator on the peer's track mean {m.stats['mean_m']:.4f} P75 {m.stats['p75_m']:.4f} m; "
            f"max |diff| {dev:.2e} m over {e_peer.size} waypoints"
        )
        worst = max(worst, dev)
    return worst


def _mmm(v: list[float]) -> str:
    return f"median {statistics.median(v):7.3f}   min {min(v):7.3f}   max {max(v):7.3f}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", "--runs", type=int, default=5, help="counted runs of each command (default 5)")
    ap.add_argument("--warmup", type=int, default=1, help="uncounted runs of each first (default 1)")
    ap.add_argument("--check-all", action="store_true", help="check the peer's scoring on every walk, not one")
    ap.add_argument("--json", type=Path, help="write the figures as JSON")
    a = ap.parse_args(argv)
    if not DATA.is_dir():
        print(f"skipped: no Microsoft walks at {DATA} (../shared/data beside the checkout)")
        return 0
    if not (PEER / "io_f.py").is_file() or not (PEER / "compute_f.py").is_file():
        print(f"skipped: the competition's code (io_f.py, compute_f.py) is not at {PEER}")
        return 0
    files = sorted(DATA.glob("*.txt"))
    if not files:
        print(f"skipped: no *.txt walks in {DATA}")
        return 0
    pdr = _pdr_exe()
    if pdr is None:
        print("expected the pdr command beside this Python or on PATH", file=sys.stderr)
        return 2
    if a.runs < 1 or a.warmup < 0:
        print("expected -n >= 1 and --warmup >= 0", file=sys.stderr)
        return 2

    dev = _check(files if a.check_all else files[:1])
    if dev > 1e-6:
        print(f"the peer script's scoring differs from pdr's evaluator by {dev:.3g} m", file=sys.stderr)
        return 1

    names = [str(f) for f in files]
    cmds = {"pdr": [pdr, "evaluate", *names], "peer": [sys.executable, str(HELPER), *names]}
    print(f"{len(files)} walks in {DATA}")
    print(f"pdr : {pdr} evaluate <{len(files)} walks>")
    print(f"peer: {sys.executable} {HELPER.relative_to(ROOT)} <{len(files)} walks>")
    wall: dict[str, list[float]] = {"pdr": [], "peer": []}
    cpu: dict[str, list[float]] = {"pdr": [], "peer": []}
    outs: dict[str, set[str]] = {"pdr": set(), "peer": set()}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(a.warmup + a.runs):
            for k, cmd in cmds.items():
                out = Path(tmp) / f"{k}.out"
                w, c, rc = _run(cmd, out)
                text = out.read_text(encoding="utf-8", errors="replace")
                if rc != 0:
                    print(f"{k} exited {rc}:\n{text[-3000:]}", file=sys.stderr)
                    return 1
                if i >= a.warmup:
                    wall[k].append(w)
                    cpu[k].append(c)
                    outs[k].add(text)
            if i >= a.warmup:
                print(f"run {i - a.warmup + 1}: pdr {wall['pdr'][-1]:.3f} s, peer {wall['peer'][-1]:.3f} s")
    for k in outs:
        if len(outs[k]) != 1:
            print(f"{k}: the timed runs printed different results", file=sys.stderr)
            return 1
    acc = {
        "pdr": _pooled(next(iter(outs["pdr"])), "traces"),
        "peer": _pooled(next(iter(outs["peer"])), "walks"),
    }
    r_wall = [p / q for p, q in zip(wall["peer"], wall["pdr"], strict=True)]
    r_cpu = [p / q for p, q in zip(cpu["peer"], cpu["pdr"], strict=True)]
    print(f"\nwhole process, {a.runs} paired runs after {a.warmup} warm-up (s)")
    for k in ("pdr", "peer"):
        print(f"  {k:<4} wall {_mmm(wall[k])}")
        print(f"  {k:<4} cpu  {_mmm(cpu[k])}")
    ratio = statistics.median(r_wall)
    print(f"  ratio peer/pdr wall {_mmm(r_wall)}   (target >= {TARGET:g})")
    print(f"  ratio peer/pdr cpu  {_mmm(r_cpu)}")
    print("\naccuracy (pooled over the scored waypoints, m)")
    for k in ("pdr", "peer"):
        print(f"  {k:<4} {acc[k]['walks']} walks   mean {acc[k]['mean_m']:.2f}   P75 {acc[k]['p75_m']:.2f}")
    verdict = "met" if ratio >= TARGET else "NOT met"
    print(f"\ntarget peer/pdr >= {TARGET:g}: {verdict} (median ratio {ratio:.2f})")
    if a.json:
        a.json.write_text(
            json.dumps(
                {"walks": len(files), "runs": a.runs, "warmup": a.warmup, "wall_s": wall, "cpu_s": cpu,
                 "ratio_wall": r_wall, "ratio_cpu": r_cpu, "accuracy": acc, "check_max_diff_m": dev},
                indent=1,
            )
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
