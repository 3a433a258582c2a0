"""The study's summary (every number, JSON-ready) and its report: ``report.md``, ``report.html``, ``results.json``.

:func:`summarize` pools the per-trace results of :func:`pdr.study.run.study_trace`:

- every calibration scored twice: **as fitted** (the method's own correction, whatever its checks
  say: ``TraceStudy.cells_fitted``) and **as a user gets it** (a refused fit replaced by the fallback:
  ``TraceStudy.cells``); the ranking is of the first, with the accepted / refused / not applicable /
  failed counts beside and the second's median / P75;
- ties: the ranked methods are grouped into tiers by a **paired comparison** (:func:`paired_difference`
  of the walks' median errors: median difference, bootstrap 95 % interval, Wilcoxon signed-rank p); a
  method whose interval against its tier's first contains 0 (or with fewer than 5 walks in common) is
  tied with it (rank ``"1="``);
- does the gate help (walks accepted against walks refused), the heading error where the truth has a
  heading, the fitted hard iron against the phone's own bias estimate;
- the refusal reasons by kind with the median and range of each of their numbers;
- the sensitivity runs reduced to slopes: the final-point error and the mean error per metre of walk
  per degree of bias (%/deg); per metre of start-end distance only where that distance is not near zero.

:func:`write_report` writes the files; ``report.html`` is one self-contained file (figures inline
as base64 PNG, no external reference).
"""

from __future__ import annotations

import base64
import html
import json
import math
import re
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pdr.study.run import PAPER_METHODS, StudyConfig, TraceStudy, cell_name, sensitivity_slope

__all__ = ["summarize", "write_report", "reason_kind", "reason_parts", "paired_difference", "REPORT_FILES"]

#: The files :func:`write_report` writes into the report folder (figures beside them).
REPORT_FILES = ("report.md", "report.html", "results.json")
FIGURES = ("cdf_calibration.png", "cdf_factors.png", "sensitivity.png", "tracks.png")
#: A calibration's status on one walk (``TraceStudy.calibration[method]["status"]``).
STATUSES = ("accepted", "refused", "not-applicable", "failed")
#: Fewer walks in common than this: a paired comparison says nothing (a tie, no p).
MIN_PAIRED_WALKS = 5
#: Walks listed one by one in the report's calibration-data table (more: counts by kind only).
MAX_WALK_ROWS = 20

# a number in a reason: not inside a word ("3-D" is 3, "p75" is none), a sign only at a word's start
_NUMBER = re.compile(r"(?<![\w.])[-+]?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")


# --------------------------------------------------------------------------- reasons


def _unbracket(s: str) -> str:
    """``s`` without its bracketed details, nested ones too."""
    prev = None
    while prev != s:
        prev, s = s, re.sub(r"\([^()]*\)", "", s)
    return s


def reason_parts(reason: str) -> tuple[str, list[float]]:
    """A refusal reason's kind (:func:`reason_kind`) and its numbers, in order (one per ``#``).

    Examples
    --------
    >>> reason_parts("residual 9.5 % of the field exceeds 8 % (the data do not lie on one sphere)")
    ('residual # % of the field exceeds # %', [9.5, 8.0])
    >>> reason_parts("the flat turn spans 4.8-17.3 s of a 3-D tumble")
    ('the flat turn spans #-# s of a #-D tumble', [4.8, 17.3, 3.0])
    """
    r = re.sub(r"^.*?calibration rejected\s*(\([^)]*\))?\s*:\s*", "", reason)
    r = re.sub(r"^[^:]*\.(txt|zip|csv|json)[^:]*:\s*", "", r)
    r = re.sub(r"^(sphere|ellipsoid|conic2d|paper-[a-z-]+|gyro-hard-iron|auto|os|none):\s*", "", r)
    r = re.sub(r"\s+([,;.:])", r"\1", _unbracket(r).replace("#", ""))
    nums = [float(m.group()) for m in _NUMBER.finditer(r)]
    kind = " ".join(_NUMBER.sub("#", r).split()).strip(" ;,.")[:120]
    if not kind:
        return "refused by its quality checks", []
    return kind, nums[: kind.count("#")]


def reason_kind(reason: str) -> str:
    """A refusal reason without its numbers, file and details: what it counts under.

    Examples
    --------
    >>> reason_kind("a.txt: calibration rejected (method sphere, 100 % circle coverage): residual 12.1 % "
    ...             "of the field exceeds 8 % (the data do not lie on one sphere)")
    'residual # % of the field exceeds # %'
    """
    return reason_parts(reason)[0]


