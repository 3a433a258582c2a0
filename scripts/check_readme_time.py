"""The README's test-suite time against the time CI measured: ``python scripts/check_readme_time.py SECONDS``.

The README says "The second runs the test suite (A–B minutes on 2 cores ...)". CI prints both and
fails when the measured time is over twice B (a suite that has grown past what the README tells a
new user); a time under A is reported only (a faster machine).
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"
CLAIM = re.compile(r"runs the test suite \((\d+)[–-](\d+) minutes on 2 cores")


def main(argv: list[str]) -> int:
    text = " ".join(README.read_text(encoding="utf-8").split())
    m = CLAIM.search(text)
    if m is None:
        print("ci: README.md: expected 'runs the test suite (A–B minutes on 2 cores', found none", file=sys.stderr)
        return 1
    lo, hi = int(m.group(1)), int(m.group(2))
    took_min = float(argv[0]) / 60.0
    print(f"ci: the test suite took {took_min:.1f} min; README.md says {lo}–{hi} min on 2 cores", file=sys.stderr)
    if took_min > 2 * hi:
        print(f"ci: the suite takes over twice the README's {hi} min: fix the suite or the README", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
