"""The live page's drawing time with many phones and long tracks (headless Chromium).

A scripted WebSocket server (tests/test_serve_page.py's) sends ``--phones`` sessions each with a
track of ``--points`` points (about an hour's steps), then ``--updates`` state messages in which
every session moves by one step. Measured (``pdrLive.lastDraw()``): the page's script time for one
state message (merging, the SVG attributes, the panel) and the time until that frame is painted
(its layout and paint included), for the first message and the median of the updates. Peer in the same run: the same updates sent as a
server that revised every track from its first point each time (``track_from`` 0, the whole track
again), which redraws every polyline whole.

    python bench/bench_serve_page.py [--phones 20] [--points 5000] [--updates 40] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from _browser import Browser, why_missing  # noqa: E402
from test_serve_page import ScriptedServer, open_page, send_and_wait, session, state  # noqa: E402

from pdr.floorplan import load_floorplan  # noqa: E402
from pdr.serve.page import render_live_page  # noqa: E402

HALL = ROOT / "maps" / "hall.geojson"


def tracks(phones: int, points: int, rng: np.random.Generator) -> list[np.ndarray]:
    steps = rng.normal(0, 0.5, (phones, points, 2))
    return [np.cumsum(s, axis=0) + [30.0, 18.0] for s in steps]


def wait_frame(b: Browser) -> dict:
    """The last message's lastDraw() once its frame is painted."""
    t_end = time.monotonic() + 10
    while True:
        d = b.js("return window.pdrLive.lastDraw()")
        if d["frame_ms"] is not None:
            return d
        assert time.monotonic() < t_end, "no frame painted"
        time.sleep(0.005)


def run(b: Browser, srv: ScriptedServer, xy: list[np.ndarray], points: int, updates: int, whole: bool) -> dict:
    open_page(b, srv, render_live_page(load_floorplan(HALL), None, False))

    def msg(n: int, first: bool) -> dict:
        out = []
        for k, t in enumerate(xy):
            frm = 0 if (first or whole) else n - 1
            out.append(session(f"phone-{k}", steps=n, x_m=float(t[n - 1, 0]), y_m=float(t[n - 1, 1]),
                               track_from=frm, track=t[frm:n].round(2).tolist()))
        return state(*out)

    send_and_wait(b, srv, msg(points - updates, True))
    first = wait_frame(b)
    ms, frame = [], []
    for i in range(updates):
        send_and_wait(b, srv, msg(points - updates + 1 + i, False))
        d = wait_frame(b)
        ms.append(d["draw_ms"])
        frame.append(d["frame_ms"])
        time.sleep(0.1)  # the server sends at most 10 a second
    held = b.js("return window.pdrLive.state('phone-0').track.length")
    assert held == points, (held, points)
    return {"first_script_ms": round(first["draw_ms"], 1), "first_frame_ms": round(first["frame_ms"], 1),
            "update_script_median_ms": round(float(np.median(ms)), 1),
            "update_frame_median_ms": round(float(np.median(frame)), 1),
            "update_frame_p90_ms": round(float(np.percentile(frame, 90)), 1)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--phones", type=int, default=20)
    ap.add_argument("--points", type=int, default=5000)
    ap.add_argument("--updates", type=int, default=40)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args()
    why = why_missing()
    if why:
        print(f"bench_serve_page: {why}", file=sys.stderr)
        return 2
    xy = tracks(a.phones, a.points, np.random.default_rng(0))
    srv, b = ScriptedServer(), Browser(1280, 800)
    try:
        out = {"phones": a.phones, "points": a.points, "updates": a.updates,
               "appended": run(b, srv, xy, a.points, a.updates, whole=False),
               "whole_tracks_peer": run(b, srv, xy, a.points, a.updates, whole=True)}
    finally:
        b.close()
        srv.stop()
    out["frame_ratio_peer_over_appended"] = round(out["whole_tracks_peer"]["update_frame_median_ms"]
                                                 / max(out["appended"]["update_frame_median_ms"], 1e-3), 1)
    print(json.dumps(out, indent=1))
    if a.json:
        a.json.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
