"""``pdr profile``: fit a walker's stride profile (holding offset, the phone's gyro yaw bias and scale) from walks with truth."""

from __future__ import annotations

import argparse
import functools

from pdr.commands._batch import (
    add_jobs_argument,
    add_pipeline_arguments,
    batch_plans,
    config_from_args,
    each_trace,
    load_calibration,
    pipeline_inputs,
)
from pdr.commands._common import say

HELP = "fit a walker's stride profile from walks with ground truth"


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``pdr profile``."""
    p.add_argument("traces", nargs="+", metavar="TRACE_OR_DIR", help="recordings with positional ground truth: files, folders (searched recursively) or globs")
    p.add_argument("--out", required=True, metavar="PROFILE.json", help="where to write the profile")
    from pdr.commands._inputs import STRIDE_MODEL_MEANINGS, choices_help

    p.add_argument("--model", choices=list(STRIDE_MODEL_MEANINGS), default="weinberg",
                   help=choices_help("stride model", STRIDE_MODEL_MEANINGS, default="weinberg"))
    p.add_argument(
        "--no-heading-offset",
        action="store_true",
        help="do not fit the holding (heading) offset of the walker",
    )
    p.add_argument(
        "--no-gyro-bias",
        action="store_true",
        help="do not learn the walker's phone's gyroscope: its yaw bias (where the heading filter starts its bias) "
             "and its scale (the factor on its turn)",
    )
    add_pipeline_arguments(p)
    add_jobs_argument(p)


def _profile_work(cfg, cal, model: str, strides_only: bool, path: str, tr, fp):  # noqa: ANN001, ANN202
    """One walk's checks (a task of :func:`pdr.commands._batch.each_trace`; prints nothing).

    Returns its track (whose warnings the command prints), or None when only strides are fitted
    (no holding offset, no gyro bias: no heading).
    """
    from pdr.errors import ConfigError, TraceError
    from pdr.pipeline.profile import fit_profile_traces
    from pdr.pipeline.run import run_pipeline
    from pdr.position.track import truth_xy

    if tr.truth is None or not len(tr.truth) or not (tr.truth.has_xy or tr.truth.has_latlon):
        raise TraceError(f"{path}: expected ground-truth positions, found none")
    truth_xy(tr, fp)
    if strides_only:
        # strides only (no heading, so no pipeline): the walk's steps against its truth
        try:
            fit_profile_traces([tr], cfg, model, [fp], cal, fit_heading_offset=False, fit_gyro_bias=False)
        except ConfigError:
            pass  # nothing to fit on this walk alone; the pooled fit decides
        return None
    # the walk through the pipeline on its own, as the fits of the holding offset and the bias run it:
    # its failure and its warnings are its own
    return run_pipeline(tr, cfg, fp, cal)


def run(args: argparse.Namespace) -> int:
    """Fit a stride profile from walks with truth and write it as JSON.

    A walk that cannot be read, has no positional truth or fails in the pipeline is
    left out and listed at the end; the profile is fitted on the others and the exit
    code is then 2.
    """
    from pdr.commands._common import Failure, batch_exit_code, check_outputs, report_failures, report_run
    from pdr.errors import ConfigError, PdrInputError
    from pdr.pipeline.profile import fit_profile_traces
    from pdr.safe_files import write_text

    if getattr(args, "match", False):
        # the holding offset and the strides are fitted on dead-reckoned tracks: a matched track would
        # hide the errors they are fitted to remove
        raise ConfigError("--match: expected with pdr track or pdr evaluate, found it with pdr profile "
                          "(profiles are fitted on dead-reckoned tracks)")
    from pdr.commands._inputs import expand_recording_paths

    args.traces = expand_recording_paths(args.traces)
    cfg = config_from_args(args)
    outputs = [("--out", args.out)]
    inputs = [*args.traces, *pipeline_inputs(args)]
    check_outputs(outputs, inputs)
    cal = load_calibration(args)
    plans = batch_plans(args, cal)
    seen: set[str] = set()
    failures: list[Failure] = []

    work = functools.partial(_profile_work, cfg, cal, args.model, args.no_heading_offset and args.no_gyro_bias)

    def after(path, tr, fp, res):  # noqa: ANN001, ANN202
        if res is not None:
            report_run(tr, res, path, args.online_calibration, seen=seen)

    done = each_trace(args, outputs, plans, seen, failures, work, after=after, jobs=args.jobs)
    traces, fps = [d[2] for d in done], [d[3] for d in done]
    n = len(args.traces)
    left = f"; {len(failures)} of {n} walks left out (listed below)" if failures else ""
    if not traces:
        report_failures(failures, f"{len(failures)} of {n} walks failed (listed above); no profile fitted, "
                        f"{args.out} not written", n)
        return batch_exit_code(failures)
    try:
        prof = fit_profile_traces(traces, cfg, args.model, fps, cal, fit_heading_offset=not args.no_heading_offset,
                                  fit_gyro_bias=not args.no_gyro_bias)
    except PdrInputError:
        report_failures(failures, f"{len(failures)} of {n} walks failed (listed above)", n)
        raise  # nothing to fit on the others either: one line more, from main()
    write_text(args.out, prof.to_json() + "\n", inputs, "--out")  # what StrideProfile.save writes, safely
    params = ", ".join(f"{k}={v:.4g}" for k, v in prof.params.items())
    g = prof.fit.get("gyro_bias")
    bias = (f", gyro yaw bias {prof.gyro_bias_deg_s:+.2f} deg/s (mean error, smoothed, {g['mean_m_without']:.2f} -> "
            f"{g['mean_m']:.2f} m)" if g else "")
    k = prof.fit.get("gyro_scale")
    if k:
        bias += f", gyro scale {prof.gyro_scale:.3f} ({k['mean_m_without']:.2f} -> {k['mean_m']:.2f} m)"
    say(f"wrote {args.out}: {prof.model} ({params}), holding offset {prof.heading_offset_deg:+.1f} deg{bias}, "
        f"{prof.fit.get('walks')} walks, {prof.fit.get('segments')} segments, "
        f"residual {prof.fit.get('rms_m', float('nan')):.2f} m per segment{left}")
    report_failures(failures, f"{len(failures)} of {n} walks failed (listed above); the profile is fitted "
                    f"on the other {len(traces)}", n)
    return batch_exit_code(failures)
