"""The WebSocket client every bridge shares: hello, latest-wins pose stream, reconnect and resume.

A bridge's device side (a thread reading a Hydra, stdin, a UDP socket or a recording) writes
:class:`PoseSample` values into an :class:`InputSlot`, which keeps only the newest; the client
sends what is in the slot whenever it changed, at most ``max_rate_hz`` times a second, so a slow
socket or server never sees a backlog of stale poses (and websockets' small write buffer keeps the
kernel from queuing many either). Resets are counted, never dropped.

When the connection drops, the client reconnects with exponential backoff and sends ``hello`` with
the same token, which resumes control of the session. The server's ``error`` messages are printed;
a session that no longer exists or has ended stops the bridge with a clear message instead of
retrying for ever. The judged ``outcome`` of each episode is printed too.
"""

from __future__ import annotations

import asyncio
import contextlib
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TextIO
from urllib.parse import urlsplit, urlunsplit

import websockets
from pydantic import ValidationError
from websockets.asyncio.client import ClientConnection
from websockets.exceptions import ConnectionClosed, InvalidHandshake, InvalidStatus, InvalidURI

from server.bridges.errors import BridgeError
from server.protocol import (
    PROTOCOL_VERSION,
    Alert,
    DeviceKind,
    Error,
    ErrorCode,
    Hello,
    OutcomeMessage,
    Pose,
    Reset,
    Welcome,
    parse_server_message,
)

FATAL_CODES = frozenset({ErrorCode.NOT_AUTHORISED, ErrorCode.SESSION_ENDED, ErrorCode.UNSUPPORTED_VERSION})
"""Error codes after which reconnecting cannot help."""
CLOSE_POLICY = 1008
"""WebSocket close code of a refusal for good (wrong token, no such session); 1013 means retry later."""
WRITE_LIMIT_BYTES = 4096
"""websockets' send buffer high-water mark: above it ``send`` waits, so at most a few poses queue."""


class SessionGone(BridgeError):
    """The server refused the session for good (unknown, ended, or the token is not its own)."""


class _Refused(Exception):
    """The server refused this connection for now (e.g. the old connection still holds control)."""


@dataclass(frozen=True)
class PoseSample:
    """One input: hand target ``position`` (3,) m and ``quaternion`` (4,) wxyz in the world frame,
    ``grip`` in [0, 1] and optional ``fingers`` (index, middle, ring, thumb) in [0, 1]."""

    position: tuple[float, float, float]
    quaternion: tuple[float, float, float, float]
    grip: float
    fingers: tuple[float, float, float, float] | None = None


@dataclass(frozen=True)
class _Snapshot:
    version: int
    sample: PoseSample | None
    resets: int
    closed: bool


