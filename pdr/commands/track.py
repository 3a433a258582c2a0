"""``pdr track``: dead-reckon recordings; JSON (DESIGN contract), CSV or GeoJSON out.

One recording goes to stdout or ``--out FILE``; several (files, folders, globs: the rule of
:mod:`pdr.commands._inputs`) go to ``--out DIR``, one file per recording, and a recording that
fails is listed at the end while the others go on.

The pipeline options and the batch loop it shares with ``pdr evaluate``, ``profile`` and ``replay``
are in :mod:`pdr.commands._batch`. Heavy stages are imported inside the functions (``pdr --help``
stays fast).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from pdr.commands._batch import (
    add_pipeline_arguments,
    config_from_args,
    load_calibration,
    load_profile,
    pipeline_inputs,
    prepare_trace,
    venue_for,
    warn_ignored_options,
)
from pdr.commands._common import dumps_json, say
from pdr.errors import ConfigError

HELP = "dead-reckon recordings onto a floor plan (JSON, CSV or GeoJSON)"

#: ``--output-format``: each output format and what it is
OUTPUT_FORMATS = {
    "json": "the track with every step, heading and warning (the documented JSON contract)",
    "csv": "one row a step: t_s, x_m, y_m, heading_deg, stride_m",
    "geojson": "the track and its steps in WGS84 lon/lat (needs a georeferenced plan or lat/lon truth)",
}


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``pdr track``."""
    p.add_argument("traces", nargs="+", metavar="TRACE_OR_DIR",
                   help="recordings (any supported format): files, folders (searched recursively) or globs")
    p.add_argument("--profile", metavar="P", help="stride profile JSON (pdr profile)")
    p.add_argument("--output-format", choices=tuple(OUTPUT_FORMATS), default=None, metavar="FORMAT",
                   help="what is written (default json): " + "; ".join(f"{k}: {v}" for k, v in OUTPUT_FORMATS.items()))
    p.add_argument("--output", dest="output_legacy", metavar="FORMAT", help=argparse.SUPPRESS)
    p.add_argument("--out", metavar="FILE_OR_DIR",
                   help="write to FILE instead of stdout; with several recordings a folder, one NAME.json "
                        "(.csv, .geojson) per recording")
    p.add_argument("--start", metavar="X,Y", help="start point, map metres (default: the first truth point)")
    p.add_argument("--plot", metavar="FIG_OR_DIR",
                   help="a figure of the track on the plan (PNG/SVG/PDF); with --match beside the dead-reckoned "
                        "track, with the particle cloud at a few moments; with several recordings a folder "
                        "(one NAME.png each)")
    p.add_argument("--device-profile", metavar="FILE",
                   help="the phone's magnetometer profile: its hard iron starts the walk's online refinement, "
                   "and the refined one is written back (created when missing)")
    p.add_argument("--causal-heading", action="store_true",
                   help="the heading filter without its backward (RTS) smoothing pass: each step's heading from "
                        "the samples up to it, as the streaming provider (pdr stream, pdr serve) gives it")
    add_pipeline_arguments(p)


def causal_config(cfg: Any) -> Any:
    """``cfg`` with the causal heading (``--causal-heading``): the fusion filter without its RTS pass."""
    import dataclasses

    return cfg.with_heading(fusion=dataclasses.replace(cfg.heading.fusion, smooth=False))


def _lonlat(res: Any, fp: Any) -> Any:
    """A function (x, y) -> (lon, lat), or None when the frame has no place."""
    if fp is not None and getattr(fp, "georeferenced", False) and res.frame == "map":
        return fp.xy_to_lonlat
    origin = res.local_origin_latlon
    if origin is not None:
        from pdr.floorplan.frame import MapFrame

        return MapFrame.local(*origin).xy_to_lonlat
    return None


