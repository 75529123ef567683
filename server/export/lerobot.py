"""Export to the LeRobot v3.0 dataset layout.

::

    out/meta/info.json                          codebase_version v3.0, fps, features, paths
    out/meta/stats.json                         per feature: min, max, mean, std, count
    out/meta/tasks.parquet                      task, task_index
    out/meta/episodes/chunk-000/file-000.parquet one row per episode (+ outcome columns)
    out/data/chunk-000/file-000.parquet          one row per frame

Per frame: ``timestamp, frame_index, episode_index, index, task_index``, ``observation.state``
(hand position m, quaternion wxyz, Euler angles rad, grip, four finger values: 15 float32),
``observation.environment_state`` (cup, spatula and pancake poses, pancake present, fluid counts:
25 float32) and ``action`` (the commanded target pose and grip: 8 float32). The episodes table adds
the outcome per episode and per phase, so a policy or a predictor can be trained on the outcome.
Episodes are never split across data files; a new file starts when the current one would exceed
``data_files_size_in_mb`` (estimated from the row width).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from server.store import Store, StoredEpisode
from sim.episode import Phase, frame_arrays

CODEBASE_VERSION = "v3.0"
CHUNKS_SIZE = 1000
DATA_FILES_SIZE_IN_MB = 100
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
ROBOT_TYPE = "pancake_kitchen_four_finger_hand"

STATE_NAMES = [
    *(
        "hand_x",
        "hand_y",
        "hand_z",
        "hand_qw",
        "hand_qx",
        "hand_qy",
        "hand_qz",
        "hand_ax",
        "hand_ay",
        "hand_az",
    ),
    *("grip", "finger_index", "finger_middle", "finger_ring", "finger_thumb"),
]
ENV_NAMES = [
    f"{body}_{c}" for body in ("cup", "spatula", "pancake") for c in ("x", "y", "z", "qw", "qx", "qy", "qz")
] + ["pancake_present", "fluid_in_cup", "fluid_on_griddle", "fluid_spilled"]
ACTION_NAMES = [
    "target_x",
    "target_y",
    "target_z",
    "target_qw",
    "target_qx",
    "target_qy",
    "target_qz",
    "grip",
]


def _task_text(ep: StoredEpisode) -> str:
    phases = {r.phase for r in ep.meta.results} or {Phase(p) for p in ep.meta.scene_config.get("phases", [])}
    if phases == {Phase.POUR}:
        return "pour the batter onto the griddle"
    if phases == {Phase.FLIP}:
        return "flip the pancake with the spatula"
    return "pour the batter onto the griddle and flip the pancake"


def _vectors(ep: StoredEpisode) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    a = frame_arrays(ep.frames)
    state = np.column_stack([a["hand_pos"], a["hand_quat"], a["hand_euler"], a["grip"], a["fingers"]])
    env = np.column_stack(
        [
            a["cup_pos"],
            a["cup_quat"],
            a["spatula_pos"],
            a["spatula_quat"],
            a["pancake_pos"],
            a["pancake_quat"],
            a["pancake_present"].astype(np.float64),
            a["fluid_in_cup"],
            a["fluid_on_griddle"],
            a["fluid_spilled"],
        ]
    )
    action = np.column_stack([a["target_pos"], a["target_quat"], a["grip"]])
    return state.astype(np.float32), env.astype(np.float32), action.astype(np.float32)


def _fixed_list(matrix: np.ndarray) -> pa.Array:
    return pa.FixedSizeListArray.from_arrays(pa.array(matrix.reshape(-1), pa.float32()), matrix.shape[1])


def _stats(values: np.ndarray) -> dict[str, list[float] | list[int]]:
    values = values.reshape(len(values), -1).astype(np.float64)
    if len(values) == 0:
        return {"min": [], "max": [], "mean": [], "std": [], "count": [0]}
    return {
        "min": values.min(axis=0).tolist(),
        "max": values.max(axis=0).tolist(),
        "mean": values.mean(axis=0).tolist(),
        "std": values.std(axis=0).tolist(),
        "count": [len(values)],
    }


def _feature(dtype: str, names: Sequence[str] | None, shape: int = 1) -> dict:
    return {
        "dtype": dtype,
        "shape": [len(names) if names else shape],
        "names": list(names) if names else None,
    }


def export_lerobot(store: Store, episode_ids: Sequence[str], out_dir: Path, fps: float | None = None) -> dict:
    """Write ``episode_ids`` as a LeRobot v3.0 dataset in ``out_dir``; returns ``info.json``'s content.

    ``out_dir`` must not exist yet or be empty. All episodes must share one frame rate.
    """
    if out_dir.exists() and any(out_dir.iterdir()):
        raise FileExistsError(f"{out_dir} is not empty; choose a new directory for the LeRobot dataset")
    episodes = [store.load_episode(episode_id) for episode_id in episode_ids]
    rates = {ep.meta.frame_rate_hz for ep in episodes}
    if len(rates) > 1:
        raise ValueError(
            f"frame_rate_hz: episodes have different frame rates {sorted(rates)}; export them apart"
        )
    fps = fps or (rates.pop() if rates else 60.0)

    tasks: dict[str, int] = {}
    row_bytes = 8 * 5 + 4 * (len(STATE_NAMES) + len(ENV_NAMES) + len(ACTION_NAMES))
    rows_per_file = max(1, DATA_FILES_SIZE_IN_MB * 1024 * 1024 // row_bytes)
    files: list[list[pa.Table]] = [[]]
    rows_in_file = 0
    episode_rows, all_state, all_env, all_action, all_t = [], [], [], [], []
    index = 0
    for episode_index, ep in enumerate(episodes):
        n = ep.frames.num_rows
        if rows_in_file and rows_in_file + n > rows_per_file:
            files.append([])
            rows_in_file = 0
        file_number = len(files) - 1
        task = _task_text(ep)
        task_index = tasks.setdefault(task, len(tasks))
        state, env, action = _vectors(ep)
        timestamp = np.asarray(ep.frames.column("t").to_numpy(), dtype=np.float32)
        files[-1].append(
            pa.table(
                {
                    "timestamp": pa.array(timestamp, pa.float32()),
                    "frame_index": pa.array(np.arange(n), pa.int64()),
                    "episode_index": pa.array(np.full(n, episode_index), pa.int64()),
                    "index": pa.array(np.arange(index, index + n), pa.int64()),
                    "task_index": pa.array(np.full(n, task_index), pa.int64()),
                    "observation.state": _fixed_list(state),
                    "observation.environment_state": _fixed_list(env),
                    "action": _fixed_list(action),
                }
            )
        )
        results = {r.phase: r for r in ep.meta.results}
        episode_rows.append(
            {
                "episode_index": episode_index,
                "tasks": [task],
                "length": n,
                "data/chunk_index": file_number // CHUNKS_SIZE,
                "data/file_index": file_number % CHUNKS_SIZE,
                "dataset_from_index": index,
                "dataset_to_index": index + n,
                "meta/episodes/chunk_index": 0,
                "meta/episodes/file_index": 0,
                "episode_id": ep.meta.episode_id,
                "player": ep.meta.player,
                "device": ep.meta.device,
                "seed": ep.meta.seed,
                "status": ep.meta.status.value,
                "outcome": ep.meta.outcome.value,
                **{
                    f"{phase.value}_{key}": (
                        getattr(results[phase], key).value
                        if phase in results and getattr(results[phase], key) is not None
                        else None
                    )
                    for phase in Phase
                    for key in ("outcome", "failure")
                },
            }
        )
        all_state.append(state)
        all_env.append(env)
        all_action.append(action)
        all_t.append(timestamp)
        index += n
        rows_in_file += n

    for file_number, tables in enumerate(files):
        if not tables:
            continue
        path = out_dir / DATA_PATH.format(
            chunk_index=file_number // CHUNKS_SIZE, file_index=file_number % CHUNKS_SIZE
        )
        path.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(pa.concat_tables(tables), path)

    meta_dir = out_dir / "meta"
    episodes_path = out_dir / EPISODES_PATH.format(chunk_index=0, file_index=0)
    episodes_path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(
        pa.Table.from_pylist(episode_rows) if episode_rows else pa.table({"episode_index": []}), episodes_path
    )
    pq.write_table(
        pa.table(
            {
                "task_index": pa.array(list(tasks.values()), pa.int64()),
                "task": pa.array(list(tasks), pa.string()),
            }
        ),
        meta_dir / "tasks.parquet",
    )

    def stacked(parts: list[np.ndarray], width: int) -> np.ndarray:
        return np.concatenate(parts) if parts else np.zeros((0, width), np.float32)

    stats = {
        "observation.state": _stats(stacked(all_state, len(STATE_NAMES))),
        "observation.environment_state": _stats(stacked(all_env, len(ENV_NAMES))),
        "action": _stats(stacked(all_action, len(ACTION_NAMES))),
        "timestamp": _stats(stacked([t[:, None] for t in all_t], 1)),
    }
    (meta_dir / "stats.json").write_text(json.dumps(stats, indent=2))

    info = {
        "codebase_version": CODEBASE_VERSION,
        "robot_type": ROBOT_TYPE,
        "total_episodes": len(episodes),
        "total_frames": index,
        "total_tasks": len(tasks),
        "chunks_size": CHUNKS_SIZE,
        "data_files_size_in_mb": DATA_FILES_SIZE_IN_MB,
        "video_files_size_in_mb": 200,
        "fps": fps,
        "splits": {"train": f"0:{len(episodes)}"},
        "data_path": DATA_PATH,
        "video_path": None,
        "features": {
            "timestamp": _feature("float32", None),
            "frame_index": _feature("int64", None),
            "episode_index": _feature("int64", None),
            "index": _feature("int64", None),
            "task_index": _feature("int64", None),
            "observation.state": _feature("float32", STATE_NAMES),
            "observation.environment_state": _feature("float32", ENV_NAMES),
            "action": _feature("float32", ACTION_NAMES),
        },
    }
    (meta_dir / "info.json").write_text(json.dumps(info, indent=2))
    return info
