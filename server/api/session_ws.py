"""The WebSocket of a game session, ``/ws/sessions/{id}``, speaking :mod:`server.protocol`.

The first message must be ``hello`` (anything else is answered ``hello_first``; a connection without
one after :data:`HELLO_TIMEOUT_S` is closed). A ``hello`` with
the session's token makes the connection the controller; a wrong token is refused with an
``not_authorised`` error and close code 1008 (policy violation); no token makes it a spectator,
which receives state, events, alerts and the outcome, and whose control messages are answered
``not_authorised``. While a controller is connected a second ``hello`` with the token is refused
(``controller_taken``, close code 1013 "try again later"): the seat stays with the player who has
it, and a player whose connection dropped gets it back by reconnecting with the token, resuming
the same session and episode. A connection that joins mid-episode first gets the episode's events,
alerts and outcome so far, after its ``welcome``.

Every bad message is answered by an ``error`` and the connection goes on: malformed JSON, an
unknown type, wrong field types, non-finite numbers, a zero quaternion, messages over
:data:`~server.protocol.MAX_MESSAGE_BYTES`, and messages beyond the per-connection rate limit (a
token bucket of ``ws_pose_rate_hz`` and ``ws_pose_burst``; dropped, with one ``rate_limited`` error
per second at most). A pose outside the kitchen's workspace is applied clamped into it and answered
``out_of_workspace`` (at most once per second).
"""

from __future__ import annotations

import asyncio
import contextlib
import time

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from server.protocol import (
    PROTOCOL_VERSION,
    Error,
    ErrorCode,
    Hello,
    Ping,
    Pong,
    Pose,
    ProtocolError,
    Reset,
    Welcome,
    dump_server_message,
    parse_client_message,
)
from server.sessions.manager import CLIENT_QUEUE, CLOSE, STEPPED_QUEUE_POSES, Session, viewer_url
from server.sessions.ratelimit import TokenBucket

router = APIRouter()

HELLO_TIMEOUT_S = 30.0
"""A connection that has not said ``hello`` this long after connecting is closed (policy)."""
CLOSE_POLICY = 1008
CLOSE_TRY_AGAIN = 1013
CLOSE_PROTOCOL = 1002


class _Connection:
    """One client's socket: every outgoing message passes its queue, so one task sends."""

    def __init__(self, websocket: WebSocket, session: Session | None) -> None:
        self.websocket = websocket
        self.session = session
        self.queue: asyncio.Queue[tuple[str, str]] = asyncio.Queue(CLIENT_QUEUE)
        self.metrics = websocket.app.state.metrics
        settings = websocket.app.state.settings
        self.bucket = TokenBucket(settings.ws_pose_rate_hz, settings.ws_pose_burst)
        self.workspace_warned_at = -float("inf")
        self.is_controller = False

    def reply(self, message) -> None:
        """Queue a message for this client only (the oldest queued message gives way if full)."""
        if self.queue.full():
            self.queue.get_nowait()
        self.queue.put_nowait((message.type, dump_server_message(message)))

    def error(self, code: ErrorCode, text: str, fatal: bool = False) -> None:
        self.reply(Error(code=code, message=text, fatal=fatal))

    async def send_now(self, message) -> None:
        """Send directly (only before the sender task runs)."""
        self.metrics.messages.labels("out", message.type).inc()
        await self.websocket.send_text(dump_server_message(message))

    async def refuse(self, code: ErrorCode, text: str, close_code: int) -> None:
        await self.send_now(Error(code=code, message=text, fatal=True))
        await self.websocket.close(code=close_code, reason=code.value)

    async def receive(self) -> str | bytes | None:
        """The next message's payload, or None once the client has gone."""
        message = await self.websocket.receive()
        if message["type"] == "websocket.disconnect":
            return None
        text = message.get("text")
        return text if text is not None else message.get("bytes") or b""

    def parse(self, raw: str | bytes):
        """The message, or None after answering a bad or rate-limited one."""
        if not self.bucket.take():
            self.metrics.messages.labels("in", "rate_limited").inc()
            if self.bucket.should_warn():
                self.error(
                    ErrorCode.RATE_LIMITED,
                    f"more than {self.bucket.rate:g} messages/s; extra messages are dropped "
                    "(the hand follows the latest accepted pose)",
                )
            return None
        try:
            message = parse_client_message(raw)
        except ProtocolError as exc:
            self.metrics.messages.labels("in", "invalid").inc()
            self.reply(exc.to_message())
            return None
        self.metrics.messages.labels("in", message.type).inc()
        return message

    async def send_loop(self) -> None:
        while True:
            kind, text = await self.queue.get()
            if kind == CLOSE:
                await self.websocket.close(code=1000, reason="session ended")
                return
            self.metrics.messages.labels("out", kind).inc()
            await self.websocket.send_text(text)


