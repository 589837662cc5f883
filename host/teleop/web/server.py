"""The page's HTTP server (aiohttp): the page, a control websocket and the camera feeds.

    GET  /                  the page (static/)
    GET  /ws                control websocket, JSON both ways (see PROTOCOL below)
    GET  /video/{camera}    websocket of one camera: binary messages, FRAME_HEADER + JPEG;
                            the next frame is sent when the page answers "next"
    GET  /camera/{camera}.mjpg   the same camera as MJPEG (multipart/x-mixed-replace)
    GET  /api/status        the status the page shows, JSON
    POST /api/estop         e-stop every board and the base (no token needed)
    POST /api/clear         clear the e-stop (header `Authorization: Bearer TOKEN`)

Watching and the e-stop need no token; anything that moves the robot, or lets it move
again (taking control, keys, clear), does. The token is compared in constant time.
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import json
import secrets
import struct
import threading
from importlib import resources
from pathlib import Path
from typing import Any

from aiohttp import WSMsgType, web

from .control import NotPilot, WebTeleop
from .frames import FrameFeed

PROTOCOL = """\
page -> server: {"type": "hello", "token": T}      take control (the last page to do so has it)
                {"type": "ping", "id": N, "t": T}  every PING_PERIOD; answered with "pong"
                {"type": "key", "key": K, "down": B}    a pedal key (pilot only)
                {"type": "estop"}                  anyone
                {"type": "clear"}                  pilot only
server -> page: {"type": "status", ...}            every STATUS_PUSH_S: WebTeleop.snapshot()
                {"type": "auth", "ok": B}  {"type": "control", "pilot": B, "why": S}
                {"type": "pong", "id": N, "t": T, "server_t": S}
                {"type": "estopped", "failed": [...]}  {"type": "cleared"}
                {"type": "refused", "what": S, "why": S}
