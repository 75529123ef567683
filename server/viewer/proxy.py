"""The viewer through the app's one public port: viser's page and a WebSocket proxy to the session's viser.

``GET /viewer/{session_id}/`` serves viser's built client (the single ``index.html`` that viser 1.1.1
ships in ``viser/client/build``; any other file there is served too, nothing outside it). The client
opens its WebSocket at its own page URL with ``http`` made ``ws`` and the query and trailing slash
removed (``getDefaultServerFromUrl`` in viser's ``client/src/App.tsx``), unless ``?websocket=<url>``
names another (``SearchParamsUtils.ts``): so the page at ``/viewer/{id}/`` connects to
``/viewer/{id}`` on the same host, port and scheme, whatever name the deployment is reached by.

``WS /viewer/{session_id}`` proxies to the session's viser server on 127.0.0.1 (the port from
``app.state.sessions.viewer_port(session_id)``; an unknown session is closed 1008, one whose viewer
is not up yet 1013): binary and text frames both ways, the subprotocol (viser checks its version
there) and close codes passed on. Back-pressure: each direction moves one
message at a time and awaits its send, and the upstream client buffers at most ``UPSTREAM_QUEUE``
frames, so a slow browser slows the viser server's sends instead of filling memory here.

A spectator's browser may send only what viewing needs (:data:`CLIENT_MESSAGE_TYPES`, at most
:data:`CLIENT_MAX_MESSAGE` bytes, :data:`CLIENT_RATE` per second); anything else is dropped, so no
visitor can make a worker open viser's share tunnel or upload files into it.
"""

from __future__ import annotations

import asyncio
import contextlib
import importlib.util
import logging
import re
import time
from pathlib import Path
from typing import Protocol
from urllib.parse import quote

import msgpack
import websockets
from fastapi import APIRouter, HTTPException, Request, WebSocket
from fastapi.responses import FileResponse, RedirectResponse
from websockets.asyncio.client import ClientConnection, connect

log = logging.getLogger(__name__)

CLIENT_MESSAGE_TYPES = frozenset(
    {"ViewerCameraMessage", "GetRenderResponseMessage", "LocalStorageGetItemResponseMessage"}
)
"""viser client messages passed on to the viewer: the camera, and answers to the server's own requests."""
CLIENT_MAX_MESSAGE = 1 << 20
"""bytes; a larger message from a browser closes its connection (1009)."""
CLIENT_RATE = 120.0
"""messages per second a browser may send on average (bursts of twice that); the excess is dropped."""
UPSTREAM_MAX_MESSAGE = 64 << 20
"""bytes; above viser's own 50 MB frame limit, so every frame viser sends passes."""
UPSTREAM_QUEUE = 4
"""frames the upstream client reads ahead of the browser."""
UPSTREAM_OPEN_TIMEOUT = 5.0
"""s to reach the session's viser server."""
_TOKEN = re.compile(r"[!#$%&'*+\-.^_`|~0-9A-Za-z]+")
"""A subprotocol name (an HTTP token, RFC 9110)."""


def _client_build() -> Path:
    """viser's built web client, found without importing viser (the app process never runs it)."""
    spec = importlib.util.find_spec("viser")
    if spec is None or spec.origin is None:
        raise RuntimeError("viser is not installed; pip install -e . installs the pinned viser")
    root = Path(spec.origin).parent / "client" / "build"
    if not (root / "index.html").is_file():
        raise RuntimeError(f"viser's client build is missing at {root}; reinstall viser==1.1.1")
    return root.resolve()


CLIENT_BUILD = _client_build()

router = APIRouter(tags=["viewer"])


class SessionDirectory(Protocol):
    """What the proxy asks of ``app.state.sessions`` (the session manager)."""

    def get(self, session_id: str) -> object | None:
        """The live session ``session_id``, or None."""

    def viewer_port(self, session_id: str) -> int | None:
        """The loopback port of the session's viewer (None: unknown session or no viewer yet)."""


def _lookup(app, session_id: str) -> tuple[bool, int | None]:
    """(whether the session exists, its viewer's port or None while it has none)."""
    sessions: SessionDirectory | None = getattr(app.state, "sessions", None)
    if sessions is None or sessions.get(session_id) is None:
        return False, None
    return True, sessions.viewer_port(session_id)


def _viewers_enabled(app) -> bool:
    settings = getattr(app.state, "settings", None)
    return getattr(settings, "viewer_enabled", True)


def client_file(path: str) -> Path | None:
    """The file of viser's client build at URL path ``path`` ('' for the page), or None when there is
    none; ``..``, backslashes and NUL never reach the filesystem."""
    if "\\" in path or "\x00" in path:
        return None
    parts = [p for p in path.split("/") if p]
    if any(p in (".", "..") for p in parts):
        return None
    candidate = (CLIENT_BUILD.joinpath(*parts) if parts else CLIENT_BUILD / "index.html").resolve()
    if not candidate.is_relative_to(CLIENT_BUILD) or not candidate.is_file():
        return None
    return candidate


@router.get("/viewer/{session_id}", include_in_schema=False)
def viewer_page_redirect(session_id: str, request: Request) -> RedirectResponse:
    """The page lives at the trailing-slash URL (its WebSocket URL is derived from it)."""
    query = f"?{request.url.query}" if request.url.query else ""
    # Relative, so it holds behind any host name or path prefix.
    return RedirectResponse(f"{quote(session_id, safe='')}/{query}", status_code=307)


