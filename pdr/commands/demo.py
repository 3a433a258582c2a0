"""``pdr demo``: the shipped sample walk through the whole pipeline, scored against its truth.

With no arguments: the default sample walk (traces/, found through
:func:`pdr.resources.traces_dir`, so it works from an installed wheel) on
its floor plan (maps/). The magnetometer is calibrated the paper's way on
the turn in place at the start of the walk, the walk is dead-reckoned twice
(with that calibration on the raw magnetometer, and with the phone's own
OS-calibrated stream), the metrics against the walk's ground truth are
printed and a figure (track and truth on the floor plan, error over time)
is written to ``--out``, or else to ``pdr_demo.png`` in a new folder of the system's temporary
folder (``pdr-demo-XXXXXXXX``, made for this run: nothing is left in the current folder, and no
fixed name in a shared folder can be a link planted by someone else); its path is printed.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from pdr.commands._common import dumps_json, say
from pdr.errors import ConfigError

HELP = "run the shipped sample walk through the whole pipeline; print metrics, write a figure"

#: The demo's default sample walk (in pdr.resources.traces_dir()).
DEFAULT_TRACE = "hall_hand.pdr.zip"


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``pdr demo``."""
    p.add_argument(
        "--trace", metavar="TRACE", help=f"a trace with ground truth (default: the shipped {DEFAULT_TRACE})"
    )
    p.add_argument(
        "--map", metavar="MAP", help="its floor plan (default: the map the sample walk was made on)"
    )
    p.add_argument("--level", metavar="L", help="level of a multi-level plan: its id, name, short name or ordinal")
    p.add_argument(
        "--out", metavar="FIG", default=None,
        help="figure to write (.png/.svg/.pdf; default: pdr_demo.png in a new temporary folder, its path printed)"
    )
    p.add_argument(
        "--turn",
        metavar="T0,T1",
        help="seconds of the turn in place to calibrate on (default: from the walk)",
    )
    p.add_argument("--json", action="store_true", help="print the metrics as JSON")
    p.add_argument("--list", action="store_true", help="list the shipped sample walks and exit")


def _sample_walks() -> list[Path]:
    from pdr.resources import traces_dir

    return sorted(traces_dir().glob("*.pdr.zip"))


def _find_map(trace: Any, given: str | None, path: Path | None = None, level: str | None = None) -> tuple[Any, str]:
    """The floor plan and its file: ``--map``, else the one the trace brings along, else None.

    The trace's own plan is found as ``pdr track`` finds it
    (:func:`pdr.pipeline.run.resolve_map`).
    """
    from pdr.floorplan import load_floorplan
    from pdr.pipeline.run import resolve_map
    from pdr.resources import maps_dir

    if given:
        return load_floorplan(given, level=level or trace.metadata.floor_name or None), given
    found, own = resolve_map(trace, path)
    level = level or own
    if found is not None:
        return (load_floorplan(found, level=level) if level else load_floorplan(found)), found
    name = str(trace.metadata.extra.get("map_file") or "")
    if name:
        raise ConfigError(
            f"{trace.metadata.path}: its floor plan {name!r} is not in {maps_dir()}; pass --map"
        )
    return None, ""


def _turn_window(trace: Any, text: str | None) -> tuple[float, float] | None:
    """Seconds (from the first sample) of the turn in place: --turn, else the simulator's record."""
    if text:
        try:
            a, b = (float(v) for v in text.split(","))
        except ValueError:
            raise ConfigError(f"--turn: expected two numbers T0,T1 in seconds, found {text!r}") from None
        if not 0 <= a < b:
            raise ConfigError(f"--turn: expected 0 <= T0 < T1, found {text!r}")
        return a, b
    cfg = trace.metadata.extra.get("simulator_config")
    if not cfg:
        return None
    c = json.loads(cfg) if isinstance(cfg, str) else dict(cfg)
    n = float(c.get("turn_in_place") or 0.0)
    if n <= 0:
        return None
    return 0.5, 1.5 + 360.0 * n / float(c.get("turn_rate_dps", 45.0))  # 1 s standing, the turn, 1 s standing


