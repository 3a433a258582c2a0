"""``pdr calibrate TRACE... --out CAL.json``: fit a magnetometer calibration to a recording (a turn in place).

Several recordings (files, folders, globs) write one ``NAME.cal.json`` each into the folder
``--out``, one summary line each; a recording that cannot be calibrated is listed at the end.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from pdr.commands._common import dumps_json

HELP = "fit a magnetometer calibration (hard/soft iron) to a recording; write CAL.json"

_METHODS = ("none", "os", "paper-hard-iron", "paper-hv", "paper-sensor", "conic2d", "sphere", "ellipsoid",
            "gyro-hard-iron", "auto")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``pdr calibrate``."""
    parser.add_argument("traces", nargs="+", metavar="TRACE_OR_DIR",
                        help="recordings (any format pdr reads): files, folders (searched recursively) or globs")
    parser.add_argument("--out", required=True, metavar="CAL.json",
                        help="where to write the calibration; with several recordings a folder, one NAME.cal.json "
                             "each")
    from pdr.commands._inputs import add_format_argument

    add_format_argument(parser)
    from pdr.commands._inputs import CALIBRATION_METHOD_MEANINGS, choices_help

    parser.add_argument("--method", choices=_METHODS, default="auto",
                        help=choices_help("fit", CALIBRATION_METHOD_MEANINGS, _METHODS, "auto"))
    parser.add_argument("--t0", type=float, default=None, metavar="S",
                        help="fit on the window from here, s from the first sample (default: the data made for "
                             "the method: a tumble for 3-D fits, a flat turn for the paper's 2-D fits, else the walk)")
    parser.add_argument("--t1", type=float, default=None, metavar="S", help="end of that window, s from the first sample")
    parser.add_argument("--calibration-window", metavar="T0:T1", help="the same window as --t0 T0 --t1 T1")
    parser.add_argument("--field-reference", choices=("self", "wmm"), default="self",
                        help="self (default): the fit is judged by its own consistency and the World Magnetic Model "
                             "only warns; wmm: the model's strength and dip gate it (--field-tolerance, --dip-tolerance)")
    parser.add_argument("--plot", metavar="FIG.png", help="draw the paper's Fig. 5 panels (loci and azimuth); with "
                        "several recordings a folder, one NAME.png each")
    parser.add_argument("--lat", type=float, default=None, help="latitude of the recording (deg) if the trace lacks it")
    parser.add_argument("--lon", type=float, default=None, help="longitude (deg)")
    parser.add_argument("--expected-field", type=float, default=None, metavar="UT",
                        help="judge against this total field (µT) instead of the World Magnetic Model")
    parser.add_argument("--expected-dip", type=float, default=None, metavar="DEG", help="with --expected-field")
    parser.add_argument("--field-tolerance", type=float, default=10.0, metavar="PCT",
                        help="accepted field deviation from the expected, %% (default 10)")
    parser.add_argument("--dip-tolerance", type=float, default=5.0, metavar="DEG",
                        help="accepted dip deviation, degrees (default 5)")
    parser.add_argument("--max-residual", type=float, default=8.0, metavar="PCT",
                        help="largest RMS residual of |m_cal|, %% of the field (default 8)")
    parser.add_argument("--min-coverage", type=float, default=60.0, metavar="PCT",
                        help="least part of the heading circle a 2-D fit needs, %% (default 60)")
    parser.add_argument("--accept-any-field", action="store_true",
                        help="write the fit even when it disagrees with the expected field (quality says so)")
    parser.add_argument("--calibrated-mag", action="store_true",
                        help="fit the OS-calibrated magnetometer even when the raw one is present")
    parser.add_argument("--gravity-cutoff", type=float, default=1.0, metavar="HZ",
                        help="low-pass cut-off of the accelerometer for tilt (default 1 Hz)")


