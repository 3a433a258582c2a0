"""The live server's aiohttp application: the routes, the sessions, the WebSocket updates.

Routes (docs/serve.md has the messages):

- ``POST /push``: a Sensor Logger push message (:mod:`pdr.serve.push`) into its session
  (:class:`pdr.serve.session.Session`, one per ``(deviceId, sessionId)``); 200 with what became of
  it, 400 with a one-line reason, 401 without the token, 413 over the body cap, 429 over the
  session's sample rate or the sessions cap;
- ``GET /``: the live page (:func:`pdr.serve.page.render_live_page`), ``GET /static/{name}``: its
  own files, nothing else of the host;
- ``GET /live``: a WebSocket: ``{"type": "state", ...}`` at most ``max_updates_hz`` a connection,
  only when something changed, each carrying the track points that connection has not had yet;
- ``GET /sessions``, ``GET /sessions/{id}/track.geojson``: the state as data.
"""

from __future__ import annotations

import asyncio
import contextlib
import hashlib
import hmac
import json
import math
import re
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from aiohttp import WSMsgType, web

from pdr.errors import PdrInputError
from pdr.serve.push import MAX_SAMPLES_PER_MESSAGE, PushError, parse_push
from pdr.serve.session import Session, SessionLimits

__all__ = ["ServeConfig", "Hub", "make_app", "MAX_BODY_BYTES", "HUB_KEY"]

#: Largest request body accepted, bytes (413 beyond).
MAX_BODY_BYTES = 1 << 20
HUB_KEY = web.AppKey("hub", object)
_STATIC = Path(__file__).with_name("static")
_STATIC_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,80}")


@dataclass
class ServeConfig:
    """What the server was started with.

    Attributes
    ----------
    recipe : ProviderRecipe
        Makes each session's heading provider (:class:`pdr.commands._provider.ProviderRecipe`).
    pipeline : PipelineConfig
        The step detector's options and the stride model.
    profile : StrideProfile or None
    plan : FloorPlan or None
    level : str or None
    start_xy_m : (float, float)
    token : str or None
        Required on every route when set.
    record : str or None
        ``--record FILE.pdr.zip``: one recording per session (:func:`pdr.serve.record.recording_path`).
    limits : SessionLimits
    max_sessions : int
    idle_expiry_s : float
        A session without a message this long (wall clock) ends: flushed, its recording assembled.
    max_samples_per_message : int
    max_updates_hz : float
        WebSocket messages per second per connection at most.
    max_connections : int
        WebSocket connections at once (429 beyond).
    match : bool
        With a plan: the particle filter keeps each walk on it (else dead reckoning on the plan).
    start_known : bool
        ``--start`` was given (else, on a plan, the particles spread over its walkable area).
    """

    recipe: Any
    pipeline: Any
    profile: Any = None
    plan: Any = None
    level: str | None = None
    start_xy_m: tuple[float, float] = (0.0, 0.0)
    token: str | None = None
    record: str | None = None
    limits: SessionLimits = field(default_factory=SessionLimits)
    max_sessions: int = 32
    idle_expiry_s: float = 600.0
    max_samples_per_message: int = MAX_SAMPLES_PER_MESSAGE
    max_updates_hz: float = 10.0
    max_connections: int = 64
    match: bool = True
    start_known: bool = True


class _Connection:
    """One WebSocket: its wake-up, when it was last sent to, what of each track it has had."""

    def __init__(self) -> None:
        self.changed = asyncio.Event()
        self.changed.set()  # the first state at once
        self.last_sent = -math.inf
        self.track_sent: dict[str, int] = {}
        self.revisions: dict[str, int] = {}  # the session's track revision this connection has
        self.versions: dict[str, int] = {}
        self.greeted = False  # the first state goes out even with no session


