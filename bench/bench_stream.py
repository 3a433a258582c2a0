"""Speed and memory of ``pdr stream`` as a whole process, on a one-hour 100 Hz stream (issue 8 item 4).

Input: a simulated walk (``maps/hall.geojson``, ``SimConfig(seed=1, duration_s=3600)``), its
accelerometer, gyroscope and (OS-calibrated) magnetometer, each 100 Hz, one JSON line per sample
(``{"t_s", "type", "x", "y", "z"}``), merged in time order: 1.045 M lines (the walk's route ends
after 3483 s), written once to ``--input`` (default /tmp/pdr_stream_1h.jsonl) and reused while it
is there.

(a) ``python -m pdr stream < FILE > /dev/null``, a new process per repeat, timed from start to
    exit (interpreter start and imports included): lines per second over the repeats, median.
(b) Resident memory: while (a) runs, ``/proc/PID/status`` (VmRSS) and ``/proc/PID/fdinfo/0``
    (how far stdin has been read) are polled every 20 ms; the RSS when 10 % of the input has
    been read, and at the last poll before the end (≥ 99 % read); growth = the difference
    (target < 10 MB); VmHWM (peak) beside it.
(c) Peers in the same run, same input: the floor of JSON parsing (a process that only
    ``json.loads`` every line, ``python -c``), and the provider alone (``HeadingProvider.push``
    over the samples already parsed, in this process): what ``pdr stream`` adds on top of them
    (checking every line, formatting and flushing the output).

Run: /work/venv/bin/python bench/bench_stream.py [--repeats 3] [--duration 3600] [--input FILE]
Linux only (reads /proc).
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


def make_input(path: Path, duration_s: float) -> int:
    """Write the JSON-lines stream of a simulated walk; the number of lines."""
    import numpy as np

    from pdr.floorplan import load_floorplan
    from pdr.simulate import SimConfig, simulate_walk

    tr = simulate_walk(load_floorplan(ROOT / "maps" / "hall.geojson"), SimConfig(seed=1, duration_s=duration_s))
    ts, ks, vs = [], [], []
    for k, name in enumerate(("accelerometer", "gyroscope", "magnetometer")):
        s = tr[name]
        ts.append(s.t_s)
        ks.append(np.full(s.t_s.size, k))
        vs.append(s.values[:, :3])
    t, k, v = np.concatenate(ts), np.concatenate(ks), np.concatenate(vs)
    order = np.lexsort((k, t))
    names = ("acc", "gyro", "mag")
    tmp = path.with_suffix(".part")
    with open(tmp, "w", encoding="utf-8") as f:
        for ti, ki, (x, y, z) in zip(t[order].tolist(), k[order].tolist(), v[order].tolist(), strict=True):
            f.write(f'{{"t_s": {ti!r}, "type": "{names[ki]}", "x": {x!r}, "y": {y!r}, "z": {z!r}}}\n')
    tmp.replace(path)
    return int(t.size)


def _status(pid: int) -> dict[str, int]:
    out = {}
    with open(f"/proc/{pid}/status", encoding="ascii") as f:
        for line in f:
            if line.startswith(("VmRSS:", "VmHWM:")):
                key, val = line.split(":")
                out[key] = int(val.split()[0])  # kB
    return out


def _pos(pid: int) -> int:
    with open(f"/proc/{pid}/fdinfo/0", encoding="ascii") as f:
        for line in f:
            if line.startswith("pos:"):
                return int(line.split()[1])
    return 0


def run_process(cmd: list[str], path: Path, poll_s: float = 0.02) -> dict[str, float]:
    """Run ``cmd < path > /dev/null``; wall time and RSS at 10 % and at the end of the input."""
    size = path.stat().st_size
    with open(path, "rb") as fin, open(os.devnull, "wb") as fout:
        t0 = time.perf_counter()
        p = subprocess.Popen(cmd, stdin=fin, stdout=fout, stderr=subprocess.PIPE, cwd=ROOT)
        at10 = last = None
        while p.poll() is None:
            try:
                pos, st = _pos(p.pid), _status(p.pid)
            except (OSError, ValueError, IndexError):
                break
            if "VmRSS" in st:
                if at10 is None and pos >= 0.10 * size:
                    at10 = (pos / size, st["VmRSS"])
                last = (pos / size, st["VmRSS"], st.get("VmHWM", 0))
            time.sleep(poll_s)
        err = p.communicate()[1]
        wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)}: exit {p.returncode}: {err.decode(errors='replace')[-500:]}")
    r = {"wall_s": wall}
    if at10 and last:
        r.update(frac10=at10[0], rss10_kb=at10[1], frac_end=last[0], rss_end_kb=last[1], hwm_kb=last[2])
    return r


def provider_alone(path: Path) -> tuple[float, int]:
    """HeadingProvider.push over the parsed samples, in this process: (seconds, estimates)."""
    from pdr.heading.provider import HeadingProvider

    with open(path, "rb") as f:
        rows = [json.loads(line) for line in f]
    samples = [(d["t_s"], d["type"], (d["x"], d["y"], d["z"])) for d in rows]
    del rows
    prov = HeadingProvider()
    push = prov.push
    t0 = time.perf_counter()
    n = 0
    for t, k, v in samples:
        n += len(push(t, k, v))
    n += len(prov.flush())
    return time.perf_counter() - t0, n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--duration", type=float, default=3600.0, help="simulated walk, s (3600)")
    ap.add_argument("--input", type=Path, default=Path("/tmp/pdr_stream_1h.jsonl"))
    a = ap.parse_args()
    path = a.input
    if not path.exists() or a.duration != 3600.0:
        if a.duration != 3600.0 and a.input == ap.get_default("input"):
            path = path.with_name(f"pdr_stream_{a.duration:g}s.jsonl")
        t0 = time.perf_counter()
        n = make_input(path, a.duration)
        print(f"wrote {path}: {n} lines in {time.perf_counter() - t0:.1f} s")
    with open(path, "rb") as f:
        n_lines, first, last = 0, b"", b""
        for last in f:
            first = first or last
            n_lines += 1
    span_s = json.loads(last)["t_s"] - json.loads(first)["t_s"]
    size_mb = path.stat().st_size / 1e6
    print(f"input {path}: {n_lines} lines, {size_mb:.1f} MB, {span_s:.0f} s of samples "
          f"({n_lines / 3 / span_s:.1f} Hz per sensor)")

    stream_cmd = [sys.executable, "-m", "pdr", "stream"]
    parse_cmd = [sys.executable, "-c", "import json, sys\nfor line in sys.stdin.buffer: json.loads(line)"]
    runs, parse = [], []
    for _ in range(a.repeats):
        runs.append(run_process(stream_cmd, path))
        parse.append(run_process(parse_cmd, path)["wall_s"])
    empty = subprocess.run(stream_cmd, input=b"", capture_output=True, cwd=ROOT)
    t0 = time.perf_counter()
    subprocess.run(stream_cmd, input=b"", capture_output=True, cwd=ROOT, check=True)
    start_s = time.perf_counter() - t0
    assert empty.returncode == 0 and empty.stdout == b""
    prov_s, n_est = provider_alone(path)

    wall = statistics.median(r["wall_s"] for r in runs)
    print(f"\n(a) {' '.join(['python', '-m', 'pdr', 'stream'])} < {path.name} > /dev/null, {a.repeats} runs")
    each = ", ".join(f"{r['wall_s']:.2f}" for r in runs)
    print(f"    wall {wall:.2f} s (runs {each}; "
          f"start-up on empty input {start_s:.2f} s)")
    print(f"    {n_lines / wall:,.0f} lines/s ({n_lines / (wall - start_s):,.0f} lines/s less start-up); "
          f"{n_est} estimates; {span_s:.0f} s of input in {wall:.1f} s = {span_s / wall:.0f}x real time")
    print("(b) resident memory (kB): at 10 % read, at the end, growth; peak")
    for r in runs:
        if "rss10_kb" in r:
            g = r["rss_end_kb"] - r["rss10_kb"]
            print(f"    {r['rss10_kb']} ({r['frac10']:.0%} read) -> {r['rss_end_kb']} ({r['frac_end']:.1%} read): "
                  f"growth {g} kB = {g / 1024:.2f} MB (target < 10 MB); VmHWM {r['hwm_kb']}")
    pw = statistics.median(parse)
    print(f"(c) peers: json.loads only (process) {pw:.2f} s = {n_lines / pw:,.0f} lines/s; "
          f"HeadingProvider.push only (in process) {prov_s:.2f} s = {n_lines / prov_s:,.0f} lines/s")
    print(f"    pdr stream = {wall / (pw + prov_s):.2f} x (json floor + provider floor); "
          f"its own per-line overhead ~ {(wall - pw - prov_s) / n_lines * 1e6:.2f} µs")


if __name__ == "__main__":
    main()
