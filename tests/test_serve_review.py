"""Review of pdr serve: hostile or unlucky inputs that once broke it, each on a real aiohttp test server."""

from __future__ import annotations

import asyncio
import json

import numpy as np
import pytest

pytest.importorskip("aiohttp")

from aiohttp.test_utils import TestClient, TestServer  # noqa: E402
from test_serve import _config  # noqa: E402

from pdr.io import read_trace  # noqa: E402
from pdr.serve.app import HUB_KEY, make_app  # noqa: E402
from pdr.serve.record import Recorder, recover  # noqa: E402
from pdr.trace import ACC  # noqa: E402

T0_NS = 1_700_000_000_000_000_000


def _msg(mid: int, t0_s: float, n: int = 50, sid: str = "s", dev: str = "d") -> dict:
    """``n`` gyroscope + accelerometer samples at 100 Hz from ``t0_s`` s after T0."""
    pay = []
    for k in range(n):
        t = T0_NS + int((t0_s + k / 100) * 1e9)
        pay.append({"name": "totalacceleration", "time": t, "values": {"x": 0.1, "y": 0.2, "z": 9.8}})
        pay.append({"name": "gyroscope", "time": t, "values": {"x": 0.0, "y": 0.0, "z": 0.01}})
    return {"messageId": mid, "sessionId": sid, "deviceId": dev, "payload": pay}


def test_a_session_coming_back_after_expiry_keeps_its_first_recording(tmp_path):
    base = tmp_path / "walks.pdr.zip"
    cfg = _config("--record", str(base))

    async def go() -> None:
        app = make_app(cfg)
        hub = app[HUB_KEY]
        async with TestClient(TestServer(app)) as c:
            for i in range(4):
                assert (await c.post("/push", data=json.dumps(_msg(i, 0.5 * i)))).status == 200
            (sid,) = hub.sessions
            await hub.end_async(sid)  # as the idle expiry ends it
            for i in range(4, 6):  # the phone comes back with the same ids
                assert (await c.post("/push", data=json.dumps(_msg(i, 0.5 * i)))).status == 200

    asyncio.run(go())
    recs = sorted(tmp_path.glob("walks-*.pdr.zip"))
    n = sum(len(read_trace(p)[ACC].t_s) for p in recs)
    assert n == 6 * 50, [p.name for p in recs]


def test_recover_leaves_the_parts_of_another_record_name_alone(tmp_path):
    other = Recorder(tmp_path / "walks-b-0123456789ab.pdr.zip", {"device": "d"})  # --record walks-b.pdr.zip's
    other.start(None)
    other.append(ACC, np.array([1.0, 2.0]), np.ones((2, 3)))
    other.flush()
    assert recover(tmp_path / "walks.pdr.zip") == []
    assert other.folder.is_dir()


def test_recover_finds_a_second_recording_of_a_session(tmp_path):
    from pdr.serve.record import recording_path

    first = tmp_path / "walks-0123456789ab.pdr.zip"
    first.write_bytes(b"")  # taken: the next is -2
    rec = Recorder(recording_path(tmp_path / "walks.pdr.zip", "0123456789ab"), {"device": "d"})
    assert rec.path.name == "walks-0123456789ab-2.pdr.zip"
    rec.start(None)
    rec.append(ACC, np.array([1.0, 2.0]), np.ones((2, 3)))
    rec.flush()
    assert recover(tmp_path / "walks.pdr.zip") == [rec.path]


async def _statuses(plan: list[tuple[int, float]]) -> tuple[list[int], dict]:
    """Post ``(messageId, start s)`` messages of one session: their HTTP statuses, its state at the end."""
    app = make_app(_config())
    async with TestClient(TestServer(app)) as c:
        out = []
        for mid, t0 in plan:
            r = await c.post("/push", data=json.dumps(_msg(mid, t0)))
            out.append(r.status)
        (state,) = await (await c.get("/sessions")).json()
        return out, state


def test_one_message_a_day_ahead_is_refused_and_the_session_goes_on():
    plan = [(0, 0.0), (1, 0.5), (2, 86_400.0)] + [(i, 0.5 * (i - 1)) for i in range(3, 9)]
    statuses, state = asyncio.run(_statuses(plan))
    assert statuses[2] == 400
    assert statuses[3:] == [200] * 6 and state["samples"] == 8 * 2 * 50


def test_one_sample_a_day_ahead_inside_a_message_is_refused():
    async def go() -> list[int]:
        app = make_app(_config())
        async with TestClient(TestServer(app)) as c:
            bad = _msg(0, 0.0)
            bad["payload"][-1]["time"] += 86_400 * 10**9
            return [(await c.post("/push", data=json.dumps(m))).status for m in (bad, _msg(0, 0.0), _msg(1, 0.5))]

    assert asyncio.run(go()) == [400, 200, 200]


def test_a_message_id_jumped_to_1e18_is_refused_and_the_session_goes_on():
    plan = [(0, 0.0), (10**18, 3.0)] + [(i, 0.5 * i) for i in range(1, 8)]
    statuses, state = asyncio.run(_statuses(plan))
    assert statuses[1] == 400
    assert statuses[2:] == [200] * 7 and state["samples"] == 8 * 2 * 50 and state["gaps"] == 0


