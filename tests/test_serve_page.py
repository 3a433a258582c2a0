"""The live page of pdr serve (pdr.serve.page) in headless Chromium.

A small aiohttp server of this file's own serves ``render_live_page`` and sends scripted ``state``
messages over ``/live``: the page's drawing, picker, gap notice, escaping and reconnection are
checked against what was sent.
"""

from __future__ import annotations

import asyncio
import json
import math
import re
import socket
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from pdr.serve.page import render_live_page  # noqa: E402

web = pytest.importorskip("aiohttp.web", reason="aiohttp is not installed (pip install '.[serve]')")


class AppThread:
    """An aiohttp application served on a free port of 127.0.0.1 by its own event loop, in a thread."""

    def __init__(self, app) -> None:  # noqa: ANN001
        self.app = app
        self.loop = asyncio.new_event_loop()
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self.runner = web.AppRunner(app, shutdown_timeout=1.0)
        started = threading.Event()
        self.thread = threading.Thread(target=self._run, args=(started,), daemon=True)
        self.thread.start()
        assert started.wait(10), "the server did not start"

    def _run(self, started: threading.Event) -> None:
        asyncio.set_event_loop(self.loop)
        self.loop.run_until_complete(self.runner.setup())
        self.loop.run_until_complete(web.SockSite(self.runner, self.sock).start())
        started.set()
        self.loop.run_forever()

    def call(self, coro):  # noqa: ANN001, ANN201
        """Run a coroutine on the server's loop; its result."""
        return asyncio.run_coroutine_threadsafe(coro, self.loop).result(180)

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}/"

    def stop(self) -> None:
        self.call(self.runner.cleanup())
        self.loop.call_soon_threadsafe(self.loop.stop)
        self.thread.join(10)


class ScriptedServer(AppThread):
    """``GET /`` the page, ``GET /live`` a WebSocket that sends what :meth:`send` is given."""

    def __init__(self) -> None:
        self.page = ""
        self.connections: list[dict] = []  # one per WebSocket opened: its query
        self.sockets: set = set()
        app = web.Application()
        app.router.add_get("/", self._page)
        app.router.add_get("/live", self._live)
        super().__init__(app)

    async def _page(self, request):
        return web.Response(text=self.page, content_type="text/html")

    async def _live(self, request):
        ws = web.WebSocketResponse()
        await ws.prepare(request)
        self.connections.append(dict(request.query))
        self.sockets.add(ws)
        try:
            async for _ in ws:
                pass
        finally:
            self.sockets.discard(ws)
        return ws

    def send(self, msg: dict) -> None:
        """Send ``msg`` (JSON) to every open socket."""
        async def go():
            for ws in list(self.sockets):
                await ws.send_str(json.dumps(msg))
        self.call(go())

    def close_sockets(self) -> None:
        async def go():
            for ws in list(self.sockets):
                await ws.close()
        self.call(go())

    def stop(self) -> None:
        self.close_sockets()
        super().stop()


def session(sid="phone", **kw) -> dict:
    """One session of a state message, every field present."""
    s = {"id": sid, "device_id": "dev-" + sid, "t_s": 1700000000.0, "heading_deg": 90.0,
         "heading_reference": "grid", "accuracy_deg": 10.0, "disturbed": False, "steps": 2, "x_m": 1.0,
         "y_m": 0.0, "level": None, "track_from": 0, "track": [[0.0, 0.0], [1.0, 0.0]], "gaps": 0,
         "last_gap": None, "samples": 300, "dropped": 0, "warnings": []}
    s.update(kw)
    return s


def state(*sessions) -> dict:
    return {"type": "state", "server_time_s": time.time(), "sessions": list(sessions)}


def wait(b, script: str, timeout_s: float = 10.0, *args):
    """Poll ``script`` (a JS expression) until it is truthy; its value."""
    t_end = time.monotonic() + timeout_s
    while True:
        v = b.js("return " + script, *args)
        if v:
            return v
        if time.monotonic() > t_end:
            raise AssertionError(f"timed out waiting for {script}; console: {b.console()}")
        time.sleep(0.03)


