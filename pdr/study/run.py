"""The end-to-end study: every calibration choice, and every degree of heading error, scored by path error.

A grid of pipelines (:class:`StudyConfig`, from a TOML file by :func:`load_study_config`)::

    calibration x heading source x declination on/off x positioner (dead reckoning / map matching)

is run over traces with ground truth. Each trace is read and prepared (:func:`pdr.pipeline.run.prepare_track`)
once per (calibration, heading source); the declination and positioner variants are
:func:`pdr.pipeline.run.finish_track` of that preparation. Declination off is the declination-on
preparation finished with ``heading_offset_deg = -declination`` (the declination is a constant
added after fusion; a test checks it equals a run with ``declination=None``).

Each method is fitted on the data made for it in the recording (:func:`pdr.calibration.fit_method`:
the 3-D fits on a tumble, the paper's 2-D fits on a flat turn, the walk when the recording holds no
calibration motion), found once per trace (:func:`pdr.calibration.data.find_calibration_data`). A
method whose data the recording lacks is *not applicable* there: not scored, never ranked. Every
fitted method is scored twice: **as fitted** (its own correction, whatever its checks say) and
**as a user gets it** (refused → ``fallback``: ``"os"``, the OS-calibrated stream, or ``"skip"``).
``none`` is the raw stream as recorded, never refused.

Sensitivity: one chosen pipeline gets a constant heading bias b (``bias_deg``) and a white heading
noise σ (``noise_deg``, seeded) and the path error is scored against it. For a straight walk of
length L a bias b moves the final point by ``2 L sin(b / 2) ≈ L b``: 1.745 % of the distance per
degree; the mean error over the walk grows half as fast (``L b / 2``).

Each trace is one task of :func:`pdr.study.runner.run_tasks` (in this process, local processes or a Dask
cluster, with the same results); a trace that fails is a failure with its reason, the rest go on.
The report (Markdown, one self-contained HTML, JSON) is written by :mod:`pdr.study.report`.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pdr.errors import ConfigError
from pdr.study.config import (
    CALIBRATIONS,
    SensitivityConfig,
    StudyConfig,
    cell_name,
    load_study_config,
)
from pdr.study.config import FALLBACKS as FALLBACKS  # re-exported: pdr.study forwards run's public names
from pdr.study.config import PAPER_METHODS as PAPER_METHODS

__all__ = [
    "CALIBRATIONS",
    "StudyConfig",
    "SensitivityConfig",
    "StudyTask",
    "TraceStudy",
    "load_study_config",
    "study_trace",
    "run_study",
    "cell_name",
    "sensitivity_slope",
]


@dataclass(frozen=True)
class StudyTask:
    """One trace's work: its file, its group, its plan, the config (what a worker is sent)."""

    path: str
    group: str
    config: StudyConfig
    map_path: str | None = None
    level: str | None = None
    no_map: bool = False
    profile: Any = None
    format: str | None = None  # noqa: A003 - the recordings' format (--format), None to detect


@dataclass(frozen=True)
class TraceStudy:
    """One trace's results over the grid.

    Attributes
    ----------
    path, group : str
    cells : dict
        ``(calibration, heading, declination, map matching)`` -> dict with ``stats`` (the
        :func:`pdr.pipeline.evaluate.error_stats`), ``drift_pct``, ``err_m`` (per truth point, m), ``track_xy``,
        or ``error`` (why the cell failed), and ``skipped`` (refused, with ``fallback="skip"``).
    calibration : dict
        method -> ``{"used": bool, "method": fitted method, "reason": str}`` (from ``info["calibration"]``).
    declination_deg : float or None
    truth_xy : (K, 2) float
    length_m, displacement_m : float
        The truth polyline's length and its start-to-end distance.
    sensitivity : dict
        ``bias_deg``, ``final_m``, ``mean_m`` (per bias), ``noise_deg``, ``noise_final_m``,
        ``noise_mean_m`` (per σ, averaged over the seeds), or ``error``.
    warnings : list of str
        The reader's repairs.
    map_path : str or None
    cells_fitted : dict
        As ``cells``, scored **as fitted** (the method's own correction whatever its checks say);
        ``{"not_applicable": reason}`` where the recording holds no data for the method. For an
        accepted method the same dict as in ``cells`` (which is what a user gets).
    calibration_data : str
        What calibration data the recording holds, one line.
    heading_truth : bool
        The truth has a walking heading (cells then hold ``heading``).
    """

    path: str
    group: str
    cells: dict
    calibration: dict
    declination_deg: float | None
    truth_xy: np.ndarray
    length_m: float
    displacement_m: float
    sensitivity: dict
    warnings: list
    map_path: str | None = None
    cells_fitted: dict = field(default_factory=dict)
    calibration_data: str = ""
    heading_truth: bool = False


