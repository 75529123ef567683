"""The session manager: creates game sessions, tracks their worker processes and ends them.

Each session runs in a worker process of its own (:func:`~server.sessions.worker.run_worker`). The
workers are forked by multiprocessing's ``forkserver``: a clean process started once, with the
worker's modules (pybullet, the kitchen, the store, the predictor) imported in it, so a worker
carries no copy of the server's threads or sockets (as with ``spawn``) yet starts in milliseconds
instead of re-importing everything for seconds (which under load delayed every new session). A thread
per session reads the worker's reports, so the event loop never blocks on a worker; reports are
handed to the loop, which fans them out to the session's WebSocket connections. When a worker's pipe
closes without a stop having been asked for, the worker has crashed: its episode is marked
``aborted`` in the store, its clients get a fatal ``session_ended`` error, and only that session
ends. Sessions with no controller message for ``session_idle_timeout_s`` end too.
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import json
import logging
import multiprocessing
import queue as queues
import secrets
import threading
import time
from dataclasses import dataclass, field
from typing import Any

from server.live_models import ModelRegistry
from server.metrics import Metrics
from server.protocol import Error, ErrorCode, Pose, dump_server_message
from server.sessions.channel import PoseSlot, Report
from server.sessions.live import segments_of
from server.sessions.worker import MAX_SEED, WorkerConfig, run_worker
from server.settings import Settings
from server.store import Store
from sim.config import default_config
from sim.episode import new_episode_id

log = logging.getLogger(__name__)

RETRY_AFTER_S = 30
"""What a create beyond the session limit tells the client to wait (s)."""
STOP_GRACE_S = 10.0
"""How long a worker may take to close its episode and exit after a stop before it is killed."""
START_TIMEOUT_S = 120.0
"""A worker that has not reported ready this long (s) after its session was created is given up."""
CLIENT_QUEUE = 256
"""Messages queued per connection; a client that falls this far behind loses the newest ones."""

REPLAYED = 200
"""A connection that joins mid-episode first gets up to this many of the episode's earlier messages."""
_KEPT = frozenset({"event", "alert", "outcome"})
"""Messages kept for late joiners (states are not: the next one supersedes them)."""

CLOSE = "close"
"""The kind of the last item a connection's queue gets: the session is over, close the socket."""

STEPPED_QUEUE_POSES = 600
"""Poses a ``stepped`` session holds for its next ticks (10 s at 60 Hz); more are refused."""

_CTX = multiprocessing.get_context("forkserver")
_WORKER_MODULES = ["server.sessions.worker"]
"""Imported once in the fork server, so every worker starts with them loaded."""


class SessionLimitError(RuntimeError):
    """The server runs ``max_sessions`` already; try again after ``retry_after_s``."""

    def __init__(self, limit: int, retry_after_s: int = RETRY_AFTER_S) -> None:
        super().__init__(f"the server runs its maximum of {limit} sessions; try again later")
        self.retry_after_s = retry_after_s


@dataclass(frozen=True)
class SessionSpec:
    """What a player asks for: a ``nickname``, ``consent`` to share the episodes, the input
    ``device``, the ``phase`` to play (both, pour or flip) and optionally the kitchen's ``seed``."""

    nickname: str
    consent: bool
    device: str
    phase: str
    seed: int | None = None
    pacing: str = "realtime"


