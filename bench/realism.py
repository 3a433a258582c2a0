"""Realism table: the simulator beside real walks (ms-site1-f1, oxford-step-counter).

Run: ``python bench/realism.py [--data ../shared/data] [--sim-walks 6] [--markdown]``

The same estimators run on every trace:

- step frequency: the peak of the |acc| spectrum in 1.2–3.0 Hz over 8 s
  windows that are walking (|acc| std > 0.6 m/s²), median over windows, Hz;
  beside it the step frequency from step truth where a source has it
  (Oxford: ground-truth step count increments; simulator: step events);
- acceleration magnitude spread: std and P5–P95 of |acc| in walking
  windows, m/s²;
- gyro noise: std of the first difference / √2 of each gyro axis in the
  quietest 1 s windows (lowest 5 %), rad/s (what remains once motion, slow
  by comparison at 50–100 Hz, is removed); Oxford has no gyroscope;
- field strength spread indoors: std and P5–P95 of |B| of the calibrated
  magnetometer (Android's own / the simulator's OS stream), µT.

Each figure is the median over the traces of a group. Simulated walks:
phone in the hand on ``hall`` (28 steel columns) and ``office``, in a pocket
and swinging, 2 min each, seeds 1…N.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _walk_windows(t: np.ndarray, mag: np.ndarray, win_s: float) -> list[slice]:
    fs = 1.0 / np.median(np.diff(t))
    n = int(win_s * fs)
    out = []
    for i0 in range(0, len(mag) - n, n):
        if mag[i0 : i0 + n].std() > 0.6:
            out.append(slice(i0, i0 + n))
    return out


def _uniform(t: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    fs = round(1.0 / np.median(np.diff(t)))
    tu = np.arange(t[0], t[-1], 1.0 / fs)
    return tu, np.column_stack([np.interp(tu, t, v[:, j]) for j in range(v.shape[1])])


def acc_stats(t: np.ndarray, acc: np.ndarray) -> dict[str, float]:
    """Step frequency (spectral), |acc| std and P5–P95 in walking windows."""
    tu, a = _uniform(t, acc)
    fs = 1.0 / (tu[1] - tu[0])
    m = np.linalg.norm(a, axis=1)
    wins = _walk_windows(tu, m, 8.0)
    if not wins:
        return {"step_hz": np.nan, "acc_std": np.nan, "acc_p5_95": np.nan}
    f_peaks = []
    for w in wins:
        x = m[w] - m[w].mean()
        spec = np.abs(np.fft.rfft(x * np.hanning(len(x)), n=8 * len(x))) ** 2
        f = np.fft.rfftfreq(8 * len(x), 1.0 / fs)
        band = (f >= 1.2) & (f <= 3.0)
        f_peaks.append(f[band][np.argmax(spec[band])])
    walk = np.concatenate([m[w] for w in wins])
    p5, p95 = np.percentile(walk, [5, 95])
    return {"step_hz": float(np.median(f_peaks)), "acc_std": float(walk.std()), "acc_p5_95": float(p95 - p5)}


def gyro_noise(t: np.ndarray, g: np.ndarray) -> float:
    """Std of first differences / √2 in the quietest 1 s windows, rad/s (median over the axes)."""
    tu, gu = _uniform(t, g)
    n = int(round(1.0 / (tu[1] - tu[0])))
    d = np.diff(gu, axis=0) / np.sqrt(2.0)
    k = len(d) // n
    if k < 1:
        return float("nan")
    s = d[: k * n].reshape(k, n, 3).std(axis=1)  # (k, 3)
    tot = s.mean(axis=1)
    q = tot <= np.percentile(tot, 5)
    return float(np.median(s[q]))


def field_stats(b: np.ndarray) -> dict[str, float]:
    m = np.linalg.norm(b, axis=1)
    p5, p95 = np.percentile(m, [5, 95])
    return {"b_std": float(m.std()), "b_p5_95": float(p95 - p5), "b_med": float(np.median(m))}


def truth_step_hz(step_t: np.ndarray) -> float:
    dt = np.diff(np.asarray(step_t))
    dt = dt[(dt > 0.25) & (dt < 1.0)]  # steps of continuous walking
    return float(1.0 / np.median(dt)) if dt.size else float("nan")


def trace_row(tr) -> dict[str, float]:
    from pdr.trace import ACC, GYRO, MAG

    row = acc_stats(tr[ACC].t_s, tr[ACC].values)
    row["gyro_noise"] = gyro_noise(tr[GYRO].t_s, tr[GYRO].values) if tr.has(GYRO) else np.nan
    row.update(
        field_stats(tr[MAG].values) if tr.has(MAG) else {"b_std": np.nan, "b_p5_95": np.nan, "b_med": np.nan}
    )
    st = tr.truth.events.get("step_t_s") if tr.truth is not None else None
    row["truth_step_hz"] = truth_step_hz(st) if st is not None and len(st) > 3 else np.nan
    return row


def simulated(n: int) -> dict[str, list]:
    from pdr.floorplan import load_floorplan
    from pdr.resources import maps_dir
    from pdr.simulate import SimConfig, simulate_walk

    groups = {
        "sim hand (hall, steel)": ("hall.geojson", "hand"),
        "sim hand (office)": ("office.geojson", "hand"),
        "sim pocket (office)": ("office.geojson", "pocket"),
        "sim swing (museum)": ("museum.imdf", "swing"),
    }
    out = {}
    for name, (m, carry) in groups.items():
        fp = load_floorplan(maps_dir() / m)
        out[name] = [
            simulate_walk(fp, SimConfig(seed=s, duration_s=120, rate_hz=50, carry=carry))
            for s in range(1, n + 1)
        ]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(ROOT.parent / "shared" / "data"))
    ap.add_argument("--sim-walks", type=int, default=6)
    ap.add_argument("--markdown", action="store_true")
    a = ap.parse_args()
    data = Path(a.data)
    groups: dict[str, list] = {}
    ms = sorted((data / "ms-site1-f1" / "site1" / "F1" / "path_data_files").glob("*.txt"))
    if ms:
        from pdr.io.microsoft import read_microsoft

        groups["ms-site1-f1 hand (real, 50 Hz)"] = [read_microsoft(p) for p in ms]
    ox = sorted((data / "oxford-step-counter" / "validation").glob("*.csv"))
    from pdr.io.oxford import read_oxford

    # all six carrying positions; the simulator models hand, pocket and swing (not bag,
    # armband or neck pouch), which the table shows beside the real ones for scale
    for pos in ("hand", "frontpocket", "backpocket", "bag", "armband", "neckpouch"):
        files = [p for p in ox if f"_{pos}_" in p.name]
        if files:
            groups[f"oxford {pos} (real, 100 Hz)"] = [read_oxford(p) for p in files]
    if not groups:
        print(f"note: no real data under {data}; simulator only", file=sys.stderr)
    groups.update(simulated(a.sim_walks))

    cols = [
        ("group", 34, None),
        ("n", 3, None),
        ("step Hz", 7, "step_hz"),
        ("truth Hz", 8, "truth_step_hz"),
        ("|a| std", 7, "acc_std"),
        ("|a| P5-95", 9, "acc_p5_95"),
        ("gyro noise", 10, "gyro_noise"),
        ("|B| med", 7, "b_med"),
        ("|B| std", 7, "b_std"),
        ("|B| P5-95", 9, "b_p5_95"),
    ]
    units = "Hz, m/s², rad/s, µT; median over the traces of each group"
    rows = []
    for name, traces in groups.items():
        per = [trace_row(tr) for tr in traces]
        med = {
            k: float(np.nanmedian([r[k] for r in per])) if any(np.isfinite(r[k]) for r in per) else np.nan
            for k in per[0]
        }
        rows.append((name, len(traces), med))

    def fmt(v: float, key: str) -> str:
        if not np.isfinite(v):
            return "-"
        return f"{v:.4f}" if key == "gyro_noise" else f"{v:.2f}"

    if a.markdown:
        print("| " + " | ".join(c[0] for c in cols) + " |")
        print("|" + "|".join("---" for _ in cols) + "|")
        for name, n, med in rows:
            print("| " + " | ".join([name, str(n)] + [fmt(med[c[2]], c[2]) for c in cols[2:]]) + " |")
    else:
        print(" ".join(f"{c[0]:<{c[1]}}" if i == 0 else f"{c[0]:>{c[1]}}" for i, c in enumerate(cols)))
        for name, n, med in rows:
            cells = [f"{name:<34}", f"{n:>3}"] + [f"{fmt(med[c[2]], c[2]):>{c[1]}}" for c in cols[2:]]
            print(" ".join(cells))
    print(f"({units})")


if __name__ == "__main__":
    main()
