"""The study's summary: every number, JSON-ready (``results.json``); the report is :mod:`pdr.study.report`.

:func:`summarize` pools the per-trace results of :func:`pdr.study.run.study_trace`:

- every calibration scored twice: **as fitted** (the method's own correction, whatever its checks
  say: ``TraceStudy.cells_fitted``) and **as a user gets it** (a refused fit replaced by the fallback:
  ``TraceStudy.cells``); the ranking is of the first, with the accepted / refused / not applicable /
  failed counts beside and the second's median / P75;
- ties: the ranked methods are grouped into tiers by a **paired comparison** (:func:`paired_difference`
  of the walks' median errors: median difference, bootstrap 95 % interval, Wilcoxon signed-rank p); a
  method whose difference from its tier's first is not significant (an interval containing 0, p ≥ 0.05,
  or fewer than 5 walks in common) is tied with it (rank ``"1="``);
- does the gate help (walks accepted against walks refused), the heading error where the truth has a
  heading, the fitted hard iron against the phone's own bias estimate;
- the refusal reasons by kind with the median and range of each of their numbers;
- the sensitivity runs reduced to slopes: the final-point error and the mean error per metre of walk
  per degree of bias (%/deg); per metre of start-end distance only where that distance is not near zero.

"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from pdr.study.config import PAPER_METHODS, StudyConfig, cell_name
from pdr.study.data_kinds import calibration_data_kinds
from pdr.study.paired import MIN_PAIRED_WALKS, paired_difference
from pdr.study.reasons import reason_kind, reason_parts, tally
from pdr.study.run import TraceStudy, sensitivity_slope

__all__ = ["summarize", "reason_kind", "reason_parts", "paired_difference", "STATUSES", "MIN_PAIRED_WALKS"]

#: The files :func:`write_report` writes into the report folder (figures beside them).
REPORT_FILES = ("report.md", "report.html", "results.json")
FIGURES = ("cdf_calibration.png", "cdf_factors.png", "sensitivity.png", "tracks.png")
#: A calibration's status on one walk (``TraceStudy.calibration[method]["status"]``).
STATUSES = ("accepted", "refused", "not-applicable", "failed")
#: Walks listed one by one in the report's calibration-data table (more: counts by kind only).
MAX_WALK_ROWS = 20


# --------------------------------------------------------------------------- reasons (pdr.study.reasons)


def _tally_text(t: dict) -> str:
    """``"residual 9.5 (8.2–25.1) % of the field exceeds 8 % ×12; ..."``: a tally in one line."""
    return "; ".join(f"{v['text']} ×{v['count']}" for v in t.values())


# --------------------------------------------------------------------------- one walk's values


def _fitted(r: TraceStudy) -> dict:
    """The walk's cells as fitted (``cells_fitted``; a study made before it existed: ``cells``)."""
    return getattr(r, "cells_fitted", None) or r.cells


def _status(r: TraceStudy, method: str, cell: tuple | None = None) -> str | None:
    """One of :data:`STATUSES` for the method on the walk, or None (the method was not run)."""
    info = r.calibration.get(method)
    if info:
        s = info.get("status")
        if s in STATUSES:
            return s
        return "accepted" if info.get("used", True) else "refused"
    c = _fitted(r).get(cell) if cell is not None else None
    if c is None:
        return None
    if "not_applicable" in c:
        return "not-applicable"
    return "failed" if "error" in c else "accepted"


def _scored(c: dict | None) -> bool:
    return bool(c) and "stats" in c and np.asarray(c.get("err_m", ())).size > 0


def _walk_median(c: dict) -> float:
    e = np.asarray(c["err_m"], dtype=float)
    return float(np.median(e)) if e.size and np.isfinite(e).all() else math.nan


def _stats(e: np.ndarray) -> dict:
    from pdr.pipeline.evaluate import error_stats

    s = error_stats(e)
    return {k: s[k] for k in ("n", "mean_m", "median_m", "p75_m", "p95_m")}


def _pooled(cells: Sequence[dict]) -> dict:
    """Median / P75 / mean of every truth point of the scored cells."""
    errs = np.concatenate([np.asarray(c["err_m"], dtype=float) for c in cells]) if cells else np.zeros(0)
    return _stats(errs)


def _median(v: Sequence[float]) -> float | None:
    a = np.asarray([x for x in v if x is not None], dtype=float)
    a = a[np.isfinite(a)]
    return float(np.median(a)) if a.size else None


