"""Long property run of the readers: corrupted real and fixture recordings (hypothesis).

Every case corrupts one source (truncate, shuffle lines, insert NaN/inf,
garbage bytes, swap units, delete or duplicate a line; see
tests/_io_fuzz.py) and reads it with ``pdr.io.read_trace``. The readers
must raise only ``TraceError`` or succeed (with warnings).

Usage: ``python bench/fuzz_readers.py [N]`` (default 1000 examples).
Prints counts per outcome and exits 1 when any other exception occurred.
"""

from __future__ import annotations

import collections
import sys
import tempfile
import time
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from _io_fuzz import OPS, make_case, sources  # noqa: E402
from conftest import SHARED_DATA  # noqa: E402
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from pdr.errors import TraceError  # noqa: E402
from pdr.io import read_trace  # noqa: E402


def main(n: int) -> int:
    src = sources(SHARED_DATA if SHARED_DATA.is_dir() else None)
    outcome: collections.Counter[str] = collections.Counter()
    by_op: collections.Counter[tuple[str, str]] = collections.Counter()
    bugs: list[str] = []

    @settings(max_examples=n, deadline=None, database=None, suppress_health_check=list(HealthCheck))
    @given(name=st.sampled_from(sorted(src)), op=st.sampled_from(OPS), seed=st.integers(0, 2**32 - 1))
    def case(name: str, op: str, seed: int) -> None:
        with tempfile.TemporaryDirectory() as d:
            p = make_case(src[name], op, seed, Path(d))
            try:
                tr = read_trace(p)
                res = "ok+warnings" if tr.warnings else "ok"
            except TraceError:
                res = "TraceError"
            except Exception:  # noqa: BLE001 - what this run is looking for
                res = "OTHER"
                bugs.append(f"{name} {op} seed={seed}:\n{traceback.format_exc()}")
            outcome[res] += 1
            by_op[(op, res)] += 1

    t0 = time.perf_counter()
    case()
    dt = time.perf_counter() - t0
    total = sum(outcome.values())
    print(f"sources: {', '.join(sorted(src))}")
    print(f"examples: {total} in {dt:.1f} s")
    for k in ("ok", "ok+warnings", "TraceError", "OTHER"):
        print(f"  {k:12s} {outcome[k]}")
    print("per corruption (ok / ok+warnings / TraceError / OTHER):")
    for op in OPS:
        print(f"  {op:12s} " + " / ".join(str(by_op[(op, k)]) for k in ("ok", "ok+warnings", "TraceError", "OTHER")))
    for b in bugs[:5]:
        print(b)
    print(f"non-TraceError exceptions: {outcome['OTHER']} over {total} examples")
    return 1 if outcome["OTHER"] else 0


if __name__ == "__main__":
    sys.exit(main(int(sys.argv[1]) if len(sys.argv) > 1 else 1000))
