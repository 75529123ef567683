"""A session's worker process: its kitchen stepped in real time, recorded, scored live and streamed.

The process (spawned, one per session) owns a :class:`~sim.kitchen.Kitchen`, a
:class:`~sim.recorder.Recorder` writing to the store (opened here from its URL), the
:class:`~server.sessions.live.LivePredictor` and, when enabled, the session's viewer. Every command
tick (``steps_per_command`` physics steps of 1/240 s: 1/60 s by default) it takes the newest pose
from the :class:`~server.sessions.channel.PoseSlot` (ticks phase-locked to the poses' arrival by
:class:`~server.sessions.pacing.PhaseLock`), steps the kitchen, and reports to the server:
state messages at ``state_rate_hz``, events as they happen, alerts, and the judged outcome when the
episode ends. Ticks are paced to the wall clock; a tick that runs late is caught up only within
:data:`MAX_CATCH_UP_S`, beyond that the session runs slower than real time (``rtf`` < 1 in its
stats) instead of bursting to catch up.

An episode ends when the task is done (:class:`~server.sessions.messages.TaskSteps`, after
:data:`SETTLE_S` for the scene to come to rest), when the kitchen ends it (time up, or a physics
blow-up: status ``aborted`` with the reason) or on a reset (``aborted`` if unfinished). The session
then waits for a reset. A consenting player's episodes join the dataset :data:`CONTRIBUTED_DATASET`
when they end.
"""

from __future__ import annotations

import contextlib
import logging
import os
import queue
import secrets
import signal
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from multiprocessing.queues import Queue

from fluid import backend as fluid_backend
from server.protocol import dump_server_message
from server.sessions.channel import PoseSlot, SlotPose
from server.sessions.live import LivePredictor, load_models
from server.sessions.messages import TaskSteps, event_message, outcome_message, state_message
from server.sessions.pacing import PhaseLock
from server.store import EpisodeWriter, Store
from sim.config import default_config
from sim.episode import EpisodeMeta, EpisodeStatus, Event, PhaseResult, new_episode_id
from sim.kitchen import Command, Kitchen
from sim.recorder import Recorder

log = logging.getLogger(__name__)

CONTRIBUTED_DATASET = "contributed"
"""The shared dataset that consenting players' episodes join."""
SETTLE_S = 1.0
"""Simulated seconds an episode runs on after the task is done, so the judge sees the scene at rest."""
MAX_CATCH_UP_S = 0.1
"""A tick later than this drops its debt: the session runs slower than real time, without a burst."""
STEPPED_WAIT_S = 0.05
"""s a stepped session waits for its next pose before it looks at its control messages again."""
STATS_INTERVAL_S = 1.0
"""Wall-clock seconds between stats reports."""
MAX_SEED = 2**31 - 1


@dataclass(frozen=True)
class WorkerConfig:
    """Everything a worker needs (picklable: it crosses the spawn)."""

    session_id: str
    episode_id: str
    store_url: str
    phase: str
    seed: int
    player: str
    device: str
    consent: bool
    state_rate_hz: float = 30.0
    steps_per_command: int = 4
    model_paths: dict[str, str] = field(default_factory=dict)
    viewer_enabled: bool = False
    fluid_threads: int = 1


class _SessionSink:
    """The store's writer, told by the worker how an episode it ends early is closed."""

    def __init__(self, writer: EpisodeWriter, kitchen: Kitchen) -> None:
        self.writer = writer
        self.kitchen = kitchen
        self.ending: tuple[EpisodeStatus, str] | None = None
        self.closed: tuple[EpisodeStatus, str | None] | None = None

    def begin(self, meta: EpisodeMeta) -> None:
        self.ending = self.closed = None
        self.writer.begin(meta)

    def append_frames(self, frames) -> None:
        self.writer.append_frames(frames)

    def append_events(self, events) -> None:
        self.writer.append_events(events)

    def finish(self, status: EpisodeStatus, results: Sequence[PhaseResult]) -> None:
        reason = None
        if self.ending is not None:
            status, reason = self.ending
        elif status is EpisodeStatus.ABORTED:
            reason = self.kitchen.state.abort_reason or "the physics aborted the episode"
        self.writer.finish(status, results, reason=reason)
        self.closed = (status, reason)


def _open_viewer(kitchen: Kitchen, enabled: bool):
    """The session's viewer on a free loopback port, or None when disabled (viser is then never loaded)."""
    if not enabled:
        return None
    from server.viewer import SessionViewer

    return SessionViewer(kitchen, host="127.0.0.1", port=0)


