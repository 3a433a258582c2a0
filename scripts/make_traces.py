"""Regenerate the sample walks shipped in traces/ (byte for byte) with pdr.simulate.

Run: ``python scripts/make_traces.py`` (writes traces/*.pdr.zip) or
``python scripts/make_traces.py --check`` (regenerates into a temporary
folder and exits 1 unless every shipped file is byte-identical).

Each walk is a fixed :class:`pdr.simulate.SimConfig` on a map of maps/; the
files are written without the binary cache (CSV only, < 2 MB each).
"""

from __future__ import annotations

import argparse
import filecmp
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: name -> (map in maps/, level or None, SimConfig keyword arguments). The first is the demo's default.
WALKS: dict[str, tuple[str, str | None, dict]] = {
    "hall_hand.pdr.zip": (
        "hall.geojson",
        None,
        dict(
            seed=1,
            duration_s=180.0,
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
        dict(seed=2, duration_s=120.0, carry="pocket", rate_hz=100.0, truth_rate_hz=10.0, stops=1),
    ),
    "museum_swing.pdr.zip": (
        "museum.imdf",
        "G",
        dict(seed=3, duration_s=120.0, carry="swing", rate_hz=50.0, truth_rate_hz=10.0, stops=1),
    ),
    "office_hand_raw.pdr.zip": (
        "office.geojson",
        None,
        dict(
            seed=4,
            duration_s=150.0,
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
    ),  # fmt: skip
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
    return written


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="verify the shipped files instead of writing them")
    a = ap.parse_args()
    if not a.check:
        for p in make(ROOT / "traces"):
            print(f"{p.relative_to(ROOT)}: {p.stat().st_size / 1e6:.2f} MB")
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        bad = [p.name for p in make(Path(tmp)) if not filecmp.cmp(p, ROOT / "traces" / p.name, shallow=False)]
    if bad:
        print(f"differ from traces/: {', '.join(bad)}", file=sys.stderr)
        return 1
    print(f"all {len(WALKS)} sample walks regenerate byte for byte")
    return 0


if __name__ == "__main__":
    sys.exit(main())
