"""``pdr evaluate``: metrics of the pipeline against the ground truth in traces (DESIGN protocol)."""

from __future__ import annotations

import argparse
import functools
from pathlib import Path

from pdr.commands._batch import (
    add_jobs_argument,
    add_pipeline_arguments,
    batch_plans,
    config_from_args,
    each_trace,
    load_calibration,
    load_profile,
    pipeline_inputs,
    venue_for,
)
from pdr.commands._common import dumps_json, say
from pdr.errors import ConfigError

HELP = "metrics against the ground truth in the traces (one row per trace and pooled totals)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``pdr evaluate``."""
    p.add_argument("traces", nargs="+", metavar="TRACE_OR_DIR", help="recordings with ground truth: files, folders (searched recursively) or globs")
    p.add_argument("--profile", metavar="P", help="stride profile JSON (pdr profile)")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON")
    p.add_argument("--plot", metavar="DIR", help="write track, error-over-time and error-CDF figures to DIR")
    p.add_argument("--budget", action="store_true",
                   help="also split the error: the steps walked again with the truth's heading, with its "
                        "stride, with both, and with the walk's mean heading error removed (dead reckoning "
                        "only: not with --match)")
    add_pipeline_arguments(p)
    add_jobs_argument(p)


def _figure_names(index: int, name: str) -> tuple[str, str]:
    """The track and error figure files of the trace at ``index`` of the command line."""
    stem = f"{index:02d}_{Path(name).name.split('.')[0]}"
    return f"{stem}_track.png", f"{stem}_error.png"


def _plots(ev, fps, indices, out_dir: Path, starts_s, inputs=()) -> list[Path]:  # noqa: ANN001
    from pdr.view import plots

    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    errs = {}
    for i, row, fp, t0 in zip(indices, ev.rows, fps, starts_s, strict=True):
        track_png, error_png = _figure_names(i, row.name)
        ax = plots.new_axes((8.0, 6.0))
        plots.plot_track(ax, fp, row.track_xy, row.truth_xy, title=Path(row.name).name)
        written.append(plots.save_figure(ax.figure, out_dir / track_png, inputs=inputs))
        if row.err_m.size:
            ax = plots.new_axes((8.0, 3.5))
            plots.plot_error_time(ax, row.t_s, row.err_m, label=Path(row.name).name, t0_s=t0)
            written.append(plots.save_figure(ax.figure, out_dir / error_png, inputs=inputs))
            errs[Path(row.name).name] = row.err_m
    if errs:
        import numpy as np

        ax = plots.new_axes((6.0, 4.5))
        plots.plot_error_cdf(ax, {"all traces": np.concatenate(list(errs.values()))})
        written.append(plots.save_figure(ax.figure, out_dir / "error_cdf.png", inputs=inputs))
    return written


#: the error budget's figure in ``--plot DIR`` (with ``--budget``)
BUDGET_FIGURE = "error_budget.png"


def _budget_plot(budget, out_dir: Path, inputs=()) -> Path:  # noqa: ANN001
    """The error CDF of each variant of the error budget, pooled over the traces."""
    from pdr.view import plots

    ax = plots.new_axes((7.0, 4.5))
    plots.plot_error_cdf(ax, budget.errors_m)
    ax.set_title("error budget: the steps walked again with the truth's heading, stride or both")
    return plots.save_figure(ax.figure, out_dir / BUDGET_FIGURE, inputs=inputs)


def _evaluate_work(cfg, cal, prof, match: bool, path: str, tr, fp):  # noqa: ANN001, ANN202
    """One trace's track (a task of :func:`pdr.commands._batch.each_trace`; prints nothing)."""
    from pdr.pipeline.run import run_pipeline

    if tr.truth is None:
        raise ConfigError(f"{path}: expected a trace with ground truth (positions or steps), found none")
    return run_pipeline(tr, cfg, fp, cal, prof, venue=venue_for(fp, argparse.Namespace(match=match), _PLANS))


_PLANS: dict = {}  # the venues a process has loaded (one per plan)


def run(args: argparse.Namespace) -> int:
    """Track every trace, print the metrics against their truth (table or JSON), optionally the plots.

    A trace that cannot be read, has no truth or fails in the pipeline is left out and
    listed at the end (``failures`` in the JSON); the exit code is then 2, after the others
    are scored.
    """
    from pdr.commands._common import Failure, batch_exit_code, check_outputs, report_failures, report_run
    from pdr.commands._inputs import expand_recording_paths
    from pdr.pipeline.evaluate import evaluate, evaluate_one

    if args.budget and args.match:
        raise ConfigError("--budget: expected a dead-reckoned track (its steps summed) to split, found --match "
                          "(a map-matched track's positions are the particle filter's): leave out one of them")
    args.traces = expand_recording_paths(args.traces)
    cfg = config_from_args(args)
    inputs = [*args.traces, *pipeline_inputs(args), args.profile]
    outputs = [("--plot", args.plot)]
    if args.plot:
        from pdr.view.plots import check_output_dir

        check_output_dir(args.plot, "--plot")
        figs = [Path(args.plot) / f for i, p in enumerate(args.traces) for f in _figure_names(i, p)]
        outputs += [("--plot", f) for f in [*figs, Path(args.plot) / "error_cdf.png"]]
        if args.budget:
            outputs.append(("--plot", Path(args.plot) / BUDGET_FIGURE))
    check_outputs(outputs, inputs, folders=["--plot"])
    cal = load_calibration(args)
    prof = load_profile(args.profile)
    plans = batch_plans(args, cal)
    seen: set[str] = set()
    failures: list[Failure] = []

    work = functools.partial(_evaluate_work, cfg, cal, prof, args.match)

    def after(path, tr, fp, res):  # noqa: ANN001, ANN202
        report_run(tr, res, path, args.online_calibration, seen=seen)
        evaluate_one(tr, res, fp, path)  # a trace the metrics refuse fails here, on its own

    # (position on the command line, trace, plan, result, name)
    done = [(i, tr, fp, res, path) for i, path, tr, fp, res in
            each_trace(args, outputs, plans, seen, failures, work, folders=["--plot"], after=after,
                       jobs=args.jobs)]
    ev = evaluate([d[1] for d in done], [d[3] for d in done], [d[2] for d in done], names=[d[4] for d in done])
    budget = None
    if args.budget and done:
        from pdr.pipeline.budget import error_budget

        budget = error_budget([d[1] for d in done], [d[3] for d in done], [d[2] for d in done],
                              names=[d[4] for d in done])
    if args.json:
        d = ev.to_dict()
        if budget is not None:
            d["budget"] = budget.to_dict()
        d["failures"] = [f.to_dict() for f in failures]
        print(dumps_json(d, indent=1))
    elif done:
        print(ev.table())
        if budget is not None:
            print()
            print(budget.table())
    if args.plot and done:
        files = _plots(ev, [d[2] for d in done], [d[0] for d in done], Path(args.plot),
                       [d[1].t_start_s - max(args.t0 or 0.0, 0.0) for d in done], inputs)  # the recording's start
        if budget is not None and budget.errors_m["tracked"].size:  # a point scored: a curve to draw
            files.append(_budget_plot(budget, Path(args.plot), inputs))
        say(f"wrote {len(files)} figures to {args.plot}")
    report_failures(failures, f"{len(failures)} of {len(args.traces)} traces failed (listed above); "
                    f"{len(done)} scored", len(args.traces))
    return batch_exit_code(failures)