@pytest.fixture(scope="module")
def server():
    s = ScriptedServer()
    yield s
    s.stop()


def open_page(b, server, page: str, query: str = "") -> None:
    server.page = page
    n = len(server.connections)
    b.driver.get(server.url + query)
    wait(b, "window.pdrLive && window.pdrLive.ready")
    wait(b, "window.pdrLive.status() === 'live'")
    t_end = time.monotonic() + 5
    while len(server.connections) <= n or not server.sockets:
        assert time.monotonic() < t_end, "the page opened no WebSocket"
        time.sleep(0.02)


def send_and_wait(b, server, msg: dict) -> None:
    n = b.js("return window.pdrLive.messages()")
    server.send(msg)
    wait(b, "window.pdrLive.messages() > arguments[0]", 10.0, n)


def cone_angles(b) -> tuple[float, float, float, float]:
    """The drawn cone's centre (map m) and the azimuths of its two edges (deg clockwise from +y)."""
    d = b.js("return window.pdrLive.walker().cone")
    assert d, "no cone drawn"
    v = [float(x) for x in re.findall(r"-?\d+(?:\.\d+)?(?:e-?\d+)?", d)]
    cx, cy, ax, ay, bx, by = v[0], v[1], v[2], v[3], v[-2], v[-1]
    az = [math.degrees(math.atan2(px - cx, -(py - cy))) % 360 for px, py in ((ax, ay), (bx, by))]
    return cx, -cy, az[0], az[1]


# --------------------------------------------------------------------------- no browser


def test_page_is_self_contained_and_fills_every_placeholder():
    from pdr.floorplan import load_floorplan
    from pdr.resources import maps_dir

    for page in (render_live_page(None, None, False),
                 render_live_page(load_floorplan(maps_dir() / "museum.imdf"), "1", True, title="<b>x</b>")):
        assert "@@PDR_" not in page
        assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", page)  # no CDN
        assert "<b>x</b>" not in page
        data = json.loads(re.search(r'<script type="application/json" id="pdr-data">(.*?)</script>', page, re.S)[1])
        assert data["live_path"] == "/live"
    assert data["token_required"] is True and [lv["name"] for lv in data["plans"][0]["levels"]] == ["G", "1"]
    assert data["level"] == 1


# --------------------------------------------------------------------------- in the browser