def test_websocket_connections_are_capped():
    from pdr.serve.app import ServeConfig

    cap = ServeConfig.max_connections

    async def go() -> list[int]:
        app = make_app(_config())
        async with TestClient(TestServer(app)) as c:
            socks, refused = [], []
            for _ in range(cap + 2):
                try:
                    socks.append(await c.ws_connect("/live"))
                except Exception as e:  # noqa: BLE001 (the handshake refused: its status)
                    refused.append(getattr(e, "status", None))
            assert len(app[HUB_KEY].connections) <= cap
            for ws in socks:
                await ws.close()
            return refused

    assert asyncio.run(go()) == [429, 429]


def test_warnings_said_once_are_remembered_within_a_bound():
    async def go() -> int:
        app = make_app(_config())
        async with TestClient(TestServer(app)) as c:
            for i in range(300):  # each message: eight sensor names never seen (ignored, not rate-limited)
                pay = [{"name": f"x{i}-{k}", "time": T0_NS, "values": {}} for k in range(8)]
                body = {"messageId": i, "sessionId": "s", "deviceId": "d", "payload": pay}
                assert (await c.post("/push", data=json.dumps(body))).status == 200
            (s,) = app[HUB_KEY].sessions.values()
            assert len(s.warnings) == s.limits.warnings_kept
            return len(s._noted)

    assert asyncio.run(go()) <= 256


def test_held_messages_are_bounded_in_samples_not_only_in_count():
    from pdr.serve.push import parse_push
    from pdr.serve.session import Session

    cfg = _config()
    s = Session("0123456789ab", "d", "s", cfg.recipe, cfg.pipeline, limits=cfg.limits)
    pay = [{"name": "gyroscope", "time": T0_NS + k * 100_000, "values": {"x": 0.0, "y": 0.0, "z": 0.0}}
           for k in range(10_000)]  # the most one message may hold, in 1 s of sample time
    big = parse_push(json.dumps({"messageId": 1, "sessionId": "s", "deviceId": "d", "payload": pay}).encode())
    most = 0
    for mid in range(1, 6):  # message 0 never comes: each waits for it, within the reorder window
        big.message_id = mid
        s.accept(big)
        most = max(most, sum(m.n_samples for m in s._held.values()))
    assert most <= 25_000, most  # the rate bucket's 10 s (15,000 samples) and one message more at most


def test_housekeeping_goes_on_after_one_recording_fails(tmp_path):
    import shutil

    cfg = _config("--record", str(tmp_path / "walks.pdr.zip"))

    async def go() -> tuple[list, list, list]:
        app = make_app(cfg)
        hub = app[HUB_KEY]
        async with TestClient(TestServer(app)) as c:
            assert (await c.post("/push", data=json.dumps(_msg(0, 0.0, dev="a")))).status == 200
            (a,) = hub.sessions.values()
            shutil.rmtree(a.recorder.folder)  # its folder gone (removed by hand, a full disk...): its flush fails
            mag = _msg(1, 0.5, dev="a")
            mag["payload"].append({"name": "magnetometer", "time": T0_NS + 10**9, "values": {"x": 20.0, "y": 0.0,
                                                                                           "z": -40.0}})
            assert (await c.post("/push", data=json.dumps(mag))).status == 200
            await asyncio.sleep(1.2)  # a housekeeping second: a's flush raises
            assert (await c.post("/push", data=json.dumps(_msg(0, 0.0, dev="b")))).status == 200
            cfg.idle_expiry_s = 0.3
            for _ in range(100):  # the housekeeping still ends idle sessions (recordings assembled in a thread)
                await asyncio.sleep(0.1)
                if not hub.sessions and len(hub.ended) + len(hub.failed) >= 2:
                    break
            return list(hub.sessions), list(hub.ended), list(hub.failed)

    left, ended, failed = asyncio.run(go())
    assert left == [] and len(ended) == 1 and len(failed) == 1 and ended[0] not in failed[0]


def test_a_record_folder_that_cannot_be_made_is_refused_at_start(tmp_path):
    from pdr.errors import ConfigError

    (tmp_path / "a-file").write_text("")
    with pytest.raises(ConfigError, match="--record"):
        _config("--record", str(tmp_path / "a-file" / "walks.pdr.zip"))


def test_a_token_header_that_is_not_utf8_gets_401_not_500():
    async def go() -> list[bytes]:
        srv = TestServer(make_app(_config("--token", "secret-token-1")))
        await srv.start_server()
        try:
            out = []
            for path in (b"/sessions", b"/", b"/live", b"/static/x.js"):
                r, w = await asyncio.open_connection("127.0.0.1", srv.port)
                w.write(b"GET " + path + b" HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer secret-token-1\xff\r\n"
                        b"Connection: close\r\n\r\n")
                await w.drain()
                out.append((await r.read()).split(b"\r\n")[0])
                w.close()
            return out
        finally:
            await srv.close()

    assert asyncio.run(go()) == [b"HTTP/1.1 401 Unauthorized"] * 4


def test_a_phone_back_after_a_long_stall_of_its_samples_is_not_refused():
    from pdr.serve.push import PushError, parse_push
    from pdr.serve.session import Session

    now = [0.0]
    cfg = _config()
    s = Session("0123456789ab", "d", "s", cfg.recipe, cfg.pipeline, limits=cfg.limits, clock=lambda: now[0])
    s.accept(parse_push(json.dumps(_msg(0, 0.0)).encode()))
    now[0] = 900.0  # 15 minutes of messages without samples (not idle), then samples again
    with pytest.raises(PushError, match="jumping ahead"):
        s.accept(parse_push(json.dumps(_msg(1, 86_400.0)).encode()))
    assert s.accept(parse_push(json.dumps(_msg(1, 900.0)).encode()))["status"] == "accepted"