def _split_reasons(full: str) -> list[str]:
    """The reasons joined by ``"; "`` outside brackets, each once, without their bracketed details."""
    return [p for p in _unbracket(full).split(";") if p.strip()]


def _num(v: float) -> str:
    """A number as a reason would print it: 3 significant digits, no exponent in 0.001..1e6."""
    a = abs(v)
    if a >= 1000:
        return f"{v:.0f}"
    if a == 0 or a >= 0.001:
        return f"{v:.3g}"
    return f"{v:.2g}"


def _with_numbers(kind: str, numbers: Sequence[dict]) -> str:
    """A kind with each ``#`` replaced by its number's median (and range, when the walks differ).

    Examples
    --------
    >>> _with_numbers("residual # % of the field exceeds # %",
    ...               [{"median": 9.5, "min": 8.2, "max": 25.1}, {"median": 8.0, "min": 8.0, "max": 8.0}])
    'residual 9.5 (8.2–25.1) % of the field exceeds 8 %'
    """
    pieces = kind.split("#")
    out = pieces[0]
    for i, p in enumerate(pieces[1:]):
        if i < len(numbers) and numbers[i].get("median") is not None:
            s = numbers[i]
            dash = "–" if s["min"] >= 0 else " to "
            out += (_num(s["median"]) if s["min"] == s["max"] else
                    f"{_num(s['median'])} ({_num(s['min'])}{dash}{_num(s['max'])})")
        else:
            out += "?"
        out += p
    return out


def _tally(reasons: Iterable[str], split: bool = True) -> dict:
    """Reasons by kind: ``{kind: {"count", "text" (the kind with its numbers), "numbers", "example"}}``.

    ``numbers`` holds, per ``#`` of the kind, the median, min and max over the reasons of that kind;
    the kinds are in decreasing count.
    """
    acc: dict[str, dict] = {}
    for full in reasons:
        for part in (_split_reasons(full) if split else [full]) or ["?"]:
            k, nums = reason_parts(part)
            slot = acc.setdefault(k, {"count": 0, "values": [], "example": full[:300]})
            slot["count"] += 1
            slot["values"].append(nums)
    out = {}
    for k, slot in sorted(acc.items(), key=lambda kv: (-kv[1]["count"], kv[0])):
        n_num = k.count("#")
        stats = []
        for j in range(n_num):
            v = np.array([x[j] for x in slot["values"] if j < len(x)], dtype=float)
            stats.append({"median": float(np.median(v)), "min": float(v.min()), "max": float(v.max())} if v.size
                         else {"median": None, "min": None, "max": None})
        out[k] = {"count": slot["count"], "text": _with_numbers(k, stats), "numbers": stats,
                  "example": slot["example"]}
    return out


def _tally_text(t: dict) -> str:
    """``"residual 9.5 (8.2–25.1) % of the field exceeds 8 % ×12; ..."``: a tally in one line."""
    return "; ".join(f"{v['text']} ×{v['count']}" for v in t.values())


# --------------------------------------------------------------------------- the paired comparison


