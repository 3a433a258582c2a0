"""Speed of the heading (issue 18): the compiled step per sample, the batch loop, the pipeline, ``pdr track``.

Everything against imufusion in the same run (quote the ratios: the machine is shared and noisy).

What it measures, on a simulated 10-minute walk (``maps/hall.geojson``, ``SimConfig(seed=1,
duration_s=600)``, about 100 Hz; accelerometer and gyroscope share their timestamps, the
magnetometer has its own clock):

(a) ``HeadingProvider.update`` cost: the three streams are merged in time order and fed as they
    would arrive (samples that share a timestamp go into one call: acc + gyro, then mag), a fresh
    provider per repeat (default ``reorder_window_s`` = 50 ms); the cost is the loop's wall time
    divided by the number of gyroscope samples (one 100 Hz sample of all three sensors), µs; the
    median over the repeats, with the cost per ``update`` call beside it. Target ≤ 4 µs per sample.
(b) Batch throughput: pdr's batch heading (``pdr.heading.batch.replay_heading``: the same compiled
    step in one compiled loop, given each stream on its own clock) against ``imufusion.Ahrs.update``
    called once per sample in a Python loop (ENU, gain 0.5, rejection 10°, 5 s) on the same samples
    in the same run (the gyroscope clock, the accelerometer on it, the magnetometer's latest sample
    at or before each gyroscope time); gyroscope samples per second for both. imufusion runs with
    one fixed sample period (its fastest use; the ratio is taken against it) and, for reference,
    with ``set_sample_period`` per sample. Medians of ``--repeats`` alternating repeats, and the
    median of the per-repeat ratio pdr / imufusion. Target ≥ 5.
(c) ``run_pipeline`` (the whole pipeline: tilt, fused heading with the RTS pass, steps, stride,
    track) on a one-hour 100 Hz walk (``bench/bench_track.py``'s), accelerometer samples per second,
    against imufusion's per-sample loop (b) in the same run. Target ≥ 5×.
(d) ``pdr track WALK.pdr.zip --output-format json`` on that hour as a whole process (compile cache warm:
    one run first), against ``python -c "import numpy, scipy.signal"``; medians of ``--repeats``
    alternating runs and the median ratio. Target ≤ 1.5×. Timed with Python's bytecode cached, as an
    installed package has it (pip writes it at install): the warm-up runs with ``PYTHONDONTWRITEBYTECODE``
    unset (this development machine sets it, and a checkout that never wrote its bytecode compiles pdr's
    ~90 modules from source in every process, ~0.2 s). ``--no-process`` skips (c) and (d).

Run: /work/venv/bin/python bench/bench_provider_speed.py [--repeats 5] [--duration 600] [--markdown]
(needs imufusion: ``pip install -e .[bench]``)
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def walk(duration_s: float) -> dict[str, np.ndarray]:
    """The simulated walk's streams: t and values of acc, gyro, mag (each its own clock)."""
    from pdr.floorplan import load_floorplan
    from pdr.simulate import SimConfig, simulate_walk
    from pdr.trace import ACC, GYRO, MAG

    tr = simulate_walk(load_floorplan(ROOT / "maps" / "hall.geojson"), SimConfig(seed=1, duration_s=duration_s))
    out = {}
    for key, name in (("acc", ACC), ("gyro", GYRO), ("mag", MAG)):
        s = tr[name]
        out[f"t_{key}"], out[key] = np.asarray(s.t_s, float), np.asarray(s.values, float)
    return out


def events(w: dict[str, np.ndarray]) -> list[tuple[float, dict[str, tuple[float, float, float]]]]:
    """The three streams merged in time order; samples with the same timestamp in one call."""
    rows = []
    for order, key in enumerate(("acc", "gyro", "mag")):
        for t, v in zip(w[f"t_{key}"].tolist(), w[key].tolist(), strict=True):
            rows.append((t, order, key, tuple(v)))
    rows.sort(key=lambda r: (r[0], r[1]))
    out: list[tuple[float, dict[str, tuple[float, float, float]]]] = []
    for t, _, key, v in rows:
        if out and out[-1][0] == t and key not in out[-1][1]:
            out[-1][1][key] = v
        else:
            out.append((t, {key: v}))
    return out


