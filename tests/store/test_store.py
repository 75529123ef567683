"""The store on SQLite and PostgreSQL: incremental writing, reading back, filters, recovery, errors."""

from __future__ import annotations

import threading
from datetime import UTC, datetime, timedelta

import pyarrow as pa
import pytest
from factories import make_events, make_frames, make_meta

from server.store import EpisodeFilter, EpisodeNotFoundError, EpisodeWriter, Store, StoreError
from server.store.tables import EpisodeRow
from sim.episode import (
    EpisodeStatus,
    FailureKind,
    Outcome,
    Phase,
    PhaseResult,
    frame_arrays,
    frames_to_table,
)


class FakeClock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


POUR_OK = (PhaseResult(Phase.POUR, Outcome.OK),)


def _record(store, n_frames=120, results=POUR_OK, **meta):
    writer = EpisodeWriter(store)
    episode_meta = make_meta(**meta)
    writer.begin(episode_meta)
    frames = make_frames(n_frames)
    writer.append_frames(frames)
    writer.append_events(make_events(n_frames))
    writer.finish(EpisodeStatus.COMPLETE, list(results))
    return episode_meta, frames


def test_recorded_episode_reads_back_identically(store):
    meta, frames = _record(store, n_frames=150)
    episode = store.load_episode(meta.episode_id)
    assert episode.frames.equals(frames_to_table(frames))
    assert episode.events == make_events(150)
    assert episode.meta.status is EpisodeStatus.COMPLETE
    assert episode.meta.results == (PhaseResult(Phase.POUR, Outcome.OK),)
    assert episode.meta.scene_config == meta.scene_config
    assert episode.meta.started_at == meta.started_at


def test_writer_flushes_at_least_every_interval(store):
    clock = FakeClock()
    writer = EpisodeWriter(store, flush_interval_s=1.0, clock=clock)
    meta = make_meta()
    writer.begin(meta)
    frames = make_frames(180)
    for i, frame in enumerate(frames):
        clock.now = i / 60
        writer.append_frames([frame])
        flushed = store.summary(meta.episode_id).n_frames
        # what a kill now would lose: the buffered frames, never more than one second of them
        assert (i + 1) - flushed <= 60
    assert store.summary(meta.episode_id).meta.status is EpisodeStatus.IN_PROGRESS
    writer.finish(EpisodeStatus.ABORTED, [], reason="player left")
    summary = store.summary(meta.episode_id)
    assert summary.n_frames == 180
    assert summary.meta.status is EpisodeStatus.ABORTED
    assert summary.abort_reason == "player left"


def test_a_background_writer_flushes_on_its_own_thread_and_loses_nothing(store, monkeypatch):
    clock = FakeClock()
    writer = EpisodeWriter(store, flush_interval_s=1.0, clock=clock, background=True)
    threads = []
    append = store.append

    def recording_append(*args, **kwargs):
        threads.append(threading.current_thread().name)
        return append(*args, **kwargs)

    monkeypatch.setattr(store, "append", recording_append)
    meta = make_meta()
    writer.begin(meta)
    for i, frame in enumerate(make_frames(200)):
        clock.now = i / 60
        writer.append_frames([frame])
    writer.append_events(make_events(200))
    writer.flush()  # waits for the queued flushes, then writes the rest on this thread
    assert len(threads) == 4 and all(name.startswith("episode-writer") for name in threads[:3]), threads
    assert store.summary(meta.episode_id).n_frames == 200
    writer.finish(EpisodeStatus.COMPLETE, list(POUR_OK))
    episode = store.load_episode(meta.episode_id)
    assert episode.frames.equals(frames_to_table(make_frames(200))) and episode.events == make_events(200)
    writer.close()


def test_a_failed_background_flush_is_raised_by_the_next_call(store, monkeypatch):
    clock = FakeClock()
    writer = EpisodeWriter(store, flush_interval_s=1.0, clock=clock, background=True)
    writer.begin(make_meta())

    def failing_append(*args, **kwargs):
        raise StoreError("the database went away")

    monkeypatch.setattr(store, "append", failing_append)
    frames = make_frames(130)
    clock.now = 1.0
    writer.append_frames(frames[:61])  # due: queued on the writer thread, which fails
    with pytest.raises(StoreError, match="went away"):
        writer.flush()
    writer.close()