def paired_difference(a: Sequence[float], b: Sequence[float], *, resamples: int = 10_000, seed: int = 0) -> dict:
    """The paired difference ``a − b`` over walks: its median, a bootstrap 95 % interval, a Wilcoxon p.

    Parameters
    ----------
    a, b : sequence of float
        One statistic per walk (the walk's median error, m), the same walks in the same order; a walk
        where either is not finite is left out.
    resamples : int
        Bootstrap resamples of the walks (drawn at once from ``numpy.random.default_rng(seed)``).
    seed : int

    Returns
    -------
    dict
        ``n`` (walks), ``median_diff_m`` (median of the differences), ``ci95_m`` (``[lo, hi]``: the
        2.5 and 97.5 percentiles of the resampled medians; None below 2 walks), ``p`` (Wilcoxon
        signed-rank, two-sided; None below :data:`MIN_PAIRED_WALKS` walks or when every difference is
        0) and ``significant`` (at least :data:`MIN_PAIRED_WALKS` walks, an interval without 0 and
        p < 0.05: on few walks the bootstrap interval alone is too narrow).

    Examples
    --------
    >>> r = paired_difference([2.0, 3.0, 4.0, 5.0, 6.0, 7.0], [1.0] * 6)
    >>> r["n"], r["median_diff_m"], r["p"], r["significant"]
    (6, 3.5, 0.03125, True)
    >>> paired_difference([1.0, 2.0, 3.0, 4.0, 5.0], [1.0, 2.0, 3.0, 4.0, 5.0])["p"] is None
    True
    """
    x = np.asarray(a, dtype=float).ravel()
    y = np.asarray(b, dtype=float).ravel()
    if x.shape != y.shape:
        raise ValueError(f"paired_difference: expected as many values in a as in b, found {x.size} and {y.size}")
    ok = np.isfinite(x) & np.isfinite(y)
    d = x[ok] - y[ok]
    n = int(d.size)
    out: dict[str, Any] = {"n": n, "median_diff_m": None, "ci95_m": None, "p": None, "significant": False}
    if n == 0:
        return out
    out["median_diff_m"] = float(np.median(d))
    if n >= 2:
        idx = np.random.default_rng(seed).integers(0, n, size=(resamples, n))
        lo, hi = np.percentile(np.median(d[idx], axis=1), [2.5, 97.5])
        out["ci95_m"] = [float(lo), float(hi)]
        out["significant"] = bool(n >= MIN_PAIRED_WALKS and (lo > 0 or hi < 0))
    if n >= MIN_PAIRED_WALKS and np.any(d != 0):
        from scipy.stats import wilcoxon

        try:
            p = float(wilcoxon(d).pvalue)
        except ValueError:  # every difference 0 after scipy's own zero handling
            p = math.nan
        out["p"] = p if math.isfinite(p) else None
    # significant: both the bootstrap interval (without 0) and the signed-rank test (p < 0.05) say so
    out["significant"] = bool(out["significant"] and out["p"] is not None and out["p"] < 0.05)
    return out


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
        "calibration_data": _calibration_data(results),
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
        rec["reasons"] = _tally(i.get("reason") or "" for i in refused)
        rec["not_applicable_reasons"] = _tally((i.get("reason") or "" for i in infos
                                                if _status_of(i) == "not-applicable"), split=False)
        rec["failed_reasons"] = _tally((i.get("reason") or "" for i in infos if _status_of(i) == "failed"),
                                       split=False)
        rec["warnings"] = _tally((w for i in infos for w in i.get("warnings") or ()), split=False)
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
                    "reasons": _tally(why, split=False)})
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


_KINDS = {"tumble": "tumble", "flat-turn": "flat turn", "walk-corners": "walk corners", "window": "named window",
          "recording": "calibration recording"}


def _data_kinds(r: TraceStudy) -> set[str]:
    """The kinds of calibration data in a walk: from its ``calibration_data`` line, else the fits' windows."""
    line = getattr(r, "calibration_data", None) or ""
    wins = [w for info in r.calibration.values() if isinstance(w := info.get("window"), dict)]
    ks = {"recording"} if any(w.get("source") for w in wins) else set()
    if not line:
        return ks | {w.get("kind") for w in wins if w.get("kind") != "walk"}
    for part in line.split(";"):
        p = part.strip().lower()
        if p.startswith(("tumble", "figure-eight")):
            ks.add("tumble")
        elif p.startswith("flat turn"):
            ks.add("flat-turn")
        elif p.startswith("window"):
            ks.add("window")
        if "corners" in p:
            ks.add("walk-corners")
    return ks


def _calibration_data(results: Sequence[TraceStudy]) -> dict:
    """What calibration data the walks hold: per walk, counts by kind, and the notes (each said once)."""
    kinds = dict.fromkeys([*_KINDS.values(), "none"], 0)
    walks = []
    notes: dict[str, dict] = {}
    for r in results:
        ks = _data_kinds(r)
        for k, name in _KINDS.items():
            kinds[name] += k in ks
        kinds["none"] += not ks & {"tumble", "flat-turn", "window", "recording"}
        walks.append({"path": r.path, "group": r.group, "calibration_data": getattr(r, "calibration_data", None) or None})
        for c, info in r.calibration.items():
            if info.get("note"):
                n = notes.setdefault(info["note"], {"note": info["note"], "walks": set(), "methods": []})
                n["walks"].add(r.path)
                if c not in n["methods"]:
                    n["methods"].append(c)
    return {"kinds": kinds, "walks": walks,
            "notes": [{**n, "walks": len(n["walks"])} for n in sorted(notes.values(), key=lambda n: -len(n["walks"]))]}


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


# --------------------------------------------------------------------------- figures