def _jsonable(v: Any) -> Any:
    """The value with numpy arrays and scalars as lists and numbers (strict JSON is the writer's)."""
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return _jsonable(v.tolist())
    if isinstance(v, np.generic):
        return v.item()
    if v is None or isinstance(v, (str, int, float, bool)):
        return v
    return str(v)


def _reference(cfg: StudyConfig) -> tuple[bool, bool]:
    """The declination and positioner the calibrations are ranked at: on and dead reckoning where in the grid."""
    d = True if True in cfg.declinations else cfg.declinations[0]
    m = False if False in cfg.map_matching else cfg.map_matching[0]
    return d, m


# --------------------------------------------------------------------------- the summary


def summarize(config: StudyConfig, results: Sequence[TraceStudy], failures: Sequence[dict] = ()) -> dict:
    """Every number of the study, JSON-ready (``results.json``), from the per-trace results.

    Parameters
    ----------
    config : StudyConfig
    results : sequence of TraceStudy
        The traces that were studied, in order.
    failures : sequence of dict
        ``{"file", "error"}`` of the traces that failed.

    Returns
    -------
    dict
        ``groups``, ``reference`` (the declination and positioner of the ranking), ``choices`` (per
        cell and group: as fitted and as a user gets it), ``ranking`` (per group and heading source:
        the ranked calibrations as fitted, with tiers and paired comparisons), ``ties``,
        ``not_applicable`` (per group: methods with no walk they apply to), ``gate`` (per group and
        heading: accepted against refused walks), ``hard_iron_vs_os``, ``calibration_data``,
        ``refusals`` (per method: counts and reasons with their numbers), ``sensitivity``, ``traces``
        and ``failures``. docs/study.md says what each key holds.
    """
    groups = list(dict.fromkeys(r.group for r in results))
    scopes = [*groups, "all"] if len(groups) > 1 else groups or ["all"]

    def members(g: str) -> list[tuple[int, TraceStudy]]:
        return [(i, r) for i, r in enumerate(results) if g == "all" or r.group == g]

    d_ref, m_ref = _reference(config)
    choices = [_choice(cell, scopes, members) for cell in config.cells()]
    refusals = _refusals(config, results, scopes, members)
    ranking: dict[str, dict] = {}
    ties: dict[str, dict] = {}
    gate: dict[str, dict] = {}
    not_applicable: dict[str, list] = {}
    for g in scopes:
        rs = members(g)
        na = _not_applicable(config, rs, d_ref, m_ref)
        not_applicable[g] = na
        skip = {x["calibration"] for x in na}
        ranking[g], ties[g], gate[g] = {}, {}, {}
        for h in config.headings:
            ranking[g][h], ties[g][h] = _rank(config, rs, h, d_ref, m_ref, skip)
            gate[g][h] = _gate(config, rs, h, d_ref, m_ref)
    return {
        "groups": groups,
        "reference": {"declination": d_ref, "map_matching": m_ref},
        "choices": choices,
        "ranking": ranking,
        "ties": ties,
        "not_applicable": not_applicable,
        "gate": gate,
        "hard_iron_vs_os": {g: _hard_iron(config, members(g)) for g in scopes},
        "calibration_data": calibration_data_kinds(results),
        "refusals": refusals,
        "sensitivity": _sensitivity_summary(config, results, scopes, members),
        "traces": [_trace_dict(r, config) for r in results],
        "failures": list(failures),
    }


def _choice(cell: tuple, scopes: list, members: Callable) -> dict:
    entry: dict[str, Any] = {"name": cell_name(cell), "calibration": cell[0], "heading": cell[1],
                             "declination": cell[2], "map_matching": cell[3], "groups": {}}
    for g in scopes:
        rs = [r for _, r in members(g)]
        fit = [_fitted(r)[cell] for r in rs if _scored(_fitted(r).get(cell))]
        user = [r.cells[cell] for r in rs if _scored(r.cells.get(cell))]
        drifts = [c["drift_pct"] for c in fit if c.get("drift_pct") is not None]
        us = _pooled(user)
        entry["groups"][g] = {
            "traces": len(fit), **_pooled(fit),
            "drift_pct": float(np.median(drifts)) if drifts else None,
            "failed": sum(1 for r in rs if "error" in _fitted(r).get(cell, {})),
            "not_applicable": sum(1 for r in rs if "not_applicable" in _fitted(r).get(cell, {})),
            "skipped": sum(1 for r in rs if r.cells.get(cell, {}).get("skipped")),
            "user_traces": len(user), "user_median_m": us["median_m"], "user_p75_m": us["p75_m"],
        }
    return entry