class InputSlot:
    """A thread-safe latest-value slot between a device thread and the client's event loop."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._taken_changed = threading.Condition(self._lock)
        self._sample: PoseSample | None = None
        self._version = 0
        self._taken = 0
        self._resets = 0
        self._closed = False
        self._loop: asyncio.AbstractEventLoop | None = None
        self._event: asyncio.Event | None = None
        self.connected = threading.Event()
        """Set once the first ``welcome`` arrived (a recording waits for it before it plays)."""

    def put(self, sample: PoseSample) -> int:
        """Replace the current sample (from any thread); returns its version."""
        with self._lock:
            self._sample = sample
            self._version += 1
            version = self._version
        self._notify()
        return version

    def wait_taken(self, version: int, timeout: float) -> bool:
        """Wait until the sender has taken sample ``version`` (or a newer one); False on timeout."""
        with self._taken_changed:
            return self._taken_changed.wait_for(lambda: self._taken >= version, timeout=timeout)

    def request_reset(self) -> None:
        """Ask for one ``reset`` message (from any thread)."""
        with self._lock:
            self._resets += 1
        self._notify()

    def close(self) -> None:
        """The source has ended: the client sends what is left and finishes."""
        with self._lock:
            self._closed = True
        self._notify()

    @property
    def closed(self) -> bool:
        with self._lock:
            return self._closed

    def _notify(self) -> None:
        with self._lock:
            loop, event = self._loop, self._event
        if loop is not None and event is not None:
            with contextlib.suppress(RuntimeError):  # a closed loop: nobody is waiting any more
                loop.call_soon_threadsafe(event.set)

    def bind(self, loop: asyncio.AbstractEventLoop) -> None:
        with self._lock:
            self._loop, self._event = loop, asyncio.Event()

    def take(self) -> _Snapshot:
        """The current state; pending resets are handed over (and so cleared)."""
        with self._lock:
            snap = _Snapshot(self._version, self._sample, self._resets, self._closed)
            self._resets = 0
            self._taken = self._version
            self._taken_changed.notify_all()
            if self._event is not None:
                self._event.clear()
            return snap

    def give_back_resets(self, count: int) -> None:
        """Resets taken but not sent (the connection dropped first) are sent after reconnecting."""
        with self._lock:
            self._resets += count

    async def changed(self) -> None:
        assert self._event is not None, "bind() the slot to the running loop first"
        await self._event.wait()


@dataclass(frozen=True)
class ClientConfig:
    """Where and how to connect. ``server`` is the server's base URL (http, https, ws or wss);
    times in s."""

    server: str
    session_id: str
    token: str
    device: DeviceKind
    max_rate_hz: float = 200.0  # under the server's default per-connection limit of 240 messages/s
    backoff_initial_s: float = 0.5
    backoff_max_s: float = 10.0
    open_timeout_s: float = 5.0
    outcome_wait_s: float = 0.0  # after the source ended, wait this long for the episode's outcome

    def __post_init__(self) -> None:
        if not self.session_id or not self.token:
            raise ValueError("a session id and its control token are needed (from POST /api/sessions)")
        for name in ("max_rate_hz", "backoff_initial_s", "backoff_max_s", "open_timeout_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: must be > 0, got {getattr(self, name)!r}")
        if self.outcome_wait_s < 0:
            raise ValueError(f"outcome_wait_s: must be >= 0, got {self.outcome_wait_s!r}")
        session_ws_url(self.server, self.session_id)  # a bad URL fails here, not at the first connect

    @property
    def ws_url(self) -> str:
        return session_ws_url(self.server, self.session_id)


def session_ws_url(server: str, session_id: str) -> str:
    """``ws[s]://host:port/ws/sessions/{session_id}`` from the server's base URL."""
    parts = urlsplit(server if "://" in server else f"http://{server}")
    scheme = {"http": "ws", "https": "wss", "ws": "ws", "wss": "wss"}.get(parts.scheme)
    if scheme is None or not parts.netloc:
        raise BridgeError(f"--server {server!r}: expected a URL such as http://127.0.0.1:8000")
    path = parts.path.rstrip("/") + f"/ws/sessions/{session_id}"
    return urlunsplit((scheme, parts.netloc, path, "", ""))


@dataclass
class ClientStats:
    """What the client did: poses sent, samples overwritten before they could be sent, resets
    sent, connections made and samples the protocol refused."""

    sent: int = 0
    overwritten: int = 0
    resets: int = 0
    connections: int = 0
    invalid: int = 0
    outcomes: list[OutcomeMessage] = field(default_factory=list)


def describe_outcome(outcome: OutcomeMessage) -> str:
    results = ", ".join(f"{phase}: {result}" for phase, result in outcome.results.items()) or "no phase"
    reason = f" ({outcome.reason})" if outcome.reason else ""
    return f"episode {outcome.episode_id} {outcome.status}: {outcome.outcome} [{results}] score {outcome.score}{reason}"


