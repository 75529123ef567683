"""The store's :class:`~sim.episode.EpisodeSink`: writes an episode while it is played."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor

from server.store.engine import StoreError
from server.store.store import Store
from sim.episode import EpisodeMeta, EpisodeStatus, Event, Frame, PhaseResult, frames_to_table

DEFAULT_FLUSH_INTERVAL_S = 1.0
"""Wall-clock seconds between flushes: a killed process loses at most this much of its episode."""


class EpisodeWriter:
    """Buffers frames and events and flushes them to the store at least every ``flush_interval_s``.

    Each flush is one transaction that appends a compressed frame chunk, the new events and a
    heartbeat, so a process killed mid-episode leaves everything up to its last flush. Frames must
    arrive in order with consecutive ``frame_index`` starting at 0.

    ``background=True`` runs the periodic flushes on one writer thread (in order), so a real-time
    caller's loop never waits for compression and a database commit; a failed background flush is
    raised by the next call. :meth:`flush` and :meth:`finish` always wait until everything is written.
    Call :meth:`close` when done with a background writer.
    """

    def __init__(
        self,
        store: Store,
        flush_interval_s: float = DEFAULT_FLUSH_INTERVAL_S,
        clock: Callable[[], float] = time.monotonic,
        background: bool = False,
    ) -> None:
        if not flush_interval_s > 0:
            raise ValueError(f"flush_interval_s: must be > 0 s, got {flush_interval_s}")
        self.store = store
        self.flush_interval_s = flush_interval_s
        self._clock = clock
        self._pool = ThreadPoolExecutor(1, thread_name_prefix="episode-writer") if background else None
        self._pending: Future | None = None
        self._episode_id: str | None = None
        self._frames: list[Frame] = []
        self._events: list[Event] = []
        self._next_frame = 0
        self._next_event_seq = 0
        self._last_flush = 0.0

    @property
    def episode_id(self) -> str | None:
        """The id of the episode being written (None before :meth:`begin` or after :meth:`finish`)."""
        return self._episode_id

    def begin(self, meta: EpisodeMeta) -> None:
        if self._episode_id is not None:
            raise StoreError(f"episode {self._episode_id} is still open; finish it first")
        self.store.begin_episode(meta)
        self._episode_id = meta.episode_id
        self._frames, self._events = [], []
        self._next_frame = self._next_event_seq = 0
        self._last_flush = self._clock()

    def append_frames(self, frames: Sequence[Frame]) -> None:
        self._require_open()
        for frame in frames:
            if not isinstance(frame, Frame):
                raise TypeError(f"append_frames takes Frame records, got {type(frame).__name__}")
            if frame.frame_index != self._next_frame:
                raise ValueError(f"frame_index: expected {self._next_frame}, got {frame.frame_index}")
            self._next_frame += 1
        self._frames.extend(frames)
        self._flush_if_due()

    def append_events(self, events: Sequence[Event]) -> None:
        self._require_open()
        for event in events:
            if not isinstance(event, Event):
                raise TypeError(f"append_events takes Event records, got {type(event).__name__}")
        self._events.extend(events)
        self._flush_if_due()

    def flush(self) -> None:
        """Write everything buffered now (one transaction) and wait for earlier background flushes."""
        self._require_open()
        self._wait_pending()
        self._write(*self._take_batch())

    def close(self) -> None:
        """Stop the background writer thread (after the flushes it has queued)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)

    def finish(
        self, status: EpisodeStatus, results: Sequence[PhaseResult], reason: str | None = None
    ) -> None:
        self.flush()
        self.store.finish_episode(self._episode_id, status, results, reason=reason)
        self._episode_id = None

    def _flush_if_due(self) -> None:
        if self._clock() - self._last_flush < self.flush_interval_s:
            return
        if self._pool is None:
            self.flush()
            return
        if self._pending is not None and self._pending.done():
            self._wait_pending()  # raises what a background flush raised
        self._pending = self._pool.submit(self._write, *self._take_batch())

    def _take_batch(self) -> tuple[str, list[Frame], list[Event], int]:
        """Hand over what is buffered; the buffers start empty again."""
        batch = (self._episode_id, self._frames, self._events, self._next_event_seq)
        self._next_event_seq += len(self._events)
        self._frames, self._events = [], []
        self._last_flush = self._clock()
        return batch

    def _write(self, episode_id: str, frames: list[Frame], events: list[Event], first_seq: int) -> None:
        if frames or events:
            table = frames_to_table(frames) if frames else None
            self.store.append(episode_id, table, events, first_seq)

    def _wait_pending(self) -> None:
        pending, self._pending = self._pending, None
        if pending is not None:
            pending.result()

    def _require_open(self) -> None:
        if self._episode_id is None:
            raise StoreError("no episode is open: call begin(meta) first")
