"""The studio's web server: Starlette on uvicorn, bound to 127.0.0.1, every request and
websocket checked against a token made at start. It drives one StudioSession (or a Replay):
HTTP for commands and the page, a websocket that streams frames while the world plays."""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import json
import secrets
import socket
import time
from collections.abc import AsyncIterator
from importlib import resources
from typing import Any

from starlette.applications import Starlette
from starlette.requests import HTTPConnection, Request
from starlette.responses import JSONResponse, PlainTextResponse, Response
from starlette.routing import Route, WebSocketRoute
from starlette.types import ASGIApp, Receive, Scope, Send
from starlette.websockets import WebSocket, WebSocketDisconnect

from hitabc.core.errors import HitabError, UsageError

from .session import AGENT, CONTROLLER, TESTING, TRAINING, Replay, StudioSession

HOST = "127.0.0.1"
COOKIE = "hitabc_studio"
#: Frames per second the websocket streams.
FPS = 30
#: Ticks per second at speed 1 (the page's speed multiplies it).
TICKS_PER_SECOND = 30.0
STATIC = {"studio.js": "text/javascript", "studio.css": "text/css", "index.html": "text/html"}


def new_token() -> str:
    return secrets.token_urlsafe(24)


class TokenGuard:
    """Refuses every request and websocket that does not carry the token: in the query
    (`?token=`), the `X-Studio-Token` header or the cookie the page gets with it."""

    def __init__(self, app: ASGIApp, token: str) -> None:
        self.app = app
        self.token = token

    def allowed(self, conn: HTTPConnection) -> bool:
        given = (
            conn.query_params.get("token")
            or conn.headers.get("x-studio-token")
            or conn.cookies.get(COOKIE)
            or ""
        )
        return hmac.compare_digest(given.encode(), self.token.encode())

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        conn = HTTPConnection(scope)
        if self.allowed(conn):
            await self.app(scope, receive, send)
            return
        if scope["type"] == "websocket":
            await send({"type": "websocket.close", "code": 1008})
            return
        response = PlainTextResponse(
            "403: this studio needs the token of the URL it printed", status_code=403
        )
        await response(scope, receive, send)


class Studio:
    """The session and what plays it: play/pause, speed, the clients to stream to."""

    def __init__(self, session: StudioSession | None = None, replay: Replay | None = None) -> None:
        self.session = session
        self.replay = replay
        self.playing = False
        self.speed = 1.0
        self.clients: set[WebSocket] = set()
        self._debt = 0.0

    # -- commands -------------------------------------------------------------------------
    def command(self, op: str, args: dict[str, Any]) -> dict[str, Any]:
        """Run one command of the page; returns what changed for it to redraw."""
        s = self.session
        if s is None:
            raise UsageError("a replay takes no commands")
        if op == "play":
            self.playing = True
        elif op == "pause":
            self.playing = False
        elif op == "step":
            self.playing = False
            s.step(int(args.get("ticks", 1)))
        elif op == "speed":
            self.speed = max(0.1, min(64.0, float(args["speed"])))
        elif op == "select":
            s.select(str(args["kind"]), int(args["index"]))
        elif op == "press":
            node = None
            if "kind" in args:
                node = (str(args["kind"]), int(args["index"]))
            s.press(str(args["state"]), node)
            if not self.playing:  # a press while paused takes effect at once
                s.step(1)
        elif op == "mode":
            s.set_mode(str(args["mode"]))
        elif op == "behavior":
            s.set_behavior(str(args["behavior"]))
            self.playing = False
        elif op == "train":
            s.train()
            s.set_mode(TESTING)
        elif op == "reset":
            self.playing = False  # a new episode starts paused: the first press comes first
            seed = args.get("seed")
            s.reset(None if seed is None else int(seed))
        elif op == "undo":
            s.undo()
            if s.mode == TESTING:
                s.train()
        elif op == "delete":
            s.delete(int(args["index"]))
        elif op == "save_demos":
            s.save_demos(args.get("folder") or None)
        elif op == "save_library":
            s.save_library(str(args["path"]))
        else:
            raise KeyError(op)
        return self.status()

    def status(self) -> dict[str, Any]:
        if self.session is None:
            assert self.replay is not None
            return {"scene": self.replay.scene()}
        out = self.session.status()
        out["playing"] = self.playing
        out["speed"] = self.speed
        return out

    # -- streaming ------------------------------------------------------------------------
    def advance(self, dt: float) -> None:
        """Play for dt seconds of wall time."""
        s = self.session
        if s is None or not self.playing:
            self._debt = 0.0
            return
        self._debt += dt * TICKS_PER_SECOND * self.speed
        ticks = min(int(self._debt), 64)
        self._debt -= ticks
        if ticks > 0:
            for _ in range(ticks):
                s.step(1)
                if s.done():
                    self.playing = False  # the episode is over: the trainer resets
                    break

    async def loop(self) -> None:
        last = time.perf_counter()
        while True:
            # a frame every 1/FPS s: the time the last one took is not slept again
            await asyncio.sleep(max(0.001, 1.0 / FPS - (time.perf_counter() - last)))
            now = time.perf_counter()
            try:
                self.advance(now - last)
            except HitabError as e:
                self.playing = False
                if self.session is not None:
                    self.session.messages.append(_message(e))
            last = now
            if not self.clients or self.session is None:
                continue
            frame = self.session.frame()
            frame["playing"] = self.playing
            frame["speed"] = self.speed
            text = json.dumps({"frame": frame})
            for ws in list(self.clients):
                try:
                    await ws.send_text(text)
                except (WebSocketDisconnect, RuntimeError):
                    self.clients.discard(ws)


