"""``pdr replay``: walks replayed on their floor plans in one self-contained, offline HTML page.

``--compare SPEC`` adds a track from another pipeline choice. SPEC is one or more comma-separated
items, each ``KEY=VALUE`` or the bare ``match``:

- ``heading=auto|fusion|compass|gyro|os...`` (the heading source),
- ``magnetometer=auto|os|raw``, ``carry=auto|hand|pocket``, ``stride-model=constant|weinberg|kim|frequency``,
- ``online-calibration=METHOD`` (fit a calibration method to the walk; ``none``: no fit),
- ``calibration=CAL.json`` (a calibration file; ``none``: no calibration),
- ``declination=auto|none|DEG``, ``refine=on|off`` (hard-iron refinement while walking),
- ``match`` (map matching; ``match=off``: dead reckoning).

E.g. ``--compare heading=compass --compare online-calibration=ellipsoid,match``.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from typing import Any

from pdr.commands._common import say
from pdr.errors import ConfigError

HELP = "walks replayed on their floor plans in one offline web page (time slider, levels, metrics)"

#: Keys of ``--compare`` and what each sets.
COMPARE_KEYS = ("heading", "magnetometer", "carry", "stride-model", "online-calibration", "calibration",
                "declination", "refine", "match")


@dataclass(frozen=True)
class CompareSpec:
    """One ``--compare`` track: its label (the spec as given), its config changes and calibration file.

    ``changes`` are :class:`~pdr.pipeline.config.PipelineConfig` options, ``heading_changes`` the
    heading step's (``PipelineConfig.heading``); :meth:`apply` makes the track's config.
    """

    label: str
    changes: dict
    calibration_path: str | None = None
    calibration_set: bool = False
    heading_changes: dict = field(default_factory=dict)

    def apply(self, cfg):  # noqa: ANN001, ANN201
        """``cfg`` with this spec's changes (dead reckoning unless the spec says match)."""
        c = cfg.replace(**{"positioner": "dead-reckoning", **self.changes})
        return c.with_heading(**self.heading_changes) if self.heading_changes else c


