"""Compile pdr's heading step once, into numba's cache: the batch run and the streaming provider.

The test suite runs this once before its workers start (``tests/conftest.py``): with an empty cache
(a fresh install) every worker and every ``python -m pdr`` the tests start would otherwise compile
the same functions at the same time (~25 s of CPU each on this machine). A user never needs it: the
first run compiles and caches by itself.

    python scripts/warm_compile.py
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

TRACE = Path(__file__).resolve().parents[1] / "traces" / "hall_hand.pdr.zip"


def warm() -> float:
    """Run the pipeline on the sample hall walk and the provider on 4 s of a synthetic turn; seconds taken."""
    t0 = time.perf_counter()
    from pdr import HeadingProvider, read_trace, run_pipeline

    run_pipeline(read_trace(TRACE))
    p = HeadingProvider()
    for i in range(400):
        t = i / 100.0
        yaw = 0.5 * t
        p.update(t, acc=(0.0, 0.0, 9.81), gyro=(0.0, 0.0, 0.5),
                 mag=(20.0 * math.cos(yaw), -20.0 * math.sin(yaw), -40.0))
    return time.perf_counter() - t0


if __name__ == "__main__":
    np.seterr(all="ignore")
    print(f"warm_compile: heading step compiled or loaded in {warm():.1f} s")