@dataclass(eq=False)
class Session:
    """One live session as the server process sees it."""

    id: str
    token: str
    spec: SessionSpec
    episode_id: str
    seed: int
    slot: PoseSlot
    workspace: tuple[tuple[float, ...], tuple[float, ...]]
    process: Any = None
    conn: Any = None
    created_at: float = field(default_factory=time.time)
    last_activity: float = field(default_factory=time.monotonic)
    viewer_port: int | None = None
    stepped_poses: Any = None
    """A ``stepped`` session's queue of poses (one per tick, in order); None for real-time pacing."""
    ready: bool = False
    controller: object | None = None
    subscribers: set[asyncio.Queue] = field(default_factory=set)
    history: list[tuple[str, str]] = field(default_factory=list)
    stop_reason: str | None = None
    failure: str | None = None
    ended: bool = False
    exited: asyncio.Event = field(default_factory=asyncio.Event)
    _send_lock: threading.Lock = field(default_factory=threading.Lock)

    @property
    def worker_pid(self) -> int | None:
        """The worker process's pid (for operators and tests; never sent to clients)."""
        return None if self.process is None else self.process.pid

    def check_token(self, token: str) -> bool:
        """Whether ``token`` is this session's control token (constant-time compare)."""
        return hmac.compare_digest(token.encode(), self.token.encode())

    def touch(self) -> None:
        """A controller message arrived: the session is not idle."""
        self.last_activity = time.monotonic()

    def submit_pose(self, pose: Pose) -> bool:
        """Make ``pose`` the hand's target: latest pose wins (nothing queues), or, in a ``stepped``
        session, the next tick's command in order. False when a stepped session's queue is full."""
        if self.stepped_poses is None:
            self.slot.write(
                pose.seq, time.monotonic(), pose.position, pose.quaternion, pose.grip, pose.fingers
            )
            return True
        try:
            self.stepped_poses.put_nowait((pose.seq, pose.position, pose.quaternion, pose.grip, pose.fingers))
        except queues.Full:
            return False
        return True

    def in_workspace(self, position: tuple[float, float, float]) -> bool:
        lo, hi = self.workspace
        return all(a <= v <= b for v, a, b in zip(position, lo, hi, strict=True))

    def control(self, kind: str, payload: Any = None) -> None:
        """Send a control message to the worker (ignored once the worker is gone)."""
        with self._send_lock, contextlib.suppress(OSError):
            self.conn.send((kind, payload))

    def broadcast(self, kind: str, text: str, must_arrive: bool = False) -> None:
        """Queue a server message (JSON text of ``kind``) for every connection.

        A stalled client whose queue is full misses the message (the next state supersedes it),
        unless it ``must_arrive``: then the oldest queued message makes room for it.
        """
        for queue in self.subscribers:
            if queue.full():
                if not must_arrive:
                    continue
                queue.get_nowait()
            queue.put_nowait((kind, text))

    def subscribe(self, queue: asyncio.Queue) -> None:
        """Add a connection's queue: it gets the episode's events, alerts and outcome so far (the
        newest :data:`REPLAYED` of them), then everything broadcast from now on."""
        for item in self.history[-REPLAYED:]:
            if not queue.full():
                queue.put_nowait(item)
        self.subscribers.add(queue)

    def public(self) -> dict[str, Any]:
        """What spectators may know of the session (no token)."""
        return {
            "session_id": self.id,
            "nickname": self.spec.nickname,
            "device": self.spec.device,
            "phase": self.spec.phase,
            "pacing": self.spec.pacing,
            "episode_id": self.episode_id,
            "created_at": self.created_at,
            "controlled": self.controller is not None,
            "spectators": max(0, len(self.subscribers) - (self.controller is not None)),
            "viewer_url": viewer_url(self.id),
            "ws_url": ws_url(self.id),
        }


def new_control_token() -> str:
    """A fresh control token: 256 random bits as 64 hex digits.

    Hex, not ``token_urlsafe``: one url-safe token in 64 starts with ``-``, and a bridge given it as
    ``--token -x...`` reads it as an option and stops ("expected one argument")."""
    return secrets.token_hex(32)


def viewer_url(session_id: str) -> str:
    """The session's viewer page, relative to the app."""
    return f"/viewer/{session_id}/"


def ws_url(session_id: str) -> str:
    """The session's WebSocket, relative to the app."""
    return f"/ws/sessions/{session_id}"


