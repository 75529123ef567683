"""Exports: the Parquet bundle round-trips exactly; bad files change nothing; LeRobot v3.0 reads back."""

from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest
from factories import make_events, make_frames, make_meta

from server.export import ExportFormatError, export_lerobot, export_parquet, import_parquet
from server.export.lerobot import ACTION_NAMES, ENV_NAMES, STATE_NAMES
from server.store import EpisodeExistsError, EpisodeWriter, Store
from sim.episode import EpisodeStatus, FailureKind, Outcome, Phase, PhaseResult, frame_arrays


def _record(store, n_frames, results, **meta):
    writer = EpisodeWriter(store)
    episode = make_meta(**meta)
    writer.begin(episode)
    writer.append_frames(make_frames(n_frames))
    writer.append_events(make_events(n_frames))
    writer.finish(EpisodeStatus.COMPLETE, results)
    return episode.episode_id


@pytest.fixture
def two_episodes(store):
    ok = _record(store, 90, [PhaseResult(Phase.POUR, Outcome.OK)], player="ann")
    failed = _record(
        store,
        150,
        [PhaseResult(Phase.FLIP, Outcome.FAILED, FailureKind.FELL_OFF)],
        player="bob",
        scene_config={"phases": ["flip"]},
    )
    return store, [ok, failed]


def test_parquet_round_trip_gives_identical_arrays_and_events(two_episodes, tmp_path):
    store, ids = two_episodes
    path = tmp_path / "export.parquet"
    assert export_parquet(store, ids, path) == 240
    target = Store.open(f"sqlite:///{tmp_path / 'other.sqlite3'}")
    report = import_parquet(target, path)
    assert report.imported == ids
    for episode_id in ids:
        before, after = store.load_episode(episode_id), target.load_episode(episode_id)
        assert after.frames.equals(before.frames)
        for name, column in frame_arrays(before.frames).items():
            np.testing.assert_array_equal(frame_arrays(after.frames)[name], column)
        assert after.events == before.events
        assert after.meta == before.meta
    with pytest.raises(EpisodeExistsError, match="already in the store"):
        import_parquet(target, path)
    assert import_parquet(target, path, skip_existing=True).skipped == sorted(ids)
    # any Parquet reader sees the frames as a plain table
    table = pq.read_table(path)
    assert table.num_rows == 240 and table.column_names[0] == "episode_id"


def _stored_ids(store):
    return sorted(s.meta.episode_id for s in store.list_episodes())


def test_corrupt_or_foreign_files_are_clear_errors_and_change_nothing(two_episodes, tmp_path):
    store, ids = two_episodes
    path = tmp_path / "export.parquet"
    export_parquet(store, ids, path)
    target = Store.open(f"sqlite:///{tmp_path / 'target.sqlite3'}")

    truncated = tmp_path / "truncated.parquet"
    truncated.write_bytes(path.read_bytes()[: len(path.read_bytes()) // 2])
    with pytest.raises(ExportFormatError, match="not a readable Parquet file"):
        import_parquet(target, truncated)

    foreign = tmp_path / "foreign.parquet"
    pq.write_table(pq.read_table(path).replace_schema_metadata({}), foreign)
    with pytest.raises(ExportFormatError, match="not a pancake-kitchen episode export"):
        import_parquet(target, foreign)

    with pytest.raises(ExportFormatError, match="no such file"):
        import_parquet(target, tmp_path / "missing.parquet")

    # a bad frame in the second episode: nothing of the first may be imported either
    table = pq.read_table(path)
    grip = table.column("grip").to_numpy().copy()
    grip[-1] = np.nan
    bad = tmp_path / "bad.parquet"
    pq.write_table(table.set_column(table.schema.get_field_index("grip"), "grip", [grip]), bad)
    with pytest.raises(ExportFormatError, match=f"episode {ids[1]}: grip: non-finite"):
        import_parquet(target, bad)

    # an unknown enum value in the metadata
    meta = json.loads(table.schema.metadata[b"pancake.episodes"])
    meta[0]["events"][0]["kind"] = "pancake_exploded"
    unknown = tmp_path / "unknown.parquet"
    pq.write_table(
        table.replace_schema_metadata(
            {**table.schema.metadata, b"pancake.episodes": json.dumps(meta).encode()}
        ),
        unknown,
    )
    with pytest.raises(ExportFormatError, match="unknown EventKind 'pancake_exploded'"):
        import_parquet(target, unknown)
    assert _stored_ids(target) == []


def test_lerobot_export_reads_back_with_documented_columns(two_episodes, tmp_path):
    store, ids = two_episodes
    out = tmp_path / "lerobot"
    export_lerobot(store, ids, out)
    info = json.loads((out / "meta" / "info.json").read_text())
    for key in (
        "codebase_version",
        "robot_type",
        "total_episodes",
        "total_frames",
        "total_tasks",
        "chunks_size",
        "data_files_size_in_mb",
        "fps",
        "splits",
        "data_path",
        "features",
    ):
        assert key in info
    assert info["codebase_version"] == "v3.0"
    assert (info["total_episodes"], info["total_frames"], info["total_tasks"], info["fps"]) == (
        2,
        240,
        2,
        60.0,
    )
    data = pq.read_table(out / info["data_path"].format(chunk_index=0, file_index=0))
    expected = {
        "timestamp",
        "frame_index",
        "episode_index",
        "index",
        "task_index",
        "observation.state",
        "action",
    }
    assert expected <= set(data.column_names)
    assert data.num_rows == 240
    assert data.column("index").to_pylist() == list(range(240))
    assert data.column("episode_index").to_pylist() == [0] * 90 + [1] * 150
    state = np.array(data.column("observation.state").to_pylist())
    assert state.shape == (240, len(STATE_NAMES)) == (240, info["features"]["observation.state"]["shape"][0])
    original = frame_arrays(store.load_frames(ids[0]))
    np.testing.assert_allclose(state[:90, :3], original["hand_pos"], rtol=1e-6)
    assert np.array(data.column("action").to_pylist()).shape == (240, len(ACTION_NAMES))
    env = np.array(data.column("observation.environment_state").to_pylist())
    assert env.shape == (240, len(ENV_NAMES))
    episodes = pq.read_table(out / "meta" / "episodes" / "chunk-000" / "file-000.parquet").to_pylist()
    assert [e["outcome"] for e in episodes] == ["ok", "failed"]
    assert episodes[1]["flip_failure"] == "fell_off"
    assert (episodes[1]["dataset_from_index"], episodes[1]["dataset_to_index"], episodes[1]["length"]) == (
        90,
        240,
        150,
    )
    tasks = pq.read_table(out / "meta" / "tasks.parquet").to_pylist()
    assert {t["task_index"] for t in tasks} == {0, 1}
    stats = json.loads((out / "meta" / "stats.json").read_text())
    assert stats["observation.state"]["count"] == [240]
    np.testing.assert_allclose(stats["action"]["max"][-1], 1.0)  # grip reaches 1
    with pytest.raises(FileExistsError, match="not empty"):
        export_lerobot(store, ids, out)