_PLANS: dict = {}  # a process's floor plans, by (file, level)


def _plan(task: StudyTask, trace: Any) -> tuple[Any, str | None]:
    from pdr.pipeline.run import resolve_map

    map_path, level = task.map_path, task.level
    if map_path is None and not task.no_map:
        map_path, own = resolve_map(trace, task.path)
        level = level or own
    if map_path is None:
        return None, None
    key = (str(map_path), level)
    if key not in _PLANS:
        from pdr.floorplan import load_floorplan

        _PLANS[key] = load_floorplan(map_path, level=level) if level else load_floorplan(map_path)
    return _PLANS[key], str(map_path)


def _score(trace: Any, res: Any, fp: Any, name: str) -> dict:
    from pdr.pipeline.evaluate import evaluate_one

    row = evaluate_one(trace, res, fp, name)
    heading = None
    if row.extra.get("heading_rms_deg") is not None:
        heading = {"median_deg": row.extra.get("heading_median_abs_deg"), "rms_deg": row.extra["heading_rms_deg"],
                   "mean_deg": row.extra.get("heading_mean_deg")}
    return {"stats": row.stats, "drift_pct": row.extra.get("drift_pct"), "err_m": row.err_m,
            "track_xy": row.track_xy, "wall_crossings": row.extra.get("wall_crossings"), "heading": heading}


def _brief(e: BaseException, path: str) -> str:
    msg = " ".join(str(e).split())
    return msg[len(path) + 2:] if msg.startswith(path + ": ") else msg


