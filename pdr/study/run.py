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

import dataclasses
import math
import zlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pdr.errors import ConfigError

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

#: The calibration choices of the default grid (the paper's three, the better fits, the OS's own).
CALIBRATIONS = ("none", "paper-hard-iron", "paper-hv", "paper-sensor", "sphere", "ellipsoid", "gyro-hard-iron",
                "auto", "os")
#: The paper's methods, and the better fits, as the report ranks them.
PAPER_METHODS = ("paper-hard-iron", "paper-hv", "paper-sensor")
FALLBACKS = ("os", "skip")


@dataclass(frozen=True)
class SensitivityConfig:
    """The pipeline the heading bias and noise are injected into, and their values.

    Attributes
    ----------
    calibration, heading : str
        Its calibration method and heading source.
    declination : bool
    map_matching : bool
    bias_deg : tuple of float
        Constant biases added to every step's heading, deg clockwise (0..10 by default).
    noise_deg : tuple of float
        1-σ of a white noise added to each step's heading, deg.
    noise_seeds : int
        Draws of the noise per σ (averaged).
    """

    calibration: str = "os"
    heading: str = "fusion"
    declination: bool = True
    map_matching: bool = False
    bias_deg: tuple[float, ...] = tuple(float(b) for b in range(11))
    noise_deg: tuple[float, ...] = (0.0, 5.0, 10.0, 15.0, 20.0)
    noise_seeds: int = 3


@dataclass(frozen=True)
class StudyConfig:
    """The study's grid and options (frozen).

    Attributes
    ----------
    calibrations : tuple of str
        Methods of :data:`pdr.calibration.METHODS` fitted to each walk.
    headings : tuple of str
        Heading sources (``compass``, ``fusion``, ...).
    declinations : tuple of bool
        Declination on (WMM) and / or off.
    map_matching : tuple of bool
        Dead reckoning (False) and / or map matching (True).
    fallback : {"os", "skip"}
        What a refused calibration does: the OS-calibrated stream, or the walk left out of that method.
    profile : str or None
        A stride profile JSON (``pdr profile``) used for every walk; None: the population default.
    particles, seed : int
        Map matching's particles and seed.
    sensitivity : SensitivityConfig
    source : str
        Where the config came from (a TOML file, or ``defaults``).
    field_reference : {"self", "wmm"}
        ``self``: every fit judged by its own consistency (the World Magnetic Model warns);
        ``wmm``: the model's strength and dip gate the fits (``[options] field_reference``).
    """

    calibrations: tuple[str, ...] = CALIBRATIONS
    headings: tuple[str, ...] = ("compass", "fusion")
    declinations: tuple[bool, ...] = (True, False)
    map_matching: tuple[bool, ...] = (False, True)
    fallback: str = "os"
    profile: str | None = None
    particles: int = 1000
    seed: int = 0
    sensitivity: SensitivityConfig = field(default_factory=SensitivityConfig)
    source: str = "defaults"
    field_reference: str = "self"

    def cells(self) -> list[tuple[str, str, bool, bool]]:
        """Every (calibration, heading, declination, map matching) of the grid, in the report's order."""
        return [(c, h, d, m) for c in self.calibrations for h in self.headings for d in self.declinations
                for m in self.map_matching]

    def to_dict(self) -> dict:
        """JSON-ready."""
        return dataclasses.asdict(self)


def cell_name(cell: Sequence[Any]) -> str:
    """``"os / fusion / decl on / DR"``: a grid cell's name in the tables."""
    c, h, d, m = cell
    return f"{c} / {h} / decl {'on' if d else 'off'} / {'MM' if m else 'DR'}"


def _choices(where: str, key: str, v: Any, allowed: Sequence[Any] | None, kind: type) -> tuple:
    vals = v if isinstance(v, list) else [v]
    if not vals:
        raise ConfigError(f"{where}: {key}: expected at least one choice, found an empty list")
    for x in vals:
        if not isinstance(x, kind) or (kind is not bool and isinstance(x, bool)):
            raise ConfigError(f"{where}: {key}: expected {kind.__name__} values, found {x!r}")
        if allowed is not None and x not in allowed:
            raise ConfigError(f"{where}: {key}: expected one of {', '.join(map(str, allowed))}, found {x!r}")
    return tuple(dict.fromkeys(vals))


def _numbers(where: str, key: str, v: Any, lo: float, hi: float) -> tuple[float, ...]:
    vals = v if isinstance(v, list) else [v]
    out = []
    for x in vals:
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not (math.isfinite(x) and lo <= x <= hi):
            raise ConfigError(f"{where}: {key}: expected numbers in {lo:g}..{hi:g}, found {x!r}")
        out.append(float(x))
    if not out:
        raise ConfigError(f"{where}: {key}: expected at least one number, found an empty list")
    return tuple(out)


def _only(where: str, table: str, d: dict, keys: Sequence[str]) -> None:
    unknown = sorted(set(d) - set(keys))
    if unknown:
        raise ConfigError(f"{where}: [{table}]: expected keys {', '.join(keys)}, found {', '.join(unknown)}")