def _figures(summary: dict, config: StudyConfig, results: Sequence[TraceStudy], out: Path) -> dict[str, Path]:
    from pdr.view.plots import new_axes, plot_error_cdf, plot_track, save_figure

    figs: dict[str, Path] = {}
    groups = summary["groups"] or ["all"]
    d_ref, m_ref = _reference(config)
    head = "fusion" if "fusion" in config.headings else config.headings[0]
    axs = new_axes((6.0 * len(groups), 4.6), ncols=len(groups))
    axs = np.atleast_1d(axs)
    for ax, g in zip(axs, groups, strict=True):
        series = {}
        for c in config.calibrations:
            cell = (c, head, d_ref, m_ref)
            e = [_fitted(r)[cell]["err_m"] for r in results if (g == "all" or r.group == g)
                 and _scored(_fitted(r).get(cell))]
            if e:
                series[c] = np.concatenate(e)
        if series:
            plot_error_cdf(ax, series)
        ax.set_title(f"{g}: calibration as fitted ({head}, decl {'on' if d_ref else 'off'}, "
                     f"{'MM' if m_ref else 'DR'})", fontsize=9)
    figs["cdf_calibration.png"] = save_figure(axs[0].figure, out / "cdf_calibration.png", dpi=90)
    axs = np.atleast_1d(new_axes((16.0, 4.4), ncols=3))
    for ax, (title, idx, fmt) in zip(axs, (("declination", 2, lambda v: "on" if v else "off"),
                                           ("heading source", 1, str),
                                           ("positioner", 3, lambda v: "map matching" if v else "dead reckoning")),
                                     strict=True):
        series: dict[str, list] = {}
        for r in results:
            for cell, c in _fitted(r).items():
                if _scored(c):
                    series.setdefault(fmt(cell[idx]), []).append(c["err_m"])
        plot_error_cdf(ax, {k: np.concatenate(v) for k, v in series.items()})
        ax.set_title(f"{title} (every other choice pooled, as fitted, all traces)", fontsize=9)
    figs["cdf_factors.png"] = save_figure(axs[0].figure, out / "cdf_factors.png", dpi=90)
    sens = summary["sensitivity"]
    axs = np.atleast_1d(new_axes((12.0, 4.4), ncols=2))
    b = np.asarray(sens["bias_deg"])
    for g, s in sens["groups"].items():
        if not s.get("traces") or (g == "all" and len(sens["groups"]) > 1):
            continue
        axs[0].plot(b, s["curve_final_pct"], "o-", label=f"{g}: final point ({_f(s['final_pct_per_deg'])} %/deg)")
        axs[0].plot(b, s["curve_mean_pct"], "s--", label=f"{g}: mean ({_f(s['mean_pct_per_deg'])} %/deg)")
        axs[1].plot(sens["noise_deg"], s["noise_mean_m"], "o-", label=f"{g}: mean error")
        axs[1].plot(sens["noise_deg"], s["noise_final_m"], "s--", label=f"{g}: final-point error")
    axs[0].plot(b, sens["expected_final_pct_per_deg"] * b, "k:", label="straight walk, final point: 1.745 %/deg")
    axs[0].set_xlabel("injected heading bias (deg)")
    axs[0].set_ylabel("error / walked length (%), median over walks")
    axs[1].set_xlabel("injected heading noise, 1-σ per step (deg)")
    axs[1].set_ylabel("error (m), median over walks")
    for ax in axs:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    axs[0].set_title(f"bias into {sens['pipeline']}", fontsize=9)
    axs[1].set_title(f"noise into {sens['pipeline']}", fontsize=9)
    figs["sensitivity.png"] = save_figure(axs[0].figure, out / "sensitivity.png", dpi=90)
    panels = []
    for g in groups:
        ch = [e for e in summary["choices"] if e["groups"].get(g, {}).get("median_m") is not None]
        if not ch:
            continue
        best = min(ch, key=lambda e: e["groups"][g]["median_m"])
        worst = max(ch, key=lambda e: e["groups"][g]["median_m"])
        bc = (best["calibration"], best["heading"], best["declination"], best["map_matching"])
        wc = (worst["calibration"], worst["heading"], worst["declination"], worst["map_matching"])
        rs = [r for r in results if (g == "all" or r.group == g) and _scored(_fitted(r).get(bc))
              and _scored(_fitted(r).get(wc)) and _fitted(r)[bc].get("track_xy") is not None
              and _fitted(r)[wc].get("track_xy") is not None]
        if not rs:
            continue
        # the walk whose error under the best choice is the group's median walk
        med = sorted(rs, key=lambda r: _walk_median(_fitted(r)[bc]))[len(rs) // 2]
        panels.append((g, med, bc, wc))
    if panels:
        from pdr.floorplan import load_floorplan

        axs = np.atleast_1d(new_axes((7.0 * len(panels), 6.0), ncols=len(panels)))
        for ax, (g, r, bc, wc) in zip(axs, panels, strict=True):
            fp = None
            if r.map_path:
                try:
                    fp = load_floorplan(r.map_path)
                except Exception:  # noqa: BLE001 - a figure without its plan rather than none
                    fp = None
            plot_track(ax, fp, _fitted(r)[bc]["track_xy"], r.truth_xy, label=f"best: {cell_name(bc)}",
                       mark_crossings=False, title=f"{g}: {Path(r.path).name}")
            ax.plot(*np.asarray(_fitted(r)[wc]["track_xy"]).T, "-", color="#d62728", lw=1.2,
                    label=f"worst: {cell_name(wc)}")
            ax.legend(fontsize=7, loc="best")
        figs["tracks.png"] = save_figure(axs[0].figure, out / "tracks.png", dpi=90)
    return figs


# --------------------------------------------------------------------------- the report


def _f(v: Any, nd: int = 2) -> str:
    return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.{nd}f}"