def test_walker_track_cone_steps_and_heading(browser, server):
    b = browser
    open_page(b, server, render_live_page(None, None, False))
    assert b.js("return window.pdrLive.sessions()") == []
    assert b.js("return getComputedStyle(document.getElementById('nosessions')).display") == "block"
    send_and_wait(b, server, state(session()))
    assert b.js("return window.pdrLive.chosen()") == "phone"
    w = b.js("return window.pdrLive.walker()")
    assert w["shown"] and (w["x"], w["y"]) == pytest.approx((1.0, 0.0))
    cx, cy, a1, a2 = cone_angles(b)
    assert (cx, cy) == pytest.approx((1.0, 0.0)) and (a1, a2) == pytest.approx((80.0, 100.0), abs=1e-6)
    assert b.js("return document.getElementById('steps').textContent") == "2"
    assert b.js("return document.getElementById('n-heading').textContent") == "90.0° grid ±10.0°"
    assert b.js("return document.getElementById('n-compass').textContent") == "ok"
    # heading 90° is east: the arrow points right on the screen; y up: a walker further north is higher
    arrow = b.js("var a = document.querySelector('.walker .arrow'); return [+a.getAttribute('x1'), +a.getAttribute('x2'),"
                 " +a.getAttribute('y1'), +a.getAttribute('y2')]")
    assert arrow[1] > arrow[0] and arrow[3] == pytest.approx(arrow[2])
    top0 = b.js("return document.querySelector('.walker .dot').getBoundingClientRect().top")

    # the next points appended, the walker moved, steps up, a narrower cone about a new heading
    send_and_wait(b, server, state(session(track_from=2, track=[[2.0, 3.0]], x_m=2.5, y_m=3.5, steps=3,
                                           heading_deg=0.0, accuracy_deg=4.0)))
    assert b.js("return window.pdrLive.state().track") == [[0, 0], [1, 0], [2, 3]]
    w = b.js("return window.pdrLive.walker()")
    assert (w["x"], w["y"]) == pytest.approx((2.5, 3.5))
    assert b.js("return document.querySelector('.walker .dot').getBoundingClientRect().top") < top0
    _, _, a1, a2 = cone_angles(b)
    assert (a1, (a2 + 180) % 360 - 180) == pytest.approx((356.0, 4.0), abs=1e-6)
    assert b.js("return document.getElementById('steps').textContent") == "3"
    pts = b.js("return Array.from(document.querySelector('#tracks polyline').points).map(p => [p.x, p.y])")
    assert pts == [[0, 0], [1, 0], [2, -3]]  # the track so far (y drawn down), then the tail to the walker now
    assert b.js("var l = document.querySelector('#walkers line.tail'); return ['x1', 'y1', 'x2', 'y2'].map("
                "function (k) { return +l.getAttribute(k); })") == [2, -3, 2.5, -3.5]
    # the tail revised: the page replaces what it held from track_from on
    send_and_wait(b, server, state(session(track_from=1, track=[[1.0, 1.0], [2.0, 1.0]], x_m=2.0, y_m=1.0)))
    assert b.js("return window.pdrLive.state().track") == [[0, 0], [1, 1], [2, 1]]
    assert b.js("return Array.from(document.querySelector('#tracks polyline').points).map(p => [p.x, p.y])") == [
        [0, 0], [1, -1], [2, -1]]
    # without an accuracy there is no cone, the arrow stays
    send_and_wait(b, server, state(session(track_from=3, track=[], accuracy_deg=None)))
    assert b.js("return window.pdrLive.walker().cone") is None
    last = b.js("return window.pdrLive.lastDraw()")
    assert 0 <= last["drawn_at_s"] - last["server_time_s"] < 5 and 0 <= last["draw_ms"] < 1000
    assert b.js("return document.querySelector('.walker .arrow').getAttribute('display')") == "inline"
    assert b.js("return window.pdrLive.errors") == []
    assert [e for e in b.console() if e["level"] == "SEVERE"] == []
    # nothing fetched from anywhere but the page itself (the socket is no resource)
    assert b.js("return performance.getEntriesByType('resource').map(e => e.name)") == []


def test_no_plan_grid_rescales_to_the_track(browser, server):
    b = browser
    open_page(b, server, render_live_page(None, None, False))
    send_and_wait(b, server, state(session()))
    assert b.js("return document.querySelectorAll('#grid path.gridlines').length") == 1
    w0 = b.js("return window.pdrLive.view().w")
    assert w0 < 60
    send_and_wait(b, server, state(session(track_from=2, track=[[100.0, 0.0], [150.0, 80.0]], x_m=150.0, y_m=80.0)))
    vb = b.js("return window.pdrLive.view()")
    assert vb["w"] >= 150 and vb["x"] <= 0 and vb["x"] + vb["w"] >= 150 and vb["y"] <= -80 and vb["y"] + vb["h"] >= 0
    label = b.js("return document.querySelector('#scale text').textContent")
    assert label != "" and float(label.split()[0]) >= 10
    # the user zooms: the view stays where the user put it
    b.js("document.getElementById('zin').click()")
    w1 = b.js("return window.pdrLive.view().w")
    send_and_wait(b, server, state(session(track_from=4, track=[[300.0, 80.0]], x_m=300.0, y_m=80.0)))
    assert b.js("return window.pdrLive.view().w") == pytest.approx(w1)
    b.js("document.getElementById('zfit').click()")
    assert b.js("return window.pdrLive.view().w") >= 300