class BridgeClient:
    """Streams an :class:`InputSlot` into a game session until the slot closes or ``stop`` is set.

    ``on_message`` sees every parsed server message (states, events, alerts, ...); ``out`` gets the
    client's human-readable lines (connections, server errors, alerts, outcomes).
    """

    def __init__(
        self,
        config: ClientConfig,
        slot: InputSlot,
        out: TextIO | None = None,
        on_message: Callable[[object], None] | None = None,
    ) -> None:
        self.config = config
        self.slot = slot
        self.out = out or sys.stderr
        self.on_message = on_message
        self.stats = ClientStats()
        self._seq = 0
        self._was_up = False
        self._outcome_event: asyncio.Event | None = None

    def _say(self, text: str) -> None:
        print(f"bridge: {text}", file=self.out, flush=True)

    async def run(self, stop: asyncio.Event | None = None) -> ClientStats:
        """Connect, stream, reconnect; returns the stats when the source has ended (and the
        outcome wait is over) or ``stop`` was set. :class:`SessionGone` when the server refuses
        the session for good."""
        stop = stop or asyncio.Event()
        self.slot.bind(asyncio.get_running_loop())
        self._outcome_event = asyncio.Event()
        backoff = self.config.backoff_initial_s
        while not stop.is_set():
            try:
                await self._connection(stop)
                return self.stats
            except SessionGone:
                raise
            except (OSError, TimeoutError, ConnectionClosed, InvalidHandshake, _Refused) as exc:
                if stop.is_set():
                    break
                if self._was_up:  # it had worked: start the backoff over
                    backoff = self.config.backoff_initial_s
                self._say(
                    f"connection to {self.config.ws_url} lost or refused ({_why(exc)}); retrying in {backoff:.1f} s"
                )
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(stop.wait(), timeout=backoff)
            backoff = min(backoff * 2.0, self.config.backoff_max_s)
        return self.stats

    async def _connection(self, stop: asyncio.Event) -> None:
        self._was_up = False
        try:
            ws = await websockets.connect(
                self.config.ws_url,
                open_timeout=self.config.open_timeout_s,
                write_limit=WRITE_LIMIT_BYTES,
                close_timeout=1.0,
            )
        except InvalidStatus as exc:
            status = exc.response.status_code
            if status in (403, 404, 410):
                raise SessionGone(
                    f"the server answered HTTP {status} for session {self.config.session_id}: it does not "
                    "know this session (a restarted server may have lost it). Create a new session "
                    "(POST /api/sessions) and start the bridge with its id and token"
                ) from None
            raise
        except InvalidURI as exc:
            raise BridgeError(f"bad server URL {self.config.ws_url}: {exc}") from None
        async with ws:
            await self._hello(ws)
            self._was_up = True
            self.slot.connected.set()
            receiver = asyncio.create_task(self._receive(ws))
            sender = asyncio.create_task(self._send(ws))
            stopper = asyncio.create_task(stop.wait())
            try:
                done, _ = await asyncio.wait({receiver, sender, stopper}, return_when=asyncio.FIRST_COMPLETED)
            finally:
                for task in (receiver, sender, stopper):
                    task.cancel()
                await asyncio.gather(receiver, sender, stopper, return_exceptions=True)
            for task in done:
                if task is not stopper and task.exception() is not None:
                    raise task.exception()
            if receiver in done:
                raise ConnectionClosed(ws.close_rcvd, ws.close_sent)

    async def _hello(self, ws: ClientConnection) -> None:
        hello = Hello(protocol_version=PROTOCOL_VERSION, device=self.config.device, token=self.config.token)
        with contextlib.suppress(ConnectionClosed):
            # a server may refuse (an unknown session) before it reads hello: its error is still queued
            await ws.send(hello.model_dump_json())
        try:
            raw = await asyncio.wait_for(ws.recv(), timeout=self.config.open_timeout_s)
            message = parse_server_message(raw)
        except ConnectionClosed as exc:
            self._refused_by_close(exc)
            raise
        except ValidationError as exc:
            raise BridgeError(f"the server's answer to hello is not a protocol message: {exc}") from None
        if isinstance(message, Error):
            self._server_error(message, answering_hello=True)
            raise _Refused(f"[{message.code.value}] {message.message}")
        if not isinstance(message, Welcome):
            raise BridgeError(f"the server answered hello with {message.type!r}, expected 'welcome'")
        if message.role != "controller":
            raise SessionGone(
                f"the server made this connection a {message.role}, not the controller: check the token "
                f"of session {self.config.session_id}"
            )
        self.stats.connections += 1
        verb = "connected to" if self.stats.connections == 1 else "resumed"
        self._say(
            f"{verb} session {message.session_id}, episode {message.episode_id} (viewer: {message.viewer_url})"
        )

    def _refused_by_close(self, exc: ConnectionClosed) -> None:
        close = exc.rcvd
        if close is not None and (close.code == CLOSE_POLICY or 4000 <= close.code < 5000):
            raise SessionGone(
                f"the server closed the connection to session {self.config.session_id} "
                f"(code {close.code}: {close.reason or 'no reason given'}); create a new session "
                "(POST /api/sessions) if it has ended or was lost"
            ) from None

    def _server_error(self, error: Error, answering_hello: bool = False) -> None:
        """Print a server error; raise :class:`SessionGone` when reconnecting cannot help."""
        self._say(f"server error [{error.code.value}]: {error.message}")
        if error.code is ErrorCode.CONTROLLER_TAKEN:
            return  # the seat frees when the old connection times out: retry
        if error.code in FATAL_CODES or error.fatal:
            hint = ""
            if error.code is ErrorCode.SESSION_ENDED:
                lost = " (a restarted server has lost its live sessions)" if answering_hello else ""
                hint = f"{lost}; create a new session (POST /api/sessions) and start the bridge with its id and token"
            raise SessionGone(
                f"session {self.config.session_id} refused: [{error.code.value}] {error.message}{hint}"
            )

    async def _receive(self, ws: ClientConnection) -> None:
        try:
            async for raw in ws:
                try:
                    message = parse_server_message(raw)
                except ValidationError:
                    self._say(f"ignored a message the protocol does not know: {str(raw)[:120]}")
                    continue
                if isinstance(message, Error):
                    self._server_error(message)
                elif isinstance(message, OutcomeMessage):
                    self.stats.outcomes.append(message)
                    self._say("outcome: " + describe_outcome(message))
                    assert self._outcome_event is not None
                    self._outcome_event.set()
                elif isinstance(message, Alert):
                    self._say(
                        f"alert: the {message.segment} is predicted to fail (score {message.score:.2f})"
                    )
                if self.on_message is not None:
                    self.on_message(message)
        except ConnectionClosed as exc:
            self._refused_by_close(exc)
            raise

    def _pose(self, sample: PoseSample) -> Pose | None:
        try:
            pose = Pose(
                seq=self._seq,
                client_time=time.monotonic(),
                position=sample.position,
                quaternion=sample.quaternion,
                grip=sample.grip,
                fingers=sample.fingers,
            )
        except ValidationError as exc:
            self.stats.invalid += 1
            if self.stats.invalid == 1 or self.stats.invalid % 100 == 0:
                self._say(f"skipped an invalid pose ({self.stats.invalid} so far): {exc.errors()[0]['msg']}")
            return None
        self._seq += 1
        return pose

    async def _send(self, ws: ClientConnection) -> None:
        interval = 1.0 / self.config.max_rate_hz
        sent_version = -1  # after a reconnect the newest pose is sent again at once
        next_at = 0.0
        while True:
            snap = self.slot.take()
            if snap.resets:
                try:
                    for _ in range(snap.resets):
                        await ws.send(Reset().model_dump_json())
                except ConnectionClosed:
                    self.slot.give_back_resets(snap.resets)
                    raise
                self.stats.resets += snap.resets
            if snap.sample is not None and snap.version != sent_version:
                if sent_version >= 0:
                    self.stats.overwritten += snap.version - sent_version - 1
                sent_version = snap.version
                pose = self._pose(snap.sample)
                if pose is not None:
                    await ws.send(pose.model_dump_json())
                    self.stats.sent += 1
                now = time.monotonic()
                next_at = max(next_at + interval, now)
                await asyncio.sleep(next_at - now)
                continue
            if snap.closed:
                await self._await_outcome()
                return
            await self.slot.changed()

    async def _await_outcome(self) -> None:
        wait = self.config.outcome_wait_s
        assert self._outcome_event is not None
        if wait <= 0 or self._outcome_event.is_set():
            return
        try:
            await asyncio.wait_for(self._outcome_event.wait(), timeout=wait)
        except TimeoutError:
            self._say(f"the input ended; no outcome arrived within {wait:.0f} s")


