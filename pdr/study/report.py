"""The study's report: ``report.md``, ``report.html``, ``results.json``, from the summary (:mod:`pdr.study.summary`).

The numbers and what they mean are :mod:`pdr.study.summary`'s (:func:`summarize`, :func:`paired_difference`,
re-exported here); this module draws the figures and writes the blocks as Markdown and HTML.

:func:`write_report` writes the files; ``report.html`` is one self-contained file (figures inline
as base64 PNG, no external reference).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pdr.safe_files import check_output, write_bytes, write_text
from pdr.safe_text import printable
from pdr.study.report_text import html_page, markdown, name
from pdr.study.run import StudyConfig, TraceStudy, cell_name
from pdr.study.summary import (  # noqa: F401 - summarize, reason_kind, reason_parts, paired_difference: re-exported
    FIGURES,
    MAX_WALK_ROWS,
    MIN_PAIRED_WALKS,
    REPORT_FILES,
    _fitted,
    _jsonable,
    _reference,
    _scored,
    _tally_text,
    _walk_median,
    paired_difference,
    reason_kind,
    reason_parts,
    summarize,
)

__all__ = ["summarize", "write_report", "reason_kind", "reason_parts", "paired_difference", "REPORT_FILES"]


# --------------------------------------------------------------------------- figures


def _label(text: object) -> str:
    """A name in a figure's text: control characters escaped, ``$`` not read as mathtext."""
    return printable(text).replace("$", "\\$")


def _save(figs: dict[str, bytes], fig: Any, out: Path, file: str, inputs: Sequence[Any]) -> None:
    """Draw ``fig`` as PNG once: the bytes kept for report.html, written safely as ``out/file``."""
    from pdr.view.figure_files import figure_bytes

    data = figure_bytes(fig, ".png", dpi=90)
    write_bytes(out / file, data, inputs)
    figs[file] = data


def _figures(summary: dict, config: StudyConfig, results: Sequence[TraceStudy], out: Path,
             inputs: Sequence[Any] = ()) -> dict[str, bytes]:
    from pdr.view.plots import new_axes, plot_error_cdf, plot_track

    figs: dict[str, bytes] = {}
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
        ax.set_title(f"{_label(g)}: calibration as fitted ({head}, decl {'on' if d_ref else 'off'}, "
                     f"{'MM' if m_ref else 'DR'})", fontsize=9)
    _save(figs, axs[0].figure, out, "cdf_calibration.png", inputs)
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
    _save(figs, axs[0].figure, out, "cdf_factors.png", inputs)
    sens = summary["sensitivity"]
    axs = np.atleast_1d(new_axes((12.0, 4.4), ncols=2))
    b = np.asarray(sens["bias_deg"])
    for g, s in sens["groups"].items():
        if not s.get("traces") or (g == "all" and len(sens["groups"]) > 1):
            continue
        axs[0].plot(b, s["curve_final_pct"], "o-", label=f"{_label(g)}: final point ({_f(s['final_pct_per_deg'])} %/deg)")
        axs[0].plot(b, s["curve_mean_pct"], "s--", label=f"{_label(g)}: mean ({_f(s['mean_pct_per_deg'])} %/deg)")
        axs[1].plot(sens["noise_deg"], s["noise_mean_m"], "o-", label=f"{_label(g)}: mean error")
        axs[1].plot(sens["noise_deg"], s["noise_final_m"], "s--", label=f"{_label(g)}: final-point error")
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
    _save(figs, axs[0].figure, out, "sensitivity.png", inputs)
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
                       mark_crossings=False, title=f"{_label(g)}: {_label(Path(r.path).name)}")
            ax.plot(*np.asarray(_fitted(r)[wc]["track_xy"]).T, "-", color="#d62728", lw=1.2,
                    label=f"worst: {cell_name(wc)}")
            ax.legend(fontsize=7, loc="best")
        _save(figs, axs[0].figure, out, "tracks.png", inputs)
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
              + ", ".join(f"{name(g)} ({sum(1 for t in summary['traces'] if t['group'] == g)})" for g in groups) + "."))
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
            b.append(("h", 3, f"{name(g)}, heading {h}"))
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
    hdr = ["choice"] + [f"{name(g)} {k}" for g in scopes for k in ("median", "P75", "user")] + ["not applicable", "failed"]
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
        b.append(("table", ["file", "reason"], [[name(f["file"]), name(f["error"])] for f in summary["failures"]]))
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
                  [[name(Path(w["path"]).name), name(w["group"]), w["calibration_data"] or "–"] for w in cd["walks"]]))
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
            b.append(("h", 3, f"{name(g)}, heading {h}"))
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
            b.append(("h", 3, name(g)))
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
    b.append(("table", ["method", *[f"{name(g)}: accepted / refused / n. a. / failed" for g in scopes], "why refused"], rows))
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
            rows.append([name(g), str(x["traces"]), _f(x["final_pct_per_deg"], 3),
                         _f(x["final_pct_per_deg_of_displacement"], 3)
                         + (f" ({x['displacement_skipped']} loops left out)" if x["displacement_skipped"] else ""),
                         _f(x["mean_pct_per_deg"], 3), _f(x["mean_over_final"], 2)])
    b.append(("table", ["group", "walks", "final %/deg of length", "final %/deg of start–end distance",
                        "mean %/deg of length", "mean / final"], rows))
    b.append(("fig", "sensitivity.png", "Path error against the injected bias and noise"))
    b.append(("fig", "tracks.png", "The best and the worst choice's tracks on the plan, as fitted (the group's "
                                   "median walk)"))
    return b


#: The blocks as Markdown and as one HTML page (:mod:`pdr.study.report_text`).
_markdown = markdown
_html = html_page


def write_report(out_dir: str | Path, config: StudyConfig, results: Sequence[TraceStudy], summary: dict,
                 meta: dict, inputs: Sequence[str | Path | None] = ()) -> list[Path]:
    """Write ``report.md``, ``report.html`` (self-contained), ``results.json`` and the figures into ``out_dir``.

    Every file is written by :mod:`pdr.safe_files`: a symbolic link at any of its paths, or a path
    that is one of ``inputs`` (the same file), is refused before it is written; each file replaces
    the old one in one rename. Names from the walks (groups, files) are code spans in report.md
    (:mod:`pdr.study.report_text`): shown as text, never read as Markdown or HTML.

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
    inputs : paths
        The study's inputs (traces, config, map, profile): no output may be one of them.

    Returns
    -------
    list of Path
        The files written.
    """
    from pdr.strict_json import dumps_json

    out = Path(out_dir)
    inputs = [p for p in inputs if p is not None]
    for f in (*REPORT_FILES, *FIGURES):  # every path checked before the first is written
        check_output(out / f, inputs)
    out.mkdir(parents=True, exist_ok=True)
    figs = _figures(summary, config, results, out, inputs) if results else {}
    blocks = _blocks(summary, meta)
    write_text(out / "report.md", _markdown(blocks, figs), inputs)
    write_text(out / "report.html", _html(blocks, figs), inputs)
    write_text(out / "results.json", dumps_json(_jsonable({**meta, **summary}), indent=1) + "\n", inputs)
    return [out / f for f in REPORT_FILES] + [out / f for f in figs]
