"""``pdr evaluate``: metrics of the pipeline against the ground truth in traces (DESIGN protocol)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from pdr.commands.track import (
    add_pipeline_arguments,
    config_from_args,
    load_calibration,
    load_inputs,
    load_profile,
)
from pdr.errors import ConfigError

HELP = "metrics against the ground truth in the traces (one row per trace and pooled totals)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``pdr evaluate``."""
    p.add_argument("traces", nargs="+", metavar="TRACE", help="recordings with ground truth")
    p.add_argument("--profile", metavar="P", help="stride profile JSON (pdr profile)")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON")
    p.add_argument("--plot", metavar="DIR", help="write track, error-over-time and error-CDF figures to DIR")
    add_pipeline_arguments(p)


def _plots(ev, fps, out_dir: Path) -> list[Path]:
    from pdr import plots

    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    errs = {}
    for i, (row, fp) in enumerate(zip(ev.rows, fps, strict=True)):
        stem = f"{i:02d}_{Path(row.name).name.split('.')[0]}"
        ax = plots.new_axes((8.0, 6.0))
        plots.plot_track(ax, fp, row.track_xy, row.truth_xy, title=Path(row.name).name)
        written.append(plots.save_figure(ax.figure, out_dir / f"{stem}_track.png"))
        if row.err_m.size:
            ax = plots.new_axes((8.0, 3.5))
            plots.plot_error_time(ax, row.t_s - row.t_s[0], row.err_m, label=Path(row.name).name)
            written.append(plots.save_figure(ax.figure, out_dir / f"{stem}_error.png"))
            errs[Path(row.name).name] = row.err_m
    if errs:
        import numpy as np

        ax = plots.new_axes((6.0, 4.5))
        plots.plot_error_cdf(ax, {"all traces": np.concatenate(list(errs.values()))})
        written.append(plots.save_figure(ax.figure, out_dir / "error_cdf.png"))
    return written


def run(args: argparse.Namespace) -> int:
    """Track every trace, print the metrics against their truth (table or JSON), optionally the plots."""
    from pdr.commands._common import report_warnings
    from pdr.evaluate import evaluate
    from pdr.pipeline import run_pipeline

    cfg = config_from_args(args)
    if args.plot:
        from pdr.plots import check_output_dir

        check_output_dir(args.plot, "--plot")
    cal = load_calibration(args)
    prof = load_profile(args.profile)
    traces, fps, results = [], [], []
    from pdr.io import read_traces

    for path, raw in zip(args.traces, read_traces(args.traces), strict=True):
        tr, fp = load_inputs(path, args, raw)
        if tr.truth is None:
            raise ConfigError(f"{path}: expected a trace with ground truth (positions or steps), found none")
        traces.append(tr)
        fps.append(fp)
        results.append(run_pipeline(tr, cfg, fp, cal, prof))
        report_warnings(results[-1], tr.metadata.path)
    ev = evaluate(traces, results, fps, names=args.traces)
    if args.json:
        print(json.dumps(ev.to_dict(), indent=1, allow_nan=False))
    else:
        print(ev.table())
    if args.plot:
        files = _plots(ev, fps, Path(args.plot))
        print(f"wrote {len(files)} figures to {args.plot}", file=sys.stderr)
    return 0
