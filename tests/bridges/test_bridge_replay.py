"""Replay sources: recordings from the store or an exported Parquet bundle, played in time order."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from factories import make_events, make_frames, make_meta
from polling import wait_for

from server.bridges.client import InputSlot
from server.bridges.errors import BridgeError
from server.bridges.replay import Recording, ReplaySource, SessionClock, load_recording
from server.export import export_parquet
from server.protocol import BodyPose, State
from server.store import Store, StoredEpisode
from sim.episode import EpisodeStatus, PhaseResult, frames_to_table


class RecordingSlot(InputSlot):
    """An input slot that also keeps every sample put into it."""

    def __init__(self) -> None:
        super().__init__()
        self.all = []

    def put(self, sample) -> None:
        self.all.append(sample)
        super().put(sample)


@pytest.fixture
def stored(tmp_path):
    url = f"sqlite:///{tmp_path / 'store.sqlite3'}"
    store = Store.open(url)
    episodes = []
    for _ in range(2):
        frames = make_frames(90)
        meta = make_meta(status=EpisodeStatus.COMPLETE, results=(PhaseResult("flip", "ok"),))
        episodes.append(StoredEpisode(meta, frames_to_table(frames), make_events(len(frames))))
    store.save_episodes(episodes)
    yield url, store, episodes
    store.close()


def test_a_stored_episode_replays_its_commanded_targets(stored):
    url, _, episodes = stored
    rec = load_recording(episodes[0].meta.episode_id, url)
    frames = make_frames(90)[1:]  # frame 0 is the reset; frame k + 1 holds command k
    assert rec.meta.episode_id == episodes[0].meta.episode_id and len(rec.t) == 89
    np.testing.assert_allclose(rec.t, np.arange(89) / 60)
    np.testing.assert_allclose(rec.positions, [f.target_pos for f in frames])
    np.testing.assert_allclose(rec.quaternions, [f.target_quat for f in frames])
    np.testing.assert_allclose(rec.grip, [f.grip for f in frames])
    assert rec.sample(5).fingers is None  # recorded fingers are measured, not commanded
    assert rec.duration == pytest.approx(88 / 60)


def test_an_exported_bundle_replays_one_episode_by_id(stored, tmp_path):
    url, store, episodes = stored
    path = tmp_path / "two.parquet"
    export_parquet(store, [e.meta.episode_id for e in episodes], path)
    with pytest.raises(BridgeError, match="holds 2 episodes; pick one with --episode-id"):
        load_recording(str(path), url)
    second = episodes[1].meta.episode_id
    assert load_recording(str(path), url, episode_id=second).meta.episode_id == second
    with pytest.raises(BridgeError, match="holds no episode nope"):
        load_recording(str(path), url, episode_id="nope")


def test_missing_or_bad_recordings_are_clear_errors(stored, tmp_path):
    url, _, _ = stored
    with pytest.raises(BridgeError, match=r"no episode 'nope' in the store.*pancake episodes list"):
        load_recording("nope", url)
    bad = tmp_path / "bad.parquet"
    bad.write_text("not parquet")
    with pytest.raises(BridgeError, match="not a readable Parquet file"):
        load_recording(str(bad), url)


def test_replay_waits_for_the_connection_then_plays_every_frame_in_order(stored):
    url, _, episodes = stored
    rec = load_recording(episodes[0].meta.episode_id, url)
    slot = RecordingSlot()
    source = ReplaySource(rec, slot, speed=50.0).start()
    try:
        assert not threading.Event().wait(0.2) and slot.all == []  # nothing before the welcome
        slot.connected.set()
        assert wait_for(lambda: slot.closed)
    finally:
        source.stop()
    assert slot.closed and source.played == 89
    np.testing.assert_allclose([s.position for s in slot.all], rec.positions)
    with pytest.raises(ValueError, match="speed"):
        ReplaySource(rec, InputSlot(), speed=0.0)


def test_an_episode_without_frames_cannot_replay():
    meta = make_meta(status=EpisodeStatus.ABORTED)
    with pytest.raises(BridgeError, match="no commands"):
        Recording.from_episode(StoredEpisode(meta, frames_to_table([]), []))


def state(t: float) -> State:
    pose = BodyPose(position=(0.0, 0.0, 0.0), quaternion=(1.0, 0.0, 0.0, 0.0))
    return State(
        t=t,
        frame_index=0,
        phase="flip",
        hand=pose,
        grip=0.0,
        held="none",
        cup=pose,
        spatula=pose,
        pancake=None,
        fluid={},
    )


def test_session_clock_follows_the_states_and_never_runs_far_ahead():
    wall = [10.0]
    clock = SessionClock(max_lead_s=0.05, clock=lambda: wall[0])
    assert clock() is None
    clock.on_message(state(3.0))
    clock.on_message("not a state")
    wall[0] += 0.02
    assert clock() == pytest.approx(3.02)
    wall[0] += 1.0  # the session stalled: no state for a second
    assert clock() == pytest.approx(3.05)
    clock.on_message(state(3.1))
    assert clock() == pytest.approx(3.1)


def test_replay_by_a_session_clock_waits_for_it(stored):
    url, _, episodes = stored
    rec = load_recording(episodes[0].meta.episode_id, url)
    session_t = [None]
    slot = RecordingSlot()
    slot.connected.set()
    source = ReplaySource(rec, slot, clock=lambda: session_t[0]).start()
    try:
        assert not threading.Event().wait(0.1) and slot.all == []  # no state yet
        session_t[0] = 5.0  # the start: frame 0 goes out
        assert wait_for(lambda: len(slot.all) == 1)
        session_t[0] = 5.5  # frames up to t = 0.5 s, i.e. 31 of them
        assert wait_for(lambda: len(slot.all) >= 31)
        threading.Event().wait(0.1)
        assert len(slot.all) == 31 and not slot.closed  # the session has not got further
        session_t[0] = 100.0
        assert wait_for(lambda: slot.closed)
    finally:
        source.stop()
    assert source.played == 89


def test_a_just_begun_episode_is_replayed_from_its_start(stored):
    url, _, episodes = stored
    rec = load_recording(episodes[0].meta.episode_id, url)
    session_t = [0.3]  # the first state the replay sees: 0.3 s into the episode
    slot = RecordingSlot()
    slot.connected.set()
    source = ReplaySource(rec, slot, clock=lambda: session_t[0], align_within_s=1.0).start()
    try:
        assert wait_for(lambda: len(slot.all) >= 19)
        threading.Event().wait(0.1)
        assert len(slot.all) == 19  # commands due by 0.3 s (t <= 18/60) go out at once, the newest last
        assert source.joined_at == 0.3
    finally:
        source.stop()


def test_a_lossless_replay_waits_for_each_frame_to_be_taken(stored):
    """For a stepped session: a slow sender takes every frame, in order, none replaced by the next."""
    url, _, episodes = stored
    rec = load_recording(episodes[0].meta.episode_id, url)
    slot = InputSlot()
    slot.connected.set()
    source = ReplaySource(rec, slot, speed=1000.0, lossless=True).start()
    taken, last = [], 0
    deadline = time.monotonic() + 30
    try:
        while time.monotonic() < deadline:
            snap = slot.take()
            if snap.version != last:
                taken.append(snap.sample.position)
                last = snap.version
            elif snap.closed:
                break
            time.sleep(0.001)  # a sender slower than the source's clock
    finally:
        source.stop()
    np.testing.assert_allclose(taken, rec.positions)
