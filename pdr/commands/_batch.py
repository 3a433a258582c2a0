"""What the batch commands share: the pipeline options, the config from them, the inputs, the loop over traces.

``pdr track``, ``evaluate``, ``profile``, ``replay`` (and ``calibrate``, ``study`` for a few) use these:
the pipeline options (:func:`add_pipeline_arguments`), the config they make (:func:`config_from_args`),
the plan, calibration and profile they name, and the loop over many traces (:func:`each_trace`, in this
process or ``--jobs N`` processes). Heavy stages are imported inside the functions (``pdr --help``
stays fast).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from typing import Any

from pdr.commands._common import say
from pdr.errors import ConfigError
from pdr.position.match_config import DEFAULT_PARTICLES


def _xy(text: str, what: str) -> tuple[float, float]:
    try:
        a, b = (float(v) for v in text.split(","))
    except ValueError:
        raise ConfigError(f"{what}: expected two numbers 'A,B', found {text!r}") from None
    return a, b


def add_pipeline_arguments(p: argparse.ArgumentParser) -> None:
    """Options of the pipeline shared by track, evaluate and profile."""
    from pdr.commands._inputs import add_format_argument

    add_format_argument(p)
    g = p.add_argument_group("pipeline")
    g.add_argument(
        "--map", metavar="MAP", help="floor plan (default: a Microsoft trace's own geojson_map.json)"
    )
    g.add_argument("--no-map", action="store_true", help="do not look for a floor plan beside the trace")
    g.add_argument("--level", metavar="L", help="level of a multi-level plan: its id, name, short name or ordinal")
    g.add_argument("--calibration", metavar="CAL.json", help="magnetometer calibration (pdr calibrate)")
    g.add_argument(
        "--online-calibration",
        metavar="METHOD",
        help="without --calibration: fit this calibration method on the data made for it in the walk (3-D fits "
             "on a tumble, the paper's 2-D fits on a flat turn, the walk when it holds no calibration motion; "
             "see pdr calibrate --method)",
    )
    g.add_argument("--calibration-from", metavar="RECORDING",
                   help="fit the calibration (--online-calibration METHOD, default auto) on a separate calibration "
                        "recording (the paper's procedure: calibrate once, then walk) and apply it to the walks")
    g.add_argument("--calibration-window", metavar="T0:T1",
                   help="fit --online-calibration on this window, seconds from the recording's first sample")
    g.add_argument("--field-reference", choices=("self", "wmm"), default="self",
                   help="self (default): a fit is judged by its own consistency, the World Magnetic Model only "
                        "warns; wmm: the model's strength and dip gate the fit")
    from pdr.commands._inputs import (
        CARRY_MEANINGS,
        HEADING_MEANINGS,
        MAGNETOMETER_MEANINGS,
        STRIDE_MODEL_MEANINGS,
        choices_help,
    )
    from pdr.heading.sources import HEADING_SOURCES

    headings = ["auto", *HEADING_SOURCES]
    g.add_argument("--heading", choices=headings, default="auto",
                   help=choices_help("heading source", HEADING_MEANINGS, headings, "auto"))
    g.add_argument("--no-refine", action="store_true",
                   help="do not refine a raw magnetometer's hard iron while walking")
    g.add_argument("--magnetometer", choices=list(MAGNETOMETER_MEANINGS), default="auto",
                   help=choices_help("which magnetometer stream", MAGNETOMETER_MEANINGS, default="auto"))
    g.add_argument("--carry", choices=list(CARRY_MEANINGS), default="auto",
                   help=choices_help("how the phone is carried", CARRY_MEANINGS, default="auto"))
    g.add_argument("--stride-model", choices=list(STRIDE_MODEL_MEANINGS), default="weinberg",
                   help=choices_help("stride model when no --profile is given", STRIDE_MODEL_MEANINGS,
                                     default="weinberg"))
    g.add_argument("--declination", default="auto", help="'auto' (WMM), a number of degrees east, or 'none'")
    g.add_argument("--place", metavar="LAT,LON", help="place for the magnetic model (overrides trace/map)")
    g.add_argument("--initial-heading", type=float, metavar="DEG", help="gyro-only: heading at the start")
    g.add_argument("--match", action="store_true",
                   help="map matching: a particle filter keeps the walk inside the floor plan (and moves it "
                        "between levels where the barometer says so and the plan has stairs or lifts)")
    g.add_argument("--particles", type=int, default=None, metavar="N",
                   help=f"--match: particles (default {DEFAULT_PARTICLES})")
    g.add_argument("--seed", type=int, default=0, metavar="N",
                   help="--match: seed of the filter (the same seed gives the same track)")
    g.add_argument("--floor-height", type=_floor_height_arg, default=None, metavar="M|auto",
                   help="height of one storey, m, for the barometer's floor changes (default auto: estimated "
                        "from the recording's own changes, 4 m when they give none)")
    g.add_argument("--t0", type=float, help="start, seconds from the trace's first sample")
    g.add_argument("--t1", type=float, help="end, seconds from the trace's first sample")


def _jobs(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number of processes >= 1, found {text!r}")
    return n


def add_jobs_argument(p: argparse.ArgumentParser, scheduler: bool = False) -> None:
    """``--jobs N`` (local processes, :mod:`pdr.study.runner`), and with ``scheduler`` ``--scheduler tcp://HOST:PORT``."""
    p.add_argument("--jobs", type=_jobs, default=1, metavar="N",
                   help="work on N traces at once in local processes (default 1: in this process)")
    if scheduler:
        p.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                       help="run on the workers of this Dask scheduler (pip install 'pdr[cluster]')")


