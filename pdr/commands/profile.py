"""``pdr profile``: fit a walker's stride profile (and holding offset) from walks with truth."""

from __future__ import annotations

import argparse
import sys

from pdr.commands.track import add_pipeline_arguments, config_from_args, load_calibration, load_inputs

HELP = "fit a walker's stride profile from walks with ground truth"


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``pdr profile``."""
    p.add_argument("traces", nargs="+", metavar="TRACE", help="recordings with positional ground truth")
    p.add_argument("--out", required=True, metavar="PROFILE.json", help="where to write the profile")
    p.add_argument(
        "--model",
        choices=["constant", "weinberg", "kim", "frequency"],
        default="weinberg",
        help="stride model",
    )
    p.add_argument(
        "--no-heading-offset",
        action="store_true",
        help="do not fit the holding (heading) offset of the walker",
    )
    add_pipeline_arguments(p)


def run(args: argparse.Namespace) -> int:
    """Fit a stride profile from walks with truth and write it as JSON."""
    from pdr.pipeline import fit_profile_traces

    cfg = config_from_args(args)
    traces, fps = [], []
    from pdr.io import read_traces

    for path, raw in zip(args.traces, read_traces(args.traces), strict=True):
        tr, fp = load_inputs(path, args, raw)
        traces.append(tr)
        fps.append(fp)
    prof = fit_profile_traces(
        traces, cfg, args.model, fps, load_calibration(args), fit_heading_offset=not args.no_heading_offset
    )
    prof.save(args.out)
    params = ", ".join(f"{k}={v:.4g}" for k, v in prof.params.items())
    print(
        f"wrote {args.out}: {prof.model} ({params}), holding offset {prof.heading_offset_deg:+.1f} deg, "
        f"{prof.fit.get('walks')} walks, {prof.fit.get('segments')} segments, "
        f"residual {prof.fit.get('rms_m', float('nan')):.2f} m per segment",
        file=sys.stderr,
    )
    return 0
