"""``pdr study``: every calibration choice (and each degree of heading error) scored by path error."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from pdr.commands._batch import add_jobs_argument
from pdr.commands._common import say
from pdr.errors import ConfigError

HELP = "every calibration choice scored by path error over walks with truth: report.md, report.html, results.json"


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``pdr study``."""
    p.add_argument("traces", nargs="+", metavar="TRACE_OR_DIR",
                   help="recordings with ground truth, folders of them (searched recursively) or globs (the folder's "
                        "name is the traces' group, a file's group is its folder's name)")
    p.add_argument("--out", required=True, metavar="DIR", help="the report folder (created when missing)")
    p.add_argument("--config", metavar="STUDY.toml", help="the grid and the sensitivity (default: every choice; "
                   "see pdr.study.run.load_study_config)")
    p.add_argument("--map", metavar="MAP", help="floor plan for every trace (default: each trace's own)")
    p.add_argument("--level", metavar="L", help="level of a multi-level plan")
    p.add_argument("--no-map", action="store_true", help="no floor plan (no map matching)")
    from pdr.commands._inputs import add_format_argument

    add_format_argument(p)
    p.add_argument("--progress", action="store_true", help="a progress bar even when stderr is no terminal")
    p.add_argument("--field-reference", choices=("self", "wmm"), default=None,
                   help="self (default): each fit judged by its own consistency, the World Magnetic Model only "
                        "warns; wmm: the model's strength and dip gate the fits (overrides the config)")
    add_jobs_argument(p, scheduler=True)


def _versions() -> dict:
    import platform

    import numpy
    import scipy
    import shapely

    from pdr import __version__

    return {"pdr": __version__, "numpy": numpy.__version__, "scipy": scipy.__version__,
            "shapely": shapely.__version__, "python": platform.python_version()}


def run(args: argparse.Namespace) -> int:
    """Run the study over every trace, write the report; list the traces that failed (exit 2 then)."""
    import shlex

    from pdr.commands._common import Failure, batch_exit_code, check_outputs, failure_of, report_failures
    from pdr.study.report import REPORT_FILES, summarize, write_report
    from pdr.study.run import StudyTask, load_study_config, run_study
    from pdr.study.runner import check_scheduler, progress_wanted
    from pdr.study.summary import FIGURES

    if args.scheduler is not None:
        check_scheduler(args.scheduler)
    cfg = load_study_config(args.config)
    if args.field_reference is not None:
        import dataclasses

        cfg = dataclasses.replace(cfg, field_reference=args.field_reference)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out}: expected a folder for the report, found a file")
    from pdr.commands._inputs import expand_recordings

    traces = expand_recordings(args.traces)
    inputs = [*args.traces, *[t for t, _ in traces], args.map, args.config, cfg.profile]
    check_outputs([("--out", out), *[("--out", out / f) for f in (*REPORT_FILES, *FIGURES)]], inputs,
                  folders=["--out"])
    prof = None
    if cfg.profile:
        from pdr.motion.stride import StrideProfile

        prof = StrideProfile.load(cfg.profile)
    if args.map:
        from pdr.floorplan import load_floorplan

        load_floorplan(args.map, level=args.level) if args.level else load_floorplan(args.map)  # fails early
    tasks = [StudyTask(path=p, group=g, config=cfg, map_path=args.map, level=args.level, no_map=args.no_map,
                       profile=prof, format=args.format) for p, g in traces]
    t0 = time.perf_counter()
    outcomes = run_study(tasks, jobs=args.jobs, scheduler=args.scheduler,
                         progress=args.progress or progress_wanted())
    elapsed = time.perf_counter() - t0
    failures: list[Failure] = []
    results = []
    seen: set[str] = set()
    for task, o in zip(tasks, outcomes, strict=True):
        if not o.ok:
            failures.append(failure_of(task.path, o.error))
            continue
        results.append(o.value)
        for w in o.value.warnings:
            line = f"warning: {task.path}: {w}"
            if line not in seen:
                seen.add(line)
                say(line)
    counts: dict[str, dict[str, int]] = {}
    for r in results:
        for c, info in r.calibration.items():
            slot = counts.setdefault(c, {})
            slot[info.get("status", "accepted")] = slot.get(info.get("status", "accepted"), 0) + 1
    fb = "the walk is left out of it" if cfg.fallback == "skip" else "scored on the OS-calibrated stream"
    for c, n in counts.items():  # one line per method (the report lists every walk's reason)
        parts = [f"{what} on {n[k]} of {len(results)} walks" for k, what in (
            ("refused", "refused by its own checks"), ("failed", "could not be fitted"),
            ("not-applicable", "not applicable")) if n.get(k)]
        if parts:
            say(f"warning: calibration {c}: " + ", ".join(parts) + f" (why: {out}/report.md); as a user gets it, "
                  f"a refused walk is {fb}")
    argv = getattr(args, "_argv", None)
    command = "pdr " + " ".join(shlex.quote(a) for a in argv) if argv is not None else "pdr study " + " ".join(
        shlex.quote(a) for a in [*args.traces, "--out", str(out)])
    runner = (f"Dask scheduler {args.scheduler}" if args.scheduler else
              f"{args.jobs} local processes" if args.jobs > 1 else "in one process")
    meta = {"command": command, "versions": _versions(), "config": cfg.to_dict(), "elapsed_s": elapsed,
            "runner": runner}
    summary = summarize(cfg, results, [f.to_dict() for f in failures])
    files = write_report(out, cfg, results, summary, meta, inputs=inputs)
    say(f"wrote {out}: {len(results)} traces x {len(cfg.cells())} choices in {elapsed:.1f} s "
          f"({runner}); {len(files)} files")
    report_failures(failures, f"{len(failures)} of {len(tasks)} traces failed (listed above and in the report); "
                    f"{len(results)} studied", len(tasks))
    return batch_exit_code(failures)
