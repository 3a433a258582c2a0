"""Regenerate the sample walks shipped in traces/ with pdr.simulate.

Run: ``python scripts/make_traces.py`` (writes traces/*.pdr.zip) or
``python scripts/make_traces.py --check`` (regenerates into a temporary
folder and exits 1 unless every shipped file holds the same numbers:
:func:`walk_differences`; bytes differ between CPUs in the last place).

Each walk is a fixed :class:`pdr.simulate.SimConfig` on a map of maps/, with
its route written out below (first drawn by ``FloorPlan.random_route``; fixed
here so that the walks do not change when the route planner does); the files
are written without the binary cache (CSV only, < 2 MB each).
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

#: Routes (map metres) of the sample walks.
_ROUTE_HALL_HAND = (
    (40.26, 8.26),
    (35.26, 29.26),
    (33.76, 30.76),
    (26.76, 8.76),
    (20.26, 2.26),
    (24.26, 3.76),
    (19.76, 12.26),
    (6.26, 23.76),
    (25.26, 22.76),
    (26.26, 21.76),
    (32.76, 20.76),
    (49.76, 21.26),
    (50.26, 21.76),
    (48.76, 5.26),
    (12.39, 1.53),
)
_ROUTE_OFFICE_POCKET = (
    (33.26, 3.76),
    (36.26, 7.76),
    (35.76, 8.26),
    (20.76, 8.26),
    (35.76, 8.26),
    (36.26, 7.26),
    (35.76, 4.26),
    (36.26, 7.76),
    (35.76, 8.26),
    (5.26, 8.76),
    (35.76, 8.26),
    (36.26, 7.26),
    (34.76, 2.76),
    (37.76, 3.76),
    (38.26, 7.76),
    (34.76, 8.26),
    (23.16, 8.26),
)
_ROUTE_MUSEUM_SWING = (
    (10.26, -1.24),
    (10.26, -2.24),
    (9.26, -2.74),
    (-11.24, -3.24),
    (1.26, -6.74),
    (2.26, -7.74),
    (0.26, 7.76),
    (-0.24, 8.26),
    (-2.74, 4.26),
    (-9.74, -1.74),
    (-8.24, -4.74),
    (-9.74, -1.74),
    (-5.24, 6.76),
    (-4.74, 6.76),
    (-9.74, -2.24),
    (-7.74, -4.74),
    (-6.74, -4.74),
    (1.26, -2.74),
    (2.76, -1.24),
    (5.76, 0.26),
    (-0.74, 6.76),
    (1.76, -2.74),
    (0.38, -4.12),
)
_ROUTE_OFFICE_HAND_RAW = (
    (41.26, 8.26),
    (22.26, 8.26),
    (35.76, 8.26),
    (38.76, 4.76),
    (35.76, 8.26),
    (4.76, 8.26),
    (35.76, 8.26),
    (38.26, 6.26),
    (35.76, 8.26),
    (1.76, 8.76),
    (7.16, 9.15),
)
#: name -> (map in maps/, level or None, SimConfig keyword arguments). The first is the demo's default.
WALKS: dict[str, tuple[str, str | None, dict]] = {
    "hall_hand.pdr.zip": (
        "hall.geojson",
        None,
        dict(
            seed=1,
            route=_ROUTE_HALL_HAND,
            carry="hand",
            rate_hz=50.0,
            truth_rate_hz=10.0,
            turn_in_place=1.5,
            stops=2,
        ),
    ),
    "office_pocket.pdr.zip": (
        "office.geojson",
        None,
        dict(
            seed=2,
            route=_ROUTE_OFFICE_POCKET,
            carry="pocket",
            rate_hz=100.0,
            truth_rate_hz=10.0,
            stops=1,
        ),
    ),
    "museum_swing.pdr.zip": (
        "museum.imdf",
        "G",
        dict(
            seed=3,
            route=_ROUTE_MUSEUM_SWING,
            carry="swing",
            rate_hz=50.0,
            truth_rate_hz=10.0,
            stops=1,
        ),
    ),
    "office_hand_raw.pdr.zip": (
        "office.geojson",
        None,
        dict(
            seed=4,
            route=_ROUTE_OFFICE_HAND_RAW,
            carry="hand",
            rate_hz=50.0,
            truth_rate_hz=10.0,
            turn_in_place=2.0,
            pitch_deg=45.0,
            roll_deg=20.0,
            hard_iron_ut=(-48.0, -81.0, -292.0),
            anomalies=4,
            os_calibration=False,
        ),
    ),
}


def make(out_dir: Path) -> list[Path]:
    """Write every sample walk into out_dir; returns the paths."""
    from pdr.floorplan import load_floorplan
    from pdr.io.native import write_trace
    from pdr.simulate import SimConfig, simulate_walk

    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for name, (map_name, level, kw) in WALKS.items():
        map_path = ROOT / "maps" / map_name
        fp = load_floorplan(map_path, level=level)
        trace = simulate_walk(fp, SimConfig(**kw), map_file=str(map_path))
        written.append(write_trace(trace, out_dir / name, cache=False))
    (out_dir / VERSIONS_FILE).write_text(json.dumps(generator_versions(), indent=1, sort_keys=True) + "\n")
    return written


VERSIONS_FILE = "GENERATED_WITH.json"


def generator_versions() -> dict[str, str]:
    """The library versions the bytes depend on (numpy's random streams, scipy's filters, shapely's routes)."""
    import numpy
    import scipy
    import shapely

    return {"numpy": numpy.__version__, "scipy": scipy.__version__, "shapely": shapely.__version__}


#: a number as the walks write it: CSV sensor columns rounded to 2–6 decimals, the rest ``repr``
_NUMBER = re.compile(r"-?\d+(?:\.(\d+))?(?:[eE][-+]?\d+)?")
#: rounded numbers of one member that may differ by one unit of their last digit (a last-place difference
#: of the value before rounding, across CPUs, lands on the other side of a rounding edge now and then)
MAX_LAST_DIGIT_FLIPS = 10


def walk_differences(made: Path, shipped: Path) -> list[str]:
    """How two sample-walk archives differ beyond a machine's last place (empty: the same walk).

    Every member must hold the same text around its numbers. A number written in full (more than six
    decimals, or in a JSON member) must agree to 1e-12 relative; a rounded one (1–6 decimals in a CSV
    member) exactly, but for at most :data:`MAX_LAST_DIGIT_FLIPS` per member off by one unit of its last
    digit. A JSON member's ``crc32`` values are not compared (they are the CRCs of those very bytes).
    """
    import zipfile

    out = []
    with zipfile.ZipFile(made) as a, zipfile.ZipFile(shipped) as b:
        if sorted(a.namelist()) != sorted(b.namelist()):
            return [f"{made.name}: members {sorted(a.namelist())} against {sorted(b.namelist())}"]
        for name in a.namelist():
            x, y = a.read(name).decode(), b.read(name).decode()
            if x == y:
                continue
            is_json = name.endswith(".json")
            if is_json:
                x, y = (json.dumps(_drop_key(json.loads(v), "crc32"), sort_keys=True) for v in (x, y))
            (gv, gt, _), (wv, wt, digits) = _numbers(x), _numbers(y)
            if gt != wt or len(gv) != len(wv):
                out.append(f"{made.name}/{name}: the text around the numbers differs")
                continue
            got, want, d = np.array(gv), np.array(wv), np.array(digits)
            rounded = (d >= 1) & (d <= 6) & (not is_json)
            full_bad = ~rounded & (np.abs(got - want) > 1e-12 * np.maximum(np.abs(want), 1.0))
            unit = np.where(rounded, 10.0 ** -np.where(rounded, d, 0), 0.0)
            flips = rounded & (got != want)
            far = flips & (np.abs(got - want) > 1.01 * unit)
            if full_bad.any() or far.any() or flips.sum() > MAX_LAST_DIGIT_FLIPS:
                bad = full_bad | far | flips
                out.append(f"{made.name}/{name}: {int(bad.sum())} numbers differ, e.g. {got[bad][:3]} against "
                           f"{want[bad][:3]}")
    return out


def _drop_key(obj, key: str):  # noqa: ANN001, ANN202
    if isinstance(obj, dict):
        return {k: _drop_key(v, key) for k, v in obj.items() if k != key}
    if isinstance(obj, list):
        return [_drop_key(v, key) for v in obj]
    return obj


def _numbers(text: str) -> tuple[list[float], str, list[int]]:
    """Every number of ``text``, the text with each number cut out, and each number's count of decimals."""
    values, digits = [], []
    for m in _NUMBER.finditer(text):
        values.append(float(m.group(0)))
        digits.append(-1 if "e" in m.group(0).lower() else len(m.group(1) or ""))
    return values, _NUMBER.sub("#", text), digits


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="verify the shipped files instead of writing them")
    a = ap.parse_args()
    if not a.check:
        for p in make(ROOT / "traces"):
            print(f"{p.relative_to(ROOT)}: {p.stat().st_size / 1e6:.2f} MB")
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        bad = [d for p in make(Path(tmp)) for d in walk_differences(p, ROOT / "traces" / p.name)]
    if bad:
        print("differ from traces/:\n  " + "\n  ".join(bad), file=sys.stderr)
        return 1
    print(f"all {len(WALKS)} sample walks regenerate with the same numbers")
    return 0


if __name__ == "__main__":
    sys.exit(main())
