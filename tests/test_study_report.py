"""The study's summary and report (pdr.study.report) on made-up per-trace results: every number known.

The walks are :class:`pdr.study.run.TraceStudy` objects built here (no pipeline run), so that the ranking,
its ties, the paired comparison, the gate, the heading error, the hard iron against the phone's own
estimate, the reasons with their numbers and the sensitivity's loops are each checked against answers
worked out by hand.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re

import numpy as np
import pytest

from pdr.study.report import (
    _blocks,
    _markdown,
    paired_difference,
    reason_kind,
    reason_parts,
    summarize,
    write_report,
)
from pdr.study.run import SensitivityConfig, StudyConfig, TraceStudy

H = "fusion"
METHODS = ("none", "os", "sphere", "ellipsoid", "paper-hv")
CFG = StudyConfig(calibrations=METHODS, headings=(H,), declinations=(True,), map_matching=(False,),
                  sensitivity=SensitivityConfig(bias_deg=(0.0, 5.0, 10.0), noise_deg=(0.0,), noise_seeds=1))
META = {"command": "pdr study walks --out r", "versions": {"numpy": np.__version__}, "config": CFG.to_dict(),
        "elapsed_s": 1.0, "runner": "in one process"}
TS_FIELDS = {f.name for f in dataclasses.fields(TraceStudy)}


def _cell(err_m, heading_deg=None):
    e = np.asarray(err_m, dtype=float)
    return {"stats": {"n": e.size, "mean_m": float(e.mean()), "median_m": float(np.median(e)),
                      "p75_m": float(np.percentile(e, 75)), "p95_m": float(np.percentile(e, 95))},
            "drift_pct": float("nan"), "err_m": e, "track_xy": np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]),
            "wall_crossings": 0,
            "heading": None if heading_deg is None else {"median_deg": heading_deg, "rms_deg": heading_deg * 1.2,
                                                         "err_deg": np.full(3, heading_deg)}}


def _info(method, status="accepted", reason=None, **kw):
    return {"method": method, "status": status, "used": status == "accepted",
            "fitted": method if status in ("accepted", "refused") else None, "window": kw.pop("window", None),
            "reason": reason, "note": kw.pop("note", None), "hard_iron_ut": kw.pop("hard_iron_ut", None),
            "field_ut": 40.0, "dip_deg": 50.0, "warnings": kw.pop("warnings", []),
            "os_bias_ut": kw.pop("os_bias_ut", None)}


def _walk(i, errors, *, status=None, reasons=None, group="g", heading=None, length_m=100.0, displacement_m=50.0,
          calibration_data="tumble / figure-eight 4.8-17.3 s", os_bias=None, hard_iron=None, notes=None):
    """One walk: ``errors[method]`` = its median error as fitted (m), or "na" (no data for it)."""
    status = status or {}
    cells, fitted, calib = {}, {}, {}
    base = np.array([0.5, 1.0, 1.5])  # median 1.0: a walk's median error = its value
    for m in METHODS:
        cell = (m, H, True, False)
        e = errors.get(m, "na")
        st = "not-applicable" if e == "na" else status.get(m, "accepted")
        calib[m] = _info(m, st, (reasons or {}).get(m) or ("no flat turn in this recording" if e == "na" else None),
                         os_bias_ut=os_bias, hard_iron_ut=(hard_iron or {}).get(m), note=(notes or {}).get(m),
                         window={"kind": "tumble", "label": "tumble", "t0_s": 4.8, "t1_s": 17.3, "turned_deg": 900,
                                 "source": None} if e != "na" else None)
        if e == "na":
            fitted[cell] = cells[cell] = {"not_applicable": calib[m]["reason"]}
            continue
        fitted[cell] = _cell(base * e, None if heading is None else heading[m])
        cells[cell] = fitted[cell] if st == "accepted" else _cell(base * errors["os"])  # refused: the os stream
    final = [0.0, 0.05 * displacement_m, 0.1 * displacement_m]
    kw = dict(path=f"/data/{group}/walk{i}.txt", group=group, cells=cells, calibration=calib, declination_deg=3.0,
              truth_xy=np.array([[0.0, 0.0], [displacement_m, 0.0]]), length_m=length_m,
              displacement_m=displacement_m,
              sensitivity={"bias_deg": [0.0, 5.0, 10.0], "final_m": final, "mean_m": [f / 2 for f in final],
                           "noise_deg": [0.0], "noise_final_m": [final[0]], "noise_mean_m": [final[0] / 2]},
              warnings=[], map_path=None, cells_fitted=fitted, calibration_data=calibration_data,
              heading_truth=heading is not None)
    if not {"cells_fitted", "calibration_data", "heading_truth"} <= TS_FIELDS:  # pdr.study.run before issue 17
        from types import SimpleNamespace

        return SimpleNamespace(**kw)
    return TraceStudy(**kw)


def _winner_walks(n=10):
    """sphere ~1 m, ellipsoid the same ± 0.01 (a tie), os ~2 m, none ~4 m; paper-hv never applies."""
    rng = np.random.default_rng(3)
    out = []
    for i in range(n):
        s = 1.0 + 0.2 * rng.random()
        out.append(_walk(i, {"sphere": s, "ellipsoid": s + (0.01 if i % 2 else -0.01),
                             "os": 2.0 + 0.3 * rng.random(), "none": 4.0 + rng.random()}))
    return out


def _rows(s, g="g"):
    return {x["calibration"]: x for x in s["ranking"][g][H]}


def _md(s):
    return _markdown(_blocks(s, META), {})


def _assert_no_hash(md):
    for line in md.splitlines():
        if "#" in line:
            assert re.match(r"^#+ ", line), line


# --------------------------------------------------------------------------- the statistics


def test_paired_difference_known_answers_and_scipy():
    from scipy import stats

    d = np.random.default_rng(5).normal(0.3, 1.0, size=23)
    r = paired_difference(d + 2.0, np.full(23, 2.0))
    # the same bootstrap as scipy's (percentile method, the same generator and draws)
    ref = stats.bootstrap((d,), lambda x, axis: np.median(x, axis=axis), n_resamples=10_000, method="percentile",
                          rng=np.random.default_rng(0), vectorized=True).confidence_interval
    assert r["ci95_m"] == pytest.approx([ref.low, ref.high], abs=1e-12)
    assert r["median_diff_m"] == pytest.approx(float(np.median(d)), abs=1e-12)
    assert r["p"] == pytest.approx(stats.wilcoxon(d).pvalue)
    assert r["n"] == 23 and r["significant"] == (ref.low > 0 or ref.high < 0)
    # all six differences positive: exact two-sided p = 2 / 2**6
    r = paired_difference([2, 3, 4, 5, 6, 7], [1, 1, 1, 1, 1, 1])
    assert (r["median_diff_m"], r["p"], r["significant"]) == (3.5, 0.03125, True)
    assert 1.0 <= r["ci95_m"][0] <= 3.5 <= r["ci95_m"][1] <= 6.0
    # a constant difference: the interval is that constant
    assert paired_difference([3.0] * 8, [1.0] * 8)["ci95_m"] == [2.0, 2.0]
    # fewer than 5 walks: no p, never significant, however large the difference
    r = paired_difference([10, 11, 12, 13], [1, 1, 1, 1])
    assert r["p"] is None and not r["significant"] and r["n"] == 4
    # identical: no p, not significant; non-finite walks left out; nothing in common
    r = paired_difference([1.0, 2.0, 3.0, 4.0, 5.0, math.nan], [1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    assert (r["n"], r["p"], r["significant"], r["ci95_m"]) == (5, None, False, [0.0, 0.0])
    assert paired_difference([], [])["median_diff_m"] is None
    with pytest.raises(ValueError, match="as many values"):
        paired_difference([1.0], [1.0, 2.0])


def test_reasons_keep_their_numbers():
    assert reason_parts("residual 9.5 % of the field exceeds 8 % (the data do not lie on one sphere/circle: "
                        "a walk; relax with --max-residual)") == ("residual # % of the field exceeds # %", [9.5, 8.0])
    assert reason_parts("the calibrated heading does not turn as the gyroscope says: 7.4° RMS, beyond 6°") == (
        "the calibrated heading does not turn as the gyroscope says: #° RMS, beyond #°", [7.4, 6.0])
    # a range, a negative number, a number inside a word
    assert reason_parts("window 4.8-17.3 s, bias -15 µT, p75 too high") == (
        "window #-# s, bias # µT, p75 too high", [4.8, 17.3, -15.0])
    assert reason_kind("") == "refused by its quality checks"


# --------------------------------------------------------------------------- the ranking


def test_clear_winner_ties_and_not_applicable():
    s = summarize(CFG, _winner_walks())
    rows = _rows(s)
    ranked = [x["calibration"] for x in s["ranking"]["g"][H]]
    assert ranked == ["ellipsoid", "sphere", "os", "none"] or ranked == ["sphere", "ellipsoid", "os", "none"]
    assert rows["sphere"]["rank_label"] == rows["ellipsoid"]["rank_label"] == "1="
    assert (rows["os"]["rank"], rows["os"]["rank_label"], rows["none"]["rank_label"]) == (3, "3", "4")
    assert s["ties"]["g"][H]["tiers"][1:] == [["os"], ["none"]] and not s["ties"]["g"][H]["all_tied"]
    # paper-hv has no data in any walk: listed, never ranked
    assert "paper-hv" not in rows
    na = s["not_applicable"]["g"]
    assert [x["calibration"] for x in na] == ["paper-hv"] and na[0]["walks"] == 10
    assert list(na[0]["reasons"]) == ["no flat turn in this recording"]
    # the paired comparison against os: every walk better by about 1 m, Wilcoxon exact p = 2 / 2**10
    v = rows["sphere"]["vs_os"]
    assert v["n"] == 10 and v["significant"] and v["p"] == pytest.approx(2 / 1024)
    assert -1.3 < v["ci95_m"][0] < v["median_diff_m"] < v["ci95_m"][1] < -0.7
    assert rows["os"]["vs_os"] is None and rows["none"]["vs_os"]["median_diff_m"] > 1.5
    best = s["ties"]["g"][H]["best"]
    assert rows[best]["vs_best"] is None and rows["os"]["vs_best"]["other"] == best
    # counts: accepted / refused / not applicable / failed
    assert (rows["sphere"]["accepted"], rows["sphere"]["refused"], rows["sphere"]["not_applicable"]) == (10, 0, 0)
    md = _md(s)
    _assert_no_hash(md)
    assert "| 1= | sphere |" in md and "| 3 | os |" in md
    assert "paper-hv *paper*: not applicable: no flat turn in this recording (10 walks); never ranked." in md
    assert "p 0.002" in md and re.search(r"\| sphere \|[^\n]*\| -0\.9\d \[-1\.\d\d, -0\.\d\d\] \* \| p 0\.002 \| 10 \|", md)
    assert "sphere is better than os by" in md


def test_all_tied_is_said_and_marked():
    walks = [_walk(i, {"none": 2.0, "os": 2.0, "sphere": 2.0 + 0.5 * i, "ellipsoid": 1.0 + i}) for i in range(3)]
    s = summarize(CFG, walks)
    t = s["ties"]["g"][H]
    assert t["all_tied"] and len(t["tiers"]) == 1
    assert {x["rank_label"] for x in s["ranking"]["g"][H]} == {"1="}
    assert all(x["vs_best"] is None or x["vs_best"]["p"] is None for x in s["ranking"]["g"][H])  # 3 walks: no p
    md = _md(s)
    assert "No calibration differs from another on these walks" in md
    assert "| 1= | none |" in md and "| 1= | os |" in md
    _assert_no_hash(md)


def test_refusals_with_numbers_and_the_gate():
    walks = []
    resid = [9.5, 8.2, 25.1]
    for i in range(8):
        refused = i < 3
        reason = None
        if refused:
            reason = (f"residual {resid[i]} % of the field exceeds 8 % (the data do not lie on one sphere/circle: "
                      "fitted on the walk; relax with --max-residual); the calibrated heading does not turn as the "
                      f"gyroscope says: {6.5 + i}° RMS, beyond 6° (the calibrated field's turning)")
        # the refused walks are the ones where the fit is bad: 5 m against the os stream's 2 m
        walks.append(_walk(i, {"none": 3.0, "os": 2.0, "sphere": 5.0 if refused else 1.0, "ellipsoid": 1.1},
                           status={"sphere": "refused" if refused else "accepted"}, reasons={"sphere": reason}))
    s = summarize(CFG, walks)
    r = s["refusals"]["sphere"]
    assert (r["walks"], r["refused"], r["accepted"], r["not_applicable"]) == (8, 3, 5, 0)
    k = r["reasons"]["residual # % of the field exceeds # %"]
    assert k["count"] == 3 and k["numbers"][0] == {"median": 9.5, "min": 8.2, "max": 25.1}
    assert k["text"] == "residual 9.5 (8.2–25.1) % of the field exceeds 8 %"
    g = r["reasons"]["the calibrated heading does not turn as the gyroscope says: #° RMS, beyond #°"]
    assert g["text"] == "the calibrated heading does not turn as the gyroscope says: 7.5 (6.5–8.5)° RMS, beyond 6°"
    assert s["refusals"]["paper-hv"]["not_applicable_reasons"]["no flat turn in this recording"]["count"] == 8
    # ranking as fitted: sphere's pooled median is over its 8 walks; as a user gets it, the refused 3 are os's
    row = _rows(s)["sphere"]
    assert (row["accepted"], row["refused"], row["traces"]) == (5, 3, 8)
    # pooled points: 5 walks of 0.5 / 1 / 1.5 m and 3 of 2.5 / 5 / 7.5 as fitted; the 3 refused as os's 1 / 2 / 3
    assert row["median_m"] == pytest.approx(1.5) and row["user_median_m"] == pytest.approx(1.0)
    assert row["p75_m"] > 1.4  # the refused walks' 5 m
    # does the gate help? accepted 1 m, refused 5 m as fitted, 2 m with the fallback
    gate = {x["calibration"]: x for x in s["gate"]["g"][H]}["sphere"]
    assert (gate["accepted_walks"], gate["refused_walks"]) == (5, 3)
    assert gate["accepted_median_m"] == pytest.approx(1.0) and gate["refused_median_m"] == pytest.approx(5.0)
    assert gate["refused_user_median_m"] == pytest.approx(2.0)
    assert gate["refused_vs_user"]["median_diff_m"] == pytest.approx(3.0) and gate["refused_vs_user"]["n"] == 3
    md = _md(s)
    _assert_no_hash(md)
    assert "residual 9.5 (8.2–25.1) % of the field exceeds 8 % ×3" in md
    assert "Does the gate help?" in md and "| sphere | 5 | 1.00 | 3 | 5.00 | 2.00 | +3.00" in md


def test_heading_error_and_hard_iron_against_the_phones_estimate():
    bias = [10.0, -20.0, 5.0]
    walks = []
    for i in range(6):
        walks.append(_walk(i, {"none": 3.0, "os": 2.0, "sphere": 1.0 + 0.1 * i, "ellipsoid": 1.5},
                           heading={"none": 20.0, "os": 4.0 + i, "sphere": 2.0, "ellipsoid": 3.0},
                           os_bias=bias, hard_iron={"sphere": [bias[0] + 1.0 + 0.1 * i, bias[1], bias[2]],
                                                    "os": bias, "ellipsoid": [bias[0], bias[1] + 3.0, bias[2] + 4.0]}))
    s = summarize(CFG, walks)
    rows = _rows(s)
    assert rows["os"]["heading_err_deg"] == pytest.approx(6.5) and rows["none"]["heading_err_deg"] == 20.0
    assert rows["sphere"]["heading_walks"] == 6
    hi = {x["calibration"]: x for x in s["hard_iron_vs_os"]["g"]}
    assert hi["sphere"]["median_ut"] == pytest.approx(1.25) and hi["sphere"]["walks"] == 6
    assert hi["ellipsoid"]["median_ut"] == pytest.approx(5.0) and "os" not in hi  # the estimate itself
    assert "none" not in hi and "paper-hv" not in hi  # no hard iron to compare
    md = _md(s)
    _assert_no_hash(md)
    assert "heading err °" in md and "| 6.5 |" in md
    assert "Hard iron against the phone's own estimate" in md and "| sphere | 6 | 1.25 | 1.00–1.50 |" in md
    # no heading truth: the column says "–"
    s = summarize(CFG, _winner_walks(3))
    assert all(x["heading_err_deg"] is None for x in s["ranking"]["g"][H])


def test_a_loop_walk_gives_no_absurd_ratio():
    walks = [_walk(0, {"none": 3.0, "os": 2.0, "sphere": 1.0}, displacement_m=60.0),
             _walk(1, {"none": 3.0, "os": 2.0, "sphere": 1.0}, displacement_m=1e-9),  # ends where it started
             _walk(2, {"none": 3.0, "os": 2.0, "sphere": 1.0}, displacement_m=4.0, length_m=100.0)]  # 4 % < 5 %
    # the loop's final point hardly moves with the bias: a slope per 1e-9 m would be about 1e9 %/deg
    walks[1].sensitivity["final_m"] = [0.0, 0.01, 0.02]
    s = summarize(CFG, walks)["sensitivity"]["groups"]["g"]
    assert s["displacement_skipped"] == 2 and s["displacement_walks"] == 1 and s["mean_over_final_walks"] == 1
    # walk 0: the final point moves 3 m per 5° over 60 m of start-end distance
    assert s["final_pct_per_deg_of_displacement"] == pytest.approx(100 * 0.6 / 60.0)
    assert s["mean_over_final"] == pytest.approx(0.5)
    md = _md(summarize(CFG, walks))
    assert "(2 loops left out)" in md
    big = [float(x) for x in re.findall(r"\d+(?:\.\d+)?", md) if float(x) > 1e6]
    assert not big, big


def test_calibration_data_and_notes_said_once():
    note = "the recording's only magnetometer is OS-calibrated: 'none' and 'os' are the same input"
    walks = [_walk(i, {"none": 2.0, "os": 2.0, "sphere": 1.0}, notes={"none": note, "os": note},
                   calibration_data="tumble / figure-eight 4.8-17.3 s; flat turn 23.6-38.3 s, 712° turned")
             for i in range(3)]
    walks.append(_walk(3, {"none": 2.0, "os": 2.0, "sphere": "na"}, calibration_data="no calibration motion"))
    s = summarize(CFG, walks)
    cd = s["calibration_data"]
    assert (cd["kinds"]["tumble"], cd["kinds"]["flat turn"], cd["kinds"]["none"]) == (3, 3, 1)
    assert [w["calibration_data"] for w in cd["walks"]][-1] == "no calibration motion"
    assert cd["notes"] == [{"note": note, "walks": 3, "methods": ["none", "os"]}]
    md = _md(s)
    assert md.count("'none' and 'os' are the same input") == 1
    assert "tumble 3, flat turn 3, none 1" in md and "| `walk0.txt` | `g` | tumble / figure-eight 4.8-17.3 s; flat turn" in md
    # sphere applies to 3 of 4 walks: ranked, with its not-applicable walk counted
    row = _rows(s)["sphere"]
    assert (row["traces"], row["not_applicable"], row["rank"]) == (3, 1, 1)
    _assert_no_hash(md)


def test_groups_strict_json_and_the_files(tmp_path, monkeypatch):
    import pdr.study.report as sr

    monkeypatch.setattr(sr, "_figures", lambda *a: {})  # the figures are drawn in tests/test_study.py
    walks = _winner_walks(6) + [_walk(10 + i, {"none": 3.0, "os": 2.0, "sphere": 1.0, "ellipsoid": 1.0},
                                      group="h") for i in range(2)]
    s = summarize(CFG, walks, [{"file": "bad.txt", "error": "unknown trace format"}])
    assert set(s["ranking"]) == {"g", "h", "all"} and s["groups"] == ["g", "h"]
    assert _rows(s, "all")["sphere"]["traces"] == 8
    files = write_report(tmp_path, CFG, walks, s, META)
    text = (tmp_path / "results.json").read_text()
    res = json.loads(text, parse_constant=lambda c: pytest.fail(f"non-strict JSON constant {c}"))
    assert res["traces"][0]["cells_fitted"]["sphere / fusion / decl on / DR"]["drift_pct"] is None  # NaN -> null
    assert res["ranking"]["g"][H][0]["rank_label"] == "1="
    md = (tmp_path / "report.md").read_text()
    _assert_no_hash(md)
    assert "bad.txt" in md and (tmp_path / "report.html") in files
    page = (tmp_path / "report.html").read_text()
    assert "<h2>Ranking of the calibrations</h2>" in page and "paper-hv *paper*: not applicable" in page