def _why(exc: BaseException) -> str:
    if isinstance(exc, ConnectionClosed):
        return f"closed, code {exc.rcvd.code}" if exc.rcvd is not None else "closed"
    return f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__


def run_bridge(
    config: ClientConfig,
    slot: InputSlot,
    out: TextIO | None = None,
    on_message: Callable[[object], None] | None = None,
    stop_when: threading.Event | None = None,
) -> ClientStats:
    """Run a :class:`BridgeClient` to its end on a fresh event loop (blocking).

    In the main thread, SIGINT (Ctrl-C) and SIGTERM stop it cleanly: the client closes the
    connection and returns, so the caller's ``finally`` blocks (restoring a device) still run.
    ``stop_when`` set from any thread stops it the same way.
    """

    async def main() -> ClientStats:
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        previous = {}
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                previous[sig] = signal.signal(sig, lambda *_: loop.call_soon_threadsafe(stop.set))

        async def watch() -> None:
            while stop_when is not None and not stop_when.is_set():
                await asyncio.sleep(0.05)
            stop.set()

        watcher = asyncio.create_task(watch()) if stop_when is not None else None
        try:
            return await BridgeClient(config, slot, out, on_message).run(stop)
        finally:
            if watcher is not None:
                watcher.cancel()
            for sig, handler in previous.items():
                signal.signal(sig, handler)

    return asyncio.run(main())