def _counts(rs: Sequence[tuple[int, TraceStudy]], method: str, cell: tuple | None = None) -> dict:
    n = {"walks": 0, "accepted": 0, "refused": 0, "not_applicable": 0, "failed": 0}
    for _, r in rs:
        s = _status(r, method, cell)
        if s is None:
            continue
        n["walks"] += 1
        n[s.replace("-", "_")] += 1
    return n


def _refusals(config: StudyConfig, results: Sequence[TraceStudy], scopes: list, members: Callable) -> dict:
    out = {}
    for c in config.calibrations:
        rec: dict[str, Any] = {**_counts(list(enumerate(results)), c),
                               "groups": {g: _counts(members(g), c) for g in scopes}}
        infos = [r.calibration[c] for r in results if r.calibration.get(c)]
        refused = [i for i in infos if _status_of(i) == "refused"]
        rec["reasons"] = tally(i.get("reason") or "" for i in refused)
        rec["not_applicable_reasons"] = tally((i.get("reason") or "" for i in infos
                                                if _status_of(i) == "not-applicable"), split=False)
        rec["failed_reasons"] = tally((i.get("reason") or "" for i in infos if _status_of(i) == "failed"),
                                       split=False)
        rec["warnings"] = tally((w for i in infos for w in i.get("warnings") or ()), split=False)
        out[c] = rec
    return out


def _status_of(info: dict) -> str:
    s = info.get("status")
    return s if s in STATUSES else ("accepted" if info.get("used", True) else "refused")


def _not_applicable(config: StudyConfig, rs: Sequence[tuple[int, TraceStudy]], d_ref: bool, m_ref: bool) -> list:
    """The methods no walk of the group has data for: never ranked, listed with their reasons."""
    out = []
    for c in config.calibrations:
        cells = [(c, h, d_ref, m_ref) for h in config.headings]
        st = [_status(r, c, cells[0]) for _, r in rs]
        st = [s for s in st if s is not None]
        scored = any(_scored(_fitted(r).get(cell)) for _, r in rs for cell in cells)
        if not st or scored or any(s != "not-applicable" for s in st):
            continue
        why = []
        for _, r in rs:
            info = r.calibration.get(c) or {}
            text = info.get("reason") or next((_fitted(r)[k]["not_applicable"] for k in cells
                                               if "not_applicable" in _fitted(r).get(k, {})), "")
            why.append(text or "no data for this method in the recording")
        out.append({"calibration": c, "paper": c in PAPER_METHODS, "walks": len(st),
                    "reasons": tally(why, split=False)})
    return out


def _rank(config: StudyConfig, rs: Sequence[tuple[int, TraceStudy]], h: str, d_ref: bool, m_ref: bool,
          skip: set) -> tuple[list, dict]:
    """The ranking rows of one group and heading source, and its ties."""
    rows = []
    walk_med: dict[str, dict[int, float]] = {}
    for c in config.calibrations:
        if c in skip:
            continue
        cell = (c, h, d_ref, m_ref)
        fit = [(i, r, _fitted(r)[cell]) for i, r in rs if _scored(_fitted(r).get(cell))]
        user = [r.cells[cell] for _, r in rs if _scored(r.cells.get(cell))]
        walk_med[c] = {i: _walk_median(x) for i, _, x in fit}
        fs, us = _pooled([x for _, _, x in fit]), _pooled(user)
        head = [x["heading"]["median_deg"] for _, r, x in fit if getattr(r, "heading_truth", True)
                and isinstance(x.get("heading"), dict) and x["heading"].get("median_deg") is not None]
        rows.append({"calibration": c, "paper": c in PAPER_METHODS, "median_m": fs["median_m"], "p75_m": fs["p75_m"],
                     "traces": len(fit), **_counts(rs, c, cell),
                     "user_median_m": us["median_m"], "user_p75_m": us["p75_m"], "user_traces": len(user),
                     "heading_err_deg": _median(head), "heading_walks": len(head),
                     "rank": None, "rank_label": "–", "tier": None, "tied": False, "vs_best": None, "vs_os": None})
    cache: dict[tuple[str, str], dict] = {}

    def pair(a: str, b: str) -> dict:
        if (a, b) not in cache:
            common = sorted(set(walk_med[a]) & set(walk_med[b]))
            cache[(a, b)] = {"other": b, **paired_difference([walk_med[a][i] for i in common],
                                                               [walk_med[b][i] for i in common])}
        return cache[(a, b)]

    ranked = sorted((x for x in rows if x["median_m"] is not None), key=lambda x: (x["median_m"], x["calibration"]))
    tiers: list[list[dict]] = []
    for x in ranked:
        if tiers and not pair(x["calibration"], tiers[-1][0]["calibration"])["significant"]:
            tiers[-1].append(x)
        else:
            tiers.append([x])
    pos = 1
    for k, t in enumerate(tiers):
        for x in t:
            x.update(rank=pos, tier=k + 1, tied=len(t) > 1, rank_label=f"{pos}=" if len(t) > 1 else str(pos))
        pos += len(t)
    best = ranked[0]["calibration"] if ranked else None
    for x in ranked:
        if best is not None and x["calibration"] != best:
            x["vs_best"] = pair(x["calibration"], best)
        if "os" in walk_med and x["calibration"] != "os":
            x["vs_os"] = pair(x["calibration"], "os")
    out = ranked + [x for x in rows if x["median_m"] is None]
    all_tied = len(ranked) > 1 and len(tiers) == 1
    note = None
    if all_tied:
        note = ("no calibration differs from another on these walks: every paired difference's 95 % interval "
                f"contains 0, or fewer than {MIN_PAIRED_WALKS} walks are in common; the order (by median, then "
                "name) means nothing")
    elif any(len(t) > 1 for t in tiers):
        note = ("'=' marks a tie: no significant paired difference from the first method of its tier "
                f"(95 % interval containing 0, or fewer than {MIN_PAIRED_WALKS} walks in common)")
    return out, {"best": best, "all_tied": all_tied, "tiers": [[x["calibration"] for x in t] for t in tiers],
                 "note": note}