class Hub:
    """The sessions and the WebSocket connections of one server."""

    def __init__(self, config: ServeConfig) -> None:
        self.config = config
        self.sessions: dict[str, Session] = {}
        self.connections: set[_Connection] = set()
        self.pushes = 0
        self.refused = 0
        self.ended: list[str] = []  # recordings assembled
        self.failed: list[str] = []  # recordings that could not be written: why

    @staticmethod
    def session_key(device_id: str, session_id: str) -> str:
        """The server's id of a phone's session: short, URL-safe, the same for the same ids."""
        return hashlib.sha256(f"{device_id}\x00{session_id}".encode()).hexdigest()[:12]

    def session_for(self, device_id: str, session_id: str, query: Any) -> Session | None:
        """The session of these ids, made on its first message (None: the sessions cap is reached)."""
        sid = self.session_key(device_id, session_id)
        s = self.sessions.get(sid)
        if s is not None:
            return s
        if len(self.sessions) >= self.config.max_sessions:
            return None
        cfg = self.config
        rec = None
        if cfg.record:
            from pdr.serve.record import Recorder, recording_path

            place = cfg.recipe.place
            rec = Recorder(recording_path(cfg.record, sid), {
                "device": device_id, "lat_deg": None if place is None else place[0],
                "lon_deg": None if place is None else place[1],
                "extra": {"session_id": session_id, "device_id": device_id, "server_session": sid}})
        platform = query.get("platform")
        std = query.get("standardised", query.get("standardized", "")).lower() in ("1", "true", "yes", "on")
        s = Session(sid, device_id, session_id, cfg.recipe, cfg.pipeline, profile=cfg.profile,
                    start_xy_m=cfg.start_xy_m, limits=cfg.limits, recorder=rec,
                    platform=platform if platform in ("android", "ios") else None, standardised=std,
                    plan=cfg.plan, match=cfg.pipeline.match if cfg.match else None, start_known=cfg.start_known)
        self.sessions[sid] = s
        return s

    def notify(self) -> None:
        """Something changed: wake every connection."""
        for c in self.connections:
            c.changed.set()

    def end(self, sid: str) -> Any:
        """End a session: release what it holds, forget it; its recorder to close (None without one)."""
        s = self.sessions.pop(sid)
        try:
            s.flush()
        finally:
            self.notify()
        return s.recorder

    def close_recording(self, recorder: Any) -> None:
        """Assemble a recording (seconds for a long session: run it off the event loop)."""
        out = recorder.close()
        if out is not None:
            self.ended.append(str(out))

    async def end_async(self, sid: str) -> None:
        """:meth:`end`, the recording assembled in a thread while the server goes on."""
        rec = self.end(sid)
        if rec is not None:
            try:
                await asyncio.get_running_loop().run_in_executor(None, self.close_recording, rec)
            except OSError as e:  # one recording lost (a full disk, its folder removed): the server goes on
                self.failed.append(f"{rec.path}: {e.strerror or e}")

    async def expire(self) -> None:
        """End the sessions idle longer than ``idle_expiry_s``; flush the recordings of the others."""
        idle = []
        for sid, s in list(self.sessions.items()):
            if s.idle_s() > self.config.idle_expiry_s:
                idle.append(sid)
            elif s.recorder is not None:
                try:
                    s.recorder.flush()
                except OSError as e:  # kept in memory, tried again next second; the other sessions go on
                    s.note(f"--record: cannot write {s.recorder.folder} ({e.strerror or e})")
        for sid in idle:
            await self.end_async(sid)

    def state_for(self, conn: _Connection) -> dict | None:
        """The state message for one connection, or None when nothing changed since its last one."""
        if conn.greeted and set(conn.versions) == set(self.sessions) and all(
                conn.versions[k] == s.version for k, s in self.sessions.items()):
            return None
        out = []
        for sid, s in self.sessions.items():
            k = conn.track_sent.get(sid, 0)
            revised = s.live.revised_since(conn.revisions.get(sid, 0))
            if revised is not None:  # the tail changed: sent again from there
                k = min(k, revised)
            st = s.state(track_from=k)
            conn.track_sent[sid] = k + len(st["track"])
            conn.revisions[sid] = s.live.revision
            conn.versions[sid] = s.version
            out.append(st)
        for gone in set(conn.versions) - set(self.sessions):
            conn.versions.pop(gone, None)
            conn.track_sent.pop(gone, None)
            conn.revisions.pop(gone, None)
        conn.greeted = True
        return {"type": "state", "server_time_s": time.time(), "sessions": out}


def _authorised(request: web.Request, token: str | None) -> bool:
    if token is None:
        return True
    given = request.query.get("token")
    auth = request.headers.get("Authorization", "")
    if auth.startswith("Bearer "):
        given = auth[7:].strip()
    # surrogateescape: a header's bytes that are not UTF-8 reach here as surrogates (a plain encode raised: 500)
    return given is not None and hmac.compare_digest(given.encode("utf-8", "surrogateescape"), token.encode())


def _refuse(status: int, reason: str) -> web.Response:
    return web.json_response({"error": reason}, status=status)


def _hub(request: web.Request) -> Hub:
    return request.app[HUB_KEY]


async def push(request: web.Request) -> web.Response:
    """``POST /push``: one Sensor Logger message."""
    hub = _hub(request)
    cfg = hub.config
    if not _authorised(request, cfg.token):
        return _refuse(401, "expected the server's token (Authorization: Bearer T, or ?token=T)")
    body = await request.read()  # over client_max_size: aiohttp answers 413
    try:
        msg = parse_push(body, cfg.max_samples_per_message)
    except PushError as e:
        hub.refused += 1
        return _refuse(400, str(e))
    s = hub.session_for(msg.device_id, msg.session_id, request.query)
    if s is None:
        hub.refused += 1
        return _refuse(429, f"expected at most {cfg.max_sessions} sessions at once, found that many live: "
                            "try again when one has ended")
    if not s.take_rate(msg.n_samples):
        hub.refused += 1
        return _refuse(429, f"expected at most {cfg.limits.max_samples_per_s:g} samples a second on average from "
                            "one session, found more")
    try:
        result = s.accept(msg)
    except PushError as e:
        hub.refused += 1
        return _refuse(400, str(e))
    except PdrInputError as e:  # a sample the provider refused (the parser's checks should have)
        hub.refused += 1
        return _refuse(400, str(e).splitlines()[0])
    hub.pushes += 1
    result["session"] = s.id
    hub.notify()
    return web.json_response(result)