"""
TOKEN_BYTES = 18  # 24 URL-safe characters
STATUS_PUSH_S = 0.1
FRAME_HEADER = struct.Struct("<dI")  # the frame's read time (s, server clock), its number
MJPEG_BOUNDARY = "frame"
NO_TOKEN = "a token is required to move the robot"
SHUTDOWN_S = 1.0


def new_token() -> str:
    return secrets.token_urlsafe(TOKEN_BYTES)


def static_dir() -> Path:
    return Path(str(resources.files(__package__) / "static"))


class Page:
    """One control websocket: whether it gave the token, and its outgoing messages."""

    def __init__(self, ws: web.WebSocketResponse) -> None:
        self.ws = ws
        self.authenticated = False

    async def send(self, message: dict[str, Any]) -> None:
        with contextlib.suppress(ConnectionError, RuntimeError):  # closing: nothing to tell
            await self.ws.send_str(json.dumps(message))


class TeleopServer:
    def __init__(self, teleop: WebTeleop, feed: FrameFeed, token: str) -> None:
        self.teleop = teleop
        self.feed = feed
        self.token = token
        self.pages: set[Page] = set()

    def token_ok(self, token: object) -> bool:
        return isinstance(token, str) and hmac.compare_digest(token.encode(), self.token.encode())

    def app(self) -> web.Application:
        app = web.Application()
        app.add_routes([
            web.get("/", self.index),
            web.get("/ws", self.control),
            web.get("/video/{camera}", self.video),
            web.get("/camera/{camera}.mjpg", self.mjpeg),
            web.get("/api/status", self.status),
            web.post("/api/estop", self.http_estop),
            web.post("/api/clear", self.http_clear),
            web.static("/static", static_dir()),
        ])  # fmt: skip
        return app

    # -- HTTP ----------------------------------------------------------------------
    async def index(self, _: web.Request) -> web.FileResponse:
        return web.FileResponse(static_dir() / "index.html")

    async def status(self, _: web.Request) -> web.Response:
        return web.json_response(self.snapshot())

    async def http_estop(self, _: web.Request) -> web.Response:
        failed = await asyncio.to_thread(self.teleop.estop)
        return web.json_response({"estopped": True, "failed": failed})

    async def http_clear(self, request: web.Request) -> web.Response:
        header = request.headers.get("Authorization", "")
        if not self.token_ok(header.removeprefix("Bearer ")):
            return web.json_response({"refused": NO_TOKEN}, status=403)
        await asyncio.to_thread(self.teleop.clear)
        return web.json_response({"cleared": True})

    def snapshot(self) -> dict[str, Any]:
        snapshot = self.teleop.snapshot()
        snapshot["cameras"] = {name: {"error": self.feed.errors.get(name)}
                               for name in self.feed.names}  # fmt: skip
        return snapshot

    # -- the control websocket -------------------------------------------------------
    async def control(self, request: web.Request) -> web.WebSocketResponse:
        ws = web.WebSocketResponse(heartbeat=5.0)
        await ws.prepare(request)
        page = Page(ws)
        self.pages.add(page)
        pusher = asyncio.create_task(self._push_status(page))
        try:
            async for msg in ws:
                if msg.type != WSMsgType.TEXT:
                    continue
                self.teleop.heard(page)
                try:
                    message = json.loads(msg.data)
                    if not isinstance(message, dict):
                        raise ValueError("not an object")
                except ValueError:
                    await page.send({"type": "refused", "what": "message", "why": "not JSON"})
                    continue
                await self.handle(page, message)
        finally:
            pusher.cancel()
            self.pages.discard(page)
            self.teleop.leave(page)
        return ws

    async def handle(self, page: Page, message: dict[str, Any]) -> None:
        kind = message.get("type")
        if kind == "ping":
            await page.send({"type": "pong", "id": message.get("id"), "t": message.get("t"),
                             "server_t": self.teleop.clock()})  # fmt: skip
        elif kind == "estop":
            failed = await asyncio.to_thread(self.teleop.estop)
            await page.send({"type": "estopped", "failed": failed})
        elif kind == "hello":
            await self.hello(page, message.get("token"))
        elif kind == "key":
            await self.key(page, message)
        elif kind == "clear":
            if not page.authenticated or not self.teleop.is_pilot(page):
                await page.send({"type": "refused", "what": "clear", "why": NO_TOKEN
                                 if not page.authenticated else "another page has control"})
                return  # fmt: skip
            await asyncio.to_thread(self.teleop.clear)
            await page.send({"type": "cleared"})
        else:
            await page.send({"type": "refused", "what": str(kind), "why": "unknown message"})

    async def hello(self, page: Page, token: object) -> None:
        page.authenticated = self.token_ok(token)
        await page.send({"type": "auth", "ok": page.authenticated})
        if not page.authenticated:
            return
        previous = self.teleop.take_control(page)
        await page.send({"type": "control", "pilot": True, "why": "this page has control"})
        if isinstance(previous, Page):
            await previous.send({"type": "control", "pilot": False,
                                 "why": "another page took control"})  # fmt: skip

    async def key(self, page: Page, message: dict[str, Any]) -> None:
        key, down = message.get("key"), message.get("down", True)
        what = f"key {key}"
        if not page.authenticated:
            await page.send({"type": "refused", "what": what, "why": NO_TOKEN})
            return
        try:
            self.teleop.key(page, str(key), bool(down))
        except NotPilot as exc:
            await page.send({"type": "refused", "what": what, "why": str(exc)})
        except ValueError as exc:
            await page.send({"type": "refused", "what": what, "why": str(exc)})

    async def _push_status(self, page: Page) -> None:
        while not page.ws.closed:
            snapshot = self.snapshot()
            snapshot["pilot"] = self.teleop.is_pilot(page)
            await page.send({"type": "status", **snapshot})
            await asyncio.sleep(STATUS_PUSH_S)

    # -- the cameras -----------------------------------------------------------------
    def _camera(self, request: web.Request) -> str:
        name = request.match_info["camera"]
        if name not in self.feed.cameras:
            known = ", ".join(self.feed.names)
            raise web.HTTPNotFound(text=f"no camera {name!r} (cameras: {known})")
        return name

    async def video(self, request: web.Request) -> web.WebSocketResponse:
        name = self._camera(request)
        ws = web.WebSocketResponse(heartbeat=5.0)
        await ws.prepare(request)
        self.feed.watch(name, +1)
        try:
            seq = 0
            while not ws.closed:
                frame = await self.feed.next_frame(name, seq)
                seq = frame.seq
                await ws.send_bytes(FRAME_HEADER.pack(frame.t, frame.seq) + frame.jpeg)
                msg = await ws.receive()  # "next": the page shows it, and is ready for more
                if msg.type != WSMsgType.TEXT:
                    break
        except ConnectionError:
            pass
        finally:
            self.feed.watch(name, -1)
        return ws

    async def mjpeg(self, request: web.Request) -> web.StreamResponse:
        name = self._camera(request)
        response = web.StreamResponse(headers={
            "Content-Type": f"multipart/x-mixed-replace; boundary={MJPEG_BOUNDARY}",
            "Cache-Control": "no-store"})  # fmt: skip
        await response.prepare(request)
        self.feed.watch(name, +1)
        try:
            seq = 0
            while True:
                frame = await self.feed.next_frame(name, seq)
                seq = frame.seq
                await response.write(f"--{MJPEG_BOUNDARY}\r\nContent-Type: image/jpeg\r\n"
                                     f"Content-Length: {len(frame.jpeg)}\r\n\r\n".encode()
                                     + frame.jpeg + b"\r\n")  # fmt: skip
        except ConnectionError:
            pass
        finally:
            self.feed.watch(name, -1)
        return response


class BackgroundServer:
    """The server on its own event loop thread (the command and the tests use it)."""

    def __init__(self, server: TeleopServer, host: str = "127.0.0.1", port: int = 0) -> None:
        self.server = server
        self._loop = asyncio.new_event_loop()
        # Open feeds do not end by themselves: a stop waits this long for them, then cancels.
        self._runner = web.AppRunner(server.app(), handle_signals=False,
                                     shutdown_timeout=SHUTDOWN_S)  # fmt: skip
        self._thread = threading.Thread(target=self._loop.run_forever, name="teleop-http",
                                        daemon=True)  # fmt: skip
        self._loop.run_until_complete(self._runner.setup())
        site = web.TCPSite(self._runner, host, port)
        self._loop.run_until_complete(site.start())
        bound = site._server.sockets[0].getsockname() if site._server else (host, port)  # type: ignore[union-attr]
        self.host, self.port = bound[0], bound[1]
        self._thread.start()

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/"

    def close(self) -> None:
        async def shutdown() -> None:
            for page in list(self.server.pages):
                await page.ws.close()
            await self._runner.cleanup()

        asyncio.run_coroutine_threadsafe(shutdown(), self._loop).result(timeout=10.0)
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(timeout=5.0)
        self._loop.close()