async def _hello(conn: _Connection) -> Hello | None:
    """The connection's ``hello`` (None when the client leaves or does not say it in time)."""
    deadline = asyncio.get_running_loop().time() + HELLO_TIMEOUT_S
    while True:
        try:
            async with asyncio.timeout_at(deadline):
                raw = await conn.receive()
        except TimeoutError:
            await conn.refuse(ErrorCode.HELLO_FIRST, f"no hello within {HELLO_TIMEOUT_S:g} s", CLOSE_POLICY)
            return None
        if raw is None:
            return None
        message = conn.parse(raw)
        if message is None:
            await _flush(conn)
            continue
        if isinstance(message, Hello):
            return message
        await conn.send_now(Error(code=ErrorCode.HELLO_FIRST, message="send hello first"))


async def _flush(conn: _Connection) -> None:
    while not conn.queue.empty():
        kind, text = conn.queue.get_nowait()
        conn.metrics.messages.labels("out", kind).inc()
        await conn.websocket.send_text(text)


def _handle(conn: _Connection, session: Session, message) -> None:
    if isinstance(message, Ping):
        conn.reply(Pong(client_time=message.client_time, server_time=time.time()))
        return
    if isinstance(message, Hello):
        conn.error(ErrorCode.INVALID, "hello was already received on this connection")
        return
    if not conn.is_controller:
        conn.error(
            ErrorCode.NOT_AUTHORISED, f"{message.type} needs the session's token (this is a spectator)"
        )
        return
    session.touch()
    if isinstance(message, Pose):
        if not session.in_workspace(message.position):
            now = time.monotonic()
            if now - conn.workspace_warned_at >= 1.0:
                conn.workspace_warned_at = now
                lo, hi = session.workspace
                conn.error(
                    ErrorCode.OUT_OF_WORKSPACE,
                    f"position {list(message.position)} is outside the workspace {list(lo)}..{list(hi)} m; "
                    "the hand's target is clamped into it",
                )
        if not session.submit_pose(message):
            conn.error(
                ErrorCode.RATE_LIMITED,
                f"pose {message.seq} refused: this stepped session already holds its next "
                f"{STEPPED_QUEUE_POSES} poses; send the next after the states catch up",
            )
    elif isinstance(message, Reset):
        session.control("reset", None)


async def _receive_loop(conn: _Connection, session: Session) -> None:
    while True:
        raw = await conn.receive()
        if raw is None:
            return
        message = conn.parse(raw)
        if message is not None:
            _handle(conn, session, message)


@router.websocket("/ws/sessions/{session_id}")
async def session_socket(websocket: WebSocket, session_id: str) -> None:
    """A game session's WebSocket (see the module docstring and :mod:`server.protocol`)."""
    await websocket.accept()
    session = websocket.app.state.sessions.get(session_id)
    conn = _Connection(websocket, session)
    if session is None:
        await conn.refuse(ErrorCode.SESSION_ENDED, f"no live session {session_id!r}", CLOSE_POLICY)
        return
    try:
        hello = await _hello(conn)
        if hello is None:
            return
        if hello.protocol_version != PROTOCOL_VERSION:
            await conn.refuse(
                ErrorCode.UNSUPPORTED_VERSION,
                f"protocol version {hello.protocol_version} is not spoken here; use {PROTOCOL_VERSION}",
                CLOSE_PROTOCOL,
            )
            return
        if hello.token is not None:
            if not session.check_token(hello.token):
                await conn.refuse(ErrorCode.NOT_AUTHORISED, "wrong token for this session", CLOSE_POLICY)
                return
            if session.controller is not None:
                await conn.refuse(
                    ErrorCode.CONTROLLER_TAKEN,
                    "another connection controls this session; connect without a token to watch",
                    CLOSE_TRY_AGAIN,
                )
                return
            conn.is_controller = True
            session.controller = conn
            session.touch()
        if session.ended:
            await conn.refuse(ErrorCode.SESSION_ENDED, "the session has ended", CLOSE_POLICY)
            return
        session.subscribe(conn.queue)  # the episode so far, then everything new, after the welcome
        await conn.send_now(
            Welcome(
                session_id=session.id,
                episode_id=session.episode_id,
                role="controller" if conn.is_controller else "spectator",
                state_rate_hz=websocket.app.state.settings.state_rate_hz,
                viewer_url=viewer_url(session.id),
            )
        )
        sender = asyncio.create_task(conn.send_loop())
        receiver = asyncio.create_task(_receive_loop(conn, session))
        done, pending = await asyncio.wait({sender, receiver}, return_when=asyncio.FIRST_COMPLETED)
        for task in pending:
            task.cancel()
        for task in (*done, *pending):
            with contextlib.suppress(asyncio.CancelledError, WebSocketDisconnect, RuntimeError):
                await task
    except WebSocketDisconnect:
        pass
    finally:
        session.subscribers.discard(conn.queue)
        if session.controller is conn:
            session.controller = None