async def sessions(request: web.Request) -> web.Response:
    """``GET /sessions``: every session's state without its track."""
    hub = _hub(request)
    if not _authorised(request, hub.config.token):
        return _refuse(401, "expected the server's token")
    return web.json_response([s.state(with_track=False) for s in hub.sessions.values()])


async def track_geojson(request: web.Request) -> web.Response:
    """``GET /sessions/{id}/track.geojson``: the committed track."""
    from pdr.serve.geojson import track_feature_collection

    hub = _hub(request)
    if not _authorised(request, hub.config.token):
        return _refuse(401, "expected the server's token")
    s = hub.sessions.get(request.match_info["sid"])
    if s is None:
        return _refuse(404, f"no session {request.match_info['sid'][:40]!r}")
    return web.json_response(track_feature_collection(s, hub.config.plan),
                             content_type="application/geo+json")


async def page(request: web.Request) -> web.Response:
    """``GET /``: the live page."""
    hub = _hub(request)
    if not _authorised(request, hub.config.token):
        return web.Response(status=401, text="expected the server's token: open /?token=T")
    try:
        from pdr.serve.page import render_live_page
    except ImportError:
        html = ("<!doctype html><meta charset=utf-8><title>pdr serve</title><h1>pdr serve</h1>"
                "<p>The live page is not installed; the state is at <a href=sessions>/sessions</a> and on the "
                "WebSocket /live.</p>")
    else:
        html = render_live_page(hub.config.plan, hub.config.level, hub.config.token is not None)
    return web.Response(text=html, content_type="text/html", headers={"Cache-Control": "no-store"})


async def static(request: web.Request) -> web.StreamResponse:
    """``GET /static/{name}``: a file of the page's own folder, by its plain name only."""
    hub = _hub(request)
    if not _authorised(request, hub.config.token):
        return _refuse(401, "expected the server's token")
    name = request.match_info["name"]
    if not _STATIC_NAME.fullmatch(name) or not _STATIC.is_dir() or name not in {p.name for p in _STATIC.iterdir()
                                                                                 if p.is_file()}:
        raise web.HTTPNotFound()
    return web.FileResponse(_STATIC / name)


async def live(request: web.Request) -> web.StreamResponse:
    """``GET /live``: the WebSocket of state messages."""
    hub = _hub(request)
    if not _authorised(request, hub.config.token):
        return _refuse(401, "expected the server's token: /live?token=T")
    if len(hub.connections) >= hub.config.max_connections:  # each costs a state message 10 times a second
        return _refuse(429, f"expected at most {hub.config.max_connections} live connections at once, found that "
                            "many open")
    ws = web.WebSocketResponse(heartbeat=30.0, max_msg_size=1 << 16)
    conn = _Connection()
    hub.connections.add(conn)  # before the handshake's await: the cap holds for handshakes at once too
    sender = None
    try:
        await ws.prepare(request)
        sender = asyncio.create_task(_send_states(ws, hub, conn))
        async for m in ws:  # the client says nothing the server needs: read only to see it close
            if m.type == WSMsgType.ERROR:
                break
    finally:
        hub.connections.discard(conn)
        if sender is not None:
            sender.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await sender
    return ws


async def _send_states(ws: web.WebSocketResponse, hub: Hub, conn: _Connection) -> None:
    loop = asyncio.get_running_loop()
    period = 1.0 / hub.config.max_updates_hz
    while not ws.closed:
        await conn.changed.wait()
        wait = conn.last_sent + period - loop.time()
        if wait > 0:
            await asyncio.sleep(wait)
        conn.changed.clear()
        msg = hub.state_for(conn)
        if msg is None:
            continue
        try:
            await ws.send_str(json.dumps(msg, allow_nan=False, separators=(",", ":")))
        except (ConnectionError, RuntimeError):
            return
        conn.last_sent = loop.time()


async def _housekeeping(app: web.Application) -> Any:
    hub: Hub = app[HUB_KEY]

    async def every_second() -> None:
        while True:
            await asyncio.sleep(1.0)
            await hub.expire()

    task = asyncio.create_task(every_second())
    yield
    task.cancel()
    with contextlib.suppress(asyncio.CancelledError):
        await task
    await asyncio.gather(*(hub.end_async(sid) for sid in list(hub.sessions)))


def make_app(config: ServeConfig) -> web.Application:
    """The application of :func:`pdr.commands.serve.run` (and of the tests' client)."""
    app = web.Application(client_max_size=MAX_BODY_BYTES)
    app[HUB_KEY] = Hub(config)
    app.router.add_post("/push", push)
    app.router.add_get("/", page)
    app.router.add_get("/live", live)
    app.router.add_get("/sessions", sessions)
    app.router.add_get("/sessions/{sid}/track.geojson", track_geojson)
    app.router.add_get("/static/{name}", static)
    app.cleanup_ctx.append(_housekeeping)
    return app