def _pair_cells(p: dict | None) -> list[str]:
    """A paired comparison in three cells: ``"+0.42 [+0.10, +0.80]"``, the p, the walks."""
    if not p:
        return ["–", "–", "–"]
    d = "–" if p["median_diff_m"] is None else f"{p['median_diff_m']:+.2f}"
    if p.get("ci95_m"):
        lo, hi = p["ci95_m"]
        d += f" [{lo:+.2f}, {hi:+.2f}]"
    pv = "–" if p.get("p") is None else ("p < 0.001" if p["p"] < 0.001 else f"p {p['p']:.3f}")
    return [d + (" *" if p.get("significant") else ""), pv, str(p["n"])]


def _counts_cell(x: dict) -> str:
    return f"{x['accepted']} / {x['refused']} / {x['not_applicable']} / {x['failed']}"


def _pair_text(a: str, p: dict) -> str:
    lo, hi = p["ci95_m"] or (math.nan, math.nan)
    pv = "" if p.get("p") is None else f", Wilcoxon p {p['p']:.3g}"
    word = "better than" if p["median_diff_m"] < 0 else "worse than"
    return (f"{a} is {word} {p['other']} by {abs(p['median_diff_m']):.2f} m (median over {p['n']} walks, "
            f"95 % interval {lo:+.2f} to {hi:+.2f} m{pv})")


def _blocks(summary: dict, meta: dict) -> list[tuple]:
    """The report as blocks: ("h", level, text), ("p", text), ("ul", items), ("table", header, rows), ("fig", file, caption), ("code", text)."""
    groups = summary["groups"] or ["all"]
    scopes = [*groups, "all"] if len(groups) > 1 else groups
    ref = summary["reference"]
    fallback = meta.get("config", {}).get("fallback", "os")
    where = (f"declination {'on' if ref['declination'] else 'off'}, "
             f"{'map matching' if ref['map_matching'] else 'dead reckoning'}")
    b: list[tuple] = [("h", 1, "pdr study: every calibration choice scored by path error")]
    n_tr = len(summary["traces"])
    b.append(("p", f"{n_tr} traces studied in {meta.get('elapsed_s', 0):.1f} s "
                   f"({meta.get('runner', '')}); {len(summary['failures'])} failed. Groups: "
              + ", ".join(f"{g} ({sum(1 for t in summary['traces'] if t['group'] == g)})" for g in groups) + "."))
    b += _data_blocks(summary)
    b.append(("h", 2, "Ranking of the calibrations"))
    b.append(("p", "Each method is scored as fitted: its own correction on every walk it has data for, whatever "
                   "its quality checks say. 'as a user gets it' is the same method with a refused fit replaced by "
                   f"the fallback ({fallback}). median / P75: every scored truth point of the walks, metres, "
                   f"{where}. accepted / refused / not applicable / failed: walks, by what the method's checks "
                   "said. A method's rank is its tier's: walking down the list by median, a method joins the tier "
                   "above when its paired difference from the tier's first method is not significant (a "
                   "bootstrap 95 % interval of the median difference of the walks' median errors containing 0, "
                   f"or fewer than {MIN_PAIRED_WALKS} walks in common); '1=' marks a tie. The paper's methods "
                   "are marked *paper*."))
    for g in scopes:
        for h, rows in summary["ranking"].get(g, {}).items():
            b.append(("h", 3, f"{g}, heading {h}"))
            b.append(("table", ["rank", "calibration", "median m", "P75 m", "walks scored",
                                "accepted / refused / not applicable / failed", "as a user gets it: median / P75 m",
                                "heading err °"],
                      [[x["rank_label"], x["calibration"] + (" *paper*" if x["paper"] else ""), _f(x["median_m"]),
                        _f(x["p75_m"]), str(x["traces"]), _counts_cell(x),
                        f"{_f(x['user_median_m'])} / {_f(x['user_p75_m'])}", _f(x["heading_err_deg"], 1)]
                       for x in rows]))
            b += _not_applicable_blocks(summary["not_applicable"].get(g, []))
            t = summary["ties"].get(g, {}).get(h, {})
            if t.get("note"):
                b.append(("p", t["note"][0].upper() + t["note"][1:] + "."))
            b += _paired_blocks(rows, t)
    b.append(("fig", "cdf_calibration.png", "Error CDF per calibration, as fitted"))
    b += _gate_blocks(summary, scopes, where)
    b += _hard_iron_blocks(summary, scopes)
    b.append(("h", 2, "Every choice"))
    b.append(("p", "As fitted: median and P75 of every scored truth point, metres; 'user' = the median as a user "
                   "gets it (a refused fit replaced by the fallback)."))
    hdr = ["choice"] + [f"{g} {k}" for g in scopes for k in ("median", "P75", "user")] + ["not applicable", "failed"]
    rows = []
    for e in summary["choices"]:
        rows.append([e["name"]] + [_f(e["groups"][g][k]) for g in scopes for k in ("median_m", "p75_m", "user_median_m")]
                    + [str(sum(e["groups"][g]["not_applicable"] for g in groups)),
                       str(sum(e["groups"][g]["failed"] for g in groups))])
    b.append(("table", hdr, rows))
    b.append(("fig", "cdf_factors.png", "Error CDF per declination, heading source and positioner"))
    b += _refusal_blocks(summary, scopes)
    b += _sensitivity_blocks(summary)
    if summary["failures"]:
        b.append(("h", 2, "Failed traces"))
        b.append(("table", ["file", "reason"], [[f["file"], f["error"]] for f in summary["failures"]]))
    b.append(("h", 2, "How this was made"))
    b.append(("code", meta["command"]))
    b.append(("p", "Versions: " + ", ".join(f"{k} {v}" for k, v in meta["versions"].items()) + "."))
    b.append(("code", json.dumps(meta["config"], indent=1)))
    return b


