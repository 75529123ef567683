"""Durability across processes: a killed writer, two concurrent writers on one store."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from factories import make_frames, make_meta

from server.store import EpisodeWriter, Store
from sim.episode import EpisodeStatus, frames_to_table, new_episode_id

WRITER = Path(__file__).with_name("writer_process.py")
TESTS_DIR = Path(__file__).parent.parent


def _spawn(*args: str) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS_DIR), os.environ.get("PYTHONPATH", "")])}
    return subprocess.Popen([sys.executable, str(WRITER), *args], env=env, stderr=subprocess.PIPE, text=True)


def _wait_for(predicate, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


def test_sigkill_mid_episode_leaves_an_aborted_episode_with_its_flushed_frames(store_url, tmp_path):
    store = Store.open(store_url)
    other, other_frames = make_meta(), make_frames(40)
    writer = EpisodeWriter(store)
    writer.begin(other)
    writer.append_frames(other_frames)
    writer.finish(EpisodeStatus.COMPLETE, [])

    episode_id = new_episode_id()
    ready = tmp_path / "flushed"
    process = _spawn(store_url, episode_id, "100000", "240", "0.25", str(ready))
    try:
        _wait_for(lambda: ready.exists() and int(ready.read_text() or 0) >= 120, 60, "two flushes")
    finally:
        process.send_signal(signal.SIGKILL)
        process.wait(timeout=10)
        process.stderr.close()
    flushed_before_kill = store.summary(episode_id).n_frames
    assert store.summary(episode_id).meta.status is EpisodeStatus.IN_PROGRESS
    store.close()

    restarted = Store.open(store_url)
    summary = restarted.summary(episode_id)
    assert summary.meta.status is EpisodeStatus.ABORTED
    assert summary.n_frames == flushed_before_kill >= 120
    frames = restarted.load_frames(episode_id)
    assert frames.column("frame_index").to_pylist() == list(range(flushed_before_kill))
    assert frames.equals(frames_to_table(make_frames(flushed_before_kill)))
    untouched = restarted.load_episode(other.episode_id)
    assert untouched.meta.status is EpisodeStatus.COMPLETE
    assert untouched.frames.equals(frames_to_table(other_frames))
    restarted.close()


def test_two_processes_writing_at_once_lose_no_frame(store_url):
    Store.open(store_url).close()  # migrate once, so both writers start on the same schema
    ids = [new_episode_id(), new_episode_id()]
    n_frames = 1500
    # a flush every few frames: hundreds of write transactions from each process, interleaved
    processes = [_spawn(store_url, episode_id, str(n_frames), "0", "0.002") for episode_id in ids]
    for process in processes:
        _, stderr = process.communicate(timeout=120)
        assert process.returncode == 0, stderr
    store = Store.open(store_url)
    for episode_id in ids:
        episode = store.load_episode(episode_id)
        assert episode.meta.status is EpisodeStatus.COMPLETE
        assert episode.frames.equals(frames_to_table(make_frames(n_frames)))
        assert len(episode.events) == 3
    store.close()
