"""Scripted players and dataset generation on the real engine: determinism, physics-decided outcomes,
resumable generation without duplicates."""

from __future__ import annotations

import ast
import dataclasses
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from server.generate import GenerationSpec, pending_tasks, plan_task
from server.store import EpisodeFilter, Store
from sim.config import KitchenConfig, PhaseSelect
from sim.episode import EpisodeStatus, MemorySink, Outcome
from sim.kitchen import Kitchen
from sim.players.humanize import Humanity
from sim.players.scripted import ScriptedPlayer
from sim.players.session import play_scripted_episode
from sim.players.styles import FlipParams, get_style

PLAYERS_DIR = Path(__file__).resolve().parents[2] / "sim" / "players"


@pytest.mark.parametrize(
    "phase",
    [
        "flip",
        # the pour steps the SPH fluid too, whose sums must not depend on thread timing (~10 s of fluid)
        pytest.param("pour", marks=pytest.mark.slow),
    ],
)
def test_the_same_seed_gives_the_same_episode_frame_for_frame(phase):
    first, second = MemorySink(), MemorySink()
    meta_a, results_a = play_scripted_episode(first, phase, "steady", seed=11)
    meta_b, results_b = play_scripted_episode(second, phase, "steady", seed=11)
    assert results_a == results_b
    assert meta_a.player_params == meta_b.player_params
    assert first.frames == second.frames
    assert [e.to_dict() for e in first.events] == [e.to_dict() for e in second.events]


def _play(params: FlipParams) -> str:
    cfg = KitchenConfig(phase=PhaseSelect.FLIP)
    still = dataclasses.replace(get_style("careful"), humanity=Humanity(0, 0, 0, 0, 0, 0, 0, 0))
    player = ScriptedPlayer(cfg, still, seed=0)
    player.flip = params
    kitchen = Kitchen(cfg)
    try:
        state = kitchen.reset(0)
        while (command := player.act(state)) is not None:
            result = kitchen.step(command)
            state = result.state
            if result.done:
                break
        kitchen.end()
        (verdict,) = kitchen.judge()
    finally:
        kitchen.close()
    return verdict.failure.value if verdict.failure else verdict.outcome.value


def test_changing_only_the_blade_angle_changes_the_outcome():
    flat = FlipParams(math.radians(3), 0.3, -0.01, 0.06, 0.3)
    steep = dataclasses.replace(flat, blade_angle=math.radians(35))
    flat_result, steep_result = _play(flat), _play(steep)
    assert flat_result != steep_result
    assert steep_result in ("pushed_off", "fell_off")


def test_no_player_code_can_set_an_outcome():
    """The players only move the hand: they never call the judge, build a result or name an outcome."""
    forbidden = {"PhaseResult", "Outcome", "FailureKind", "judge", "judge_flip", "judge_pour"}
    for path in PLAYERS_DIR.glob("*.py"):
        tree = ast.parse(path.read_text())
        called = {
            getattr(n.func, "id", getattr(n.func, "attr", None))
            for n in ast.walk(tree)
            if isinstance(n, ast.Call)
        }
        attributes = {
            n.value.id
            for n in ast.walk(tree)
            if isinstance(n, ast.Attribute) and isinstance(n.value, ast.Name)
        }
        assert not called & forbidden, f"{path.name} calls {called & forbidden}"
        assert not attributes & {"Outcome", "FailureKind"}, f"{path.name} names an outcome"
        assert "sim.outcome" not in path.read_text()


def test_tasks_are_a_pure_function_of_seed_and_index():
    spec = GenerationSpec(dataset="d", episodes=10, seed=4)
    assert plan_task(spec, 3) == plan_task(spec, 3)
    assert plan_task(spec, 3).episode_id != plan_task(spec, 4).episode_id
    assert plan_task(spec, 3).episode_id != plan_task(spec, 3, attempt=1).episode_id
    with pytest.raises(ValueError, match="unknown player style"):
        GenerationSpec(dataset="d", episodes=1, seed=0, styles=("lazy",))


