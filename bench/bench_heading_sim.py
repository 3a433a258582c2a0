"""Heading error of fusion vs compass alone vs gyroscope alone on simulated walks with steel anomalies.

Issue 8's heading targets, measured in one run on the hall plan (``maps/hall.geojson``: 28 steel
columns, plus ``--anomalies`` random dipoles on its walls), phone in the hand, one walk of
``--duration`` s per seed:

1. Heading RMSE per walk (track heading at each step − truth walking direction at mid-step, on
   the map's grid, as :func:`pdr.pipeline.evaluate.evaluate` computes it) for the fused heading causal
   (``FusionConfig(smooth=False)``: what the streaming provider gives) and smoothed (RTS, the
   offline default), the compass alone, and the gyroscope alone started from the true walking
   direction at the start (``initial_heading_deg`` = truth − ``map_north_deg``, reference
   ``given``). Median over seeds; target: fusion ≥ 30 % lower than the compass and the gyroscope.
2. A 20 s disturbance: from ``--disturb-t`` s, a constant field fixed in the world is added to
   both magnetometer streams of a copy of each walk (through the phone's soft iron). ``add``: a
   horizontal ``--disturb-ut`` µT field towards magnetic east (a large steel mass nearby; 50 µT
   moves the Earth's strength and dip past the field check's 12 µT / 12° bands); ``rotate``: the
   Earth's field turned by ``--rotate-deg`` about the vertical (the same strength and dip: no
   field check can see it, only the filter's gate). The header gives the change of strength and
   dip (Earth's field alone, before the steel columns).
   Heading error of the steps inside the stretch (max and RMS vs truth, the undisturbed walk's
   max for the floor set by the steel columns and hand sway; ``Δmax``: the largest change from
   the same pipeline on the undisturbed walk) and of the 20 s after it. Target: fusion within 3°
   through the stretch.

A third table splits off the start: the causal filter has no north until its first accepted
compass measurement (``accuracy_deg`` < 180; the simulated OS hard-iron estimate is ~20 µT off per
axis until its first update at 3–10 s, so the field check refuses the start), and its steps before
that fix carry a heading on an arbitrary north. It gives every heading's RMSE over the steps after
that fix only.

    python bench/bench_heading_sim.py [--seeds 12] [--anomalies 20] [--duration 180] [--per-seed]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time

import numpy as np

MAP = "hall.geojson"


def heading_error_deg(trace, result, map_north_deg: float) -> np.ndarray:
    """Per-step heading error, deg: track − truth walking direction at mid-step, in the track's frame.

    The same rule as :func:`pdr.pipeline.evaluate.evaluate_one` (which scores only ``true``/``grid``
    tracks), also applied to a ``given`` (gyroscope) track, whose frame is the map's grid here.
    """
    from pdr.frames import angle_diff_deg

    truth = np.asarray(trace.truth.series["walk_heading_true_deg"], dtype=float)
    if result.heading_reference in ("grid", "given"):
        truth = truth - map_north_deg
    elif result.heading_reference != "true":
        raise ValueError(f"heading error: expected a grid, true or given track, found {result.heading_reference!r}")
    th = np.degrees(np.interp(result.heading_t_s, trace.truth.t_s, np.unwrap(np.radians(truth))))
    return np.asarray(angle_diff_deg(result.heading_deg, th), dtype=float)


def rms(d: np.ndarray) -> float:
    """Root mean square (nan for no samples)."""
    return float(np.sqrt(np.mean(d * d))) if d.size else float("nan")


def disturbed(trace, t0_s: float, t1_s: float, field_enu_ut: np.ndarray):
    """A copy of ``trace`` with ``field_enu_ut`` (world ENU, µT) added to the magnetometers in [t0, t1].

    The world vector is turned into the device frame with the truth attitude (device → ENU
    quaternions) at each magnetometer sample, then through the phone's soft iron
    W = S⁻¹ (``metadata.extra["soft_iron"]`` = S), as the simulator makes ``m_raw = W b + h``.
    """
    from scipy.spatial.transform import Rotation

    from pdr.trace import MAG, MAG_UNCAL

    tr = trace.truth
    w_soft = np.linalg.inv(np.asarray(trace.metadata.extra["soft_iron"], dtype=float))
    sensors = dict(trace.sensors)
    for name in (MAG, MAG_UNCAL):
        if not trace.has(name):
            continue
        s = trace[name]
        m = (s.t_s >= t0_s) & (s.t_s <= t1_s)
        q = np.column_stack([np.interp(s.t_s[m], tr.t_s, tr.series[k]) for k in ("qx", "qy", "qz", "qw")])
        b_dev = Rotation.from_quat(q).inv().apply(field_enu_ut)  # ENU -> device
        v = np.array(s.values, dtype=float)
        v[m, :3] += b_dev @ w_soft.T
        sensors[name] = dataclasses.replace(s, values=v)
    return dataclasses.replace(trace, sensors=sensors)


def earth_field_enu(trace) -> np.ndarray:
    """The simulated walk's Earth field (WMM at its place and date), ENU µT."""
    e = trace.metadata.extra
    d, i, f = np.radians(float(e["declination_deg"])), np.radians(float(e["inclination_deg"])), float(e["field_ut"])
    return f * np.array([np.cos(i) * np.sin(d), np.cos(i) * np.cos(d), -np.sin(i)])