def config_from_args(args: argparse.Namespace, start: str | None = None) -> Any:
    """A :class:`~pdr.pipeline.run.PipelineConfig` from parsed options."""
    from pdr.pipeline.run import PipelineConfig

    decl: Any = args.declination
    if isinstance(decl, str) and decl.lower() == "none":
        decl = None
    elif isinstance(decl, str) and decl != "auto":
        try:
            decl = float(decl)
        except ValueError:
            raise ConfigError(f"--declination: expected 'auto', 'none' or degrees, found {decl!r}") from None
    lat = lon = None
    if args.place:
        lat, lon = _xy(args.place, "--place")
    from pdr.position.mapmatch import MatchConfig

    match = getattr(args, "match", False)
    particles = getattr(args, "particles", None)
    seed = getattr(args, "seed", 0)
    if not match and (particles is not None or seed != 0):
        given = ([f"--particles {particles}"] if particles is not None else []) + ([f"--seed {seed}"] if seed else [])
        raise ConfigError(f"--particles/--seed: expected --match with them, found {' '.join(given)} without it")
    particles = DEFAULT_PARTICLES if particles is None else particles
    cfg = PipelineConfig(
        positioner="map-match" if match else "dead-reckoning",
        match=MatchConfig(n_particles=particles, seed=seed),
        floor_height_m=getattr(args, "floor_height", None),
        heading_source=args.heading,
        magnetometer=args.magnetometer,
        carry=args.carry,
        stride_model=args.stride_model,
        declination=decl,
        lat_deg=lat,
        lon_deg=lon,
        initial_heading_deg=args.initial_heading,
        start_xy_m=_xy(start, "--start") if start else None,
        calibration_method=args.online_calibration,
        calibration_window_s=window_arg(getattr(args, "calibration_window", None)),
        field_reference=getattr(args, "field_reference", "self") or "self",
    )
    return cfg.with_heading(refine=None) if getattr(args, "no_refine", False) else cfg


def _floor_height_arg(text: str) -> float | None:
    """``--floor-height``: ``auto`` (None) or metres."""
    if text.strip().lower() == "auto":
        return None
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected metres or auto, found {text!r}") from None


def window_arg(text: str | None) -> tuple[float, float] | None:
    """``--calibration-window T0:T1`` as (t0, t1) seconds, or None."""
    if text is None:
        return None
    try:
        a, b = (float(v) for v in str(text).split(":"))
    except ValueError:
        raise ConfigError(f"--calibration-window: expected T0:T1 (seconds from the first sample), found {text!r}") from None
    if not (math.isfinite(a) and math.isfinite(b) and 0.0 <= a < b):
        raise ConfigError(f"--calibration-window: expected 0 <= T0 < T1 seconds, found {text!r}")
    return a, b


def load_inputs(path: str, args: argparse.Namespace, trace: Any = None) -> tuple[Any, Any]:
    """Read a trace (sliced by ``--t0``/``--t1``) and its floor plan.

    The plan: ``--map``, else a Microsoft trace's own ``geojson_map.json``,
    else the shipped plan a simulated walk records (``map_file``).
    ``trace``: the trace of ``path`` already read (e.g. by ``pdr.io.read_traces``).
    """
    trace, fp, _ = prepare_trace(path, args, trace)
    return trace, fp


def prepare_trace(
    path: str, args: argparse.Namespace, trace: Any = None, plans: dict | None = None
) -> tuple[Any, Any, str | None]:
    """As :func:`load_inputs`, and the floor plan's file; ``plans`` caches the plans over a batch."""
    from pdr.io import read_trace

    trace = read_trace(path, format=getattr(args, "format", None)) if trace is None else trace
    if args.t0 is not None or args.t1 is not None:
        trace = trace.slice_relative(args.t0, args.t1)
    fp, map_path = plan_of(path, trace, args, plans)
    return trace, fp, map_path


