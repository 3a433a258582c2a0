"""pdr serve on a real aiohttp server (its test client): pushes in, state and WebSocket out, recordings.

The served heading equals the same provider run offline over the recorded samples (1e-6 deg), the
served track equals ``pdr track --causal-heading`` on the recording (to the metre), gaps are
reported, and hostile pushes get a 4xx while the server goes on.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("aiohttp")

from _push import entries_from_export, entries_from_trace, messages, shuffled  # noqa: E402
from aiohttp.test_utils import TestClient, TestServer  # noqa: E402

from pdr.cli import main  # noqa: E402
from pdr.commands.serve import add_arguments, build_config  # noqa: E402
from pdr.io import read_trace  # noqa: E402
from pdr.serve.app import HUB_KEY, make_app  # noqa: E402
from pdr.serve.session import SessionLimits  # noqa: E402
from pdr.trace import ACC, GYRO, MAG, MAG_UNCAL  # noqa: E402

FIX = Path(__file__).parent / "fixtures" / "io"
FAST = SessionLimits(max_samples_per_s=1e9)  # the tests push faster than real time


def _config(*argv: str, limits: SessionLimits = FAST):
    p = argparse.ArgumentParser()
    add_arguments(p)
    cfg = build_config(p.parse_args(list(argv)))
    cfg.limits = limits
    return cfg


def _run(coro):  # noqa: ANN001, ANN202
    return asyncio.run(coro)


@pytest.fixture(scope="module")
def walk():
    from pdr.floorplan import load_floorplan
    from pdr.resources import maps_dir
    from pdr.simulate import SimConfig, simulate_walk

    return simulate_walk(load_floorplan(maps_dir() / "hall.geojson"), SimConfig(seed=5, duration_s=60.0))


def _offline(cfg, rec_path: Path, first_t_s: float):  # noqa: ANN001, ANN202
    """The same provider over the recorded samples in time order: {t (s from first): heading_deg}."""
    import datetime as dt

    tr = read_trace(rec_path)
    kinds = {ACC: "acc", GYRO: "gyro", MAG: "mag", MAG_UNCAL: "mag_uncal"}
    order = {"acc": 0, "gyro": 1, "mag": 2, "mag_uncal": 3}
    rows = [(t, order[kinds[n]], kinds[n], tuple(v)) for n in tr.sensors if n in kinds
            for t, v in zip(tr[n].t_s.tolist(), tr[n].values[:, :3].tolist(), strict=True)]
    rows.sort(key=lambda r: (r[0], r[1]))
    prov = cfg.recipe.make(when_utc=dt.datetime.fromtimestamp(rows[0][0], tz=dt.timezone.utc))
    out = {}
    for t, _, kind, v in rows:
        for e in prov.push(t, kind, v):
            out[round(e.t_s - first_t_s, 6)] = e.heading_deg
    for e in prov.flush():
        out[round(e.t_s - first_t_s, 6)] = e.heading_deg
    return out


async def _push_all(client, msgs, query: str = "", ws_log: list | None = None):  # noqa: ANN001, ANN202
    """Post every message; the session's state after each; the WebSocket's messages meanwhile."""
    states = []
    ws = await client.ws_connect("/live" + query) if ws_log is not None else None
    for m in msgs:
        r = await client.post("/push" + query, data=json.dumps(m))
        assert r.status == 200, await r.text()
        r = await client.get("/sessions" + query)
        states.append((await r.json())[0])
        if ws is not None:
            while True:
                try:
                    got = await ws.receive(timeout=0.001)
                except asyncio.TimeoutError:
                    break
                ws_log.append((asyncio.get_running_loop().time(), json.loads(got.data)))
    if ws is not None:
        await asyncio.sleep(0.25)
        while True:
            try:
                got = await ws.receive(timeout=0.2)
            except asyncio.TimeoutError:
                break
            ws_log.append((asyncio.get_running_loop().time(), json.loads(got.data)))
        await ws.close()
    return states


def test_simulated_walk_shuffled_and_dropped_equals_offline_heading_and_pdr_track(walk, tmp_path):
    rng = np.random.default_rng(1)
    msgs = messages(entries_from_trace(walk), 0.5)
    lost = {30, 71}
    sent = shuffled([m for m in msgs if m["messageId"] not in lost], rng)
    base = tmp_path / "walk.pdr.zip"
    cfg = _config("--record", str(base))
    ws_log: list = []

    async def go():  # noqa: ANN202
        app = make_app(cfg)
        async with TestClient(TestServer(app)) as c:
            states = await _push_all(c, sent, ws_log=ws_log)
            (s,) = app[HUB_KEY].sessions.values()
            return states, s

    states, s = _run(go())
    (rec,) = tmp_path.glob("walk-*.pdr.zip")
    # headings: the provider offline over the recorded samples, at every estimate the state showed
    off = _offline(cfg, rec, s.first_t_s)
    shown = [(st["heading_t_s"], st["heading_deg"]) for st in states if st["heading_deg"] is not None]
    assert len(shown) > 100
    assert max(abs(off[t] - h) for t, h in shown) < 1e-6
    # gaps: the two lost messages, the last one reported
    assert states[-1]["gaps"] == 2 and states[-1]["last_gap"]["missing"] == 1
    assert states[-1]["samples"] == sum(len(m["payload"]) for m in sent)
    # the track: pdr track with the causal heading on the recording
    out = tmp_path / "track.json"
    assert main(["track", str(rec), "--causal-heading", "--carry", "hand", "--out", str(out)]) == 0
    ref = json.loads(out.read_text())["steps"]
    xy = np.array(s.track[1:])
    assert len(ref) > 60 and abs(len(xy) - len(ref)) <= 1
    n = min(len(xy), len(ref))
    ref_xy = np.array([[r["x_m"], r["y_m"]] for r in ref[:n]])
    assert np.hypot(*(xy[:n] - ref_xy).T).max() < 1.0
    # the WebSocket: at most 10 messages a second, the track pieces add up to the track sent
    times = np.array([m["server_time_s"] for _, m in ws_log])  # when the server made each (the client reads in bursts)
    assert len(times) >= 3
    assert np.diff(times).min() > 0.095
    held: list = []
    for _, m in ws_log:  # as the page keeps it: the points from track_from on replaced
        if not m["sessions"]:  # the first state, before the first push
            continue
        (ss,) = m["sessions"]
        assert ss["track_from"] <= len(held)
        held = held[:ss["track_from"]] + ss["track"]
    # (the last steps are committed when the session ends, after the socket closed)
    assert len(held) > 60 and np.allclose(held, s.track[:len(held)])
    assert ws_log[-1][1]["sessions"][0]["gaps"] == 2


@pytest.mark.parametrize("name,query", [("sl_android", ""), ("sl_ios.zip", "?platform=ios"),
                                        ("sl_ios_nogravity.zip", "?platform=ios")])
def test_sensor_logger_fixtures_map_as_the_file_reader(name, query, tmp_path):
    entries = entries_from_export(FIX / name)
    msgs = messages(entries, 0.2)
    base = tmp_path / "sl.pdr.zip"
    cfg = _config("--record", str(base))

    async def go():  # noqa: ANN202
        app = make_app(cfg)
        async with TestClient(TestServer(app)) as c:
            states = await _push_all(c, msgs, query)
            (s,) = app[HUB_KEY].sessions.values()
            return states, s

    states, s = _run(go())
    (rec,) = tmp_path.glob("sl-*.pdr.zip")
    got, want = read_trace(rec), read_trace(FIX / name)
    # the same accelerometer (with gravity, Android frame, m/s²), gyroscope and magnetometer as the reader's
    for stream in (ACC, GYRO, MAG):
        assert np.array_equal(got[stream].t_s, want[stream].t_s)
        assert np.allclose(got[stream].values, want[stream].values[:, :3], rtol=0, atol=1e-9)
    assert np.mean(got[ACC].values[:, 2]) == pytest.approx(9.81, abs=0.1)
    off = _offline(cfg, rec, s.first_t_s)
    shown = [(st["heading_t_s"], st["heading_deg"]) for st in states if st["heading_deg"] is not None]
    assert shown and max(abs(off[t] - h) for t, h in shown) < 1e-6


def _hostile_cases() -> list[tuple[str, bytes, int]]:
    ok = {"messageId": 0, "sessionId": "h", "deviceId": "d", "payload": [
        {"name": "accelerometer", "time": 1714557600000000000, "values": {"x": 0.0, "y": 0.0, "z": 0.1}}]}

    def with_payload(p: list, mid: int = 1) -> bytes:
        return json.dumps({**ok, "messageId": mid, "payload": p}).encode()

    s = {"name": "gyroscope", "time": 1714557600000000000, "values": {"x": 0.0, "y": 0.0, "z": 0.0}}
    tiny = {"name": "x", "time": 1, "values": {}}
    return [
        ("not JSON", b"{this is not json", 400),
        ("an array", b"[1, 2, 3]", 400),
        ("10 MB", b"{" + b" " * (10 << 20) + b"}", 413),
        ("a million samples", json.dumps({**ok, "payload": []}).encode()[:-2]
         + b",".join([json.dumps(s).encode()] * 1_000_000) + b"]}", 413),
        ("10001 samples under 1 MB", with_payload([tiny] * 10_001), 400),
        ("1e308", with_payload([{**s, "values": {"x": 1e308, "y": 0.0, "z": 0.0}}]), 400),
        ("1e999", with_payload([{**s, "values": {"x": 0.0, "y": 0.0, "z": 0.0}}]).replace(b'"x": 0.0', b'"x": 1e999'),
         400),
        ("NaN", with_payload([{**s, "values": {"x": float("nan"), "y": 0.0, "z": 0.0}}]), 400),
        ("a string value", with_payload([{**s, "values": {"x": "1", "y": 0.0, "z": 0.0}}]), 400),
        ("time in seconds", with_payload([{**s, "time": 1714557600}]), 400),
        ("no messageId", json.dumps({k: v for k, v in ok.items() if k != "messageId"}).encode(), 400),
        ("a boolean messageId", json.dumps({**ok, "messageId": True}).encode(), 400),
        ("nested too deep", b"[" * 100_000 + b"]" * 100_000, 400),
        ("time going backwards", with_payload([{**s, "time": 1714557500000000000}], mid=5), 400),
    ]


def test_hostile_pushes_get_4xx_and_the_server_goes_on():
    cfg = _config()

    async def go():  # noqa: ANN202
        app = make_app(cfg)
        async with TestClient(TestServer(app)) as c:
            # a session with time: 3 s of samples
            t0 = 1714557600000000000
            pay = [{"name": n, "time": t0 + i * 10_000_000, "values": {"x": 0.1, "y": 0.2, "z": 9.8 if n[0] == "t" else 0.1}}
                   for i in range(300) for n in ("totalacceleration", "gyroscope", "magnetometer")]
            r = await c.post("/push", data=json.dumps({"messageId": 0, "sessionId": "h", "deviceId": "d", "payload": pay}))
            assert r.status == 200
            codes = {}
            for what, body, want in _hostile_cases():
                r = await c.post("/push", data=body)
                text = await r.text()
                codes[what] = (r.status, want, text)
            # unknown names: accepted, ignored, counted
            r = await c.post("/push", data=json.dumps({"messageId": 1, "sessionId": "h", "deviceId": "d", "payload": [
                {"name": "battery", "time": t0, "values": {"level": 0.5}}, {"name": "wifi", "time": t0, "values": {}}]}))
            unknown = (r.status, await r.json())
            r = await c.get("/sessions")
            (st,) = await r.json()
            pay2 = [{**p, "time": p["time"] + 3_000_000_000} for p in pay]
            r = await c.post("/push", data=json.dumps({"messageId": 2, "sessionId": "h", "deviceId": "d", "payload": pay2}))
            return codes, unknown, st, r.status

    codes, unknown, st, after = _run(go())
    for what, (got, want, text) in codes.items():
        assert got == want, (what, got, text)
        if got == 400:
            assert "\n" not in json.loads(text)["error"]
    assert unknown[0] == 200 and st["ignored"] == 2
    assert any("battery" in w for w in st["warnings"])
    assert after == 200  # the session goes on


def test_token_limits_and_sessions_cap(tmp_path):
    cfg = _config("--token", "s3cret-token", limits=SessionLimits(max_samples_per_s=100.0, burst_s=1.0))
    cfg.max_sessions = 2
    t0 = 1714557600000000000

    def msg(sid: str, n: int, mid: int = 0) -> str:
        return json.dumps({"messageId": mid, "sessionId": sid, "deviceId": "d", "payload": [
            {"name": "gyroscope", "time": t0 + i * 10_000_000, "values": {"x": 0, "y": 0, "z": 0}} for i in range(n)]})

    async def go():  # noqa: ANN202
        app = make_app(cfg)
        out = {}
        async with TestClient(TestServer(app)) as c:
            out["push no token"] = (await c.post("/push", data=msg("a", 1))).status
            out["push wrong token"] = (await c.post("/push", data=msg("a", 1),
                                                    headers={"Authorization": "Bearer nope"})).status
            good = {"Authorization": "Bearer s3cret-token"}
            out["push bearer"] = (await c.post("/push", data=msg("a", 10), headers=good)).status
            out["push query"] = (await c.post("/push?token=s3cret-token", data=msg("b", 10))).status
            out["third session"] = (await c.post("/push", data=msg("c", 1), headers=good)).status
            out["over the rate"] = (await c.post("/push", data=msg("a", 200, 1), headers=good)).status
            out["page no token"] = (await c.get("/")).status
            r = await c.get("/?token=s3cret-token")
            out["page"] = r.status
            out["page type"] = r.content_type
            out["sessions no token"] = (await c.get("/sessions")).status
            out["live no token"] = (await c.get("/live")).status
            ws = await c.ws_connect("/live?token=s3cret-token")
            got = await ws.receive(timeout=2.0)
            out["live first"] = json.loads(got.data)["type"]
            await ws.close()
            out["path escape"] = (await c.get("/static/..%2Fapp.py?token=s3cret-token")).status
            out["geojson"] = (await c.get("/sessions/" + app[HUB_KEY].session_key("d", "a")
                                          + "/track.geojson?token=s3cret-token")).status
        return out

    out = _run(go())
    assert out["push no token"] == out["push wrong token"] == 401
    assert out["push bearer"] == out["push query"] == 200
    assert out["third session"] == 429 and out["over the rate"] == 429
    assert out["page no token"] == out["sessions no token"] == out["live no token"] == 401
    assert out["page"] == 200 and out["page type"] == "text/html" and out["live first"] == "state"
    assert out["path escape"] == 404 and out["geojson"] == 200


def test_cli_refuses_an_open_bind_without_a_token_and_names_the_extra(capsys):
    assert main(["serve", "--host", "0.0.0.0"]) == 2
    assert "--token" in capsys.readouterr().err
    code = ("import sys; sys.modules['aiohttp'] = None\nfrom pdr.cli import main\nsys.exit(main(['serve']))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "pip install 'pdr[serve]'" in r.stderr


def test_geojson_in_map_metres_without_a_georeferenced_plan(walk):
    msgs = messages(entries_from_trace(walk), 1.0)[:40]
    cfg = _config()

    async def go():  # noqa: ANN202
        app = make_app(cfg)
        async with TestClient(TestServer(app)) as c:
            await _push_all(c, msgs)
            (sid,) = app[HUB_KEY].sessions
            r = await c.get(f"/sessions/{sid}/track.geojson")
            return r.status, await r.json(), (await c.get("/sessions/nope/track.geojson")).status

    status, gj, missing = _run(go())
    assert status == 200 and missing == 404
    line = gj["features"][0]
    assert line["geometry"]["type"] == "LineString" and line["properties"]["coordinates"] == "map metres"
    assert len(line["geometry"]["coordinates"]) == len(gj["features"])  # the start + one point a step


def test_a_killed_recorder_loses_at_most_the_unflushed_samples(tmp_path):
    from pdr.serve.record import Recorder, recording_path, recover

    path = recording_path(tmp_path / "r.pdr.zip", "0123456789ab")
    rec = Recorder(path, {"device": "d"})
    rec.start(None)
    t = np.arange(500) * 0.01 + 1714557600.0
    v = np.random.default_rng(0).normal(size=(500, 3)) + [0.0, 0.0, 9.81]
    rec.append(ACC, t[:300], v[:300])
    rec.flush()
    rec.append(ACC, t[300:], v[300:])  # not flushed: what a kill loses
    # the server is killed here: nothing closes the recorder; the next start recovers the folder
    (out,) = recover(tmp_path / "r.pdr.zip")
    tr = read_trace(out)
    assert np.array_equal(tr[ACC].t_s, t[:300]) and np.array_equal(tr[ACC].values, v[:300])


def test_session_memory_is_bounded():
    """Four minutes of 100 Hz: the rings hold the windows, not the session (bench_serve (c): ten minutes, 3 phones)."""
    from pdr.serve.push import PushMessage
    from pdr.serve.session import Session

    cfg = _config()
    s = Session("x", "d", "s", cfg.recipe, cfg.pipeline, limits=FAST)
    t0 = 1714557600.0
    rng = np.random.default_rng(0)
    for k in range(240):
        t = t0 + k + np.arange(100) * 0.01
        acc = np.c_[0 * t, 0 * t, 9.81 + 2.0 * np.sin(2 * np.pi * 1.8 * (t - t0))] + rng.normal(0, 0.05, (100, 3))
        m = PushMessage(k, "s", "d", {"totalacceleration": (t, acc), "gyroscope": (t, np.zeros((100, 3))),
                                      "magnetometer": (t, np.tile([-20.0, 0.0, -40.0], (100, 1)))})
        s.accept(m)
    assert len(s.live._acc) <= 100 * (s.limits.step_window_s + 2.5)
    assert len(s.live._heading) <= 100 * (s.limits.heading_keep_s + 1.5)
    assert len(s.track) > 400  # 1.8 steps a second for 4 minutes, all committed but the last seconds'


def test_on_a_plan_the_particle_filter_follows_pdr_track_match(walk, tmp_path):
    """The live filter's forward mean against ``pdr track --match`` (the best final particle's ancestry)."""
    from pdr.resources import maps_dir

    plan = str(maps_dir() / "hall.geojson")
    start = f"{walk.truth.x_m[0]},{walk.truth.y_m[0]}"
    cfg = _config("--map", plan, "--start", start, "--record", str(tmp_path / "m.pdr.zip"))

    async def go():  # noqa: ANN202
        app = make_app(cfg)
        async with TestClient(TestServer(app)) as c:
            states = await _push_all(c, messages(entries_from_trace(walk), 0.5))
            (s,) = app[HUB_KEY].sessions.values()
            return states, s

    states, s = _run(go())
    assert states[-1]["heading_reference"] == "grid"
    (rec,) = tmp_path.glob("m-*.pdr.zip")
    out = tmp_path / "t.json"
    assert main(["track", str(rec), "--causal-heading", "--carry", "hand", "--map", plan, "--start", start,
                 "--match", "--out", str(out)]) == 0
    ref = np.array([[r["x_m"], r["y_m"]] for r in json.loads(out.read_text())["steps"]])
    xy = np.array(s.track[1:])
    assert abs(len(xy) - len(ref)) <= 1
    n = min(len(xy), len(ref))
    d = np.hypot(*(xy[:n] - ref[:n]).T)
    assert np.median(d) < 3.0 and d.max() < 6.0
    from pdr.floorplan import load_floorplan

    assert load_floorplan(plan).contains_xy(xy[:, 0], xy[:, 1]).mean() > 0.95  # on the plan


def test_an_idle_session_ends_and_its_recording_is_assembled_while_the_server_runs(tmp_path):
    cfg = _config("--record", str(tmp_path / "idle.pdr.zip"))
    cfg.idle_expiry_s = 1.0  # (with 0.3 s the test failed once in a parallel run of the suite: a push slower than that)
    msgs = messages(entries_from_export(FIX / "sl_android"), 0.5)

    async def go():  # noqa: ANN202
        app = make_app(cfg)
        async with TestClient(TestServer(app)) as c:
            await _push_all(c, msgs)
            part = list(tmp_path.glob("idle-*.pdr.zip.part"))
            for _ in range(100):
                await asyncio.sleep(0.1)
                if not app[HUB_KEY].sessions and list(tmp_path.glob("idle-*.pdr.zip")):
                    break
            return part, await (await c.get("/sessions")).json(), list(tmp_path.glob("idle-*.pdr.zip"))

    part, live, done = _run(go())
    assert len(part) == 1  # while it ran: the appended samples
    assert live == [] and len(done) == 1 and not list(tmp_path.glob("*.part"))
    assert len(read_trace(done[0])[ACC]) == len(read_trace(FIX / "sl_android")[ACC])


def test_the_command_serves_on_a_port_and_assembles_the_recording_when_stopped(tmp_path):
    import os
    import signal
    import socket
    import time
    import urllib.request

    with socket.socket() as so:
        so.bind(("127.0.0.1", 0))
        port = so.getsockname()[1]
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    proc = subprocess.Popen([sys.executable, "-m", "pdr", "serve", "--port", str(port), "--record",
                             str(tmp_path / "cli.pdr.zip")], env=env, stderr=subprocess.PIPE, text=True)
    try:
        for _ in range(200):
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.1).close()
                break
            except OSError:
                time.sleep(0.05)
        for m in messages(entries_from_export(FIX / "sl_android"), 0.5):
            req = urllib.request.Request(f"http://127.0.0.1:{port}/push", data=json.dumps(m).encode(), method="POST")
            with urllib.request.urlopen(req, timeout=10) as r:
                assert r.status == 200
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/sessions", timeout=10) as r:
            (st,) = json.loads(r.read())
        proc.send_signal(signal.SIGINT)
        err = proc.communicate(timeout=60)[1]
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0
    assert f"http://127.0.0.1:{port}/push" in err
    (rec,) = tmp_path.glob("cli-*.pdr.zip")
    assert f"wrote {rec}" in err
    assert len(read_trace(rec)[ACC]) == st["samples"] - len(read_trace(rec)[GYRO]) - len(read_trace(rec)[MAG])


def test_two_phones_at_once_do_not_touch_each_other(walk):
    one = messages(entries_from_trace(walk), 0.5, device_id="phone-a")[:60]
    two = [{**m, "deviceId": "phone-b"} for m in one if m["messageId"] != 20]  # phone b loses one
    cfg = _config()

    async def go(msgs):  # noqa: ANN001, ANN202
        app = make_app(cfg)
        async with TestClient(TestServer(app)) as c:
            for m in msgs:
                assert (await c.post("/push", data=json.dumps(m))).status == 200
            return {s["device_id"]: s for s in await (await c.get("/sessions")).json()}

    both = _run(go([m for pair in zip(one, two, strict=False) for m in pair] + one[len(two):]))
    alone = _run(go(one))
    a, b = both["phone-a"], both["phone-b"]
    keys = ("heading_deg", "heading_t_s", "steps", "x_m", "y_m", "samples", "gaps")
    assert {k: a[k] for k in keys} == {k: alone["phone-a"][k] for k in keys}
    assert a["gaps"] == 0 and b["gaps"] == 1 and a["id"] != b["id"]


def test_the_push_url_of_an_open_bind_is_this_machines_network_address(monkeypatch):
    """``--host 0.0.0.0``: the URL the phone needs names the interface of the default route, not the name's
    address (127.0.0.1 on many Linux machines); with none, a placeholder the server's message explains."""
    import socket

    from pdr.commands import serve

    class Probe:  # a UDP socket whose "connect" picks the routing interface (nothing is sent)
        def __init__(self, family, kind, addr):  # noqa: ANN001
            self.family, self.addr = family, addr

        def __enter__(self):  # noqa: ANN204
            return self

        def __exit__(self, *a):  # noqa: ANN002, ANN204
            return False

        def connect(self, where):  # noqa: ANN001, ANN201
            if self.addr is None:
                raise OSError("Network is unreachable")

        def getsockname(self):  # noqa: ANN201
            return (self.addr, 40000)

    monkeypatch.setattr(socket, "gethostbyname", lambda name: "127.0.1.1")  # the Debian hosts file's entry
    monkeypatch.setattr(socket, "socket", lambda f, k: Probe(f, k, "192.168.1.23"))
    assert serve._push_url("0.0.0.0", 8000, "T") == "http://192.168.1.23:8000/push?token=T"
    monkeypatch.setattr(socket, "socket", lambda f, k: Probe(f, k, "fd00::7"))
    assert serve._push_url("::", 8001, None) == "http://[fd00::7]:8001/push"
    monkeypatch.setattr(socket, "socket", lambda f, k: Probe(f, k, None))  # no route: the name is loopback too
    assert serve._push_url("0.0.0.0", 8000, None) == f"http://{serve.NO_ADDRESS}:8000/push"
    monkeypatch.setattr(socket, "gethostbyname", lambda name: "10.0.0.5")
    assert serve._push_url("0.0.0.0", 8000, None) == "http://10.0.0.5:8000/push"
    assert serve._push_url("127.0.0.1", 8000, None) == "http://127.0.0.1:8000/push"  # as given
    # any unspecified form is every interface (not printed back as given); IPv6 has no name fallback
    assert serve._push_url("0:0:0:0:0:0:0:0", 8000, None) == f"http://{serve.NO_ADDRESS}:8000/push"
    monkeypatch.setattr(socket, "socket", lambda f, k: Probe(f, k, "fe80::1%eth0"))  # link-local: not the phone's
    assert serve._push_url("::", 8000, None) == f"http://{serve.NO_ADDRESS}:8000/push"
    monkeypatch.setattr(socket, "socket", lambda f, k: Probe(f, k, "fd00::7%eth0"))
    assert serve._push_url("::", 8000, None) == "http://[fd00::7]:8000/push"  # the scope id is this machine's
