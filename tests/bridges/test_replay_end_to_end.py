"""Replay through the bridge into a fresh session of the real server reproduces a recorded outcome."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest
from live_server import start_server
from session_api import create_session

from server.cli import main
from server.export import export_parquet
from server.store import Store, StoredEpisode
from sim.episode import EventKind, MemorySink, frame_arrays, frames_to_table
from sim.players.session import play_scripted_episode

pytestmark = [pytest.mark.slow, pytest.mark.timeout(600)]

SERVER_ENV = {"PANCAKE_VIEWER_ENABLED": "0"}


def recorded_flip(tmp_path: Path, style: str, seed: int) -> tuple[Path, StoredEpisode]:
    """A scripted flip episode, exported as a Parquet bundle."""
    sink = MemorySink()
    play_scripted_episode(sink, "flip", style, seed)
    meta = dataclasses.replace(sink.meta, status=sink.status, results=sink.results)
    episode = StoredEpisode(meta, frames_to_table(sink.frames), list(sink.events))
    store = Store.open(f"sqlite:///{tmp_path / 'recorded.sqlite3'}")
    try:
        store.save_episodes([episode])
        path = tmp_path / "flip.parquet"
        export_parquet(store, [meta.episode_id], path)
    finally:
        store.close()
    return path, episode


def results_of(meta) -> dict[str, str]:
    return {r.phase.value: (r.failure.value if r.failure else r.outcome.value) for r in meta.results}


def replay_into_a_session(
    tmp_path: Path,
    path: Path,
    episode: StoredEpisode,
    capsys,
    env: dict[str, str],
    pacing: str = "realtime",
    bridge_args: tuple[str, ...] = (),
) -> tuple:
    """Replay the exported ``path`` through ``pancake bridge replay`` into a fresh session of the
    episode's seed on a real server; the bridge's captured output and the replayed stored episode."""
    with start_server(tmp_path / "server", env=env) as server:
        created = create_session(server.base_url, device="replay", seed=episode.meta.seed, pacing=pacing)
        status = main(
            [
                "bridge", "replay", str(path), "--server", server.base_url, "--session", created["session_id"],
                "--token", created["token"], "--outcome-wait", "150", *bridge_args,
            ]
        )  # fmt: skip
        captured = capsys.readouterr()
        assert status == 0, captured.err
        store = Store.open(f"sqlite:///{server.data_dir / 'pancake.sqlite3'}", recover=False)
        try:
            return captured, store.load_episode(created["episode_id"])
        finally:
            store.close()


def test_a_replayed_flip_is_judged_as_it_was_recorded(tmp_path, capsys):
    path, episode = recorded_flip(tmp_path, "steady", 1)
    recorded = results_of(episode.meta)
    # a state after every 60 Hz tick: each recorded command goes out as soon as its tick is next
    env = {**SERVER_ENV, "PANCAKE_STATE_RATE_HZ": "60"}
    captured, replayed = replay_into_a_session(tmp_path, path, episode, capsys, env)
    commands = frame_arrays(episode.frames)["target_pos"][1:]  # frame k + 1 holds command k
    # the commands went out in order until the session judged the episode (its task can be done
    # before the recording's last frame); when the session's ticks bunch up (a loaded machine
    # catching up), commands due together replace each other in the slot, as the server would
    sent = re.search(
        r"bridge: (\d+) poses sent \((\d+) replaced by newer ones before sending, 0 invalid", captured.err
    )
    ticks = min(len(commands), len(replayed.frames) - 1)  # the session's ticks the replay had commands for
    assert sent and ticks - 1 <= int(sent[1]) + int(sent[2]) <= len(commands), captured.err
    text = ", ".join(f"{k}: {v}" for k, v in recorded.items())
    assert f"recorded: {episode.meta.results[0].outcome.value} [{text}]" in captured.out
    assert replayed.meta.device == "replay" and replayed.meta.seed == episode.meta.seed
    # tick k of the session ran recorded command k, or (sent on time, but read by a server tick
    # that ran late on a loaded machine) a neighbour of it
    ran = frame_arrays(replayed.frames)["target_pos"][1 : len(commands) + 1]
    on_time = int(np.sum(np.all(np.isclose(commands[: len(ran)], ran, atol=1e-12), axis=1)))
    assert on_time >= 0.5 * len(commands), f"only {on_time} of {len(commands)} ticks ran their command"
    if on_time == len(commands):  # the physics saw the recorded commands: it must judge alike
        assert "(same;" in captured.out and results_of(replayed.meta) == recorded, captured.out
    elif results_of(replayed.meta) != recorded:
        # a flip's outcome changes with single ticks of lag (offline, 7 % of ticks lagged changed
        # it in most trials), and the session's ticks follow the wall clock: not the bridge's doing
        pytest.xfail(
            f"{len(commands) - on_time} of {len(commands)} ticks ran late, and the flip ended otherwise"
        )


def test_a_flip_replayed_into_a_stepped_session_reproduces_it_exactly(tmp_path, capsys):
    """A ``stepped`` session runs one tick per pose, in order: every tick gets the command it had
    when recorded, whatever the machine's load, so the physics must judge the flip alike."""
    path, episode = recorded_flip(tmp_path, "steady", 1)
    recorded = results_of(episode.meta)
    captured, replayed = replay_into_a_session(
        tmp_path, path, episode, capsys, SERVER_ENV, pacing="stepped", bridge_args=("--pace", "steps")
    )
    assert re.search(r"bridge: \d+ poses sent \(0 replaced by newer ones before sending", captured.err), (
        captured.err
    )
    commands = frame_arrays(episode.frames)["target_pos"][1:]
    ran = frame_arrays(replayed.frames)["target_pos"][1:]
    n = min(len(commands), len(ran))  # the session judges the episode once its task is done
    # ... which is when the spatula was put down: every command up to then ran, on its own tick
    put_down = max(e.frame_index for e in episode.events if e.kind is EventKind.SPATULA_RELEASED)
    assert n >= put_down and np.array_equal(commands[:n], ran[:n]), (n, put_down, len(commands))
    assert results_of(replayed.meta) == recorded and "(same;" in captured.out, captured.out