def render(res: Any, fmt: str, fp: Any = None) -> str:
    """The track as JSON, CSV or GeoJSON text."""
    if fmt == "json":
        # one step per line; json's C encoder (an indent would switch to the slow Python one)
        d = res.to_dict()
        steps = d.pop("steps")
        body = ",\n  ".join(dumps_json(st) for st in steps)
        return dumps_json(d)[:-1] + ', "steps": [' + ("\n  " + body + "\n" if steps else "") + "]}"
    if fmt == "csv":
        lines = ["t_s,x_m,y_m,heading_deg,stride_m"]
        lines += [
            f"{t:.3f},{x:.3f},{y:.3f},{h:.2f},{s:.3f}"
            for t, x, y, h, s in zip(res.t_s, res.x_m, res.y_m, res.heading_deg, res.stride_m, strict=True)
        ]
        return "\n".join(lines)
    t, xy = res.polyline()
    conv = _lonlat(res, fp)
    if conv is None:
        # RFC 7946: coordinates are WGS84 lon/lat; map metres would be read as degrees
        raise ConfigError(
            f"--output-format geojson: expected a georeferenced track (a floor plan with an origin, or ground truth "
            f"in lat/lon), found map metres only (frame {res.frame!r}); use --output-format json or csv"
        )
    lon, lat = conv(xy[:, 0], xy[:, 1])
    coords = [[float(a), float(b)] for a, b in zip(lon, lat, strict=True)]
    props = {
        "kind": "track",
        "heading_reference": res.heading_reference,
        "coordinates": "lon/lat (WGS84)",
        "steps": len(res),
    }
    if len(res) == 0:
        # a LineString needs two positions: the start alone is a Point
        geom = {"type": "Point", "coordinates": coords[0]}
        props.update(kind="start", note="no steps detected: the track is its start point")
    else:
        geom = {"type": "LineString", "coordinates": coords}
    feats = [{"type": "Feature", "geometry": geom, "properties": props}]
    for i in range(len(res)):
        feats.append(
            {
                "type": "Feature",
                "geometry": {"type": "Point", "coordinates": coords[i + 1]},
                "properties": {
                    "kind": "step",
                    "t_s": float(res.t_s[i]),
                    "x_m": float(res.x_m[i]),
                    "y_m": float(res.y_m[i]),
                    "heading_deg": float(res.heading_deg[i]),
                    "stride_m": float(res.stride_m[i]),
                },
            }
        )
    return dumps_json({"type": "FeatureCollection", "features": feats})


def _plot(path: str, trace: Any, res: Any, fp: Any, cfg: Any, cal: Any, prof: Any, venue: Any,
          inputs: Any = ()) -> None:
    """``--plot``: the track on its plan; a matched one beside its dead reckoning, with particle clouds."""
    from pdr.pipeline.run import run_pipeline
    from pdr.position.track import truth_xy
    from pdr.view.plots import new_axes, plot_match, plot_track, save_figure

    truth = truth_xy(trace, fp)[1] if trace.truth is not None and len(trace.truth) else None
    ax = new_axes((9.0, 7.0))
    report = res.positioner_report
    if report is not None and hasattr(report, "clouds"):
        dr = run_pipeline(trace, cfg.replace(positioner="dead-reckoning"), fp, cal, prof, venue=venue)
        plot_match(ax, fp, res.polyline()[1], dr.polyline()[1], truth, report.clouds)
    else:
        plot_track(ax, fp, res.polyline()[1], truth)
    save_figure(ax.figure, path, inputs=inputs)
    say(f"wrote {path}")


def output_format(args: argparse.Namespace) -> str:
    """The ``--output-format`` asked for; the old ``--output FORMAT`` still works, with a warning."""
    old = getattr(args, "output_legacy", None)
    if old is None:
        return args.output_format or "json"
    if old not in OUTPUT_FORMATS:
        raise ConfigError(f"--output {old}: --output named the output format ({', '.join(OUTPUT_FORMATS)}), "
                          "found something else; write to a file with --out FILE, choose the format with "
                          "--output-format")
    if args.output_format is not None and args.output_format != old:
        raise ConfigError(f"--output {old} and --output-format {args.output_format}: expected one format, found two")
    say(f"warning: --output {old} is now --output-format {old} (--output goes in a later release)")
    return old