class WorkerSession:
    """The worker's state and loop (see the module docstring)."""

    def __init__(
        self, cfg: WorkerConfig, conn: Connection, slot: PoseSlot, stepped_poses: Queue | None = None
    ) -> None:
        self.cfg = cfg
        self.conn = conn
        self.slot = slot
        self.stepped_poses = stepped_poses
        self.store = Store.open(cfg.store_url, recover=False)
        self.kitchen = Kitchen(default_config(cfg.phase, steps_per_command=cfg.steps_per_command))
        # Flushes (compression and a commit, once a second) on the writer's thread, off the tick.
        self.writer = EpisodeWriter(self.store, background=True)
        self.sink = _SessionSink(self.writer, self.kitchen)
        self.recorder = Recorder(
            self.kitchen,
            self.sink,
            player=cfg.player,
            device=cfg.device,
            player_params={"session_id": cfg.session_id, "consent": cfg.consent},
        )
        self.live = LivePredictor(load_models(cfg.model_paths))
        self.steps = TaskSteps(self.kitchen.config.phase)
        self.viewer = None
        self.dt = self.kitchen.config.command_dt
        self.ticks_per_frame = 4 // cfg.steps_per_command
        self.ticks_per_state = max(1, round(1.0 / (self.dt * cfg.state_rate_hz)))
        self.running = True
        self.orphaned = False
        self.playing = False
        self.episode_id = cfg.episode_id
        self.command: Command | None = None
        self.last_seq: int | None = None
        self._slot_writes = 0
        self.phase = PhaseLock()
        self._tick = 0
        self._lags: list[float] = []
        self._applies: list[float] = []
        self._sim_time = 0.0

    # --- reporting -----------------------------------------------------------------------------

    def send(self, kind: str, payload) -> None:
        """Report to the server; once the server is gone, stop (after closing the episode)."""
        if self.orphaned:
            return
        try:
            self.conn.send((kind, payload))
        except OSError:  # BrokenPipeError and kin: the server process has died
            self._orphan()

    def _orphan(self) -> None:
        self.orphaned = True
        self.running = False
        log.warning("the server went away: closing the episode and exiting")

    def broadcast(self, message) -> None:
        self.send("broadcast", (message.type, dump_server_message(message)))

    def _broadcast_events(self, events: Sequence[Event]) -> None:
        for event in events:
            self.broadcast(event_message(event))
            if self.viewer is not None:
                self.viewer.label_event(event.kind.value, self.kitchen.state.hand_pos, event.t)

    def _broadcast_state(self) -> None:
        message = state_message(self.kitchen.state, self.steps.step, self.last_seq, self.live.score)
        self.broadcast(message)
        if self.viewer is not None:
            self.viewer.update(self.kitchen, self.kitchen.state)
            for segment, score in self.live.segment_scores().items():
                self.viewer.set_score(segment, score)

    # --- episodes ------------------------------------------------------------------------------

    def start_episode(self, episode_id: str, seed: int) -> None:
        state = self.recorder.reset(seed, episode_id=episode_id)
        self.episode_id = episode_id
        self.live.reset()
        self.steps.reset()
        self.command = Command(tuple(state.hand_pos.tolist()), tuple(state.hand_quat.tolist()), 0.0)
        self.playing = True
        self._tick = 0
        if self.viewer is None:
            self.viewer = _open_viewer(self.kitchen, self.cfg.viewer_enabled)
            self.send("ready", {"viewer_port": None if self.viewer is None else int(self.viewer.port)})
        else:
            self.viewer.reset(self.kitchen)
        self.send("episode", {"episode_id": episode_id, "seed": seed})
        events = self.kitchen.events
        self._sent_events = len(events)
        self._broadcast_events(events)
        self.live.on_frame(state.frame_index, state.t, state.hand_pos, state.hand_quat)
        self._broadcast_state()

    def end_episode(self, reason: str | None = None) -> None:
        """Close the episode: judged, recorded (``aborted`` with ``reason`` when given), announced."""
        if not self.playing:
            return
        if reason is not None:
            self.sink.ending = (EpisodeStatus.ABORTED, reason)
        results = self.recorder.finish()
        self.playing = False
        events = self.kitchen.events[self._sent_events :]
        self._sent_events += len(events)
        self._broadcast_events(events)
        status, why = self.sink.closed
        if self.cfg.consent:
            self.store.assign_dataset([self.episode_id], CONTRIBUTED_DATASET)
        self._broadcast_state()
        self.broadcast(outcome_message(self.episode_id, status.value, results, why))

    # --- the loop ------------------------------------------------------------------------------

    def handle_control(self) -> None:
        try:
            kind, payload = self.conn.recv()
        except (EOFError, OSError):
            self._orphan()
            self.end_episode(reason="the server went away")
            return
        if kind == "reset":
            self.end_episode(reason="reset by the player")
            seed = payload if payload is not None else secrets.randbelow(MAX_SEED)
            self.start_episode(new_episode_id(), seed)
        elif kind == "stop":
            self.end_episode(reason=str(payload))
            self.running = False
        else:
            raise ValueError(f"unknown control message {kind!r}")

    def _take_pose(self) -> None:
        if self.stepped_poses is not None:
            return  # a stepped session's command is set by its queue, one per tick
        pose: SlotPose | None = self.slot.read_newer(self._slot_writes)
        if pose is None:
            return
        self._slot_writes = pose.writes
        wait = time.monotonic() - pose.received_at
        self._applies.append(wait)
        self.phase.observe(wait)
        self.command = Command(pose.position, pose.quaternion, pose.grip, pose.fingers)
        self.last_seq = pose.seq

    def tick(self) -> None:
        """One command tick: newest pose in, kitchen stepped, frame scored, messages out."""
        self._take_pose()
        if not self.playing:
            return
        result = self.recorder.step(self.command)
        self._tick += 1
        self._sim_time += self.dt
        self._sent_events += len(result.events)
        self.steps.update(result.events)
        alerts = self.live.on_events(result.events)
        self._broadcast_events(result.events)
        s = result.state
        if self._tick % self.ticks_per_frame == 0:
            alerts += self.live.on_frame(s.frame_index, s.t, s.hand_pos, s.hand_quat)
        for alert in alerts:
            self.broadcast(alert)
            if self.viewer is not None:
                self.viewer.mark_alert(alert.segment, alert.position, alert.t)
        if result.done or (self.steps.done_at is not None and s.t >= self.steps.done_at + SETTLE_S):
            self.end_episode()
        elif self._tick % self.ticks_per_state == 0:
            self._broadcast_state()

    def _report_stats(self, wall: float) -> None:
        rtf = self._sim_time / wall if wall > 0 else 0.0
        self.send(
            "stats", {"tick_lag_s": self._lags, "apply_s": self._applies, "rtf": rtf, "playing": self.playing}
        )
        self._lags, self._applies, self._sim_time = [], [], 0.0

    def run_stepped(self) -> None:
        """A ``stepped`` session: one tick per pose, in the order they came, as fast as they come
        (never faster than the physics runs), so a replay feeds every tick the command it had."""
        self.start_episode(self.cfg.episode_id, self.cfg.seed)
        stats_from = time.monotonic()
        while self.running:
            if self.conn.poll():
                self.handle_control()
                continue
            try:
                seq, position, quaternion, grip, fingers = self.stepped_poses.get(timeout=STEPPED_WAIT_S)
            except queue.Empty:
                pass
            else:
                self.command = Command(position, quaternion, grip, fingers)
                self.last_seq = seq
                self.tick()
            if self.orphaned:
                self.end_episode(reason="the server went away")
            now = time.monotonic()
            if now - stats_from >= STATS_INTERVAL_S:
                self._report_stats(now - stats_from)
                stats_from = now

    def run(self) -> None:
        if self.stepped_poses is not None:
            self.run_stepped()
            return
        self.start_episode(self.cfg.episode_id, self.cfg.seed)
        deadline = time.monotonic()
        stats_from = deadline
        while self.running:
            now = time.monotonic()
            late = now - deadline
            self._lags.append(max(0.0, late))
            if late > MAX_CATCH_UP_S:
                deadline = now  # run slower than real time rather than burst
            self.tick()
            if self.orphaned:
                self.end_episode(reason="the server went away")
            deadline += self.dt - self.phase.shift()
            if now - stats_from >= STATS_INTERVAL_S:
                self._report_stats(now - stats_from)
                stats_from = now
            while self.running and (wait := deadline - time.monotonic()) > 0:
                if self.conn.poll(wait):
                    self.handle_control()
            if self.running and self.conn.poll():
                self.handle_control()

    def close(self) -> None:
        if self.viewer is not None:
            self.viewer.close()
        self.writer.close()
        self.kitchen.close()
        self.store.close()


def run_worker(
    cfg: WorkerConfig, conn: Connection, slot: PoseSlot, stepped_poses: Queue | None = None
) -> None:
    """The worker process's entry point: run the session until told to stop or the server is gone."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the server stops its workers itself on Ctrl-C
    logging.basicConfig(level=logging.INFO, format=f"%(levelname)s session {cfg.session_id}: %(message)s")
    logging.getLogger("alembic").setLevel(logging.WARNING)  # the store's migration check on open
    # Read when the batter's fluid world starts Taichi, which happens in this process, not the fork server.
    os.environ[fluid_backend.ENV_THREADS] = str(cfg.fluid_threads)
    session = None
    try:
        session = WorkerSession(cfg, conn, slot, stepped_poses)
        session.run()
        session.send("ended", "stopped")
    except BaseException as exc:
        log.exception("session worker failed")
        with contextlib.suppress(OSError):
            conn.send(("fatal", f"{type(exc).__name__}: {exc}"))
        raise SystemExit(1) from None
    finally:
        if session is not None:
            session.close()
