"""pdr replay: page size, write time and time to interactive in headless Chromium (issue 12 targets).

Sections (all by default, or pick with the flags):

``--hour``  a one-hour walk at 100 Hz (``pdr simulate --map maps/office.geojson --duration-s 3600``,
            made once in ``--work``): the pipeline, the page (model + HTML written: target < 3 s),
            the page's size (target < 5 MB) with dead reckoning alone and with ``--match`` and a
            ``--compare``, load-to-ready in headless Chromium (``performance.now()`` when
            ``window.pdrReplay.ready`` is set; target < 2 s) and the walkers checked against
            ``TrackResult.position_at`` (0.1 m). Peer in the same run: the still PNG users get today
            (``pdr.view.plots.plot_track``, what ``pdr track --plot`` draws) of the same walk.
``--ms``    ../shared/data/ms-site1-f1: ``pdr replay`` over all 30 walks in one page, timed; the page
            loaded, every walk picked in turn and its walkers checked; the screenshot saved as
            ``--shot`` (docs/replay.png, < 300 KB; from the page made with ``--match --compare heading=compass``).
            Peer: one PNG per walk (plot_track).

    python bench/bench_replay.py [--hour] [--ms] [--work DIR] [--shot docs/replay.png] [--json OUT]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from _browser import Browser, why_missing  # noqa: E402

from pdr.cli import main  # noqa: E402

MS = ROOT.parent / "shared" / "data" / "ms-site1-f1" / "site1" / "F1"


def _cli(argv: list[str]) -> tuple[int, str, float]:
    """Run ``pdr ARGV``; (exit code, stderr, seconds)."""
    err = io.StringIO()
    t = time.perf_counter()
    with contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, err.getvalue(), time.perf_counter() - t


def _load(b: Browser, page: Path, runs: int = 3) -> dict:
    """Median load-to-ready of ``runs`` loads: the page's own clock and the driver's wall clock, ms."""
    own, wall = [], []
    for _ in range(runs):
        t = time.perf_counter()
        own.append(b.open(page))
        wall.append(1000 * (time.perf_counter() - t))
    errors = [e for e in b.console() if e["level"] == "SEVERE"] + b.js("return window.pdrReplay.errors")
    return {"ready_ms": float(np.median(own)), "wall_ms": float(np.median(wall)), "errors": errors}


def _check(b: Browser, results: dict, n: int = 7) -> float:
    """Largest distance, m, between each page walker and ``position_at`` at ``n`` times."""
    t0, t1 = b.js("return window.pdrReplay.timeRange()")
    worst = 0.0
    for t in np.linspace(t0, t1, n):
        b.js("window.pdrReplay.setTime(arguments[0])", float(t))
        for p in b.js("return window.pdrReplay.walkerPositions()"):
            if p["label"] in results:
                want = results[p["label"]].position_at([t])[0]
                worst = max(worst, float(np.hypot(p["x"] - want[0], p["y"] - want[1])))
    return worst


def _png_peer(trace, res, fp, out: Path) -> float:
    """Seconds to draw and save the still PNG of a walk (plot_track)."""
    from pdr.position.track import truth_xy
    from pdr.view import plots

    t = time.perf_counter()
    ax = plots.new_axes((8.0, 6.0))
    truth = truth_xy(trace, fp)[1] if trace.truth is not None else None
    plots.plot_track(ax, fp, res.polyline()[1], truth)
    plots.save_figure(ax.figure, out)
    return time.perf_counter() - t


def bench_hour(work: Path, b: Browser | None) -> dict:
    from pdr.floorplan import load_floorplan
    from pdr.io import read_trace
    from pdr.pipeline.run import PipelineConfig, run_pipeline
    from pdr.view.replay import replay_walk, write_replay

    trace = work / "hour.pdr.zip"
    office = ROOT / "maps" / "office.geojson"
    if not trace.exists():
        rc, err, s = _cli(["simulate", "--map", str(office), "--duration-s", "3600", "--rate-hz", "100",
                           "--out", str(trace)])
        assert rc == 0, err
        print(f"made {trace} in {s:.1f} s", file=sys.stderr)
    out: dict = {}
    t = time.perf_counter()
    tr = read_trace(trace)
    out["read_s"] = time.perf_counter() - t
    fp = load_floorplan(office)
    t = time.perf_counter()
    res = run_pipeline(tr, PipelineConfig(), fp)
    out["pipeline_s"] = time.perf_counter() - t
    out["steps"] = len(res)
    out["truth_points"] = len(tr.truth)
    page = work / "hour.html"
    t = time.perf_counter()
    w = replay_walk(str(trace), tr, [("dead reckoning", "dead-reckoning", res)], fp)
    write_replay(page, [w])
    out["page_write_s"] = time.perf_counter() - t
    out["page_mb"] = page.stat().st_size / 1e6
    rc, err, s = _cli(["replay", str(trace), "--out", str(work / "hour_cli.html")])
    assert rc == 0, err
    out["cli_s"] = s
    rc, err, s = _cli(["replay", str(trace), "--match", "--compare", "heading=compass",
                       "--out", str(work / "hour_all.html")])
    assert rc == 0, err
    out["cli_match_compare_s"] = s
    out["page_match_compare_mb"] = (work / "hour_all.html").stat().st_size / 1e6
    out["png_peer_s"] = _png_peer(tr, res, fp, work / "hour.png")
    out["png_peer_kb"] = (work / "hour.png").stat().st_size / 1e3
    if b is not None:
        out["load"] = _load(b, page)
        out["load_match_compare"] = _load(b, work / "hour_all.html")
        b.open(page)
        out["walker_max_err_m"] = _check(b, {"dead reckoning": res})
    return out


def bench_ms(work: Path, b: Browser | None, shot: Path | None) -> dict:
    from pdr.commands._batch import load_inputs
    from pdr.io import read_trace
    from pdr.pipeline.run import PipelineConfig, run_pipeline

    walks = sorted((MS / "path_data_files").glob("*.txt"))
    if not walks:
        return {"skipped": f"{MS} is absent"}
    page = work / "ms.html"
    rc, err, s = _cli(["replay", *map(str, walks), "--out", str(page)])
    assert rc == 0, err
    out: dict = {"walks": len(walks), "cli_s": s, "page_mb": page.stat().st_size / 1e6,
                 "warnings": sum(1 for line in err.splitlines() if line.startswith("warning:"))}
    rich = work / "ms_match.html"
    rc, err, s = _cli(["replay", *map(str, walks), "--match", "--compare", "heading=compass", "--out", str(rich)])
    assert rc == 0, err
    out.update(cli_match_compare_s=s, page_match_compare_mb=rich.stat().st_size / 1e6)
    ns = argparse.Namespace(map=None, no_map=False, level=None, t0=None, t1=None)
    t = time.perf_counter()
    for i, wk in enumerate(walks[:5]):
        tr, fp = load_inputs(str(wk), ns, read_trace(wk))
        _png_peer(tr, run_pipeline(tr, PipelineConfig(), fp), fp, work / f"ms_{i}.png")
    out["png_peer_s_per_walk_incl_pipeline"] = (time.perf_counter() - t) / 5
    if b is None:
        return out
    out["load"] = _load(b, page)
    worst = 0.0
    for i, wk in enumerate(walks):
        b.js("window.pdrReplay.setWalk(arguments[0])", i)
        if i % 6 == 0:  # the walkers checked on every sixth walk (each needs its pipeline run again)
            tr, fp = load_inputs(str(wk), ns, read_trace(wk))
            worst = max(worst, _check(b, {"dead reckoning": run_pipeline(tr, PipelineConfig(), fp)}, 4))
    out["walker_max_err_m"] = worst
    out["errors_after_all_walks"] = b.js("return window.pdrReplay.errors")
    if shot is not None:
        from PIL import Image

        b.driver.set_window_size(1400, 860)
        out["load_match_compare"] = _load(b, rich)
        # the longest walk, in the middle of it
        b.js("window.pdrReplay.setWalk(arguments[0])", int(np.argmax(b.js(
            "return JSON.parse(document.getElementById('pdr-data').textContent).walks.map(w => w.duration)"))))
        t0, t1 = b.js("return window.pdrReplay.timeRange()")
        b.js("window.pdrReplay.setTime(arguments[0])", t0 + 0.55 * (t1 - t0))
        img = b.screenshot()
        img = img.resize((img.width * 3 // 4, img.height * 3 // 4), Image.LANCZOS)
        img.save(shot, optimize=True)
        out["shot"] = str(shot)
        out["shot_kb"] = shot.stat().st_size / 1e3
    return out


def run(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hour", action="store_true")
    ap.add_argument("--ms", action="store_true")
    ap.add_argument("--work", type=Path, default=None, help="folder for the walks and pages (default: a temp one)")
    ap.add_argument("--shot", type=Path, default=None, help="--ms: save the page's screenshot here (PNG)")
    ap.add_argument("--json", type=Path, default=None)
    a = ap.parse_args(argv)
    both = not (a.hour or a.ms)
    work = a.work or Path(tempfile.mkdtemp(prefix="bench-replay-"))
    work.mkdir(parents=True, exist_ok=True)
    why = why_missing()
    if why:
        print(f"warning: no browser: {why}; timing the pages only", file=sys.stderr)
    b = None if why else Browser(1280, 800)
    out: dict = {}
    try:
        if a.hour or both:
            out["hour"] = bench_hour(work, b)
            print(json.dumps({"hour": out["hour"]}, indent=1))
        if a.ms or both:
            out["ms"] = bench_ms(work, b, a.shot)
            print(json.dumps({"ms": out["ms"]}, indent=1))
    finally:
        if b is not None:
            b.close()
    if a.json:
        a.json.write_text(json.dumps(out, indent=1), encoding="utf-8")
    return out


if __name__ == "__main__":
    run()
