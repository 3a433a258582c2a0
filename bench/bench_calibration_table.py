"""Method × tilt table on simulated turns in place (the paper's Table 2 conditions).

Each method is fitted to one turn in place held at the calibration tilt (pitch 45°,
roll 30° at 40–45 µT / roll 45° at 60–65 µT; 1° hand wobble; hard iron 300 µT,
soft iron axis ratio 1.3 rotated 30°, noise 0.5 µT and 0.05 m/s²) — the ellipsoid
to one 3-D tumble instead — and scored on fresh turns (other seeds, same phone)
at other tilts. Heading = Android getOrientation device heading, RMSE in degrees
with no offset removed, the magnetometer low-passed at 2 Hz (tests/_calib_helpers.py);
the "raw" column scores unsmoothed samples at the calibration tilt (noise floor
σ/H ≈ 1.1° at place 1, 0.8° at place 2).

Run: /work/venv/bin/python bench/bench_calibration_table.py [--seeds 3]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from _calib_helpers import gravity, heading_rmse_deg  # noqa: E402

from pdr.calibration import Tolerances, fit_calibration, simulate_turn_in_place  # noqa: E402
from pdr.errors import CalibrationError  # noqa: E402

PLACES = {
    "place 1 (40-45 µT, p45 r30)": dict(field_ut=(40.0, 45.0), pitch_deg=45.0, roll_deg=30.0),
    "place 2 (60-65 µT, p45 r45)": dict(field_ut=(60.0, 65.0), pitch_deg=45.0, roll_deg=45.0),
}
TILTS = [(0.0, 0.0), (15.0, 10.0), (30.0, 20.0), (45.0, 30.0), (45.0, 45.0), (60.0, 40.0)]
METHODS = ["none", "paper-hard-iron", "paper-sensor", "paper-hv", "conic2d", "sphere", "auto", "ellipsoid"]


def one_place(cond: dict, seeds: int, wobble: float) -> dict[str, list[list[float]]]:
    res: dict[str, list[list[float]]] = {m: [] for m in METHODS}
    raw: dict[str, list[float]] = {m: [] for m in METHODS}
    for seed in range(seeds):
        cal_turn = simulate_turn_in_place(seed=seed, wobble_deg=wobble, **cond)
        tumble = simulate_turn_in_place(seed=seed, tumble=True, hard_iron_ut=cal_turn.hard_iron_ut,
                                        soft_iron=cal_turn.soft_iron_distortion, field_ut=cal_turn.expected.total_ut,
                                        dip_deg=cal_turn.expected.dip_deg)
        tests = [simulate_turn_in_place(seed=1000 + 10 * seed + i, pitch_deg=p, roll_deg=r, wobble_deg=wobble,
                                        hard_iron_ut=cal_turn.hard_iron_ut, soft_iron=cal_turn.soft_iron_distortion,
                                        field_ut=cal_turn.expected.total_ut, dip_deg=cal_turn.expected.dip_deg,
                                        n_turns=1)
                 for i, (p, r) in enumerate(TILTS)]
        for m in METHODS:
            src = tumble if m == "ellipsoid" else cal_turn
            try:
                cal = fit_calibration(src.mag_ut, gravity(src), method=m, expected=src.expected,
                                      tolerances=Tolerances(accept_any_field=True))
            except CalibrationError as e:
                print(f"  {m}: {e}")
                res[m].append([np.nan] * len(TILTS))
                continue
            res[m].append([heading_rmse_deg(cal, t) for t in tests])
            raw[m].append(heading_rmse_deg(cal, cal_turn, smooth_hz=None))
    return res, raw


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=3)
    args = ap.parse_args()
    for wobble in (1.0, 0.0, 2.0):
        print(f"\n=== hand wobble {wobble:g}°, mean over {args.seeds} seeds; heading RMSE (deg), no offset removed ===")
        for name, cond in PLACES.items():
            res, raw = one_place(cond, args.seeds, wobble)
            cal_tilt = (cond["pitch_deg"], cond["roll_deg"])
            hdr = "".join(f"  p{p:>2.0f}/r{r:<2.0f}{'*' if (p, r) == cal_tilt else ' '}" for p, r in TILTS)
            print(f"\n{name}   (* = calibration tilt; ellipsoid fitted to a tumble)")
            print(f"{'method':<16}{hdr}   raw@cal")
            for m in METHODS:
                row = np.nanmean(np.array(res[m]), axis=0)
                rawv = np.nanmean(raw[m]) if raw[m] else np.nan
                print(f"{m:<16}" + "".join(f"{v:10.2f}" for v in row) + f"{rawv:10.2f}")
            if wobble == 1.0:
                i_cal = TILTS.index(cal_tilt)
                a = np.nanmean(np.array(res["paper-hv"]), axis=0)
                b = np.nanmean(np.array(res["paper-sensor"]), axis=0)
                best = min(a[i_cal], b[i_cal])
                worst_a = max(v for i, v in enumerate(a) if i != i_cal)
                print(f"-> better paper pipeline at its tilt: {best:.2f}° (target ≤ 1.5); paper-hv away from it: "
                      f"up to {worst_a:.1f}° (degrades by {worst_a - a[i_cal]:.1f}°); ellipsoid worst over tilts: "
                      f"{np.nanmax(np.nanmean(np.array(res['ellipsoid']), axis=0)):.2f}° (target ≤ 0.5)")


if __name__ == "__main__":
    main()