@router.get(
    "/viewer/{session_id}/{path:path}",
    response_class=FileResponse,
    response_model=None,
    responses={
        307: {"description": "index.html: the page is at the folder's URL"},
        404: {"description": "No such session, or no such file of the viewer"},
    },
)
def viewer_page(session_id: str, path: str, request: Request) -> FileResponse | RedirectResponse:
    """The live 3D viewer of session ``session_id`` (viser's web client; ``path`` '' is the page).

    A session whose viewer is still starting gets the page at once: the client retries its WebSocket."""
    exists, port = _lookup(request.app, session_id)
    if not exists:
        raise HTTPException(404, f"no session {session_id!r}; create one with POST /api/sessions")
    if port is None and not _viewers_enabled(request.app):
        raise HTTPException(404, "this server runs without viewers (PANCAKE_VIEWER_ENABLED is off)")
    if path == "index.html":  # the page must load from its folder's URL to derive its WebSocket's
        query = f"?{request.url.query}" if request.url.query else ""
        return RedirectResponse(f"./{query}", status_code=307)
    file = client_file(path)
    if file is None:
        raise HTTPException(404, f"the viewer has no file {path!r}")
    return FileResponse(file, headers={"Cache-Control": "no-cache", "X-Content-Type-Options": "nosniff"})


@router.websocket("/viewer/{session_id}")
async def viewer_socket(websocket: WebSocket, session_id: str) -> None:
    """viser's WebSocket for session ``session_id``, proxied to its viewer on 127.0.0.1."""
    exists, port = _lookup(websocket.app, session_id)
    if port is None:
        await websocket.accept()
        if exists:
            await websocket.close(1013, "the viewer is starting; try again")
        else:
            await websocket.close(1008, "unknown session")
        return
    offered = [p for p in websocket.scope.get("subprotocols", []) if _TOKEN.fullmatch(p)]
    try:
        upstream = await connect(
            f"ws://127.0.0.1:{port}",
            subprotocols=offered or None,
            max_size=UPSTREAM_MAX_MESSAGE,
            max_queue=UPSTREAM_QUEUE,
            compression=None,
            open_timeout=UPSTREAM_OPEN_TIMEOUT,
            ping_interval=None,
        )
    except (OSError, TimeoutError, websockets.exceptions.WebSocketException) as exc:
        log.warning("viewer unreachable", extra={"session": session_id, "port": port, "error": str(exc)})
        await websocket.accept()
        await websocket.close(1013, "viewer unavailable; try again")
        return
    try:
        await websocket.accept(subprotocol=upstream.subprotocol)
        await _proxy(websocket, upstream)
    finally:
        await upstream.close()


def _sendable(code: int | None, default: int) -> int:
    """A close code that may go into a close frame (1005, 1006 and 1015 only describe a closing)."""
    if code == 1005:
        return 1000
    if code is not None and ((1000 <= code <= 1014 and code not in (1004, 1006)) or 3000 <= code <= 4999):
        return code
    return default


class _RateLimit:
    """A token bucket: ``rate`` per second, bursts of ``2 * rate``."""

    def __init__(self, rate: float):
        self.rate, self.tokens, self.at = rate, 2.0 * rate, time.monotonic()

    def allow(self) -> bool:
        now = time.monotonic()
        self.tokens = min(2.0 * self.rate, self.tokens + (now - self.at) * self.rate)
        self.at = now
        if self.tokens < 1.0:
            return False
        self.tokens -= 1.0
        return True


def _allowed(data: bytes) -> bool:
    """True when ``data`` is a viser client message of an allowed type (msgpack map with ``type``)."""
    try:
        message = msgpack.unpackb(data, raw=False)
    except (ValueError, msgpack.UnpackException):
        return False
    return isinstance(message, dict) and message.get("type") in CLIENT_MESSAGE_TYPES


async def _proxy(client: WebSocket, upstream: ClientConnection) -> None:
    """Move messages both ways until one side closes, then close the other with its code."""

    async def down() -> tuple[str, int, str]:
        try:
            async for data in upstream:
                if isinstance(data, bytes):
                    await client.send_bytes(data)
                else:
                    await client.send_text(data)
        except websockets.exceptions.ConnectionClosed:
            pass
        except Exception:  # the browser went away mid-send; its disconnect ends the other task
            return "client", 1001, ""
        return "upstream", _sendable(upstream.close_code, 1011), upstream.close_reason or ""

    async def up() -> tuple[str, int, str]:
        limit = _RateLimit(CLIENT_RATE)
        while True:
            message = await client.receive()
            if message["type"] == "websocket.disconnect":
                return "client", _sendable(message.get("code"), 1001), message.get("reason") or ""
            data = message.get("bytes")
            if data is None:
                continue  # viser's client speaks binary only; a text frame would break its reader
            if len(data) > CLIENT_MAX_MESSAGE:
                return "limit", 1009, f"message over {CLIENT_MAX_MESSAGE} bytes"
            if not limit.allow() or not _allowed(data):
                continue
            try:
                await upstream.send(data)
            except websockets.exceptions.ConnectionClosed:
                return "upstream", _sendable(upstream.close_code, 1011), upstream.close_reason or ""

    tasks = [asyncio.create_task(down()), asyncio.create_task(up())]
    done, pending = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    for task in pending:
        task.cancel()
    await asyncio.gather(*pending, return_exceptions=True)
    side, code, reason = next(iter(done)).result()
    reason = reason.encode()[:120].decode(errors="ignore")
    if side != "upstream":
        await upstream.close(code if side == "client" else 1000, reason if side == "client" else "")
    if side != "client":
        with contextlib.suppress(Exception):  # already closed by the browser
            await client.close(code, reason)