def study_trace(task: StudyTask) -> TraceStudy:
    """Run the grid and the sensitivity on one trace (a task of :func:`pdr.study.runner.run_tasks`).

    Raises
    ------
    TraceError, ConfigError
        The trace cannot be read, has no positional truth, or its plan fails. A cell that fails
        (e.g. map matching without a plan) is recorded in ``cells`` with its reason.
    """
    from pdr.calibration.data import find_calibration_data
    from pdr.calibration.from_trace import fit_method, os_bias_ut
    from pdr.calibration.quality import Tolerances
    from pdr.errors import TraceError
    from pdr.io import read_trace
    from pdr.pipeline.run import PipelineConfig, prepare_track
    from pdr.position.mapmatch import MatchConfig
    from pdr.position.track import truth_xy
    from pdr.trace import MAG

    cfg = task.config
    tr = read_trace(task.path, format=task.format)
    if tr.truth is None or not len(tr.truth) or not (tr.truth.has_xy or tr.truth.has_latlon):
        raise TraceError(f"{task.path}: expected ground-truth positions, found none")
    fp, map_path = _plan(task, tr)
    _, txy, _, _ = truth_xy(tr, fp)
    if len(txy) < 2:
        raise TraceError(f"{task.path}: expected at least two ground-truth points, found {len(txy)}")
    base = PipelineConfig(match=MatchConfig(n_particles=cfg.particles, seed=cfg.seed),
                          field_reference=cfg.field_reference)
    sens = cfg.sensitivity
    data = find_calibration_data(tr)
    methods = list(dict.fromkeys([*cfg.calibrations, sens.calibration]))
    fits = {c: fit_method(tr, c, data, Tolerances(field_reference=cfg.field_reference), where=task.path)
            for c in methods}
    ob = os_bias_ut(tr)
    os_bias = None if ob is None else [round(float(v), 3) for v in ob]
    calib = {}
    for c, res in fits.items():
        d = res.to_dict()
        d["reason"] = None if d["reason"] is None else _brief(Exception(d["reason"]), task.path)
        d["os_bias_ut"] = os_bias
        calib[c] = d
    preps: dict[tuple[str, str], Any] = {}
    prep_err: dict[tuple[str, str], str] = {}

    def prepared(kind: str, c: str, h: str) -> Any:
        """The preparation of method ``c`` under heading ``h``: ``own`` (its fit) or ``fallback``."""
        key = (c if kind == "own" else "\0fallback", h)
        if key in preps or key in prep_err:
            return preps.get(key)
        res = fits.get(c)
        try:
            if kind == "fallback":
                mag = "os" if tr.has(MAG) else "auto"
                prep = prepare_track(tr, base.replace(heading_source=h, magnetometer=mag), fp, None, task.profile,
                                     calibration_data=data)
            elif res.calibration is None:  # none / os on a recording whose only magnetometer is the OS's
                prep = prepare_track(tr, base.replace(heading_source=h), fp, None, task.profile, calibration_data=data)
            else:
                own = base.replace(heading_source=h)
                own = own.with_heading(refine=None) if c == "none" else own
                prep = prepare_track(tr, own, fp, res.calibration, task.profile, calibration_data=data)
        except Exception as e:  # noqa: BLE001 - a preparation's failure is its cells' reason
            prep_err[key] = _brief(e, task.path)
            return None
        preps[key] = prep
        return prep

    decl = None
    cells: dict = {}
    fitted: dict = {}
    fallback_cells: dict = {}
    for cell in cfg.cells():
        c, h, d, m = cell
        res = fits[c]
        if res.status in ("not-applicable", "failed"):
            fitted[cell] = {"not_applicable": calib[c]["reason"]} if res.status == "not-applicable" else {
                "error": calib[c]["reason"]}
        else:
            prep = prepared("own", c, h)
            fitted[cell] = (_finish(tr, prep, fp, task.path, d, m) if prep is not None
                            else {"error": prep_err[(c, h)]})
            if prep is not None and decl is None and prep.info.get("declination_deg") is not None:
                decl = float(prep.info["declination_deg"])
        if res.status == "accepted":
            cells[cell] = fitted[cell]
        elif cfg.fallback == "skip":
            cells[cell] = {"skipped": True}
        else:  # the fallback stream: the same cell for every method refused on this walk, scored once
            if (h, d, m) not in fallback_cells:
                prep = prepared("fallback", c, h)
                fallback_cells[(h, d, m)] = (_finish(tr, prep, fp, task.path, d, m) if prep is not None
                                             else {"error": prep_err[("\0fallback", h)]})
            cells[cell] = fallback_cells[(h, d, m)]
    sres = fits[sens.calibration]
    sprep = prepared("own" if sres.status in ("accepted", "refused") else "fallback", sens.calibration, sens.heading)
    if sprep is not None and decl is None and sprep.info.get("declination_deg") is not None:
        decl = float(sprep.info["declination_deg"])
    sensitivity = _sensitivity(tr, sprep, fp, task, sens)
    if sprep is None:
        sensitivity = {"error": next(iter(prep_err.values()), "not prepared")}
    seg = np.hypot(*np.diff(txy, axis=0).T)
    has_heading = tr.truth is not None and "walk_heading_true_deg" in getattr(tr.truth, "series", {})
    return TraceStudy(
        path=task.path, group=task.group, cells=cells, calibration=calib, declination_deg=decl,
        truth_xy=np.asarray(txy), length_m=float(seg.sum()), displacement_m=float(np.hypot(*(txy[-1] - txy[0]))),
        sensitivity=sensitivity, warnings=[str(w) for w in getattr(tr, "warnings", ()) or ()], map_path=map_path,
        cells_fitted=fitted, calibration_data=data.describe(), heading_truth=bool(has_heading))


