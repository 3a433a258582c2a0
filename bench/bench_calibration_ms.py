"""Real phones: ms-site1-f1 (30 walks, OPPO PBCM10 held flat). Our hard iron from each walk's raw
magnetometer against Android's own bias estimate in the same file; and which walks are refused.

The walks have no turn in place: the phone is carried flat along corridors, so the data
lie near one plane (a ring of directions) and the centre along the turn axis comes from
the World Magnetic Model's total field at the site (Hangzhou, centre of the floor plan's
bounding box; date from the trace) — method ``sphere``; ``auto`` (conic2d) is shown too.
A walk is refused when its data cover < 60 % of the heading circle (short arc) or the
fit is rejected. Independently of our fit, the heading coverage of each walk is measured
from Android's calibrated field (TYPE_MAGNETIC_FIELD, device heading, 10° sectors); a
refusal is "right" when that coverage is < 60 %.

Method ``gyro-hard-iron`` beside them: h (and the gyroscope's scale k) from how the field
turns with the gyroscope (no model field, no coverage gate; refused for too little turning,
|k − 1| > 0.2 or a 1-σ of h above 5 µT). Field checks off here too (reported apart).

Run: /work/venv/bin/python bench/bench_calibration_ms.py
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pdr.calibration import Tolerances, circle_coverage
from pdr.calibration.from_trace import calibrate_trace, calibration_inputs, expected_field_for
from pdr.errors import CalibrationError
from pdr.frames import device_heading_rad
from pdr.io import read_trace
from pdr.trace import ACC, MAG

SITE = Path(__file__).resolve().parents[2] / "shared" / "data" / "ms-site1-f1" / "site1" / "F1"


def site_latlon() -> tuple[float, float]:
    gj = json.loads((SITE / "geojson_map.json").read_text())
    pts = []

    def walk(c):
        if isinstance(c[0], (int, float)):
            pts.append(c[:2])
        else:
            for x in c:
                walk(x)

    for f in gj["features"]:
        walk(f["geometry"]["coordinates"])
    p = np.array(pts)
    return float((p[:, 1].min() + p[:, 1].max()) / 2), float((p[:, 0].min() + p[:, 0].max()) / 2)


def android_coverage(tr) -> float:
    m = tr[MAG]
    acc = tr[ACC].interp(m.t_s)
    return circle_coverage(device_heading_rad(acc, m.values))


def main() -> None:
    if not SITE.is_dir():
        print(f"skip: {SITE} absent")
        return
    lat, lon = site_latlon()
    files = sorted((SITE / "path_data_files").glob("*.txt"))
    rows = []
    for f in files:
        tr = read_trace(f)
        inp = calibration_inputs(tr)
        exp = expected_field_for(tr, lat, lon)
        cov = android_coverage(tr)
        bias = np.median(inp.os_bias_ut, axis=0)
        res = {"file": f.name, "cov": cov, "gyro": inp.turn_coverage, "bias": bias, "n": len(inp.t_s)}
        gate = Tolerances(accept_any_field=True)  # the coverage gate only; field checks reported apart
        for method in ("sphere", "auto", "gyro-hard-iron"):
            try:
                cal, _ = calibrate_trace(tr, method=method, lat_deg=lat, lon_deg=lon, tolerances=gate)
                res[method] = cal
            except CalibrationError as e:
                res[method] = str(e).split(": ", 1)[1]
        # the same fit with the coverage gate off, to compare every walk's estimate with Android's
        try:
            cal, _ = calibrate_trace(tr, method="sphere", lat_deg=lat, lon_deg=lon,
                                     tolerances=Tolerances(min_circle_coverage=0.0, accept_any_field=True))
            res["ungated"] = cal
        except CalibrationError as e:
            res["ungated"] = str(e)
        rows.append(res)
    print(f"site centre {lat:.5f}N {lon:.5f}E; expected field (WMM, {exp.source}) {exp.total_ut:.1f} µT, dip {exp.dip_deg:.1f}°")
    print(f"{'walk':<30}{'cov%':>6}{'gyro%':>6}  {'android bias (µT)':<24}{'ours - android (sphere)':<28}"
          f"{'gyro-hard-iron - android':<26}{'±1σ (µT)':<20}{'k':>6}  verdict (sphere)")
    for r in rows:
        c = r["sphere"]
        if isinstance(c, str):
            g = r["ungated"]
            d = "" if isinstance(g, str) else f"({np.round(g.hard_iron_ut - r['bias'], 1)})"
            verdict = "refused: " + c[c.find("short arc"):][:58] if "short arc" in c else "refused: " + c[:58]
        else:
            d = str(np.round(c.hard_iron_ut - r["bias"], 1))
            q = c.quality
            verdict = "fits" + ("" if q.accepted else "; field check: " + "; ".join(x.split(" (relax")[0] for x in q.reasons))
        g = r["gyro-hard-iron"]
        if isinstance(g, str):
            gd, gs, gk = "refused", "", ""
        else:
            gd, gs = str(np.round(g.hard_iron_ut - r["bias"], 1)), str(np.round(g.quality.hard_iron_sigma_ut, 1))
            gk = f"{g.quality.gyro_scale:.3f}"
        print(f"{r['file']:<30}{r['cov'] * 100:6.0f}{r['gyro'] * 100:6.0f}  {str(np.round(r['bias'], 1)):<24}{d:<28}"
              f"{gd:<26}{gs:<20}{gk:>6}  {verdict}")
    acc = [r for r in rows if not isinstance(r["sphere"], str)]
    low = [r["cov"] < 0.6 for r in rows]
    refused = [isinstance(r["sphere"], str) for r in rows]
    print(f"\nwalks: {len(rows)}; below 60 % heading coverage: {sum(low)} by Android's own calibrated heading "
          f"(cov%), {sum(r['gyro'] < 0.6 for r in rows)} by the gyroscope sweep (gyro%, what the gate uses besides the fit)")
    field_bad = [r for r in acc if not r["sphere"].quality.accepted]
    print(f"of the {len(acc)} walks past the coverage gate, {len(field_bad)} fail the field checks against the WMM "
          f"(default ±10 %, ±5°): the indoor field differs (relax with --dip-tolerance / --accept-any-field)")
    for name, lo in (("Android heading", low), ("gyro sweep", [r["gyro"] < 0.6 for r in rows])):
        print(f"refused by sphere (coverage gate): {sum(refused)}; against the {name}: rightly (< 60 %) "
              f"{sum(a and b for a, b in zip(refused, lo, strict=True))}, refused although >= 60 % "
              f"{sum(a and not b for a, b in zip(refused, lo, strict=True))}, passed although < 60 % "
              f"{sum((not a) and b for a, b in zip(refused, lo, strict=True))}")
    for label, group in (("walks past the coverage gate", acc), ("all walks, gate off", [r for r in rows if not isinstance(r["ungated"], str)])):
        key = "sphere" if label.startswith("walks past") else "ungated"
        if not group:
            continue
        diff = np.array([r[key].hard_iron_ut - r["bias"] for r in group])
        print(f"{label} ({len(group)}): median (ours − Android) per axis x, y, z = {np.round(np.median(diff, axis=0), 2)} µT; "
              f"median |diff| = {np.round(np.median(np.abs(diff), axis=0), 2)} µT")
    refused_auto = [isinstance(r["auto"], str) for r in rows]
    acc_auto = [r for r in rows if not isinstance(r["auto"], str)]
    if acc_auto:
        from collections import Counter

        chosen = Counter(r["auto"].method for r in acc_auto)
        diff = np.array([r["auto"].hard_iron_ut - r["bias"] for r in acc_auto])
        print(f"auto (prefers gyro-hard-iron; else conic2d, 3-D centre from the sphere through the ring): refused "
              f"{sum(refused_auto)}; chose {dict(chosen)}; median (ours − Android) x, y, z = "
              f"{np.round(np.median(diff, axis=0), 2)} µT over {len(acc_auto)} walks")

    gy = [r for r in rows if not isinstance(r["gyro-hard-iron"], str)]
    for r in rows:
        if isinstance(r["gyro-hard-iron"], str):
            print(f"gyro-hard-iron refused {r['file']}: {r['gyro-hard-iron']}")
    if gy:
        diff = np.array([r["gyro-hard-iron"].hard_iron_ut - r["bias"] for r in gy])
        sig = np.array([r["gyro-hard-iron"].quality.hard_iron_sigma_ut for r in gy])
        ks = np.array([r["gyro-hard-iron"].quality.gyro_scale for r in gy])
        print(f"gyro-hard-iron: refused {len(rows) - len(gy)} of {len(rows)}; median (ours − Android) x, y, z = "
              f"{np.round(np.median(diff, axis=0), 2)} µT; median |diff| = {np.round(np.median(np.abs(diff), axis=0), 2)} "
              f"µT; largest |diff| = {np.round(np.abs(diff).max(axis=0), 1)} µT; within 3 µT on every axis: "
              f"{int(np.sum(np.all(np.abs(diff) < 3, axis=1)))}; median 1-σ = {np.round(np.median(sig, axis=0), 2)} µT, "
              f"|diff| < 2σ on {np.mean(np.abs(diff) < 2 * sig) * 100:.0f} % of the axis values; "
              f"k from {ks.min():.3f} to {ks.max():.3f} (median {np.median(ks):.3f})")
        fields = np.array([r["gyro-hard-iron"].quality.field_ut for r in gy])
        print(f"gyro-hard-iron field median |m − h| = {np.median(fields):.1f} µT (WMM {exp.total_ut:.1f} µT); "
              f"{sum(not r['gyro-hard-iron'].quality.accepted for r in gy)} of {len(gy)} fail the field/dip checks "
              "against the WMM (reported, not refused here)")


if __name__ == "__main__":
    main()