def _gate(config: StudyConfig, rs: Sequence[tuple[int, TraceStudy]], h: str, d_ref: bool, m_ref: bool) -> list:
    """Per method: the error as fitted on the walks it accepted against the walks it refused."""
    out = []
    for c in config.calibrations:
        cell = (c, h, d_ref, m_ref)
        acc, ref = [], []
        for _, r in rs:
            x = _fitted(r).get(cell)
            s = _status(r, c, cell)
            if _scored(x) and s == "accepted":
                acc.append(x)
            elif _scored(x) and s == "refused":
                ref.append((x, r.cells.get(cell)))
        if not acc and not ref:
            continue
        user = [u for _, u in ref if _scored(u)]
        both = [(x, u) for x, u in ref if _scored(u)]
        out.append({"calibration": c, "accepted_walks": len(acc), "accepted_median_m": _pooled(acc)["median_m"],
                    "refused_walks": len(ref), "refused_median_m": _pooled([x for x, _ in ref])["median_m"],
                    "refused_user_median_m": _pooled(user)["median_m"],
                    "refused_vs_user": paired_difference([_walk_median(x) for x, _ in both],
                                                         [_walk_median(u) for _, u in both])})
    return out


def _hard_iron(config: StudyConfig, rs: Sequence[tuple[int, TraceStudy]]) -> list:
    """Per method: |fitted hard iron − the phone's own bias estimate| (µT) over the walks that have both."""
    out = []
    for c in config.calibrations:
        if c in PAPER_METHODS or c in ("conic2d", "none", "os"):
            continue  # 2-D fits (no z, their own horizontal block), no fit, the estimate itself
        d, acc = [], []
        for _, r in rs:
            info = r.calibration.get(c) or {}
            hi, ob = info.get("hard_iron_ut"), info.get("os_bias_ut")
            if hi is None or ob is None:
                continue
            hi, ob = np.asarray(hi, dtype=float).ravel(), np.asarray(ob, dtype=float).ravel()
            if hi.shape != (3,) or ob.shape != (3,) or not (np.isfinite(hi).all() and np.isfinite(ob).all()):
                continue
            v = float(np.linalg.norm(hi - ob))
            d.append(v)
            if _status_of(info) == "accepted":
                acc.append(v)
        if d:
            out.append({"calibration": c, "walks": len(d), "median_ut": _median(d), "min_ut": float(min(d)),
                        "max_ut": float(max(d)), "accepted_walks": len(acc), "accepted_median_ut": _median(acc)})
    return out


def _near_loop(r: TraceStudy) -> bool:
    """The walk ends about where it started: a slope per start-end distance would be absurd."""
    return not r.displacement_m >= max(1.0, 0.05 * r.length_m)