def test_writer_rejects_out_of_order_frames_and_keeps_what_it_has(store):
    writer = EpisodeWriter(store)
    meta = make_meta()
    writer.begin(meta)
    writer.append_frames(make_frames(10))
    with pytest.raises(ValueError, match="frame_index: expected 10, got 12"):
        writer.append_frames(make_frames(3, start=12))
    writer.flush()
    assert store.summary(meta.episode_id).n_frames == 10


def test_filters_select_by_outcome_device_player_and_date(store):
    ok, _ = _record(store, n_frames=10, player="ann", device="keyboard")
    failed, _ = _record(
        store,
        n_frames=10,
        player="bob",
        device="hydra",
        results=(PhaseResult(Phase.FLIP, Outcome.FAILED, FailureKind.PUSHED_OFF),),
        started_at=datetime.now(UTC) - timedelta(days=3),
    )

    def ids(**kwargs):
        return [s.meta.episode_id for s in store.list_episodes(EpisodeFilter(**kwargs))]

    assert ids() == [failed.episode_id, ok.episode_id]  # oldest first
    assert ids(outcome=Outcome.FAILED) == [failed.episode_id]
    assert ids(device="keyboard") == [ok.episode_id]
    assert ids(player="bob") == [failed.episode_id]
    assert ids(since=datetime.now(UTC) - timedelta(days=1)) == [ok.episode_id]
    assert ids(until=datetime.now(UTC) - timedelta(days=1)) == [failed.episode_id]
    assert ids(limit=1) == [failed.episode_id]
    stored = store.summary(failed.episode_id).meta
    assert stored.result(Phase.FLIP).failure is FailureKind.PUSHED_OFF


def test_missing_episode_is_a_clear_error(store):
    with pytest.raises(EpisodeNotFoundError, match="no episode 'nope'"):
        store.load_episode("nope")


def test_abandoned_episode_of_a_dead_writer_is_aborted_on_open(store_url):
    store = Store.open(store_url)
    writer = EpisodeWriter(store)
    meta = make_meta()
    writer.begin(meta)
    writer.append_frames(make_frames(30))
    writer.flush()
    live_meta = make_meta()
    EpisodeWriter(store).begin(live_meta)  # this process is alive: must not be aborted
    with store.session() as session, session.begin():
        session.get(EpisodeRow, meta.episode_id).writer_pid = 2**31 - 2  # no such process
    store.close()

    reopened = Store.open(store_url)
    summary = reopened.summary(meta.episode_id)
    assert summary.meta.status is EpisodeStatus.ABORTED
    assert "is gone" in summary.abort_reason
    assert summary.meta.results == ()  # aborted, not mislabelled
    assert reopened.load_frames(meta.episode_id).num_rows == 30
    assert reopened.summary(live_meta.episode_id).meta.status is EpisodeStatus.IN_PROGRESS
    reopened.close()


def test_writer_on_another_host_is_judged_by_its_heartbeat(store):
    fresh, stale = make_meta(), make_meta()
    for meta in (fresh, stale):
        store.begin_episode(meta)  # left in progress, as by a writer elsewhere
    with store.session() as session, session.begin():
        for episode_id, age in (
            (fresh.episode_id, timedelta(seconds=5)),
            (stale.episode_id, timedelta(hours=1)),
        ):
            row = session.get(EpisodeRow, episode_id)
            row.writer_host = "another-host.example"
            row.heartbeat_at = datetime.now(UTC) - age
    assert store.recover_abandoned() == [stale.episode_id]
    assert store.summary(fresh.episode_id).meta.status is EpisodeStatus.IN_PROGRESS


def test_store_url_that_does_not_connect_is_a_clear_error(tmp_path):
    with pytest.raises(StoreError, match="cannot open the store at postgresql") as failure:
        Store.open("postgresql://nobody:secret@127.0.0.1:1/none")
    assert "secret" not in str(failure.value)
    with pytest.raises(StoreError, match="not a valid SQLAlchemy URL"):
        Store.open("::not a url::")
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises((StoreError, OSError)):
        Store.open(f"sqlite:///{blocker}/store.sqlite3")


def test_frames_table_column_arrays(store):
    meta, _ = _record(store, n_frames=20)
    arrays = frame_arrays(store.load_frames(meta.episode_id))
    assert arrays["hand_pos"].shape == (20, 3)
    assert isinstance(store.load_frames(meta.episode_id), pa.Table)