def each_trace(args: argparse.Namespace, outputs: list, plans: dict, seen: set, failures: list,
               work: Any, folders: Sequence[str] = (), *, after: Any = None,
               jobs: int = 1) -> list[tuple[int, str, Any, Any, Any]]:
    """The batch loop of ``evaluate`` and ``profile``: every trace of ``args.traces`` that can be done.

    Each trace is read (in parallel), its reader warnings printed, prepared (``--t0/--t1``, its
    plan), its plan checked against ``outputs``, then ``work(path, trace, plan)`` is called; a
    failure anywhere is appended to ``failures`` and the batch goes on. An output onto an input
    stops the batch (nothing is written).

    ``work`` runs through :func:`pdr.study.runner.run_tasks` (``jobs`` local processes: then ``work`` is
    picklable, e.g. a :func:`functools.partial` of a module-level function, and prints nothing;
    with ``jobs=1`` it runs here and may print), and ``after(path, trace, plan, value)``, if given,
    is called in this process, in the order of the command line, to print its warnings (and may
    raise: the trace's failure). The output is the same whatever ``jobs``.

    Returns
    -------
    list of (position on the command line, path, trace, plan, what ``work`` returned)
    """
    return _each_trace_tasks(args, outputs, plans, seen, failures, work, folders, after or _nothing_after, jobs)


def _nothing_after(path: str, trace: Any, plan: Any, value: Any) -> None:
    """The ``after`` of a batch whose ``work`` reports for itself."""


def _run_work(work: Any, item: tuple) -> Any:
    """A task of :func:`each_trace`: ``work(path, trace, plan)`` (the trace unpacked when it was packed)."""
    path, tr, fp, packed = item
    if packed:
        from pdr.io import unpack_trace

        tr = unpack_trace(tr)
    return work(path, tr, fp)


def _each_trace_tasks(args, outputs, plans, seen, failures, work, folders, after, jobs):  # noqa: ANN001, ANN202
    """:func:`each_trace` with ``after``: read and prepare all, run ``work`` as tasks, then report in order."""
    import functools

    from pdr.commands._common import (
        Failure,
        OutputRefused,
        check_outputs,
        failure_of,
        read_batch,
        report_trace,
    )
    from pdr.study.runner import progress_wanted, run_tasks

    staged: list[tuple[int, str, Any, Any, Any, Any]] = []  # (i, path, raw, trace, plan, failure)
    for i, (path, raw) in enumerate(read_batch(args.traces, getattr(args, "format", None))):
        if isinstance(raw, Failure):
            staged.append((i, path, None, None, None, raw))
            continue
        try:
            tr, fp, map_path = prepare_trace(path, args, raw, plans)
            check_outputs(outputs, [map_path], folders=folders)
        except OutputRefused:
            raise  # an output onto an input: nothing is written
        except Exception as e:  # noqa: BLE001 - a trace's failure is listed, the batch goes on
            staged.append((i, path, raw, None, None, failure_of(path, e, raw)))
            continue
        staged.append((i, path, raw, tr, fp, None))
    todo = [s for s in staged if s[5] is None]
    packed = jobs > 1 and len(todo) > 1
    if packed:
        from pdr.io import pack_trace

    items = [(s[1], pack_trace(s[3]) if packed else s[3], s[4], packed) for s in todo]
    outcomes = iter(run_tasks(functools.partial(_run_work, work), items, jobs=jobs,
                              progress=progress_wanted(), desc="traces"))
    done = []
    for i, path, raw, tr, fp, fail in staged:
        if raw is not None:
            report_trace(raw, path, seen=seen)
        if fail is not None:
            failures.append(fail)
            continue
        out = next(outcomes)
        try:
            if not out.ok:
                raise out.error
            after(path, tr, fp, out.value)
        except Exception as e:  # noqa: BLE001 - a trace's failure is listed, the batch goes on
            failures.append(failure_of(path, e, tr))
            continue
        done.append((i, path, tr, fp, out.value))
    return done


def plan_of(path: str, trace: Any, args: argparse.Namespace, plans: dict | None = None) -> tuple[Any, str | None]:
    """The floor plan of a trace and its file (``--map``, else the trace's own), or ``(None, None)``."""
    map_path = args.map
    level = getattr(args, "level", None)
    if map_path is None and not args.no_map:
        from pdr.pipeline.place import carried_plan

        carried = carried_plan(trace)
        if carried is not None:  # the plan walked on, inside the recording the user named
            return _carried_plan(path, carried, level, plans), str(path)
        from pdr.pipeline.run import resolve_map

        map_path, own = resolve_map(trace, path)
        level = level or own
    if map_path is None:
        if level is not None:
            raise ConfigError(f"--level {level}: expected a floor plan (--map, or one the trace brings), found none")
        return None, None
    key = (str(map_path), level)
    if plans is not None and key in plans:
        return plans[key], str(map_path)
    from pdr.floorplan import load_floorplan

    fp = load_floorplan(map_path, level=level) if level else load_floorplan(map_path)
    if plans is not None:
        plans[key] = fp
    return fp, str(map_path)