def _message(e: HitabError) -> str:
    return "; ".join(d.message for d in e.diagnostics) if e.diagnostics else str(e)


def _static(name: str) -> bytes:
    return resources.files("hitabc.studio").joinpath("static", name).read_bytes()


class _Handlers:
    """The routes of the studio's app, over one Studio."""

    def __init__(self, studio: Studio, token: str) -> None:
        self.studio = studio
        self.token = token

    async def index(self, request: Request) -> Response:
        response = Response(_static("index.html"), media_type="text/html")
        response.set_cookie(COOKIE, self.token, httponly=True, samesite="strict")
        return response

    async def static(self, request: Request) -> Response:
        name = request.path_params["name"]
        if name not in STATIC:
            return PlainTextResponse("not found", status_code=404)
        return Response(
            _static(name), media_type=STATIC[name], headers={"Cache-Control": "no-store"}
        )

    async def status(self, request: Request) -> Response:
        return JSONResponse(self.studio.status())

    async def command(self, request: Request) -> Response:
        try:
            body = await request.json()
            op = str(body.pop("op"))
        except (ValueError, KeyError, AttributeError):
            return JSONResponse({"error": "a command is a JSON object with an 'op'"}, 400)
        try:
            return JSONResponse(self.studio.command(op, body))
        except HitabError as e:
            return JSONResponse({"error": _message(e)}, 400)
        except (KeyError, ValueError, TypeError) as e:
            return JSONResponse({"error": f"bad command {op!r}: {e}"}, 400)

    async def svg(self, request: Request) -> Response:
        session = self.studio.session
        return Response("" if session is None else session.svg(), media_type="image/svg+xml")

    async def samples_csv(self, request: Request) -> Response:
        session = self.studio.session
        if session is None or session.behavior is None:
            return PlainTextResponse("", media_type="text/csv")
        return PlainTextResponse(session.csv_text(), media_type="text/csv")

    async def replay(self, request: Request) -> Response:
        replay = self.studio.replay
        if replay is None:
            return JSONResponse({"error": "not a replay"}, 404)
        return JSONResponse({"scene": replay.scene(), "frames": replay.frames})

    async def ws(self, websocket: WebSocket) -> None:
        """Frames go out from Studio.loop; commands come in, each answered."""
        await websocket.accept()
        self.studio.clients.add(websocket)
        try:
            while True:
                msg = json.loads(await websocket.receive_text())
                op = str(msg.pop("op", ""))
                try:
                    reply = self.studio.command(op, msg)
                    await websocket.send_text(json.dumps({"status": reply}))
                except (HitabError, KeyError, ValueError, TypeError) as e:
                    text = _message(e) if isinstance(e, HitabError) else f"bad command {op!r}"
                    await websocket.send_text(json.dumps({"error": text}))
        except (WebSocketDisconnect, json.JSONDecodeError):
            pass
        finally:
            self.studio.clients.discard(websocket)


def create_app(studio: Studio, token: str) -> ASGIApp:
    """The studio's ASGI app, behind the token guard."""
    h = _Handlers(studio, token)

    @contextlib.asynccontextmanager
    async def lifespan(app: Starlette) -> AsyncIterator[None]:
        task = asyncio.create_task(studio.loop())
        try:
            yield
        finally:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task

    routes = [
        Route("/", h.index),
        Route("/static/{name}", h.static),
        Route("/api/status", h.status),
        Route("/api/command", h.command, methods=["POST"]),
        Route("/api/svg", h.svg),
        Route("/api/samples.csv", h.samples_csv),
        Route("/api/replay", h.replay),
        WebSocketRoute("/ws", h.ws),
    ]
    return TokenGuard(Starlette(routes=routes, lifespan=lifespan), token)


class PortBusy(Exception):
    """The port asked for is taken."""


def bind(port: int) -> socket.socket:
    """A listening socket on 127.0.0.1:port (0: any free port); PortBusy if taken."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    try:
        sock.bind((HOST, port))
    except OSError as e:
        sock.close()
        raise PortBusy(
            f"port {port} on {HOST} is already in use ({e.strerror}); is another "
            "studio running? Choose another with --port"
        ) from None
    sock.listen(64)
    return sock


def serve(studio: Studio, sock: socket.socket, token: str) -> None:
    """Serve until interrupted (Ctrl-C stops uvicorn cleanly)."""
    import uvicorn

    config = uvicorn.Config(
        create_app(studio, token), log_level="warning", lifespan="on", ws="websockets-sansio"
    )
    server = uvicorn.Server(config)
    server.run(sockets=[sock])


__all__ = [
    "AGENT",
    "CONTROLLER",
    "TRAINING",
    "TESTING",
    "Studio",
    "create_app",
    "bind",
    "serve",
    "new_token",
    "PortBusy",
]
