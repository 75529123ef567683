"""The replay bridge: a recorded episode's commands streamed in real time, as a device would.

The recording is the frame table of a stored episode (by id, from the store) or of an exported
Parquet bundle (``pancake episodes export``): each frame's commanded target (``target_pos``,
``target_quat``) and ``grip``, each sent when the session's simulated time (:class:`SessionClock`,
from its state messages) reaches the time the command was applied when recorded, or by the wall
clock after the connection. Paced by the session, a replay into a session created just before it
starts with the episode and feeds each 60 Hz tick the command it had; a session whose episode is
already under way is joined where it is. The recorded finger closures are the hand's measured
state, not commands, so they are not sent (the grip drives the fingers as it did when recorded).
Played into a session of the same phase and seed, the physics judges the episode again: for demos,
load tests and bug reports.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from server.bridges.client import InputSlot, PoseSample
from server.bridges.errors import BridgeError
from server.export import ExportFormatError, read_parquet_export
from server.protocol import State
from server.store import EpisodeNotFoundError, Store, StoredEpisode
from sim.episode import EpisodeMeta, frame_arrays

POLL_S = 0.002
"""s between looks at the clock while a frame waits for its time (well under a 60 Hz frame)."""


@dataclass(frozen=True)
class Recording:
    """The commands of one episode: times ``t`` (n,) s from the first frame, ``positions`` (n, 3)
    m, ``quaternions`` (n, 4) wxyz and ``grip`` (n,), with the episode's metadata."""

    meta: EpisodeMeta
    t: np.ndarray
    positions: np.ndarray
    quaternions: np.ndarray
    grip: np.ndarray

    @classmethod
    def from_episode(cls, episode: StoredEpisode) -> Recording:
        """The commands of a recorded episode. Frame 0 is the scene at reset (its target is the
        hand's start); frame ``k + 1`` holds the command applied from ``t[k]`` to ``t[k + 1]``, so
        command ``k`` is due at ``t[k] - t[0]``."""
        if episode.frames.num_rows < 2:
            raise BridgeError(
                f"episode {episode.meta.episode_id} has no commands to replay (fewer than 2 frames)"
            )
        cols = frame_arrays(episode.frames)
        return cls(
            meta=episode.meta,
            t=cols["t"][:-1] - cols["t"][0],
            positions=cols["target_pos"][1:],
            quaternions=cols["target_quat"][1:],
            grip=np.clip(cols["grip"][1:], 0.0, 1.0),
        )

    def sample(self, i: int) -> PoseSample:
        p, q = self.positions[i], self.quaternions[i]
        return PoseSample(
            position=(float(p[0]), float(p[1]), float(p[2])),
            quaternion=(float(q[0]), float(q[1]), float(q[2]), float(q[3])),
            grip=float(self.grip[i]),
        )

    @property
    def duration(self) -> float:
        return float(self.t[-1])


def load_recording(episode: str, store_url: str, episode_id: str | None = None) -> Recording:
    """The recording named by ``episode``: an exported Parquet file (``episode_id`` picks one of
    several in it) or an episode id in the store at ``store_url``."""
    path = Path(episode)
    if path.suffix == ".parquet" or path.is_file():
        try:
            episodes = read_parquet_export(path)
        except ExportFormatError as exc:
            raise BridgeError(str(exc)) from None
        ids = [e.meta.episode_id for e in episodes]
        if episode_id is not None:
            if episode_id not in ids:
                raise BridgeError(f"{path} holds no episode {episode_id}; it holds {', '.join(ids)}")
            return Recording.from_episode(episodes[ids.index(episode_id)])
        if len(episodes) != 1:
            raise BridgeError(
                f"{path} holds {len(episodes)} episodes; pick one with --episode-id ({', '.join(ids)})"
            )
        return Recording.from_episode(episodes[0])
    store = Store.open(store_url)
    try:
        return Recording.from_episode(store.load_episode(episode))
    except EpisodeNotFoundError:
        raise BridgeError(
            f"no episode {episode!r} in the store {store_url}; list them with 'pancake episodes list', "
            "or give an exported .parquet file"
        ) from None
    finally:
        store.close()