def test_disturbed_flag_and_gap_notice(browser, server):
    b = browser
    open_page(b, server, render_live_page(None, None, False))
    send_and_wait(b, server, state(session()))
    assert b.js("return getComputedStyle(document.getElementById('gap')).display") == "none"
    assert b.js("return getComputedStyle(document.getElementById('flag')).display") == "none"
    send_and_wait(b, server, state(session(disturbed=True, track_from=2, track=[],
                                           gaps=1, last_gap={"t_s": 1700000012.5, "missing": 2})))
    assert b.js("return document.getElementById('n-compass').textContent") == "disturbed"
    assert b.js("return window.pdrLive.walker().cone_fill") == "#e03131"
    assert b.js("return document.querySelector('.walker .ring').getAttribute('display')") == "inline"
    assert b.js("return getComputedStyle(document.getElementById('flag')).display") == "block"
    gap = b.js("return document.getElementById('gap')")
    assert gap.is_displayed()
    text = gap.text
    assert "1 message gap" in text and "2 missing" in text and "22:13:32.5" in text, text
    assert "fresh" in gap.get_attribute("class")
    send_and_wait(b, server, state(session(track_from=2, track=[])))
    assert b.js("return window.pdrLive.walker().cone_fill") != "#e03131"
    assert b.js("return getComputedStyle(document.getElementById('flag')).display") == "none"


def test_session_picker_follows_the_chosen_one(browser, server):
    from selenium.webdriver.common.by import By

    b = browser
    open_page(b, server, render_live_page(None, None, False))
    a, c = session("alpha"), session("beta", x_m=-5.0, y_m=7.0, track=[[-5.0, 6.0]], steps=9)
    send_and_wait(b, server, state(a, c))
    assert b.js("return window.pdrLive.sessions()") == ["alpha", "beta"]
    rows = b.driver.find_elements(By.CSS_SELECTOR, "#sessions li")
    assert [r.find_element(By.CLASS_NAME, "sid").text for r in rows] == ["alpha", "beta"]
    assert "chosen" in rows[0].get_attribute("class")
    rows[1].click()
    assert b.js("return window.pdrLive.chosen()") == "beta"
    w = b.js("return window.pdrLive.walker()")
    assert (w["x"], w["y"]) == pytest.approx((-5.0, 7.0)) and w["cone"]
    assert b.js("return document.getElementById('steps').textContent") == "9"
    assert b.js("return document.getElementById('n-device').textContent") == "dev-beta"
    assert len(b.driver.find_elements(By.CSS_SELECTOR, ".walker .cone[display=inline]")) == 1  # only the followed one's
    # beta expires: it leaves the picker and the map, alpha is followed
    send_and_wait(b, server, state(dict(a, track_from=2, track=[])))
    assert b.js("return window.pdrLive.sessions()") == ["alpha"] and b.js("return window.pdrLive.chosen()") == "alpha"
    assert b.js("return document.querySelectorAll('#sessions li').length") == 1
    assert b.js("return document.querySelectorAll('#walkers .walker').length") == 1


def test_session_ids_are_text_never_markup(browser, server):
    from selenium.webdriver.common.by import By

    b = browser
    open_page(b, server, render_live_page(None, None, False))
    evil = '<script>window.pwned=1</script><img src=x onerror="window.pwned=2">'
    send_and_wait(b, server, state(session(evil, device_id=evil, warnings=[evil], heading_reference=evil)))
    assert b.driver.find_element(By.CSS_SELECTOR, "#sessions li .sid").text == evil
    assert b.js("return document.getElementById('n-id').textContent") == evil
    assert b.js("return document.getElementById('warnings').textContent") == "⚠ " + evil
    assert b.js("return window.pwned === undefined && document.querySelectorAll('img').length === 0")
    assert b.js("return document.querySelectorAll('body script').length") == 2  # the data's and the code's
    assert b.js("return window.pdrLive.chosen()") == evil


