"""Speed of the heading provider (issue 8): per-sample streaming cost and batch throughput against imufusion.

What it measures, on a simulated 10-minute walk (``maps/hall.geojson``, ``SimConfig(seed=1,
duration_s=600)``, about 100 Hz; accelerometer and gyroscope share their timestamps, the
magnetometer has its own clock):

(a) ``HeadingProvider.update`` cost: the three streams are merged in time order and fed as they
    would arrive (samples that share a timestamp go into one call: acc + gyro, then mag), a fresh
    provider per repeat; the cost is the loop's wall time divided by the number of gyroscope
    samples (one 100 Hz sample of all three sensors), µs; the median over the repeats is
    reported, with the cost per ``update`` call beside it. Target ≤ 10 µs per sample.
(b) Batch throughput: pdr's batch heading (``pdr.provider_batch.replay_heading``, the replay of the
    same filters over arrays, given each stream on its own clock) against
    ``imufusion.Ahrs.update`` called once per sample in a Python loop (ENU, gain 0.5, rejection
    10°, 5 s) on the same samples in the same run (the gyroscope clock, the accelerometer on it,
    the magnetometer's latest sample at or before each gyroscope time); throughput in gyroscope
    samples per second for both.
    imufusion runs with one fixed sample period (its fastest use; the ratio is taken against
    it) and, for reference, with ``set_sample_period`` per sample (the clock has ~0.7 ms of
    jitter, which pdr's batch sees through ``t_s``). Samples per second, 5 alternating repeats,
    medians, and the median of the per-repeat ratio pdr / imufusion (fixed dt). Target ≥ 2.

Run: /work/venv/bin/python bench/bench_provider_speed.py [--repeats 5] [--duration 600] [--markdown]
(needs imufusion: ``pip install -e .[bench]``)
"""

from __future__ import annotations

import argparse
import sys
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
    """pdr's batch heading function: ``pdr.provider_batch.replay_heading``."""
    from pdr.provider_batch import replay_heading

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
                    [["per sample (wall time / gyroscope samples)", f"{us_sample:.2f}", "≤ 10"],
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
                    [[f"pdr.provider_batch.{name} (batch)", f"{np.median(rates_pdr):,.0f}", f"{1e6 / np.median(rates_pdr):.2f}"],
                     ["imufusion.Ahrs.update, Python loop, fixed dt", f"{np.median(rates_fus):,.0f}",
                      f"{1e6 / np.median(rates_fus):.2f}"],
                     ["imufusion, + set_sample_period(dt) per sample", f"{np.median(rates_fus_dt):,.0f}",
                      f"{1e6 / np.median(rates_fus_dt):.2f}"],
                     ["ratio pdr / imufusion fixed dt (median of per-repeat ratios)", f"{np.median(ratios):.2f}", "target ≥ 2"]],
                    args.markdown))
    return 0


if __name__ == "__main__":
    sys.exit(main())
