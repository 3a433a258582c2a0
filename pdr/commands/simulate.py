"""``pdr simulate``: a synthetic walk on a floor plan, with dense ground truth, in the own format."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from pdr.commands._common import say
from pdr.errors import ConfigError

HELP = "a synthetic walk with ground truth (sensors + dense truth), written as TRACE.pdr.zip"
#: What ``pdr simulate --help`` says about the limits (pdr/simulate/config.py has the numbers).
EPILOG = ("limits: a walk has at most {samples:,} samples per stream (its length in s × the higher of --rate-hz "
          "and --truth-rate-hz: about 1 h at 200 Hz, 2 h at 100 Hz, 8 h at 25 Hz; under 2 GB of memory); a --route "
          "is at most {km:g} km long, {points:,} points, within ±{coord:,.0f} m; a longer walk is refused before "
          "it is built")


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``pdr simulate``."""
    from pdr.simulate.config import MAX_ROUTE_COORD_M, MAX_ROUTE_M, MAX_ROUTE_POINTS, MAX_SAMPLES

    p.epilog = EPILOG.format(samples=MAX_SAMPLES, km=MAX_ROUTE_M / 1000, points=MAX_ROUTE_POINTS,
                             coord=MAX_ROUTE_COORD_M)
    p.add_argument(
        "--map", metavar="MAP", help="floor plan walked on (default: open space; then --route is needed)"
    )
    p.add_argument("--level", metavar="L", help="level of a multi-level plan")
    p.add_argument(
        "--levels", metavar="A,B[,C...]",
        help="walk over several levels of the plan in this order, climbing the stairs that join each to the next "
             "(e.g. G,1 or G,1,G: up and back down); adds a barometer (pressure, hPa, 25 Hz) and the truth floor "
             "(the level's ordinal); not with --level or --route",
    )
    p.add_argument("--floor-height-m", type=float, default=4.0, help="with --levels: height of one floor, m (4)")
    p.add_argument(
        "--waypoints", type=int, default=2, help="with --levels: random points visited on each level (2)"
    )
    p.add_argument("--out", metavar="TRACE", required=True, help="output file, *.pdr.zip")
    p.add_argument("--seed", type=int, default=0, help="random seed; the same seed writes the same bytes (0)")
    p.add_argument("--route", metavar="X,Y;X,Y...", help="waypoints in map metres, at most 100 km in all (default: a random walk)")
    p.add_argument("--duration-s", type=float, default=120.0, help="length of a random walk, 5 s to 24 h, within the sample limit below (120)")
    p.add_argument("--carry", default="hand", help="hand | pocket | swing (hand)")
    p.add_argument("--rate-hz", type=float, default=100.0, help="sensor rate, 25-200 Hz (100); with the length, within the sample limit below")
    p.add_argument("--truth-rate-hz", type=float, help="rate of the dense truth (default: the sensor rate)")
    p.add_argument(
        "--turn-in-place", type=float, default=0.0, metavar="N", help="full turns in place first (0)"
    )
    p.add_argument(
        "--calibration-motion", type=float, default=0.0, metavar="S",
        help="seconds of a figure-eight calibration motion (~5 rad/s, standing) before walking (0)",
    )
    p.add_argument("--stops", type=int, default=1, help="pauses at route corners (1)")
    p.add_argument("--stop-s", type=float, default=3.0, help="length of each pause, s (3)")
    p.add_argument("--step-hz", type=float, default=1.8, help="mean step frequency, Hz (1.8)")
    p.add_argument("--stride-m", type=float, default=0.70, help="mean stride, m (0.70)")
    p.add_argument("--pitch-deg", type=float, default=30.0, help="hand carry: pitch, deg (30; 90 = upright)")
    p.add_argument("--roll-deg", type=float, default=0.0, help="hand carry: roll, deg (0)")
    p.add_argument("--sway-deg", type=float, default=3.0, help="hand sway scale, deg (3)")
    p.add_argument("--hard-iron", metavar="X,Y,Z", help="phone hard iron, µT (default: drawn from the seed)")
    p.add_argument("--soft-iron", metavar="9 VALUES", help="distortion W row by row, m_raw = W b + h")
    p.add_argument(
        "--anomalies", type=int, default=0, metavar="N", help="extra steel-column dipoles on walls (0)"
    )
    p.add_argument("--anomaly-moment", type=float, default=60.0, help="mean dipole moment, A·m² (60)")
    p.add_argument("--lat-deg", type=float, help="place (default: the plan's origin, else Seoul)")
    p.add_argument("--lon-deg", type=float)
    p.add_argument("--start-utc", default="2026-03-02T09:00:00+00:00", help="start time (WMM epoch)")
    p.add_argument("--no-os-calibration", action="store_true", help="raw magnetometer only (no OS estimate)")
    p.add_argument("--noise-free", action="store_true", help="no sensor errors, jitter, iron or sway")


def _floats(text: str, n: int | None, option: str) -> tuple[float, ...]:
    try:
        vals = tuple(float(v) for v in text.replace(" ", "").split(","))
    except ValueError:
        raise ConfigError(f"{option}: expected comma-separated numbers, found {text!r}") from None
    if n is not None and len(vals) != n:
        raise ConfigError(f"{option}: expected {n} comma-separated numbers, found {len(vals)} in {text!r}")
    return vals