def test_reconnects_and_passes_the_token(browser, server):
    b = browser
    open_page(b, server, render_live_page(None, None, True), "?token=s%26cret")
    assert server.connections[-1] == {"token": "s&cret"}
    n = len(server.connections)
    server.close_sockets()
    wait(b, "window.pdrLive.status() === 'closed'", 5)
    assert "reconnecting" in b.js("return document.getElementById('conn').textContent")
    wait(b, "window.pdrLive.status() === 'live'", 10)
    assert len(server.connections) == n + 1 and server.connections[-1] == {"token": "s&cret"}
    # a connection that needs no token passes none, whatever the page's URL says
    open_page(b, server, render_live_page(None, None, False), "?token=abc")
    assert server.connections[-1] == {}


def test_on_a_plan_the_page_follows_the_walker_level(browser, server):
    from pdr.floorplan import load_floorplan
    from pdr.resources import maps_dir

    b = browser
    open_page(b, server, render_live_page(load_floorplan(maps_dir() / "museum.imdf"), None, False))
    shown = ("return Array.from(document.querySelectorAll('#plans g.level')).filter(g => g.getAttribute('display')"
             " !== 'none').map(g => g.getAttribute('data-level'))")
    assert b.js(shown) == ["0"] and b.js("return window.pdrLive.level()") == "G"
    assert b.js("return document.querySelectorAll('#grid path').length") == 0  # the plan, no grid
    send_and_wait(b, server, state(session(level="1", x_m=10.0, y_m=8.0)))
    assert b.js("return window.pdrLive.level()") == "1" and b.js(shown) == ["1"]
    assert b.js("return window.pdrLive.walker().shown")
    b.js("window.pdrLive.setLevel(0)")
    assert not b.js("return window.pdrLive.walker().shown")  # on another level than the one shown


# --------------------------------------------------------------------------- the real pdr serve


@pytest.fixture(scope="module")
def hall_walk():
    from pdr.floorplan import load_floorplan
    from pdr.resources import maps_dir
    from pdr.simulate import SimConfig, simulate_walk

    return simulate_walk(load_floorplan(maps_dir() / "hall.geojson"), SimConfig(seed=5, duration_s=40.0))


def real_server(walk, *argv: str) -> AppThread:
    """The app of ``pdr serve --map hall.geojson --start (the walk's start) ARGV`` on a free port."""
    import argparse

    from pdr.commands.serve import add_arguments, build_config
    from pdr.resources import maps_dir
    from pdr.serve.app import make_app
    from pdr.serve.session import SessionLimits

    p = argparse.ArgumentParser()
    add_arguments(p)
    start = f"{walk.truth.x_m[0]:.3f},{walk.truth.y_m[0]:.3f}"
    cfg = build_config(p.parse_args(["--map", str(maps_dir() / "hall.geojson"), "--start", start, *argv]))
    cfg.limits = SessionLimits(max_samples_per_s=1e9)  # pushed faster than real time
    return AppThread(make_app(cfg))


def post(url: str, msg: dict) -> int:
    import urllib.request

    req = urllib.request.Request(url, data=json.dumps(msg).encode(), headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=180) as r:  # the first messages may compile the heading step
        return r.status


def push_walk(b, srv: AppThread, msgs: list[dict], lost: set[int], speed: float) -> list[dict]:
    """Post ``msgs`` but ``lost`` at ``speed`` times the sample time; what the page shows after each (every 4th)."""
    t_first = msgs[0]["payload"][0]["time"] / 1e9
    t_wall0 = time.monotonic()
    seen = []
    for i, m in enumerate(msgs):
        t_msg = (m["payload"][-1]["time"] / 1e9 - t_first) / speed
        time.sleep(max(0.0, t_wall0 + t_msg - time.monotonic()))
        if m["messageId"] in lost:
            continue
        assert post(srv.url + "push", m) == 200
        if i % 4 == 0:
            seen.append(b.js("return {id: arguments[0], walker: window.pdrLive.walker(), "
                             "steps: document.getElementById('steps').textContent, "
                             "gap: getComputedStyle(document.getElementById('gap')).display, "
                             "gap_text: document.getElementById('gap').textContent, "
                             "heading: document.getElementById('n-heading').textContent}", m["messageId"]))
    return seen