def run(args: argparse.Namespace) -> int:
    """Run the sample walk (or ``--trace``) through the pipeline, print its scores, write the figure."""
    import numpy as np

    from pdr.errors import CalibrationError
    from pdr.io import read_trace
    from pdr.pipeline.evaluate import evaluate
    from pdr.pipeline.run import PipelineConfig, run_pipeline
    from pdr.view import plots

    if args.list:
        for p in _sample_walks():
            print(p)
        return 0
    from pdr.view.plots import check_figure_path

    if args.out is not None:
        check_figure_path(args.out, "--out")
    if args.trace:
        path = Path(args.trace)
    else:
        from pdr.resources import traces_dir

        path = traces_dir() / DEFAULT_TRACE
        if not path.exists():
            raise ConfigError(
                f"{path}: the default sample walk is missing (is the package installed with its data?)"
            )
    from pdr.commands._common import check_outputs, report_run, report_trace

    check_outputs([("--out", args.out)], [path, args.map])
    trace = read_trace(path)
    seen: set[str] = set()
    report_trace(trace, str(path), seen=seen)
    if trace.truth is None or not (trace.truth.has_xy or trace.truth.has_latlon):
        raise ConfigError(f"{path}: expected a trace with ground-truth positions, found none")
    fp, map_path = _find_map(trace, args.map, path, args.level)
    check_outputs([("--out", args.out)], [map_path])

    runs: list[tuple[str, Any, Any]] = []  # (label, calibration, config)
    cal_note = "no turn in place: calibration skipped"
    window = _turn_window(trace, args.turn)
    if window is not None:
        from pdr.calibration.from_trace import calibrate_trace

        try:
            cal, _ = calibrate_trace(
                trace.slice_relative(*window), where=f"{path} (turn {window[0]:g}-{window[1]:g} s)"
            )
            runs.append(("turn-in-place calibration", cal, PipelineConfig()))
            h = ", ".join(f"{v:.1f}" for v in cal.hard_iron_ut)
            cal_note = (
                f"calibration on the turn in place {window[0]:g}-{window[1]:g} s: {cal.method}, h = ({h}) µT"
            )
            true_h = trace.metadata.extra.get("hard_iron_ut")
            if true_h is not None:
                cal_note += " (true h = (" + ", ".join(f"{float(v):.1f}" for v in true_h) + ") µT)"
        except CalibrationError as e:
            cal_note = f"calibration rejected: {e}"
            # e names the file and the window: "FILE (turn T0-T1 s): calibration rejected ..."
            say(f"warning: {e}; the walk is tracked without this calibration")
    if trace.has("magnetometer") or not runs:
        runs.append(("OS-calibrated magnetometer", None, PipelineConfig(magnetometer="os")))

    results = [run_pipeline(trace, cfg, fp, cal) for _, cal, cfg in runs]
    for res in results:
        report_run(trace, res, str(path), seen=seen)
    ev = evaluate([trace] * len(runs), results, [fp] * len(runs), names=[label for label, _, _ in runs])
    figure = Path(args.out) if args.out is not None else _temporary_figure()
    if args.json:
        out = ev.to_dict()
        out.update(trace=str(path), map=map_path, calibration=cal_note,
                   figure=str(figure))
        print(dumps_json(out, indent=1))
    else:
        print(f"trace {path}")
        print(f"map   {map_path or '(none)'}")
        print(cal_note)
        print("\n".join(ev.table().splitlines()[:-2]))  # one row per run (a pooled row would mix them)

    axes = plots.new_axes((13.0, 5.0), ncols=2)
    best = int(np.argmin([r.stats.get("mean_m") or np.inf for r in ev.rows]))
    row = ev.rows[best]
    truth_xy = row.truth_xy
    if truth_xy is not None and len(truth_xy) > 400:  # dense simulated truth: a readable polyline
        truth_xy = truth_xy[np.unique(np.r_[np.linspace(0, len(truth_xy) - 1, 400).astype(int)])]
    plots.plot_track(axes[0], fp, row.track_xy, truth_xy, label=f"PDR track ({row.name})",
                     title=f"{path.name}: {row.name}", zoom=False)  # fmt: skip
    for other in ev.rows:
        if other is not row and other.track_xy is not None:
            axes[0].plot(other.track_xy[:, 0], other.track_xy[:, 1], "--", lw=0.9, color=plots.PALETTE[3],
                         label=other.name)
    plots.legend_outside(axes[0])
    for r in ev.rows:
        if r.err_m.size:
            plots.plot_error_time(axes[1], r.t_s, r.err_m, label=r.name, t0_s=trace.t_start_s)
    axes[1].set_title("position error against the ground truth")
    written = plots.save_figure(axes[0].figure, figure, inputs=[path, args.map, map_path])
    say(f"wrote {written}")
    return 0


def _temporary_figure() -> Path:
    """``pdr_demo.png`` in a new folder of the temporary folder, made for this run (mode 700)."""
    import tempfile

    return Path(tempfile.mkdtemp(prefix="pdr-demo-")) / "pdr_demo.png"