def run(args: argparse.Namespace) -> int:
    """Fit, judge, write CAL.json (and the figure); print a one-line summary."""
    from pdr.calibration import ExpectedField, Tolerances
    from pdr.errors import ConfigError

    for name, v, lo, hi in (("--field-tolerance", args.field_tolerance, 0, 1000), ("--dip-tolerance",
                            args.dip_tolerance, 0, 90), ("--max-residual", args.max_residual, 0, 1000),
                            ("--min-coverage", args.min_coverage, 0, 100)):
        if not (lo <= v <= hi):
            raise ConfigError(f"{name}: expected {lo}..{hi}, found {v}")
    # open-interval options (NaN fails every comparison, so it is refused too)
    for name, v, lo, hi, unit in (("--gravity-cutoff", args.gravity_cutoff, 0, 10, "Hz"),
                                  ("--expected-field", args.expected_field, 0, 1000, "µT"),
                                  ("--expected-dip", args.expected_dip, -90, 90, "deg")):
        if v is not None and not (lo < v <= hi or (name == "--expected-dip" and v == lo)):
            raise ConfigError(f"{name}: expected a number in ({lo}, {hi}] {unit}, found {v}")
    if (args.lat is None) != (args.lon is None):
        raise ConfigError("--lat and --lon go together")
    if args.expected_dip is not None and args.expected_field is None:
        raise ConfigError("--expected-dip needs --expected-field")
    from pdr.commands._batch import window_arg
    from pdr.commands._common import check_outputs
    from pdr.commands._inputs import each_recording, expand_recording_paths, outputs_for

    window = window_arg(args.calibration_window)
    if window is not None and (args.t0 is not None or args.t1 is not None):
        raise ConfigError("--calibration-window and --t0/--t1: expected one of them, found both")
    for name, v in (("--t0", args.t0), ("--t1", args.t1)):
        if v is not None and not (v == v and abs(v) < 1e9):
            raise ConfigError(f"{name}: expected a finite number of seconds, found {v}")
    if args.plot and Path(args.plot).suffix and not Path(args.plot).is_dir():
        from pdr.view.plots import check_figure_path

        check_figure_path(args.plot, "--plot")  # a figure file named: refused before anything is read
    paths = expand_recording_paths(args.traces)
    outs = outputs_for(paths, args.out, ".cal.json", "--out")
    plots = outputs_for(paths, args.plot, ".png", "--plot")
    if args.plot:
        from pdr.view.plots import check_figure_path

        for fig in plots:
            check_figure_path(fig, "--plot")
    check_outputs([*(("--out", o) for o in outs), *(("--plot", f) for f in plots)], paths)
    tol = Tolerances(
        field_tolerance=args.field_tolerance / 100.0,
        dip_tolerance_deg=args.dip_tolerance,
        max_residual_pct=args.max_residual,
        min_circle_coverage=args.min_coverage / 100.0,
        accept_any_field=args.accept_any_field,
        field_reference=args.field_reference,
    )
    expected = None
    if args.expected_field is not None:
        expected = ExpectedField(total_ut=args.expected_field, dip_deg=args.expected_dip, source="user")
    return each_recording(paths, lambda i, path: calibrate_one(path, args, window, tol, expected, outs[i], plots[i]),
                          "calibrated")


def calibrate_one(path: str, args: argparse.Namespace, window: Any, tol: Any, expected: Any, out: str,
                  plot: str | None) -> None:
    """Fit, judge and write one recording's calibration (and figure); print its summary line."""
    from pdr.calibration.data import find_calibration_data
    from pdr.calibration.from_trace import fit_method
    from pdr.commands._common import report_trace, say
    from pdr.commands._inputs import make_parent
    from pdr.errors import CalibrationError, ConfigError
    from pdr.io import read_trace
    from pdr.safe_files import output_path, write_text

    trace = read_trace(path, format=args.format)
    report_trace(trace, str(path))
    if args.t0 is not None or args.t1 is not None:
        window = (max(args.t0 or 0.0, 0.0), args.t1 if args.t1 is not None else trace.duration_s)
        if not window[0] < window[1]:
            raise ConfigError(f"--t0/--t1: expected --t0 before --t1, found {window[0]:g} and {window[1]:g}")
    data = find_calibration_data(trace, window)
    res = fit_method(trace, args.method, data, tol, expected, args.lat, args.lon, not args.calibrated_mag,
                     where=str(path), gravity_cutoff_hz=args.gravity_cutoff)
    if res.status == "not-applicable":
        raise CalibrationError(f"{path}: {args.method} not applicable: {res.reason}")
    if res.status == "failed":
        raise CalibrationError(res.reason)
    cal, inp = res.calibration, res.inputs
    if cal is None:  # none / os of a recording whose only magnetometer is the OS's
        raise CalibrationError(f"{path}: {args.method}: expected a raw magnetometer, found only the "
                               "OS-calibrated one (no OS bias estimate, nothing to fit): no calibration written")
    q = cal.quality
    if res.status == "refused" and not args.accept_any_field:
        raise CalibrationError(
            f"{path}: calibration rejected (method {cal.method}, {res.label}, {q.coverage * 100:.0f} % "
            f"{q.coverage_kind} coverage, {q.n_samples} samples): {res.reason}")
    make_parent(out)
    write_text(out, cal.to_json() + "\n", [path], "--out")  # what MagCalibration.save writes, safely
    if plot and inp is not None:
        make_parent(plot)
        from pdr.calibration.plot import plot_calibration

        with output_path(plot, [path], "--plot") as tmp:
            plot_calibration(cal, inp.mag_ut, inp.gravity_mps2, inp.t_s, title=f"{path} ({inp.source})",
                             path=tmp, t0_s=trace.t_start_s)
    summary = {
        "out": str(out),
        "method": cal.method,
        "status": res.status,
        "window": res.label or None,
        "input": inp.source if inp is not None else None,
        "samples": q.n_samples,
        "hard_iron_ut": [round(float(v), 2) for v in cal.hard_iron_ut],
        "field_ut": round(q.field_ut, 2),
        "field_kind": q.field_kind,
        "dip_deg": None if q.dip_deg is None else round(q.dip_deg, 2),
        "expected_field_ut": None if q.expected_field_ut is None else round(q.expected_field_ut, 2),
        "reference": q.reference,
        "coverage_pct": round(q.coverage * 100, 1),
        "coverage_kind": q.coverage_kind,
        "residual_pct": round(q.residual_pct, 2),
        "accepted": q.accepted,
    }
    if q.gyro_scale is not None:
        summary["gyro_scale"] = round(q.gyro_scale, 4)
        summary["gyro_turned_deg"] = round(q.gyro_turned_deg, 1)
        summary["hard_iron_sigma_ut"] = [round(v, 2) for v in q.hard_iron_sigma_ut]
    print(dumps_json(summary))
    for r in (*q.reasons, *q.warnings):
        say(f"warning: {path}: {r}")