def run(args: argparse.Namespace) -> int:
    """Track each recording; write its steps (JSON, CSV or GeoJSON) to ``--out`` or stdout."""
    from pdr.commands._common import check_outputs
    from pdr.commands._inputs import each_recording, expand_recording_paths, outputs_for

    fmt = output_format(args)
    if args.plot and Path(args.plot).suffix and not Path(args.plot).is_dir():
        from pdr.view.plots import check_figure_path

        check_figure_path(args.plot, "--plot")  # a figure file named: refused before anything is read
    paths = expand_recording_paths(args.traces)
    if len(paths) > 1 and args.out is None:
        raise ConfigError(f"{len(paths)} recordings: expected --out DIR (one file per recording), found no --out")
    outs = outputs_for(paths, args.out, "." + fmt, "--out")
    plots = outputs_for(paths, args.plot, ".png", "--plot")
    cfg = config_from_args(args, args.start)
    if getattr(args, "causal_heading", False):
        cfg = causal_config(cfg)
    inputs = [*paths, *pipeline_inputs(args), args.profile]
    if args.plot:
        from pdr.view.plots import check_figure_path

        for fig in plots:
            check_figure_path(fig, "--plot")
    # --device-profile is read and written back: no other input or output may be it
    check_outputs([*(("--out", o) for o in outs), ("--device-profile", args.device_profile),
                   *(("--plot", f) for f in plots)], inputs)
    return each_recording(paths, lambda i, path: track_one(path, args, cfg, fmt, outs[i], plots[i]), "tracked")


def track_one(path: str, args: argparse.Namespace, cfg: Any, fmt: str, out: str | None, plot: str | None) -> None:
    """Track one recording: read, run the pipeline, update the device profile, write the track (and figure)."""
    from pdr.commands._common import check_outputs, report_run, report_trace
    from pdr.commands._inputs import make_parent
    from pdr.io import read_trace
    from pdr.pipeline.run import run_pipeline
    from pdr.safe_files import write_text

    raw = read_trace(path, format=args.format)
    seen: set[str] = set()
    report_trace(raw, path, seen=seen)  # before anything can fail: a repair may be why
    trace, fp, map_path = prepare_trace(path, args, raw)
    check_outputs([("--out", out), ("--device-profile", args.device_profile)], [map_path])
    inputs = [path, *pipeline_inputs(args), args.profile, map_path]
    cal = load_calibration(args)
    dev = None
    if args.device_profile:
        from pdr.calibration.online import DeviceProfile

        dev = DeviceProfile.load(args.device_profile)
        if cal is None:
            cal = dev.calibration()
    warn_ignored_options(args, cal)
    res = run_pipeline(trace, cfg, fp, cal, load_profile(args.profile), venue=venue_for(fp, args))
    report_run(trace, res, path, args.online_calibration, seen=seen)
    if dev is not None:
        new = dev.updated(res.refiner, device=trace.metadata.device) if res.refiner is not None else dev
        if res.refiner is None:
            say(f"warning: {path}: --device-profile: no raw magnetometer refined on this walk; "
                f"{args.device_profile} left as it was")
        else:
            new.save(args.device_profile)
            h = ", ".join(f"{v:.1f}" for v in new.hard_iron_ut) if new.hard_iron_ut else "none yet"
            say(f"{args.device_profile}: hard iron ({h}) µT after {new.recordings} recording(s)")
    if plot:
        make_parent(plot)
        _plot(plot, trace, res, fp, cfg, cal, load_profile(args.profile), venue_for(fp, args), inputs)
    text = render(res, fmt, fp)
    if out:
        make_parent(out)
        write_text(out, text + "\n", inputs, "--out")
        say(f"wrote {out}: {len(res)} steps, {float(res.stride_m.sum()):.1f} m")
    else:
        sys.stdout.write(text + "\n")