class SessionManager:
    """Creates, lists and ends the sessions of one server process (see the module docstring)."""

    def __init__(self, settings: Settings, store: Store, metrics: Metrics, models: ModelRegistry) -> None:
        self.settings = settings
        self.store = store
        self.metrics = metrics
        self.models = models
        self._without_model: set[str] = set()
        self._sessions: dict[str, Session] = {}
        self._loop: asyncio.AbstractEventLoop | None = None
        self._reaper: asyncio.Task | None = None

    # --- life cycle ----------------------------------------------------------------------------

    async def start(self) -> None:
        """Start the idle reaper (call from the app's lifespan)."""
        self._loop = asyncio.get_running_loop()
        self._reaper = asyncio.create_task(self._reap_idle())
        # The fork server starts with the first session (which waits for its imports): a server
        # that never hosts a session, as in most tests, never pays for them.
        _CTX.set_forkserver_preload(_WORKER_MODULES)

    async def stop(self) -> None:
        """End every session and wait for the workers to exit."""
        if self._reaper is not None:
            self._reaper.cancel()
        sessions = list(self._sessions.values())
        for session in sessions:
            self.end(session.id, "the server is shutting down")
        for session in sessions:
            try:
                await asyncio.wait_for(session.exited.wait(), STOP_GRACE_S + 5.0)
            except TimeoutError:
                log.error("session %s: worker did not exit", session.id)

    # --- sessions ------------------------------------------------------------------------------

    async def create(self, spec: SessionSpec) -> Session:
        """Start a session and its worker; raises :class:`SessionLimitError` at ``max_sessions``."""
        if self._loop is None:
            raise RuntimeError("SessionManager.start() has not run")
        if len(self._sessions) >= self.settings.max_sessions:
            raise SessionLimitError(self.settings.max_sessions)
        scene = default_config(spec.phase).scene
        session = Session(
            id=secrets.token_hex(8),
            token=new_control_token(),
            spec=spec,
            episode_id=new_episode_id(),
            seed=spec.seed if spec.seed is not None else secrets.randbelow(MAX_SEED),
            slot=PoseSlot(_CTX),
            stepped_poses=_CTX.Queue(STEPPED_QUEUE_POSES) if spec.pacing == "stepped" else None,
            workspace=(tuple(scene.workspace_lo), tuple(scene.workspace_hi)),
        )
        cfg = WorkerConfig(
            session_id=session.id,
            episode_id=session.episode_id,
            store_url=self.settings.store_url(),
            phase=spec.phase,
            seed=session.seed,
            player=spec.nickname,
            device=spec.device,
            consent=spec.consent,
            state_rate_hz=self.settings.state_rate_hz,
            steps_per_command=self.settings.session_steps_per_command,
            model_paths=self._model_paths(spec.phase),
            viewer_enabled=self.settings.viewer_enabled,
            fluid_threads=self.settings.session_fluid_threads,
        )
        parent_conn, child_conn = _CTX.Pipe(duplex=True)
        process = _CTX.Process(
            target=run_worker,
            args=(cfg, child_conn, session.slot, session.stepped_poses),
            name=f"session-{session.id}",
            daemon=True,
        )
        session.process, session.conn = process, parent_conn
        self._sessions[session.id] = session  # counted against the limit while it starts
        try:
            # In a thread: the first start waits for the fork server to finish its imports.
            await asyncio.to_thread(process.start)
        except BaseException:
            self._sessions.pop(session.id, None)
            parent_conn.close()
            raise
        finally:
            child_conn.close()  # so the parent sees EOF when the worker dies
        self.metrics.sessions.set(len(self._sessions))
        threading.Thread(
            target=self._read_reports, args=(session,), name=f"session-{session.id}", daemon=True
        ).start()
        log.info("session %s started (phase %s, worker pid %d)", session.id, spec.phase, process.pid)
        return session

    def _model_paths(self, phase: str) -> dict[str, str]:
        """The model file per segment of ``phase`` new sessions use; a segment without one runs
        without alerts (logged once per segment)."""
        paths = {}
        for segment in segments_of(phase):
            resolved = self.models.resolve(segment.value)
            if resolved is not None:
                paths[segment.value] = str(resolved.path)
                self._without_model.discard(segment.value)
            elif segment.value not in self._without_model:
                self._without_model.add(segment.value)
                log.warning(
                    "no %s model (store, model dir or packaged): sessions run without %s alerts",
                    segment.value,
                    segment.value,
                )
        return paths

    def get(self, session_id: str) -> Session | None:
        """The live session ``session_id``, or None."""
        session = self._sessions.get(session_id)
        return session if session is not None and not session.ended else None

    def list(self) -> list[Session]:
        """Live sessions, oldest first."""
        return [s for s in self._sessions.values() if not s.ended]

    def viewer_port(self, session_id: str) -> int | None:
        """The loopback port of the session's viewer (None: unknown session or no viewer yet)."""
        session = self.get(session_id)
        return None if session is None else session.viewer_port

    def end(self, session_id: str, reason: str) -> bool:
        """Ask the session's worker to close its episode and stop; False if there is no such session."""
        session = self.get(session_id)
        if session is None:
            return False
        if session.stop_reason is None:
            session.stop_reason = reason
            session.control("stop", reason)
            threading.Thread(target=self._kill_if_stuck, args=(session,), daemon=True).start()
            log.info("session %s ending: %s", session.id, reason)
        return True

    # --- worker reports ------------------------------------------------------------------------

    def _kill_if_stuck(self, session: Session) -> None:
        session.process.join(STOP_GRACE_S)
        if session.process.is_alive():
            log.error("session %s: worker ignored the stop; killing it", session.id)
            session.process.kill()

    def _read_reports(self, session: Session) -> None:
        """The session's reader thread: worker reports to the loop until the pipe closes."""
        while True:
            try:
                report = session.conn.recv()
            except (EOFError, OSError):
                break
            if not self._call_soon(self._on_report, session, report):
                return
        session.process.join(STOP_GRACE_S)
        code = session.process.exitcode
        if session.stop_reason is None:
            try:  # the dead worker's episode: aborted, with the frames it flushed
                self.store.recover_abandoned()
            except Exception:
                log.exception("session %s: could not mark its episode aborted", session.id)
        self._call_soon(self._on_exit, session, code)

    def _call_soon(self, callback, *args) -> bool:
        try:
            self._loop.call_soon_threadsafe(callback, *args)
        except RuntimeError:  # the loop has closed: the server is gone
            return False
        return True

    def _on_report(self, session: Session, report: Report) -> None:
        kind, payload = report
        if kind == "broadcast":
            message_type, text = payload
            if message_type == "alert":
                self.metrics.alerts.labels(json.loads(text)["segment"]).inc()
            if message_type in _KEPT:
                session.history.append((message_type, text))
            session.broadcast(message_type, text)
        elif kind == "stats":
            for lag in payload["tick_lag_s"]:
                self.metrics.tick_lag.observe(lag)
            for delay in payload["apply_s"]:
                self.metrics.pose_apply.observe(delay)
            if payload["playing"]:
                self.metrics.session_rtf.labels(session.id).set(payload["rtf"])
        elif kind == "episode":
            session.history = []
            session.episode_id = payload["episode_id"]
            session.seed = payload["seed"]
        elif kind == "ready":
            session.viewer_port = payload["viewer_port"]
            session.ready = True
            session.touch()  # idle time counts from when the player can play
        elif kind == "fatal":
            session.failure = str(payload)
        elif kind != "ended":
            log.error("session %s: unknown worker report %r", session.id, kind)

    def _on_exit(self, session: Session, exit_code: int | None) -> None:
        session.ended = True
        self._sessions.pop(session.id, None)
        self.metrics.sessions.set(len(self._sessions))
        with contextlib.suppress(KeyError):
            self.metrics.session_rtf.remove(session.id)
        if session.stop_reason is not None:
            reason = f"the session ended: {session.stop_reason}"
        else:
            reason = f"the session's worker process died (exit code {exit_code})"
            if session.failure:
                reason += f": {session.failure}"
            log.error("session %s: %s", session.id, reason)
        error = Error(code=ErrorCode.SESSION_ENDED, message=reason, fatal=True)
        session.broadcast("error", dump_server_message(error), must_arrive=True)
        session.broadcast(CLOSE, "", must_arrive=True)
        session.conn.close()
        if session.stepped_poses is not None:  # its worker is gone: release the queue's pipe and locks
            session.stepped_poses.close()
            session.stepped_poses.cancel_join_thread()
        session.exited.set()
        log.info("session %s ended (%s)", session.id, reason)

    async def _reap_idle(self) -> None:
        timeout = self.settings.session_idle_timeout_s
        period = min(1.0, timeout / 4)
        while True:
            await asyncio.sleep(period)
            now = time.monotonic()
            for session in self.list():
                if session.ready and now - session.last_activity > timeout:
                    self.end(session.id, f"no controller message for {timeout:g} s")
                elif not session.ready and now - session.last_activity > START_TIMEOUT_S:
                    self.end(session.id, f"its worker did not start in {START_TIMEOUT_S:g} s")
