"""Compile pdr's heading step once, into numba's cache: the batch run and the streaming provider.

The test suite runs this before its workers start (``tests/conftest.py``), its two parts side by
side (``batch`` and ``provider``, about 50 s of CPU each on this machine): with an empty cache (a
fresh install) every worker and every ``python -m pdr`` the tests start would otherwise compile the
same functions at the same time. A user never needs it: the first run compiles and caches by itself.

    python scripts/warm_compile.py [batch|provider]     (both, one after the other, when none is named)
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

#: a sample walk with a raw magnetometer (the batch loop with the hard-iron refinement compiled in)
TRACE = Path(__file__).resolve().parents[1] / "traces" / "hall_hand.pdr.zip"


PARTS = ("batch", "provider")


def warm(parts: tuple[str, ...] = PARTS) -> float:
    """``batch``: the pipeline on the sample walk, the batch with and without a raw magnetometer, the
    stages' own objects; ``provider``: the provider on a turn. Returns s."""
    t0 = time.perf_counter()
    t = np.arange(400) / 100.0
    yaw = 0.5 * t
    acc = np.tile([0.0, 0.0, 9.81], (t.size, 1))
    gyro = np.tile([0.0, 0.0, 0.5], (t.size, 1))
    mag = np.stack([20.0 * np.cos(yaw), -20.0 * np.sin(yaw), np.full(t.size, -40.0)], axis=1)
    if "batch" in parts:
        from pdr import read_trace, run_pipeline
        from pdr.heading.batch import replay_heading

        run_pipeline(read_trace(TRACE))
        replay_heading((t, acc), (t, gyro), (t, mag), smooth=True)  # the loop without the refinement
        replay_heading((t, acc), (t, gyro), None, (t, mag + [5.0, -3.0, 2.0]))  # and with it (a raw magnetometer)
        _stages_one_call_at_a_time(t, acc, gyro, mag)  # here: the two parts then take about as long
    if "provider" in parts:
        from pdr import HeadingProvider

        p = HeadingProvider()
        for i in range(t.size):
            p.update(float(t[i]), acc=tuple(acc[i]), gyro=tuple(gyro[i]), mag=tuple(mag[i]))
    return time.perf_counter() - t0


def _stages_one_call_at_a_time(t, acc, gyro, mag) -> None:  # noqa: ANN001
    """The stages' own objects, each called from Python (their entry points compile apart from the loop's)."""
    from pdr.calibration.online import HardIronRefiner
    from pdr.heading.fusion import HeadingFilter
    from pdr.motion.attitude import GyroBias, TiltFilter

    tilt, bias, kf = TiltFilter(), GyroBias(), HeadingFilter()
    refiner = HardIronRefiner(prior_hard_iron_ut=(1.0, 2.0, 3.0))
    for i in range(t.size):
        tilt.correct(float(t[i]), *acc[i])
        tilt.predict(float(t[i]), *gyro[i])
        bias.correct(float(t[i]), *gyro[i])
        refiner.update(float(t[i]), mag[i], gyro[i])
        if i % 50 == 0:
            kf.predict(0.01, 0.5)
            kf.update(0.0, 0.01, 0.5)


if __name__ == "__main__":
    np.seterr(all="ignore")
    named = tuple(a for a in sys.argv[1:] if a in PARTS)
    if len(named) != len(sys.argv) - 1:
        sys.exit(f"warm_compile: expected parts among {', '.join(PARTS)}, got {' '.join(sys.argv[1:])}")
    print(f"warm_compile: heading step ({', '.join(named or PARTS)}) compiled or loaded in {warm(named or PARTS):.1f} s")