def _carried_plan(path: str, carried: tuple, level: str | None, plans: dict | None) -> Any:
    """The plan a recording carries (:func:`pdr.pipeline.place.carried_plan`), read as a plan file is."""
    from pathlib import Path

    from pdr.floorplan import floorplan_from_bytes

    data, name, own = carried
    key = ("carried", hash(data), level or own)
    if plans is not None and key in plans:
        return plans[key]
    fp = floorplan_from_bytes(data, f"{path}: the plan it carries ({name})", Path(name), level=level or own)
    if plans is not None:
        plans[key] = fp
    return fp


def venue_for(fp: Any, args: argparse.Namespace, plans: dict | None = None) -> Any:
    """With ``--match`` and a plan of several levels: every level of it (:func:`pdr.floorplan.load_venue`)."""
    if fp is None or not getattr(args, "match", False) or len(fp.levels) < 2:
        return None
    key = ("venue", fp.source)
    if plans is not None and key in plans:
        return plans[key]
    from pdr.floorplan import load_venue

    venue = load_venue(fp.source)
    if plans is not None:
        plans[key] = venue
    return venue


def batch_plans(args: argparse.Namespace, calibration: Any) -> dict:
    """The start of a batch command: the plan cache (a bad ``--map`` refused before any work).

    Also warns about an ``--online-calibration`` the pipeline will not fit.
    """
    plans: dict = {}
    if args.map:
        plan_of(None, None, args, plans)
    warn_ignored_options(args, calibration)
    return plans


def warn_ignored_options(args: argparse.Namespace, calibration: Any) -> None:
    """A warning on stderr for an ``--online-calibration`` the pipeline will not fit."""
    if not getattr(args, "online_calibration", None):
        return
    if args.heading == "gyro":
        why = "--heading gyro uses no magnetometer"
    elif getattr(args, "calibration_from", None):
        return  # the method fitted on --calibration-from's recording: used, not ignored
    elif calibration is not None:
        why = "--calibration given" if args.calibration else "the --device-profile's calibration is used"
    else:
        return
    say(f"warning: --online-calibration {args.online_calibration} ignored: {why}")


def pipeline_inputs(args: argparse.Namespace) -> list[Any]:
    """The files the pipeline options name (``--map``, ``--calibration``...): inputs no output may overwrite."""
    return [args.map, args.calibration, getattr(args, "calibration_from", None)]


def calibration_from_recording(args: argparse.Namespace) -> Any:
    """``--calibration-from RECORDING``: the method fitted on the data made for it there (exit 2 when refused)."""
    from pdr.calibration.data import find_calibration_data
    from pdr.calibration.from_trace import fit_method
    from pdr.calibration.quality import Tolerances
    from pdr.io import read_trace

    path = args.calibration_from
    method = args.online_calibration or "auto"
    tr = read_trace(path, format=getattr(args, "format", None))
    data = find_calibration_data(tr, window_arg(getattr(args, "calibration_window", None)))
    res = fit_method(tr, method, data, Tolerances(field_reference=getattr(args, "field_reference", "self")),
                     where=str(path))
    if res.status != "accepted":
        what = {"not-applicable": "not applicable", "failed": "could not be fitted"}.get(res.status, "refused")
        raise ConfigError(f"--calibration-from {path}: {method} {what}: {res.reason}")
    cal = res.calibration
    say(f"warning: {path}: calibration fitted ({res.label}): {cal.method}, h = ("
          + ", ".join(f"{v:.1f}" for v in cal.hard_iron_ut) + ") µT; applied to every walk")
    for w in cal.quality.warnings if cal.quality is not None else ():
        say(f"warning: {path}: {w}")
    return cal


def load_calibration(args: argparse.Namespace) -> Any:
    """The --calibration file (or the fit of --calibration-from), or None; a warning when it did not pass its checks."""
    if getattr(args, "calibration_from", None):
        if args.calibration:
            raise ConfigError("--calibration and --calibration-from: expected one of them, found both")
        return calibration_from_recording(args)
    if not args.calibration:
        return None
    from pdr.calibration import MagCalibration

    cal = MagCalibration.load(args.calibration)
    if not cal.accepted:
        why = "; ".join(getattr(cal.quality, "reasons", ()) or ()) or "refused by its quality checks"
        say(f"warning: {args.calibration}: the calibration did not pass its quality checks ({why}); "
              "applied as given")
    return cal


def load_profile(path: str | None) -> Any:
    """The --profile file, or None."""
    if not path:
        return None
    from pdr.motion.stride import StrideProfile

    return StrideProfile.load(path)