def load_study_config(path: str | Path | None = None) -> StudyConfig:
    """The study's config from a TOML file (None: :class:`StudyConfig` defaults, every choice).

    The file::

        [grid]
        calibration = ["os", "sphere", "paper-hv"]   # pdr.calibration.METHODS
        heading = ["compass", "fusion"]              # heading sources
        declination = [true, false]
        map_matching = [false, true]

        [options]
        fallback = "os"          # a refused calibration: "os" stream, or "skip" the walk
        field_reference = "self" # "wmm": the World Magnetic Model gates the fits (default: it warns)
        profile = "me.json"      # stride profile (relative to the TOML file); default: population
        particles = 1000
        seed = 0

        [sensitivity]
        calibration = "os"
        heading = "fusion"
        declination = true
        map_matching = false
        bias_deg = [0, 2, 4, 6, 8, 10]
        noise_deg = [0, 10, 20]
        noise_seeds = 3

    Raises
    ------
    ConfigError
        Not TOML, an unknown table, key or choice (the message names the file).
    """
    if path is None:
        return StudyConfig()
    try:
        import tomllib
    except ImportError:  # Python 3.10
        import tomli as tomllib  # type: ignore[no-redef]
    from pdr.calibration import METHODS
    from pdr.heading.sources import HEADING_SOURCES

    where = str(path)
    try:
        with open(path, "rb") as f:
            doc = tomllib.load(f)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{where}: expected a TOML study config, found invalid TOML ({e})") from None
    _only(where, "top level", doc, ("grid", "options", "sensitivity"))
    for t in doc:
        if not isinstance(doc[t], dict):
            raise ConfigError(f"{where}: {t}: expected a table [{t}], found {type(doc[t]).__name__}")
    kw: dict[str, Any] = {"source": where}
    g = doc.get("grid", {})
    _only(where, "grid", g, ("calibration", "heading", "declination", "map_matching"))
    heads = tuple(HEADING_SOURCES)
    if "calibration" in g:
        kw["calibrations"] = _choices(where, "grid.calibration", g["calibration"], METHODS, str)
    if "heading" in g:
        kw["headings"] = _choices(where, "grid.heading", g["heading"], heads, str)
    if "declination" in g:
        kw["declinations"] = _choices(where, "grid.declination", g["declination"], None, bool)
    if "map_matching" in g:
        kw["map_matching"] = _choices(where, "grid.map_matching", g["map_matching"], None, bool)
    o = doc.get("options", {})
    _only(where, "options", o, ("fallback", "profile", "particles", "seed", "field_reference"))
    if "fallback" in o:
        kw["fallback"] = _choices(where, "options.fallback", o["fallback"], FALLBACKS, str)[0]
    if "field_reference" in o:
        kw["field_reference"] = _choices(where, "options.field_reference", o["field_reference"], ("self", "wmm"),
                                         str)[0]
    if "profile" in o:
        if not isinstance(o["profile"], str) or not o["profile"]:
            raise ConfigError(f"{where}: options.profile: expected the path of a stride profile, found {o['profile']!r}")
        p = Path(o["profile"])
        kw["profile"] = str(p if p.is_absolute() else Path(path).parent / p)
    for key, lo, hi in (("particles", 10, 100000), ("seed", 0, 2**31 - 1)):
        if key in o:
            v = o[key]
            if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
                raise ConfigError(f"{where}: options.{key}: expected a whole number in {lo}..{hi}, found {v!r}")
            kw[key] = v
    s = doc.get("sensitivity", {})
    _only(where, "sensitivity", s, ("calibration", "heading", "declination", "map_matching", "bias_deg",
                                    "noise_deg", "noise_seeds"))
    skw: dict[str, Any] = {}
    if "calibration" in s:
        skw["calibration"] = _choices(where, "sensitivity.calibration", s["calibration"], METHODS, str)[0]
    if "heading" in s:
        skw["heading"] = _choices(where, "sensitivity.heading", s["heading"], heads, str)[0]
    for key in ("declination", "map_matching"):
        if key in s:
            skw[key] = _choices(where, f"sensitivity.{key}", s[key], None, bool)[0]
    if "bias_deg" in s:
        skw["bias_deg"] = _numbers(where, "sensitivity.bias_deg", s["bias_deg"], -45.0, 45.0)
        if len(set(skw["bias_deg"])) < 2:
            raise ConfigError(f"{where}: sensitivity.bias_deg: expected at least two biases, found {s['bias_deg']!r}")
    if "noise_deg" in s:
        skw["noise_deg"] = _numbers(where, "sensitivity.noise_deg", s["noise_deg"], 0.0, 90.0)
    if "noise_seeds" in s:
        v = s["noise_seeds"]
        if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= 100:
            raise ConfigError(f"{where}: sensitivity.noise_seeds: expected a whole number in 1..100, found {v!r}")
        skw["noise_seeds"] = v
    return StudyConfig(**kw, sensitivity=SensitivityConfig(**skw))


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
    tr = read_trace(task.path)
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
                own = base.replace(heading_source=h, refine_calibration=c != "none")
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