def parse_route(text: str) -> tuple[tuple[float, float], ...]:
    """``"x,y;x,y;..."`` (metres) -> waypoints; ConfigError naming the bad point."""
    pts = []
    for i, part in enumerate(p for p in text.split(";") if p.strip()):
        try:
            x, y = _floats(part, 2, "--route")
        except ConfigError:
            raise ConfigError(
                f"--route: point {i + 1}: expected x,y in metres, found {part.strip()!r}"
            ) from None
        pts.append((x, y))
    if len(pts) < 2:
        raise ConfigError(f"--route: expected at least two points x,y;x,y, found {len(pts)}")
    return tuple(pts)


def config_from_args(args: argparse.Namespace):
    """The :class:`~pdr.simulate.SimConfig` of the command-line options."""
    from pdr.simulate import SimConfig

    soft = None
    if args.soft_iron:
        v = _floats(args.soft_iron, 9, "--soft-iron")
        soft = (v[0:3], v[3:6], v[6:9])
    if (args.lat_deg is None) != (args.lon_deg is None):
        raise ConfigError("--lat-deg/--lon-deg: expected both or neither")
    kw = dict(
        seed=args.seed,
        route=parse_route(args.route) if args.route else None,
        duration_s=args.duration_s,
        carry=args.carry,
        rate_hz=args.rate_hz,
        truth_rate_hz=args.truth_rate_hz,
        turn_in_place=args.turn_in_place,
        calibration_motion_s=args.calibration_motion,
        stops=args.stops,
        stop_s=args.stop_s,
        step_hz=args.step_hz,
        stride_m=args.stride_m,
        pitch_deg=args.pitch_deg,
        roll_deg=args.roll_deg,
        sway_deg=args.sway_deg,
        hard_iron_ut=_floats(args.hard_iron, 3, "--hard-iron") if args.hard_iron else None,
        soft_iron=soft,
        anomalies=args.anomalies,
        anomaly_moment_am2=args.anomaly_moment,
        lat_deg=args.lat_deg,
        lon_deg=args.lon_deg,
        start_utc=args.start_utc,
        os_calibration=not args.no_os_calibration,
    )
    if args.noise_free:
        given = {k: v for k, v in kw.items() if not (k in ("hard_iron_ut", "soft_iron") and v is None)}
        return SimConfig.ideal(**given)
    return SimConfig(**kw)


def _write(trace: Any, out: Path, inputs: list) -> None:
    """``write_trace`` into a private temporary folder, then renamed over ``out`` (:func:`pdr.safe_files.output_path`)."""
    from pdr.io.native import write_trace
    from pdr.safe_files import output_path

    with output_path(out, inputs, "--out") as tmp:
        write_trace(trace, tmp)


def run(args: argparse.Namespace) -> int:
    """Simulate a walk and write it, with its ground truth, in the own format."""
    from pdr.simulate import simulate_walk

    out = Path(args.out)
    if not out.name.endswith(".pdr.zip"):
        raise ConfigError(f"--out {args.out}: expected a file name ending in .pdr.zip (the own format)")
    from pdr.commands._common import check_outputs

    check_outputs([("--out", args.out)], [args.map])
    cfg = config_from_args(args)
    if args.levels is not None:
        return _run_levels(args, cfg, out)
    fp = None
    if args.map:
        from pdr.floorplan import load_floorplan

        fp = load_floorplan(args.map, level=args.level)
    elif cfg.route is None:
        raise ConfigError(
            "simulate: expected --map MAP (a random walk on it) or --route X,Y;X,Y (open space)"
        )
    trace = simulate_walk(fp, cfg, map_file=args.map)
    _write(trace, out, [args.map])
    tr = trace.truth
    say(f"wrote {out}: {trace.duration_s:.1f} s, {tr.events['step_t_s'].size} steps, "
        f"{trace.metadata.extra['distance_m']:.1f} m, carry {cfg.carry}, {cfg.rate_hz:g} Hz, seed {cfg.seed}")
    return 0


def _run_levels(args: argparse.Namespace, cfg, out: Path) -> int:  # noqa: ANN001
    """``--levels``: a walk over several levels joined by stairs, with a barometer."""
    from pdr.floorplan import load_venue
    from pdr.simulate import LevelWalk, simulate_levels_walk

    if not args.map:
        raise ConfigError("simulate: --levels needs --map MAP (a plan with several levels)")
    if args.level is not None or cfg.route is not None:
        raise ConfigError("simulate: --levels walks its own levels and routes: expected no --level or --route with it")
    names = tuple(v.strip() for v in args.levels.split(",") if v.strip())
    walk = LevelWalk(names, floor_height_m=args.floor_height_m, waypoints=args.waypoints)
    venue = load_venue(args.map, warn=lambda w: say(f"warning: {w}"))
    trace = simulate_levels_walk(venue, walk, cfg, map_file=args.map)
    _write(trace, out, [args.map])
    tr = trace.truth
    say(f"wrote {out}: {trace.duration_s:.1f} s, {tr.events['step_t_s'].size} steps, "
        f"{trace.metadata.extra['distance_m']:.1f} m over levels {' -> '.join(names)} (stairs, "
        f"{walk.floor_height_m:g} m floors), pressure at {walk.pressure_rate_hz:g} Hz, carry {cfg.carry}, "
        f"{cfg.rate_hz:g} Hz, seed {cfg.seed}")
    return 0