def test_real_server_walk_moves_steps_cone_and_gap(browser, hall_walk):
    import urllib.request

    from _push import entries_from_trace, messages, shuffled

    from pdr.serve.app import HUB_KEY

    b = browser
    msgs = shuffled(messages(entries_from_trace(hall_walk), 0.5), np.random.default_rng(2))
    lost = {40}  # 20 s into the walk
    srv = real_server(hall_walk)
    try:
        b.driver.get(srv.url)
        wait(b, "window.pdrLive && window.pdrLive.ready && window.pdrLive.status() === 'live'")
        assert b.js("return document.querySelectorAll('#plans g.level path.walkable').length") == 1
        seen = push_walk(b, srv, msgs, lost, speed=4.0)
        with urllib.request.urlopen(srv.url + "sessions", timeout=10) as r:
            (final,) = json.loads(r.read())
        # the page catches up with the server's last state
        wait(b, "document.getElementById('steps').textContent === arguments[0]", 5, str(final["steps"]))
        w = b.js("return window.pdrLive.walker()")

        async def served_track():
            (s,) = srv.app[HUB_KEY].sessions.values()
            return [list(p) for p in s.track]

        # what the page holds after the appends and the server's revisions is the server's track
        wait(b, "window.pdrLive.state().track.length === arguments[0]", 5, len(srv.call(served_track())))
        held = np.array(b.js("return window.pdrLive.state().track"))
        assert held.shape[0] > 20 and np.abs(held - np.array(srv.call(served_track()))).max() < 1e-9
    finally:
        srv.stop()
    assert w["shown"] and (w["x"], w["y"]) == pytest.approx((final["x_m"], final["y_m"]), abs=1e-6)
    drawn = [s for s in seen if s["walker"]]
    xy = np.array([[s["walker"]["x"], s["walker"]["y"]] for s in drawn])
    assert len(drawn) >= 10
    assert np.hypot(*(xy[-1] - xy[0])) > 3 or np.ptp(xy, axis=0).max() > 3  # the walker moved on the drawing
    assert len({(round(x, 3), round(y, 3)) for x, y in xy}) >= 5  # and at many places
    steps = [int(s["steps"]) for s in drawn if s["steps"].isdigit()]
    assert steps == sorted(steps) and steps[-1] - steps[0] >= 20 and final["steps"] >= steps[-1]
    assert any(s["walker"]["cone"] for s in drawn)  # the heading cone, once the heading has an accuracy
    assert "grid" in drawn[-1]["heading"]
    # the gap notice: none before the lost message, shown after it, naming the one missing
    before = [s for s in seen if s["id"] < min(lost)]
    assert before and all(s["gap"] == "none" for s in before)
    assert seen[-1]["gap"] == "block" and "1 message gap" in seen[-1]["gap_text"], seen[-1]
    assert "1 missing" in seen[-1]["gap_text"] and final["gaps"] == 1
    assert b.js("return window.pdrLive.errors") == []


def test_real_server_token_reaches_the_socket(browser, hall_walk):
    import urllib.error
    import urllib.request

    token = "s3cret-Token"
    srv = real_server(hall_walk, "--token", token)
    try:
        with pytest.raises(urllib.error.HTTPError, match="401"):
            urllib.request.urlopen(srv.url, timeout=10)
        browser.driver.get(srv.url + "?token=" + token)
        wait(browser, "window.pdrLive && window.pdrLive.ready && window.pdrLive.status() === 'live'")
        assert json.loads(browser.js("return document.getElementById('pdr-data').textContent"))["token_required"]
    finally:
        srv.stop()