def common_clock(w: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """t, acc, gyro, mag on the gyroscope clock (acc must share it; mag: latest sample at or before t)."""
    t = w["t_gyro"]
    if w["t_acc"].shape != t.shape or not np.array_equal(w["t_acc"], t):
        acc = np.stack([np.interp(t, w["t_acc"], w["acc"][:, k]) for k in range(3)], axis=1)
    else:
        acc = w["acc"]
    j = np.clip(np.searchsorted(w["t_mag"], t, side="right") - 1, 0, len(w["t_mag"]) - 1)
    return t, acc, w["gyro"], w["mag"][j]


def time_update(ev, n_samples: int, repeats: int) -> tuple[float, float, int]:
    """Median µs per sample and per call of HeadingProvider.update over ``repeats`` fresh providers."""
    from pdr import HeadingProvider

    per = []
    for _ in range(repeats):
        p = HeadingProvider()
        upd = p.update
        t0 = time.perf_counter()
        for t, kw in ev:
            upd(t, **kw)
        per.append(time.perf_counter() - t0)
    med = float(np.median(per))
    return med / n_samples * 1e6, med / len(ev) * 1e6, n_samples


def batch_function():
    """pdr's batch heading function: ``pdr.heading.batch.replay_heading``."""
    from pdr.heading.batch import replay_heading

    return "replay_heading", replay_heading


def run_imufusion(t: np.ndarray, acc: np.ndarray, gyro: np.ndarray, mag: np.ndarray, per_sample_dt: bool = False) -> np.ndarray:
    import imufusion

    rate = 1.0 / float(np.median(np.diff(t)))
    s = imufusion.AhrsSettings()
    s.sample_rate, s.convention, s.gain = rate, imufusion.CONVENTION_ENU, 0.5
    s.gyroscope_range, s.acceleration_rejection, s.magnetic_rejection, s.rejection_timeout = 2000.0, 10.0, 10.0, 5.0
    ahrs = imufusion.Ahrs()
    ahrs.set_settings(s)
    gyr_dps, acc_g = np.degrees(gyro), acc / 9.80665  # Fusion's units: °/s, g; field in any unit
    dt = np.diff(t, prepend=t[0] - 1.0 / rate)
    n = len(t)
    q = np.empty((n, 4))
    upd, getq, setdt = ahrs.update, ahrs.get_quaternion, ahrs.set_sample_period
    if per_sample_dt:
        for i in range(n):
            setdt(dt[i])
            upd(gyr_dps[i], acc_g[i], mag[i])
            q[i] = getq()
    else:
        setdt(1.0 / rate)
        for i in range(n):
            upd(gyr_dps[i], acc_g[i], mag[i])
            q[i] = getq()
    return q


def fmt_table(head: list[str], rows: list[list[str]], markdown: bool) -> str:
    if markdown:
        out = ["| " + " | ".join(head) + " |", "|---|" + "---:|" * (len(head) - 1)]
        return "\n".join(out + ["| " + " | ".join(r) + " |" for r in rows])
    wid = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    return "\n".join("  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(r, wid, strict=True)))
                     for r in [head, *rows])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--duration", type=float, default=600.0, help="simulated walk, s (default 600)")
    ap.add_argument("--markdown", action="store_true")
    ap.add_argument("--no-process", action="store_true", help="skip (c) run_pipeline and (d) pdr track")
    args = ap.parse_args(argv)
    w = walk(args.duration)
    ev = events(w)
    t, acc, gyro, mag = common_clock(w)
    n = len(t)
    print(f"simulated walk: {n} gyroscope samples at {1 / np.median(np.diff(t)):.1f} Hz, {len(w['t_mag'])} "
          f"magnetometer samples, {t[-1] - t[0]:.0f} s; {len(ev)} update calls\n")

    us_sample, us_call, _ = time_update(ev, n, args.repeats)
    print("(a) HeadingProvider.update, acc + gyro + mag streamed in time order, median of "
          f"{args.repeats} repeats\n")
    print(fmt_table(["measure", "µs", "target"],
                    [["per sample (wall time / gyroscope samples)", f"{us_sample:.2f}", "≤ 4"],
                     ["per update call", f"{us_call:.2f}", ""]], args.markdown))

    name, batch = batch_function()
    rates_pdr, rates_fus, rates_fus_dt, ratios = [], [], [], []
    streams = ((w["t_acc"], w["acc"]), (w["t_gyro"], w["gyro"]), (w["t_mag"], w["mag"]))  # each on its own clock
    batch(*streams)  # warm-up (imports, first-call allocations)
    run_imufusion(t[:1000], acc[:1000], gyro[:1000], mag[:1000])
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        batch(*streams)
        r_pdr = n / (time.perf_counter() - t0)
        t0 = time.perf_counter()
        run_imufusion(t, acc, gyro, mag)
        r_fus = n / (time.perf_counter() - t0)
        t0 = time.perf_counter()
        run_imufusion(t, acc, gyro, mag, per_sample_dt=True)
        rates_fus_dt.append(n / (time.perf_counter() - t0))
        rates_pdr.append(r_pdr)
        rates_fus.append(r_fus)
        ratios.append(r_pdr / r_fus)
    print(f"\n(b) batch throughput, {n} samples, {args.repeats} repeats (medians)\n")
    print(fmt_table(["method", "samples/s", "µs/sample"],
                    [[f"pdr.heading.batch.{name} (batch)", f"{np.median(rates_pdr):,.0f}", f"{1e6 / np.median(rates_pdr):.2f}"],
                     ["imufusion.Ahrs.update, Python loop, fixed dt", f"{np.median(rates_fus):,.0f}",
                      f"{1e6 / np.median(rates_fus):.2f}"],
                     ["imufusion, + set_sample_period(dt) per sample", f"{np.median(rates_fus_dt):,.0f}",
                      f"{1e6 / np.median(rates_fus_dt):.2f}"],
                     ["ratio pdr / imufusion fixed dt (median of per-repeat ratios)", f"{np.median(ratios):.2f}", "target ≥ 5"]],
                    args.markdown))
    if not args.no_process:
        pipeline_and_process(args, float(np.median(rates_fus)))
    return 0


def _time_process(cmd: list[str], env: dict | None = None) -> float:
    t0 = time.perf_counter()
    r = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({r.returncode}): {r.stderr.strip()}")
    return time.perf_counter() - t0


def pipeline_and_process(args: argparse.Namespace, rate_fus: float) -> None:
    """(c) run_pipeline on one hour at 100 Hz against imufusion's loop; (d) ``pdr track`` as a process."""
    sys.path.insert(0, str(ROOT / "bench"))
    from bench_track import build_trace

    from pdr.io import read_trace
    from pdr.io.native import write_trace
    from pdr.pipeline.run import PipelineConfig, run_pipeline
    from pdr.trace import ACC

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "walk_1h_100hz.pdr.zip"
        write_trace(build_trace(1.0), path)
        tr = read_trace(path)
        n = len(tr[ACC])
        run_pipeline(tr, PipelineConfig())  # warm-up
        rates = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            run_pipeline(tr, PipelineConfig())
            rates.append(n / (time.perf_counter() - t0))
        r_pipe = float(np.median(rates))
        print(f"\n(c) run_pipeline, one hour at 100 Hz ({n} samples), {args.repeats} repeats (median)\n")
        print(fmt_table(["method", "samples/s", "ratio to imufusion loop"],
                        [["pdr.run_pipeline (whole pipeline)", f"{r_pipe:,.0f}", f"{r_pipe / rate_fus:.2f} (target ≥ 5)"],
                         ["imufusion.Ahrs.update loop, fixed dt (b)", f"{rate_fus:,.0f}", "1"]], args.markdown))
        pdr_cmd = [str(Path(sys.executable).with_name("pdr")), "track", str(path), "--output-format", "json"]
        base_cmd = [sys.executable, "-c", "import numpy, scipy.signal"]
        # as installed: pip writes every module's bytecode at install, and a checkout's processes cache it
        # unless PYTHONDONTWRITEBYTECODE is set (then, with no bytecode written yet, each process compiles
        # pdr's modules from source); so the warm-up runs with it unset: once written, the bytecode is read
        # whether the variable is set or not
        cached = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
        _time_process(pdr_cmd, cached)  # the compile cache warm, the bytecode written
        runs, base, ratio = [], [], []
        for _ in range(args.repeats):
            base.append(_time_process(base_cmd, cached))
            runs.append(_time_process(pdr_cmd, cached))
            ratio.append(runs[-1] / base[-1])
        rows = [["pdr track WALK.pdr.zip --output-format json", f"{statistics.median(runs):.2f}", f"{min(runs):.2f}"],
                ['python -c "import numpy, scipy.signal"', f"{statistics.median(base):.2f}", f"{min(base):.2f}"],
                ["ratio pdr track / import (median of per-run ratios)", f"{statistics.median(ratio):.2f}",
                 "target ≤ 1.5"]]
        print(f"\n(d) pdr track on that hour as a process (warm compile cache), {args.repeats} alternating runs\n")
        print(fmt_table(["process", "median s", "best s"], rows, args.markdown))


if __name__ == "__main__":
    sys.exit(main())
