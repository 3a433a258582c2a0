"""The live page's screenshot (docs/img/serve-live.png): the real ``pdr serve``, two simulated phones pushing.

Starts ``python -m pdr serve --map maps/hall.geojson --start X,Y --port P`` (a subprocess, stopped
at the end), pushes two simulated walks of the hall from the same start (tests/_push.py: Sensor
Logger messages of 0.5 s, the Android frame, posted to ``/push?platform=android``) in time order at
``--speed`` times real time, one message of the first phone lost, opens ``/`` in headless Chromium
and saves the page when ``--stop-at`` of the walks has been pushed.

    python scripts/serve_screenshot.py [--out docs/img/serve-live.png] [--speed 3] [--duration-s 60]
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from _browser import Browser, why_missing  # noqa: E402
from _push import entries_from_trace, messages  # noqa: E402

from pdr.floorplan import load_floorplan  # noqa: E402
from pdr.simulate import SimConfig, simulate_walk  # noqa: E402

HALL = ROOT / "maps" / "hall.geojson"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def walks(duration_s: float):
    """Two walks of the hall from one start: a simulated random route, and one through two fixed points."""
    fp = load_floorplan(HALL)
    a = simulate_walk(fp, SimConfig(seed=5, duration_s=duration_s))
    start = (float(a.truth.x_m[0]), float(a.truth.y_m[0]))
    route = np.vstack([fp.route_between(start, (56.0, 28.0)), fp.route_between((56.0, 28.0), (40.0, 6.0))[1:]])
    b = simulate_walk(fp, SimConfig(seed=11, duration_s=duration_s, route=tuple(map(tuple, route))))
    return start, a, b


def wait_ready(url: str, proc: subprocess.Popen, timeout_s: float = 60.0) -> None:
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        if proc.poll() is not None:
            raise RuntimeError(f"pdr serve exited with {proc.returncode}")
        try:
            with urllib.request.urlopen(url + "sessions", timeout=2) as r:
                if r.status == 200:
                    return
        except OSError:
            time.sleep(0.2)
    raise TimeoutError("pdr serve did not answer")


def post(url: str, msg: dict) -> None:
    req = urllib.request.Request(url + "push?platform=android", data=json.dumps(msg).encode(), headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=180) as r:
        assert r.status == 200


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "img" / "serve-live.png")
    ap.add_argument("--speed", type=float, default=3.0, help="times real time (the server caps 1500 samples/s)")
    ap.add_argument("--duration-s", type=float, default=60.0)
    ap.add_argument("--stop-at", type=float, default=0.85, help="share of the walks pushed when the shot is taken")
    a = ap.parse_args()
    why = why_missing()
    if why:
        print(f"serve_screenshot: {why}", file=sys.stderr)
        return 2
    start, wa, wb = walks(a.duration_s)
    ma = messages(entries_from_trace(wa), 0.5, session_id="hall-walk-1", device_id="pixel-7")
    mb = messages(entries_from_trace(wb), 0.5, session_id="hall-walk-2", device_id="galaxy-s23")
    lost = {("pixel-7", len(ma) // 2)}
    order = sorted(ma + mb, key=lambda m: m["payload"][-1]["time"])
    t_first = order[0]["payload"][0]["time"] / 1e9
    t_stop = t_first + a.stop_at * a.duration_s

    port = free_port()
    url = f"http://127.0.0.1:{port}/"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "pdr", "serve", "--map", str(HALL), "--start",
                             f"{start[0]:.3f},{start[1]:.3f}", "--port", str(port)], env=env)
    b = None
    try:
        wait_ready(url, proc)
        b = Browser(1280, 800)
        b.driver.get(url)
        t_end = time.monotonic() + 20
        while not b.js("return !!(window.pdrLive && window.pdrLive.ready && window.pdrLive.status() === 'live')"):
            assert time.monotonic() < t_end, "the page did not connect"
            time.sleep(0.05)
        t_wall0 = time.monotonic()
        for m in order:
            t_msg = m["payload"][-1]["time"] / 1e9
            if t_msg > t_stop:
                break
            time.sleep(max(0.0, t_wall0 + (t_msg - t_first) / a.speed - time.monotonic()))
            if (m["deviceId"], m["messageId"]) not in lost:
                post(url, m)
        time.sleep(1.0)
        with urllib.request.urlopen(url + "sessions", timeout=10) as r:
            for s in json.loads(r.read()):
                print(f"{s['id']}: {s['steps']} steps, heading {s['heading_deg']:.1f} {s['heading_reference']} "
                      f"±{s['accuracy_deg']:.1f}, gaps {s['gaps']}", file=sys.stderr)
        a.out.parent.mkdir(parents=True, exist_ok=True)
        b.screenshot().save(a.out, optimize=True)
        print(f"wrote {a.out} ({a.out.stat().st_size / 1e3:.0f} kB)", file=sys.stderr)
    finally:
        if b is not None:
            b.close()
        proc.terminate()
        proc.wait(30)
    return 0


if __name__ == "__main__":
    sys.exit(main())