def _generate(data_dir: Path, *extra: str) -> subprocess.Popen:
    env = {**os.environ, "PANCAKE_DATA_DIR": str(data_dir)}
    args = [
        "generate",
        "--episodes",
        "4",
        "--workers",
        "1",
        "--seed",
        "9",
        "--dataset",
        "resume",
        "--quiet",
        *extra,
    ]
    return subprocess.Popen(
        [sys.executable, "-m", "server.cli", *args],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def test_killed_generation_completes_on_rerun_without_duplicates(tmp_path):
    store_url = f"sqlite:///{tmp_path / 'pancake.sqlite3'}"
    process = _generate(tmp_path)
    deadline = time.monotonic() + 120
    try:
        while True:  # kill it once the first episode is complete and the second under way
            assert process.poll() is None, process.communicate()
            assert time.monotonic() < deadline, "generation made no progress"
            if (tmp_path / "pancake.sqlite3").exists():
                store = Store.open(store_url, recover=False)
                statuses = [s.meta.status for s in store.list_episodes()]
                store.close()
                if statuses.count(EpisodeStatus.COMPLETE) >= 1 and EpisodeStatus.IN_PROGRESS in statuses:
                    break
            time.sleep(0.2)
    finally:
        process.send_signal(signal.SIGKILL)
        process.communicate(timeout=10)

    rerun = _generate(tmp_path)
    out, err = rerun.communicate(timeout=300)
    assert rerun.returncode == 0, err
    assert "4 complete episodes" in out
    store = Store.open(store_url)
    spec = GenerationSpec(dataset="resume", episodes=4, seed=9)
    assert pending_tasks(store, spec) == []
    summaries = store.list_episodes(EpisodeFilter(dataset="resume"))
    complete = [s for s in summaries if s.meta.status is EpisodeStatus.COMPLETE]
    indices = sorted(s.meta.player_params["generation"]["index"] for s in complete)
    assert indices == [0, 1, 2, 3]  # every episode once
    aborted = [s for s in summaries if s.meta.status is EpisodeStatus.ABORTED]
    assert len(aborted) == 1 and aborted[0].meta.results == ()  # the killed attempt is kept, unlabelled
    assert all(s.meta.outcome in (Outcome.OK, Outcome.FAILED, Outcome.NOT_ATTEMPTED) for s in complete)
    store.close()


def _fake_generated(store, spec, index, label):
    """An episode as generation writes it, with the physics' label ``label`` (for the quota walk)."""
    from factories import make_frames, make_meta

    from server.store import EpisodeWriter
    from sim.episode import FailureKind, Phase, PhaseResult

    task = plan_task(spec, index)
    writer = EpisodeWriter(store)
    writer.begin(
        make_meta(
            episode_id=task.episode_id,
            dataset=spec.target_dataset,
            player_params={
                "generation": {"seed": spec.seed, "index": index, "attempt": 0, "phase": spec.phase}
            },
        )
    )
    writer.append_frames(make_frames(5))
    result = (
        PhaseResult(Phase.FLIP, Outcome.OK)
        if label == "ok"
        else PhaseResult(Phase.FLIP, Outcome.FAILED, FailureKind(label))
    )
    writer.finish(EpisodeStatus.COMPLETE, [result])
    return task.episode_id


def test_quotas_keep_the_first_episodes_in_index_order_that_fit(tmp_path):
    from server.generate import Quota, assign_quotas

    store = Store.open(f"sqlite:///{tmp_path / 's.sqlite3'}")
    spec = GenerationSpec(
        dataset="paper",
        episodes=50,
        seed=1,
        quotas=(Quota.parse("ok=2"), Quota.parse("pushed_off,fell_off=2")),
    )
    labels = ["fell_off", "not_turned", "ok", "ok", "ok", "pushed_off", "fell_off"]
    ids = [_fake_generated(store, spec, i, label) for i, label in enumerate(labels[:5])]
    assert assign_quotas(store, spec) is False  # one failure short
    ids += [_fake_generated(store, spec, i, label) for i, label in enumerate(labels[5:], start=5)]
    assert assign_quotas(store, spec) is True
    kept = {s.meta.episode_id for s in store.list_episodes(EpisodeFilter(dataset="paper"))}
    assert kept == {ids[0], ids[2], ids[3], ids[5]}  # not_turned and the surplus ones stay in the pool
    pooled = {s.meta.episode_id for s in store.list_episodes(EpisodeFilter(dataset="paper.pool"))}
    assert pooled == {ids[1], ids[4], ids[6]}
    with pytest.raises(ValueError, match="unknown results"):
        Quota.parse("great=3")
    with pytest.raises(ValueError, match="LABEL"):
        Quota.parse("ok")