def parse_compare(spec: str) -> CompareSpec:
    """Parse one ``--compare`` SPEC (see the module docstring).

    Raises
    ------
    ConfigError
        An unknown key, a bad value, or a key given twice (one line naming the spec).
    """
    from pdr.calibration import METHODS
    from pdr.heading.sources import HEADING_SOURCES
    from pdr.motion.stride import MODELS
    from pdr.pipeline.config import CARRIES, MAGNETOMETERS

    where = f"--compare {spec}"
    changes: dict[str, Any] = {}
    heading_changes: dict[str, Any] = {}
    cal_path = None
    cal_set = False
    seen: set[str] = set()
    items = [s.strip() for s in spec.split(",")]
    if not spec.strip() or any(not s for s in items):
        raise ConfigError(f"{where}: expected KEY=VALUE items separated by commas (keys: "
                          f"{', '.join(COMPARE_KEYS)}), found an empty item")
    for item in items:
        key, eq, value = (s.strip() for s in item.partition("="))
        if key not in COMPARE_KEYS:
            raise ConfigError(f"{where}: expected KEY=VALUE with KEY one of {', '.join(COMPARE_KEYS)}, "
                              f"found {key!r}")
        if key in seen:
            raise ConfigError(f"{where}: expected each key once, found {key!r} twice")
        seen.add(key)
        if key == "match":
            if value not in ("", "on", "off"):
                raise ConfigError(f"{where}: expected match, match=on or match=off, found {item!r}")
            changes["positioner"] = "dead-reckoning" if value == "off" else "map-match"
            continue
        if not eq or not value:
            raise ConfigError(f"{where}: expected a value after {key}=, found {item!r}")
        choices = {"heading": ("auto", *HEADING_SOURCES), "magnetometer": MAGNETOMETERS, "carry": CARRIES,
                   "stride-model": tuple(MODELS), "online-calibration": ("none", *METHODS),
                   "refine": ("on", "off")}.get(key)
        if choices is not None and value not in choices:
            raise ConfigError(f"{where}: expected {key}= one of {', '.join(choices)}, found {value!r}")
        if key == "heading":
            changes["heading_source"] = value
        elif key == "stride-model":
            changes["stride_model"] = value
        elif key in ("magnetometer", "carry"):
            changes[key] = value
        elif key == "online-calibration":
            changes["calibration_method"] = None if value == "none" else value
        elif key == "refine":
            from pdr.calibration.online import RefineConfig

            heading_changes["refine"] = RefineConfig() if value == "on" else None
        elif key == "calibration":
            cal_set = True
            cal_path = None if value == "none" else value
        elif key == "declination":
            if value in ("auto", "none"):
                changes["declination"] = None if value == "none" else "auto"
            else:
                try:
                    changes["declination"] = float(value)
                except ValueError:
                    raise ConfigError(f"{where}: expected declination= auto, none or degrees, "
                                      f"found {value!r}") from None
    return CompareSpec(spec, changes, cal_path, cal_set, heading_changes)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``pdr replay``."""
    from pdr.commands._batch import add_pipeline_arguments

    p.add_argument("traces", nargs="+", metavar="TRACE_OR_DIR", help="recordings (with ground truth, or their tracks alone): files, folders (searched recursively) or globs")
    p.add_argument("--out", metavar="PAGE.html", required=True, help="the page to write (.html)")
    p.add_argument("--compare", action="append", default=[], metavar="SPEC",
                   help="also draw the track of another pipeline choice: KEY=VALUE[,KEY=VALUE...] with KEY one of "
                        + ", ".join(COMPARE_KEYS) + " (e.g. heading=compass, online-calibration=ellipsoid, "
                        "calibration=CAL.json, match); repeatable")
    p.add_argument("--title", default=None, help="the page's title (default: the first trace's name)")
    p.add_argument("--profile", metavar="P", help="stride profile JSON (pdr profile)")
    add_pipeline_arguments(p)


def run(args: argparse.Namespace) -> int:
    """Track every trace (and its --match / --compare variants) and write one page with all of them.

    A trace that cannot be read or tracked is left out and listed at the end (exit 2 after the
    page is written with the others); a --compare track that fails on one trace is left out of
    that trace with a warning.
    """
    from pathlib import Path

    from pdr.calibration import MagCalibration
    from pdr.commands._batch import (
        batch_plans,
        config_from_args,
        each_trace,
        load_calibration,
        load_profile,
        pipeline_inputs,
        venue_for,
    )
    from pdr.commands._common import Failure, batch_exit_code, check_outputs, report_failures, report_run
    from pdr.pipeline.run import finish_track, prepare_track, run_pipeline
    from pdr.view.replay import replay_walk, write_replay

    specs = [parse_compare(s) for s in args.compare]
    from pdr.commands._inputs import expand_recording_paths

    args.traces = expand_recording_paths(args.traces)
    cfg = config_from_args(args)
    cmp_cals = [s.calibration_path for s in specs if s.calibration_path]
    outputs = [("--out", args.out)]
    inputs = [*args.traces, *pipeline_inputs(args), args.profile, *cmp_cals]
    check_outputs(outputs, inputs)
    if Path(args.out).suffix.lower() not in (".html", ".htm"):
        raise ConfigError(f"--out {args.out}: expected a .html file, found the suffix {Path(args.out).suffix!r}")
    cal = load_calibration(args)
    prof = load_profile(args.profile)
    cmp_cal = {p: MagCalibration.load(p) for p in cmp_cals}
    plans = batch_plans(args, cal)
    seen: set[str] = set()
    failures: list[Failure] = []
    match_args = argparse.Namespace(**{**vars(args), "match": True})

    def work(path, tr, fp):  # noqa: ANN001, ANN202
        results = []
        # one preparation (heading, steps, strides) for the dead-reckoned and the matched track
        prep = prepare_track(tr, cfg, fp, cal, prof, venue=venue_for(fp, args, plans) if args.match else None)
        res = finish_track(prep, "dead-reckoning")
        report_run(tr, res, path, args.online_calibration, seen=seen)
        results.append(("dead reckoning", "dead-reckoning", res))
        if args.match:
            m = finish_track(prep, "map-match")
            report_run(tr, m, path, args.online_calibration, seen=seen)
            results.append(("map matching", "map-match", m))
        for s in specs:
            c = s.apply(cfg)
            venue = venue_for(fp, match_args, plans) if c.positioner == "map-match" else None
            try:
                r = run_pipeline(tr, c, fp, cmp_cal.get(s.calibration_path) if s.calibration_set else cal, prof,
                                 venue=venue)
            except Exception as e:  # noqa: BLE001 - degrade: this comparison is left out of this walk
                say(f"warning: {path}: --compare {s.label}: {e}; not drawn")
                continue
            results.append((s.label, "compare", r))
        walk = replay_walk(path, tr, results, fp)
        for w in walk.warnings:
            say(f"warning: {w}")
        return walk

    done = each_trace(args, outputs, plans, seen, failures, work)
    if done:
        walks = [d[4] for d in done]
        title = args.title or (f"pdr replay: {Path(walks[0].name).name}" if len(walks) == 1
                               else f"pdr replay: {len(walks)} walks")
        write_replay(args.out, walks, title, inputs=inputs)
        size = Path(args.out).stat().st_size
        say(f"wrote {args.out}: {len(walks)} walk{'s' if len(walks) > 1 else ''}, {size / 1e6:.2f} MB")
    report_failures(failures, f"{len(failures)} of {len(args.traces)} traces failed (listed above); "
                    f"{len(done)} replayed" + ("" if done else f", {args.out} not written"), len(args.traces))
    return batch_exit_code(failures)