def _sensitivity_summary(config: StudyConfig, results: Sequence[TraceStudy], scopes: list, members: Any) -> dict:
    s = config.sensitivity
    out: dict[str, Any] = {"pipeline": cell_name((s.calibration, s.heading, s.declination, s.map_matching)),
                           "bias_deg": list(s.bias_deg), "noise_deg": list(s.noise_deg),
                           "expected_final_pct_per_deg": 100.0 * math.pi / 180.0,
                           "expected_mean_pct_per_deg": 50.0 * math.pi / 180.0, "groups": {}}
    for g in scopes:
        rs = [r for _, r in members(g) if "final_m" in r.sensitivity and r.length_m > 0]
        if not rs:
            out["groups"][g] = {"traces": 0}
            continue
        fin = np.array([sensitivity_slope(s.bias_deg, r.sensitivity["final_m"], r.length_m) for r in rs])
        far = np.array([not _near_loop(r) for r in rs])
        fin_d = np.array([sensitivity_slope(s.bias_deg, r.sensitivity["final_m"], r.displacement_m)
                          if not _near_loop(r) else math.nan for r in rs])
        mean = np.array([sensitivity_slope(s.bias_deg, r.sensitivity["mean_m"], r.length_m) for r in rs])
        curve_f = np.median([100.0 * np.asarray(r.sensitivity["final_m"]) / r.length_m for r in rs], axis=0)
        curve_m = np.median([100.0 * np.asarray(r.sensitivity["mean_m"]) / r.length_m for r in rs], axis=0)
        noise_m = np.median([r.sensitivity["noise_mean_m"] for r in rs], axis=0)
        noise_f = np.median([r.sensitivity["noise_final_m"] for r in rs], axis=0)
        fm = _median(fin.tolist())
        # mean / final only over the walks whose final point a bias moves (not the loops)
        fm_far = _median(fin[far].tolist()) if far.any() else None
        mm_far = _median(mean[far].tolist()) if far.any() else None
        out["groups"][g] = {
            "traces": len(rs),
            "final_pct_per_deg": fm,
            "final_pct_per_deg_p25_p75": [float(np.nanpercentile(fin, 25)), float(np.nanpercentile(fin, 75))]
            if np.isfinite(fin).any() else [None, None],
            "final_pct_per_deg_of_displacement": _median(fin_d.tolist()),
            "displacement_walks": int(np.isfinite(fin_d).sum()),
            "displacement_skipped": int((~far).sum()),
            "mean_pct_per_deg": _median(mean.tolist()),
            "mean_over_final": mm_far / fm_far if mm_far is not None and fm_far and abs(fm_far) > 1e-6 else None,
            "mean_over_final_walks": int(far.sum()),
            "curve_final_pct": curve_f.tolist(), "curve_mean_pct": curve_m.tolist(),
            "noise_mean_m": noise_m.tolist(), "noise_final_m": noise_f.tolist(),
        }
    return out


def _cell_dict(c: dict) -> dict:
    if "stats" in c:
        e = np.asarray(c.get("err_m", ()), dtype=float)
        hd = c.get("heading") if isinstance(c.get("heading"), dict) else {}
        return {"median_m": c["stats"].get("median_m"), "p75_m": c["stats"].get("p75_m"),
                "mean_m": c["stats"].get("mean_m"), "final_m": float(e[-1]) if e.size else None,
                "drift_pct": c.get("drift_pct"), "wall_crossings": c.get("wall_crossings"),
                "heading_median_deg": hd.get("median_deg"), "heading_rms_deg": hd.get("rms_deg")}
    return {k: v for k, v in c.items() if k in ("error", "skipped", "not_applicable")}


def _trace_dict(r: TraceStudy, config: StudyConfig) -> dict:
    cells = {cell_name(cell): _cell_dict(c) for cell, c in r.cells.items()}
    fitted = {cell_name(cell): _cell_dict(c) for cell, c in _fitted(r).items()}
    sens = dict(r.sensitivity)
    if "final_m" in sens:
        s = config.sensitivity
        sens["final_pct_per_deg"] = sensitivity_slope(s.bias_deg, sens["final_m"], r.length_m)
        sens["mean_pct_per_deg"] = sensitivity_slope(s.bias_deg, sens["mean_m"], r.length_m)
        sens["final_pct_per_deg_of_displacement"] = (None if _near_loop(r) else
                                                     sensitivity_slope(s.bias_deg, sens["final_m"], r.displacement_m))
    return _jsonable({"path": r.path, "group": r.group, "map": r.map_path, "length_m": r.length_m,
                      "displacement_m": r.displacement_m, "declination_deg": r.declination_deg,
                      "calibration_data": getattr(r, "calibration_data", None),
                      "heading_truth": bool(getattr(r, "heading_truth", False)),
                      "calibration": r.calibration, "cells": cells, "cells_fitted": fitted, "sensitivity": sens,
                      "warnings": r.warnings})