class SessionClock:
    """The session's simulated time (s) as its ``state`` messages tell it.

    Between two states the estimate runs on with the wall clock, but never more than ``max_lead_s``
    past the last state's ``t``: a session that runs slower than real time (a loaded machine) slows
    the replay with it, so no recorded command is skipped. None until the first state arrives.
    """

    def __init__(self, max_lead_s: float = 1.0 / 30.0, clock=time.monotonic) -> None:
        self.max_lead_s = max_lead_s
        self._clock = clock
        self._lock = threading.Lock()
        self._t: float | None = None
        self._at = 0.0
        self.changed = threading.Event()
        """Set on every state, so a waiting replay sends its command without polling delay."""

    def on_message(self, message: object) -> None:
        """Take a server message (others than ``state`` are ignored)."""
        if isinstance(message, State):
            with self._lock:
                self._t, self._at = message.t, self._clock()
            self.changed.set()

    def __call__(self) -> float | None:
        with self._lock:
            if self._t is None:
                return None
            return self._t + min(self._clock() - self._at, self.max_lead_s)


class ReplaySource:
    """Plays a :class:`Recording` into ``slot`` in a thread: after the connection, frame ``i`` goes
    out when ``clock`` has advanced ``t[i] / speed`` s from its value at the start; the slot closes
    after the last frame. ``clock`` is the wall clock by default, or a :class:`SessionClock`
    (a clock that returns None is waited for); ``wake``, set when the clock has news, cuts the wait
    short. With ``align_within_s``, a clock first seen at most that far from 0 (an episode that has
    just begun) counts from 0, so command ``i`` is due at ``t[i]`` exactly, and those already due go
    out at once (the newest wins). ``lossless`` waits after each frame until the client has taken it,
    so none is replaced by the next: for a ``stepped`` session, where every pose is one tick."""

    def __init__(
        self,
        recording: Recording,
        slot: InputSlot,
        speed: float = 1.0,
        clock: Callable[[], float | None] = time.monotonic,
        wake: threading.Event | None = None,
        align_within_s: float | None = None,
        lossless: bool = False,
    ) -> None:
        if not speed > 0:
            raise ValueError(f"speed: must be > 0, got {speed!r}")
        self.recording = recording
        self.slot = slot
        self.speed = speed
        self._clock = clock
        self._stop = threading.Event()
        self._wake = wake or threading.Event()
        self.played = 0
        self.align_within_s = align_within_s
        self.lossless = lossless
        self.joined_at: float | None = None
        """The clock's value when the replay first saw it run (s)."""
        self._thread = threading.Thread(target=self._run, name="replay", daemon=True)

    def start(self) -> ReplaySource:
        self._thread.start()
        return self

    def _wait_until(self, deadline: float | None) -> bool:
        """Wait until the clock reaches ``deadline`` (None: until it runs at all); False if stopped."""
        while not self._stop.is_set():
            now = self._clock()
            if now is not None and (deadline is None or now >= deadline):
                return True
            wait = POLL_S if now is None or deadline is None else min(POLL_S, deadline - now)
            self._wake.wait(wait)
            self._wake.clear()
        return False

    def _run(self) -> None:
        try:
            while not self.slot.connected.wait(timeout=0.1):
                if self._stop.is_set():
                    return
            if not self._wait_until(None):
                return
            self.joined_at = start = self._clock()
            if self.align_within_s is not None and start <= self.align_within_s:
                start = 0.0  # the episode began just now: play its commands on its own ticks
            for i, t in enumerate(self.recording.t):
                if not self._wait_until(start + t / self.speed):
                    return
                version = self.slot.put(self.recording.sample(i))
                while self.lossless and not self.slot.wait_taken(version, POLL_S * 50):
                    if self._stop.is_set():
                        return
                self.played += 1
        finally:
            self.slot.close()

    def finish(self) -> None:
        """Stop playing (from any thread, without waiting): the slot closes, the client ends."""
        self._stop.set()
        self._wake.set()

    def stop(self) -> None:
        self.finish()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