def _not_applicable_blocks(na: list[dict]) -> list[tuple]:
    """One line per reason: the methods it holds for, ``"not applicable: <reason> (n walks)"``, never ranked."""
    by: dict[str, list[str]] = {}
    for x in na:
        why = "; ".join(f"{v['text']} ({v['count']} walks)" for v in x["reasons"].values())
        by.setdefault(why, []).append(x["calibration"] + (" *paper*" if x["paper"] else ""))
    return [("p", f"{', '.join(ms)}: not applicable: {why}; never ranked.") for why, ms in by.items()]


def _data_blocks(summary: dict) -> list[tuple]:
    cd = summary.get("calibration_data") or {}
    if not cd.get("walks"):
        return []
    k = cd["kinds"]
    b: list[tuple] = [("h", 2, "Calibration data in the recordings")]
    shown = [n for n, v in k.items() if v or n in ("tumble", "flat turn", "none")]
    b.append(("p", "Walks holding each kind of calibration data: " + ", ".join(f"{n} {k[n]}" for n in shown)
              + ". Each method is fitted on the data made for it (3-D fits on a tumble / figure-eight, the "
                "paper's methods on a flat turn); where the recording has none, it is not applicable."))
    if len(cd["walks"]) <= MAX_WALK_ROWS:
        b.append(("table", ["walk", "group", "calibration data"],
                  [[Path(w["path"]).name, w["group"], w["calibration_data"] or "–"] for w in cd["walks"]]))
    if cd.get("notes"):
        b.append(("ul", [f"{n['note']} ({n['walks']} walks; {', '.join(n['methods'])})" for n in cd["notes"]]))
    return b


def _paired_blocks(rows: list[dict], tie: dict) -> list[tuple]:
    ranked = [x for x in rows if x["rank"] is not None]
    if len(ranked) < 2:
        return []
    best = tie.get("best")
    has_os = any(x["vs_os"] for x in ranked)
    hdr = ["calibration", f"vs best ({best}): Δ median m [95 % CI]", "p", "walks"]
    if has_os:
        hdr += ["vs os: Δ median m [95 % CI]", "p", "walks"]
    body = []
    for x in ranked:
        row = [x["calibration"], *(_pair_cells(x["vs_best"]) if x["calibration"] != best else ["(best)", "–", "–"])]
        if has_os:
            row += _pair_cells(x["vs_os"]) if x["calibration"] != "os" else ["(os)", "–", "–"]
        body.append(row)
    out: list[tuple] = [("p", "Paired comparison over the walks both methods were scored on: the median of the "
                              "per-walk differences of the walks' median errors (method − other; negative: the "
                              "method is better), its bootstrap 95 % interval (10,000 resamples) and the Wilcoxon "
                              "signed-rank p (two-sided). * = the interval excludes 0."),
                        ("table", hdr, body)]
    said = [_pair_text(x["calibration"], x["vs_os"]) for x in ranked
            if x["vs_os"] and x["vs_os"]["significant"] and x["vs_os"]["median_diff_m"] is not None]
    if said:
        out.append(("p", "; ".join(said) + "."))
    return out


