"""Method ``gyro-hard-iron`` on simulated data: error of h (µT) and speed of the fit.

- pdr.calibration.simulate turns in place (Table 2 attitude, 1° wobble) and 3-D tumbles, seeds 0-4,
  with and without soft iron (ratio 1.3): |error| per axis of h, refusals and why;
- the shipped sample walks traces/office_hand_raw.pdr.zip and traces/hall_hand.pdr.zip (true h in
  metadata.extra["hard_iron_ut"]): error of h per axis, against the sphere / auto fits of the same walk;
- the fit's time on 10,000 samples (median of 20 runs).

Run: /work/venv/bin/python bench/bench_calibration_gyro.py
"""

from __future__ import annotations

import time

import numpy as np

from pdr.calibration import Tolerances, fit_calibration, simulate_turn_in_place
from pdr.calibration.from_trace import calibrate_trace
from pdr.calibration.gyro import fit_gyro_hard_iron
from pdr.errors import CalibrationError
from pdr.io import read_trace
from pdr.resources import traces_dir

ANY = Tolerances(accept_any_field=True)


def simulated() -> None:
    print("simulate_turn_in_place, gyro-hard-iron (field checks off), error of h = fitted − true, µT")
    for tumble in (False, True):
        for soft in (None, 1.3):
            errs, refused = [], []
            for seed in range(5):
                sim = simulate_turn_in_place(seed=seed, tumble=tumble, soft_iron=soft)
                try:
                    cal = fit_calibration(sim.mag_ut, sim.acc_mps2, method="gyro-hard-iron", expected=sim.expected,
                                          tolerances=ANY, gyro_radps=sim.gyro_radps, t_s=sim.t_s)
                    errs.append(cal.hard_iron_ut - sim.hard_iron_ut)
                except CalibrationError as e:
                    refused.append(str(e).split(": ", 1)[1][:90])
                    f = fit_gyro_hard_iron(sim.t_s, sim.mag_ut, sim.gyro_radps)
                    refused[-1] += f" [fit anyway: error {np.round(f.hard_iron_ut - sim.hard_iron_ut, 1)}]"
            kind = "tumble" if tumble else "turn in place"
            line = f"  {kind:<14} soft iron {str(soft):<5}: fitted {len(errs)}/5"
            if errs:
                e = np.abs(np.array(errs))
                line += f"; max |error| per axis {np.round(e.max(axis=0), 2)}, median {np.round(np.median(e, axis=0), 2)}"
            print(line)
            for r in refused[:2]:
                print(f"      refused: {r}")


def walks() -> None:
    print("sample walks: error of h = fitted − true (metadata.extra['hard_iron_ut']), µT")
    for name in ("office_hand_raw.pdr.zip", "hall_hand.pdr.zip"):
        tr = read_trace(traces_dir() / name)
        h = np.asarray(tr.metadata.extra["hard_iron_ut"])
        for method in ("gyro-hard-iron", "sphere", "auto"):
            try:
                cal, _ = calibrate_trace(tr, method=method, tolerances=ANY)
                q = cal.quality
                extra = ""
                if q.gyro_scale is not None:
                    extra = f"; ±1σ {np.round(q.hard_iron_sigma_ut, 2)}, k {q.gyro_scale:.3f}, {q.gyro_turned_deg:.0f}° turned"
                print(f"  {name:<26}{method:<16}({cal.method}) error {np.round(cal.hard_iron_ut - h, 2)}{extra}")
            except CalibrationError as e:
                print(f"  {name:<26}{method:<16}refused: {str(e).split(': ', 1)[1][:100]}")


def speed() -> None:
    sim = simulate_turn_in_place(seed=0, tumble=True, duration_s=50.0, rate_hz=200.0, soft_iron=None)
    t, m, g = sim.t_s, sim.mag_ut, sim.gyro_radps
    assert t.size == 10000
    fit_gyro_hard_iron(t, m, g)
    runs = []
    for _ in range(20):
        t0 = time.perf_counter()
        fit_gyro_hard_iron(t, m, g)
        runs.append(time.perf_counter() - t0)
    full = []
    for _ in range(20):
        t0 = time.perf_counter()
        fit_calibration(m, sim.acc_mps2, method="gyro-hard-iron", expected=sim.expected, gyro_radps=g, t_s=t)
        full.append(time.perf_counter() - t0)
    print(f"speed, 10,000 samples: fit_gyro_hard_iron {np.median(runs) * 1e3:.1f} ms (median of 20); "
          f"fit_calibration(method='gyro-hard-iron') with its quality {np.median(full) * 1e3:.1f} ms")


if __name__ == "__main__":
    simulated()
    walks()
    speed()