def _finish(tr: Any, prep: Any, fp: Any, path: str, declination: bool, matching: bool,
            offset_deg: float = 0.0, noise_deg: float = 0.0, seed: int = 0) -> dict:
    """One cell: the preparation positioned (declination taken back when off), scored; or its ``error``."""
    from pdr.pipeline.run import finish_track

    d = prep.info.get("declination_deg")
    off = offset_deg + (-float(d) if (not declination and d is not None) else 0.0)
    try:
        if matching and fp is None:
            raise ConfigError("map matching: expected a floor plan, found none")
        res = finish_track(prep, "map-match" if matching else "dead-reckoning", heading_offset_deg=off,
                           heading_noise_deg=noise_deg, seed=seed)
        return _score(tr, res, fp, path)
    except Exception as e:  # noqa: BLE001 - a cell's failure is recorded, the others go on
        return {"error": _brief(e, path)}


def _sensitivity(tr: Any, prep: Any, fp: Any, task: StudyTask, sens: SensitivityConfig) -> dict:
    if prep is None:
        return {"error": "not prepared"}
    out: dict[str, Any] = {"bias_deg": list(sens.bias_deg), "final_m": [], "mean_m": [],
                           "noise_deg": list(sens.noise_deg), "noise_final_m": [], "noise_mean_m": []}
    for b in sens.bias_deg:
        r = _finish(tr, prep, fp, task.path, sens.declination, sens.map_matching, offset_deg=b)
        if "error" in r:
            return {"error": r["error"]}
        out["final_m"].append(float(r["err_m"][-1]))
        out["mean_m"].append(float(r["stats"]["mean_m"]))
    # the noise's seeds: the study's seed and the file's name (the same whichever way it runs)
    s0 = (task.config.seed * 1000003 + zlib.crc32(Path(task.path).name.encode())) % (2**31)
    for sig in sens.noise_deg:
        fin, mean = [], []
        for k in range(sens.noise_seeds if sig > 0 else 1):
            r = _finish(tr, prep, fp, task.path, sens.declination, sens.map_matching, noise_deg=sig, seed=s0 + k)
            if "error" in r:
                return {"error": r["error"]}
            fin.append(float(r["err_m"][-1]))
            mean.append(float(r["stats"]["mean_m"]))
        out["noise_final_m"].append(float(np.mean(fin)))
        out["noise_mean_m"].append(float(np.mean(mean)))
    return out


def sensitivity_slope(bias_deg: Sequence[float], err_m: Sequence[float], length_m: float) -> float:
    """Least-squares slope of an error against the bias, per metre of walk: % of the length per degree.

    Examples
    --------
    >>> round(sensitivity_slope([0, 1, 2], [0.0, 1.745, 3.49], 100.0), 3)
    1.745
    """
    b = np.asarray(bias_deg, dtype=float)
    e = np.asarray(err_m, dtype=float)
    if b.size < 2 or not length_m > 0 or np.ptp(b) == 0:
        return math.nan
    slope = float(np.polyfit(b, e, 1)[0])
    return 100.0 * slope / float(length_m)


def run_study(tasks: Sequence[StudyTask], *, jobs: int = 1, scheduler: Any = None,
              progress: bool = False) -> list[Any]:
    """Every task through :func:`pdr.study.runner.run_tasks`: a :class:`~pdr.study.runner.TaskOutcome` per trace, in order.

    An outcome's ``value`` is the trace's :class:`TraceStudy`; a trace that failed has its ``error``.
    """
    from pdr.study.runner import run_tasks

    return run_tasks(study_trace, list(tasks), jobs=jobs, scheduler=scheduler, progress=progress,
                     desc="study")