def _gate_blocks(summary: dict, scopes: list, where: str) -> list[tuple]:
    b: list[tuple] = [("h", 2, "Does the gate help?"),
                      ("p", "Per method, as fitted: the median error (every scored truth point, m) of the walks its "
                            "checks accepted and of the walks they refused; on the refused walks, the fallback's "
                            "error, and the paired difference fit − fallback (walks' median errors; positive: the "
                            f"fallback was better there, so refusing helped). {where[0].upper() + where[1:]}.")]
    for g in scopes:
        for h, rows in summary["gate"].get(g, {}).items():
            if not rows:
                continue
            b.append(("h", 3, f"{g}, heading {h}"))
            b.append(("table", ["calibration", "accepted walks", "median m (accepted)", "refused walks",
                                "median m (refused, as fitted)", "median m (refused, fallback)",
                                "fit − fallback Δ m [95 % CI]", "p"],
                      [[x["calibration"], str(x["accepted_walks"]), _f(x["accepted_median_m"]), str(x["refused_walks"]),
                        _f(x["refused_median_m"]), _f(x["refused_user_median_m"]),
                        *(_pair_cells(x["refused_vs_user"])[:2] if x["refused_walks"] else ["–", "–"])]
                       for x in rows]))
    return b


def _hard_iron_blocks(summary: dict, scopes: list) -> list[tuple]:
    hi = summary.get("hard_iron_vs_os") or {}
    if not any(hi.get(g) for g in scopes):
        return []
    b: list[tuple] = [("h", 2, "Hard iron against the phone's own estimate"),
                      ("p", "The distance between the fitted hard iron and the phone's own bias estimate (its "
                            "median over the recording), µT, over the walks whose recording has one; 'accepted' = "
                            "the walks the method's checks accepted. none's row is the size of the phone's estimate "
                            "itself (no correction). The paper's 2-D methods fit no z component (and paper-hv corrects the "
                            "horizontal vector with a block of its own), so their distance is not a 3-D hard-iron "
                            "error.")]
    for g in scopes:
        if hi.get(g):
            b.append(("h", 3, g))
            b.append(("table", ["calibration", "walks", "median µT", "range µT", "accepted walks", "median µT (accepted)"],
                      [[x["calibration"], str(x["walks"]), _f(x["median_ut"]), f"{_f(x['min_ut'])}–{_f(x['max_ut'])}",
                        str(x["accepted_walks"]), _f(x["accepted_median_ut"])] for x in hi[g]]))
    return b


def _refusal_blocks(summary: dict, scopes: list) -> list[tuple]:
    b: list[tuple] = [("h", 2, "Refused calibrations"),
                      ("p", "Walks accepted / refused / not applicable / failed per method and group; the refusal "
                            "reasons by kind, each number as its median (and range over the walks), ×count.")]
    rows = []
    for m, r in summary["refusals"].items():
        rows.append([m] + [_counts_cell(r["groups"][g]) for g in scopes] + [_tally_text(r["reasons"]) or "–"])
    b.append(("table", ["method", *[f"{g}: accepted / refused / n. a. / failed" for g in scopes], "why refused"], rows))
    other = [(m, r) for m, r in summary["refusals"].items()
             if r["not_applicable_reasons"] or r["failed_reasons"] or r["warnings"]]
    if other:
        b.append(("table", ["method", "not applicable", "failed", "warnings"],
                  [[m, _tally_text(r["not_applicable_reasons"]) or "–", _tally_text(r["failed_reasons"]) or "–",
                    _tally_text(r["warnings"]) or "–"] for m, r in other]))
    return b