def first_fix_s(trace, config, floorplan) -> float:
    """Time of the fused heading's first compass fix (``accuracy_deg`` < 180), s, trace clock.

    The pipeline's own heading stage (:func:`pdr.heading.estimate.estimate_heading`) on the motion
    stage's time base and tilt (:func:`pdr.motion.prepare.prepare_motion`, as :func:`pdr.pipeline.run.run_pipeline`).
    """
    from pdr.heading.estimate import estimate_heading
    from pdr.motion.prepare import prepare_motion

    hd = estimate_heading(trace, prepare_motion(trace, config), config, floorplan)
    ok = np.asarray(hd.accuracy_deg) < 180.0
    return float(hd.t_s[int(np.argmax(ok))]) if ok.any() else float("inf")


def field_change(earth_enu: np.ndarray, add_enu: np.ndarray) -> tuple[float, float]:
    """(Δ strength µT, Δ dip deg) of ``earth + add`` against ``earth`` (dip down positive)."""
    def dip(b: np.ndarray) -> float:
        return float(np.degrees(np.arctan2(-b[2], np.hypot(b[0], b[1]))))

    b = earth_enu + add_enu
    return float(np.linalg.norm(b) - np.linalg.norm(earth_enu)), dip(b) - dip(earth_enu)


def _med(v) -> float:
    v = np.asarray(v, dtype=float)
    return float(np.nanmedian(v)) if v.size else float("nan")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=12, help="walks (seeds 0.. ; refused routes skipped)")
    ap.add_argument("--duration", type=float, default=180.0, help="walk length, s")
    ap.add_argument("--anomalies", type=int, default=20, help="random steel dipoles besides the plan's columns")
    ap.add_argument("--moment", type=float, default=60.0, help="mean dipole moment, A·m²")
    ap.add_argument("--carry", default="hand", choices=["hand", "pocket", "swing"])
    ap.add_argument("--disturb-t", type=float, default=60.0, help="start of the 20 s disturbance, s")
    ap.add_argument("--disturb-s", type=float, default=20.0, help="length of the disturbance, s")
    ap.add_argument("--disturb-ut", type=float, default=50.0, help="'add': horizontal field, µT")
    ap.add_argument("--rotate-deg", type=float, default=30.0, help="'rotate': turn of the Earth's field, deg")
    ap.add_argument("--per-seed", action="store_true", help="print a row per walk too")
    a = ap.parse_args(argv)
    if a.seeds < 1:
        print(f"--seeds: expected at least 1, found {a.seeds}", file=sys.stderr)
        return 2
    from pdr.errors import ConfigError
    from pdr.floorplan import load_floorplan
    from pdr.heading.fusion import FusionConfig
    from pdr.pipeline.evaluate import evaluate
    from pdr.pipeline.run import PipelineConfig, run_pipeline
    from pdr.resources import maps_dir
    from pdr.simulate import SimConfig, simulate_walk

    t_start = time.perf_counter()
    fp = load_floorplan(maps_dir() / MAP)
    mn = float(fp.map_north_deg)
    pipes = {
        "fusion causal": PipelineConfig(heading_source="fusion").with_heading(fusion=FusionConfig(smooth=False)),
        "fusion smoothed": PipelineConfig(heading_source="fusion").with_heading(fusion=FusionConfig(smooth=True)),
        "compass": PipelineConfig(heading_source="compass"),
    }
    traces, seeds, refused = [], [], []
    seed = 0
    while len(traces) < a.seeds and seed < 10 * a.seeds:
        cfg = SimConfig(seed=seed, duration_s=a.duration, carry=a.carry, anomalies=a.anomalies,
                        anomaly_moment_am2=a.moment)
        try:
            traces.append(simulate_walk(fp, cfg, map_file=MAP))
            seeds.append(seed)
        except ConfigError:
            refused.append(seed)
        seed += 1

    # --- 1. heading RMSE per walk ---------------------------------------------------------------
    rmse: dict[str, list[float]] = {k: [] for k in [*pipes, "gyro"]}
    bias: dict[str, list[float]] = {k: [] for k in rmse}
    clean: dict[str, list] = {k: [] for k in pipes}  # results on the undisturbed walks
    after_fix: dict[str, list[float]] = {k: [] for k in rmse}
    fixes = []
    for tr in traces:
        fix = first_fix_s(tr, pipes["fusion causal"], fp)
        fixes.append(fix)
        for name, cfg in pipes.items():
            r = run_pipeline(tr, cfg, fp)
            d = heading_error_deg(tr, r, mn)
            ev = evaluate([tr], [r], [fp]).pooled  # the library's own figure: must agree
            if r.heading_reference != "grid" or abs(ev["heading_rms_deg"] - rms(d)) > 1e-9:
                raise RuntimeError(f"{name}: reference {r.heading_reference}, RMS {rms(d)} vs evaluate {ev}")
            rmse[name].append(rms(d))
            bias[name].append(float(np.mean(d)))
            clean[name].append((r, d))
            after_fix[name].append(rms(d[np.asarray(r.heading_t_s) >= fix]))
        t0 = float(tr["accelerometer"].t_s[0])
        h0 = float(np.interp(t0, tr.truth.t_s, np.unwrap(np.radians(tr.truth.series["walk_heading_true_deg"]))))
        init = (np.degrees(h0) - mn) % 360.0
        r = run_pipeline(tr, PipelineConfig(heading_source="gyro", initial_heading_deg=init), fp)
        if r.heading_reference != "given":
            raise RuntimeError(f"gyro: expected reference 'given', found {r.heading_reference!r}")
        d = heading_error_deg(tr, r, mn)
        rmse["gyro"].append(rms(d))
        bias["gyro"].append(float(np.mean(d)))
        after_fix["gyro"].append(rms(d[np.asarray(r.heading_t_s) >= fix]))

    print(f"### Heading RMSE, {len(traces)} simulated walks ({a.carry}, {a.duration:g} s, {MAP}: 28 steel columns "
          f"+ {a.anomalies} dipoles of ~{a.moment:g} A·m²)\n")
    if a.per_seed:
        names = list(rmse)
        print("| seed | " + " | ".join(names) + " | causal first fix s | causal RMSE after it |")
        print("|---:|" + "---:|" * (len(names) + 2))
        for i, sd in enumerate(seeds):
            print(f"| {sd} | " + " | ".join(f"{rmse[k][i]:.2f}" for k in names)
                  + f" | {fixes[i]:.1f} | {after_fix['fusion causal'][i]:.2f} |")
        print()
    print("| heading | median RMSE ° | mean RMSE ° | worst RMSE ° (seed) | median bias ° |")
    print("|---|---:|---:|---:|---:|")
    for k, v in rmse.items():
        w = int(np.nanargmax(v))
        print(f"| {k} | {_med(v):.2f} | {np.mean(v):.2f} | {v[w]:.2f} ({seeds[w]}) | {_med(bias[k]):+.2f} |")
    print("\n| fusion | vs compass (median of ratios) | vs gyro | ratio of medians: compass, gyro | ≥ 30 % lower? |")
    print("|---|---:|---:|---:|---|")
    for k in ("fusion causal", "fusion smoothed"):
        rc = np.asarray(rmse[k]) / np.asarray(rmse["compass"])
        rg = np.asarray(rmse[k]) / np.asarray(rmse["gyro"])
        mc, mg = _med(rmse[k]) / _med(rmse["compass"]), _med(rmse[k]) / _med(rmse["gyro"])
        ok = "yes" if mc <= 0.7 and mg <= 0.7 else "no"
        print(f"| {k} | {_med(rc):.2f} | {_med(rg):.2f} | {mc:.2f}, {mg:.2f} | {ok} |")
    print(f"\n### The same, steps after the causal filter's first compass fix only (median fix at "
          f"{_med(fixes):.1f} s, latest {max(fixes):.1f} s)\n")
    print("| heading | median RMSE ° | worst RMSE ° (seed) | ratio of medians: compass, gyro |")
    print("|---|---:|---:|---:|")
    for k, v in after_fix.items():
        w = int(np.nanargmax(v))
        print(f"| {k} | {_med(v):.2f} | {v[w]:.2f} ({seeds[w]}) | "
              f"{_med(v) / _med(after_fix['compass']):.2f}, {_med(v) / _med(after_fix['gyro']):.2f} |")

    # --- 2. the 20 s disturbance ----------------------------------------------------------------
    lo, hi = a.disturb_t, a.disturb_t + a.disturb_s
    for kind in ("add", "rotate"):
        rows: dict[str, list[tuple[float, ...]]] = {k: [] for k in pipes}
        changes = []
        for i, tr in enumerate(traces):
            if kind == "add":
                b = a.disturb_ut * np.array([np.sin(np.radians(tr.metadata.extra["declination_deg"] + 90.0)),
                                             np.cos(np.radians(tr.metadata.extra["declination_deg"] + 90.0)), 0.0])
            else:
                e = earth_field_enu(tr)
                c, s = np.cos(np.radians(a.rotate_deg)), np.sin(np.radians(a.rotate_deg))
                b = np.array([c * e[0] + s * e[1], -s * e[0] + c * e[1], e[2]]) - e  # clockwise turn
            changes.append(field_change(earth_field_enu(tr), b))
            dtr = disturbed(tr, lo, hi, b)
            for name, cfg in pipes.items():
                r = run_pipeline(dtr, cfg, fp)
                d = heading_error_deg(dtr, r, mn)
                r0, d0 = clean[name][i]
                th = np.asarray(r.heading_t_s)
                inside = (th >= lo) & (th <= hi)
                after = (th > hi) & (th <= hi + a.disturb_s)
                same = len(r) == len(r0) and np.allclose(r.heading_t_s, r0.heading_t_s)
                delta = float(np.max(np.abs(d - d0)[inside])) if same and inside.any() else float("nan")
                rows[name].append((float(np.max(np.abs(d[inside]))) if inside.any() else float("nan"),
                                   rms(d[inside]), delta,
                                   float(np.max(np.abs(d[after]))) if after.any() else float("nan"),
                                   float(np.max(np.abs(d0[inside]))) if same and inside.any() else float("nan")))
        db, dd = np.median(np.asarray(changes), axis=0)
        what = (f"{a.disturb_ut:g} µT horizontal towards magnetic east" if kind == "add"
                else f"Earth's field turned {a.rotate_deg:g}° about the vertical")
        what += f" (strength {db:+.1f} µT, dip {dd:+.1f}°)"
        print(f"\n### 20 s disturbance `{kind}`: {what}, t = {lo:g}–{hi:g} s, {len(traces)} walks\n")
        print("| heading | median max ° | median RMS ° | worst max ° (seed) | undisturbed: median max ° "
              "| median Δmax ° | median max ° next 20 s | walks ≤ 3° max | ≤ 3°? |")
        print("|---|---:|---:|---:|---:|---:|---:|---:|---|")
        for name, v in rows.items():
            m = np.asarray(v)
            w = int(np.nanargmax(m[:, 0]))
            n_ok = int(np.sum(m[:, 0] <= 3.0))
            ok = "yes" if _med(m[:, 0]) <= 3.0 else "no"
            print(f"| {name} | {_med(m[:, 0]):.2f} | {_med(m[:, 1]):.2f} | {m[w, 0]:.2f} ({seeds[w]}) | "
                  f"{_med(m[:, 4]):.2f} | {_med(m[:, 2]):.2f} | {_med(m[:, 3]):.2f} | {n_ok}/{len(m)} | {ok} |")
    extra = f"; simulator refused seeds {refused}" if refused else ""
    print(f"\nseeds {seeds[0]}..{seeds[-1]}{extra}; {time.perf_counter() - t_start:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