def _sensitivity_blocks(summary: dict) -> list[tuple]:
    s = summary["sensitivity"]
    b: list[tuple] = [("h", 2, "Sensitivity to a heading bias and a heading noise")]
    b.append(("p", f"Injected into {s['pipeline']}: bias {', '.join(_f(v, 0) for v in s['bias_deg'])} deg; "
                   f"noise σ {', '.join(_f(v, 0) for v in s['noise_deg'])} deg per step. Slopes are least squares "
                   "over the biases, per walk, divided by the walk's truth length; medians over walks. A straight "
                   f"walk's final point moves {_f(s['expected_final_pct_per_deg'], 3)} %/deg, its mean error "
                   f"{_f(s['expected_mean_pct_per_deg'], 3)} %/deg. The slope per start–end distance and the ratio "
                   "mean / final leave out the walks that end near where they started (start–end distance below "
                   "1 m or 5 % of the walked length), where they would divide by about zero."))
    rows = []
    for g, x in s["groups"].items():
        if x.get("traces"):
            rows.append([g, str(x["traces"]), _f(x["final_pct_per_deg"], 3),
                         _f(x["final_pct_per_deg_of_displacement"], 3)
                         + (f" ({x['displacement_skipped']} loops left out)" if x["displacement_skipped"] else ""),
                         _f(x["mean_pct_per_deg"], 3), _f(x["mean_over_final"], 2)])
    b.append(("table", ["group", "walks", "final %/deg of length", "final %/deg of start–end distance",
                        "mean %/deg of length", "mean / final"], rows))
    b.append(("fig", "sensitivity.png", "Path error against the injected bias and noise"))
    b.append(("fig", "tracks.png", "The best and the worst choice's tracks on the plan, as fitted (the group's "
                                   "median walk)"))
    return b


def _markdown(blocks: list[tuple], figs: dict) -> str:
    out = []
    for bl in blocks:
        if bl[0] == "h":
            out.append("#" * bl[1] + " " + bl[2])
        elif bl[0] == "p":
            out.append(bl[1])
        elif bl[0] == "ul":
            out += [f"- {x}" for x in bl[1]]
        elif bl[0] == "table":
            out.append("| " + " | ".join(bl[1]) + " |")
            out.append("|" + "---|" * len(bl[1]))
            out += ["| " + " | ".join(c.replace("|", "\\|") for c in r) + " |" for r in bl[2]]
        elif bl[0] == "fig" and bl[1] in figs:
            out.append(f"![{bl[2]}]({bl[1]})")
        elif bl[0] == "code":
            out.append("```\n" + bl[1] + "\n```")
        out.append("")
    return "\n".join(out)


def _html(blocks: list[tuple], figs: dict) -> str:
    e = html.escape
    out = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">', "<title>pdr study</title>",
           "<style>body{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em}"
           "table{border-collapse:collapse;margin:.5em 0;font-size:13px}td,th{border:1px solid #ccc;"
           "padding:2px 6px;text-align:right}td:first-child,th:first-child{text-align:left}"
           "img{max-width:100%}pre{background:#f4f4f4;padding:.5em;overflow-x:auto}</style></head><body>"]
    for bl in blocks:
        if bl[0] == "h":
            out.append(f"<h{bl[1]}>{e(bl[2])}</h{bl[1]}>")
        elif bl[0] == "p":
            out.append(f"<p>{e(bl[1])}</p>")
        elif bl[0] == "ul":
            out.append("<ul>" + "".join(f"<li>{e(x)}</li>" for x in bl[1]) + "</ul>")
        elif bl[0] == "table":
            out.append("<table><tr>" + "".join(f"<th>{e(c)}</th>" for c in bl[1]) + "</tr>")
            out += ["<tr>" + "".join(f"<td>{e(c)}</td>" for c in r) + "</tr>" for r in bl[2]]
            out.append("</table>")
        elif bl[0] == "fig" and bl[1] in figs:
            data = base64.b64encode(Path(figs[bl[1]]).read_bytes()).decode("ascii")
            out.append(f'<figure><img alt="{e(bl[2])}" src="data:image/png;base64,{data}">'
                       f"<figcaption>{e(bl[2])}</figcaption></figure>")
        elif bl[0] == "code":
            out.append(f"<pre>{e(bl[1])}</pre>")
    out.append("</body></html>")
    return "\n".join(out)


def write_report(out_dir: str | Path, config: StudyConfig, results: Sequence[TraceStudy], summary: dict,
                 meta: dict) -> list[Path]:
    """Write ``report.md``, ``report.html`` (self-contained), ``results.json`` and the figures into ``out_dir``.

    Parameters
    ----------
    out_dir : path
        Created when missing.
    config : StudyConfig
    results : sequence of TraceStudy
    summary : dict
        From :func:`summarize`.
    meta : dict
        ``command``, ``versions``, ``config``, ``elapsed_s``, ``runner``: written with the numbers.

    Returns
    -------
    list of Path
        The files written.
    """
    from pdr.strict_json import dumps_json

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figs = _figures(summary, config, results, out) if results else {}
    blocks = _blocks(summary, meta)
    (out / "report.md").write_text(_markdown(blocks, figs), encoding="utf-8")
    (out / "report.html").write_text(_html(blocks, figs), encoding="utf-8")
    (out / "results.json").write_text(dumps_json(_jsonable({**meta, **summary}), indent=1) + "\n", encoding="utf-8")
    return [out / f for f in REPORT_FILES] + list(figs.values())
