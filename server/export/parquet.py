"""The Parquet bundle: one file with every frame of a selection of episodes, plus their metadata.

Rows are the frames of all episodes (an ``episode_id`` column followed by :data:`FRAME_SCHEMA`),
ordered by episode then frame index. The file's key-value metadata ``pancake.episodes`` holds a JSON
list with each episode's metadata, events and frame count, so the file alone restores the episodes
(:func:`import_parquet`), and any Parquet reader sees the frames as a plain table.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from server.store import EpisodeExistsError, Store, StoredEpisode
from sim.episode import FRAME_SCHEMA, EpisodeMeta, Event, validate_frame_table

FORMAT_NAME = "pancake-kitchen/episodes"
FORMAT_VERSION = 1
_METADATA_KEY = b"pancake.episodes"
_FORMAT_KEY = b"pancake.format"

EXPORT_SCHEMA = pa.schema([pa.field("episode_id", pa.string(), nullable=False), *FRAME_SCHEMA]).with_metadata(
    FRAME_SCHEMA.metadata
)


class ExportFormatError(ValueError):
    """A file is not a readable pancake-kitchen Parquet export."""


def export_parquet(store: Store, episode_ids: Sequence[str], path: Path) -> int:
    """Write the episodes ``episode_ids`` to one Parquet file at ``path``; returns the frame count."""
    episodes = [store.load_episode(episode_id) for episode_id in episode_ids]
    tables, records = [], []
    for ep in episodes:
        ids = pa.array([ep.meta.episode_id] * ep.frames.num_rows, type=pa.string())
        tables.append(ep.frames.add_column(0, pa.field("episode_id", pa.string(), nullable=False), ids))
        records.append(
            {**ep.meta.to_dict(), "n_frames": ep.frames.num_rows, "events": [e.to_dict() for e in ep.events]}
        )
    table = pa.concat_tables(tables) if tables else EXPORT_SCHEMA.empty_table()
    metadata = dict(EXPORT_SCHEMA.metadata or {})
    metadata[_FORMAT_KEY] = json.dumps({"name": FORMAT_NAME, "version": FORMAT_VERSION}).encode()
    metadata[_METADATA_KEY] = json.dumps(records).encode()
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table.cast(EXPORT_SCHEMA).replace_schema_metadata(metadata), path, compression="zstd")
    return table.num_rows


@dataclass(frozen=True)
class ImportReport:
    """What :func:`import_parquet` did."""

    imported: list[str]
    skipped: list[str]


def read_parquet_export(path: Path) -> list[StoredEpisode]:
    """Read and validate an export file completely (nothing is written anywhere).

    Raises :class:`ExportFormatError` for a file that is missing, not Parquet, not an export of this
    format, or whose frames or events fail validation (the message names the episode and field).
    """
    if not path.is_file():
        raise ExportFormatError(f"{path}: no such file")
    try:
        table = pq.read_table(path)
    except (pa.ArrowException, OSError) as exc:
        raise ExportFormatError(f"{path}: not a readable Parquet file ({exc})") from None
    metadata = table.schema.metadata or {}
    try:
        fmt = json.loads(metadata[_FORMAT_KEY])
        records = json.loads(metadata[_METADATA_KEY])
    except (KeyError, json.JSONDecodeError):
        raise ExportFormatError(f"{path}: a Parquet file, but not a pancake-kitchen episode export") from None
    if fmt.get("name") != FORMAT_NAME or fmt.get("version") != FORMAT_VERSION:
        raise ExportFormatError(f"{path}: export format {fmt} is not {FORMAT_NAME} v{FORMAT_VERSION}")
    if "episode_id" not in table.column_names:
        raise ExportFormatError(f"{path}: the frame table lacks the episode_id column")
    episode_ids = table.column("episode_id").to_pylist()
    episodes, start = [], 0
    for record in records:
        episode_id = record.get("episode_id")
        try:
            meta = EpisodeMeta.from_dict(record)
            n = int(record["n_frames"])
            if episode_ids[start : start + n] != [episode_id] * n:
                raise ValueError(f"expected {n} frame rows of this episode at row {start}")
            frames = validate_frame_table(table.slice(start, n).drop_columns(["episode_id"]))
            events = [Event.from_dict(e) for e in record["events"]]
        except (KeyError, TypeError, ValueError) as exc:
            raise ExportFormatError(f"{path}: episode {episode_id}: {exc}") from None
        episodes.append(StoredEpisode(meta, frames, events))
        start += n
    if start != table.num_rows:
        raise ExportFormatError(f"{path}: {table.num_rows - start} frame rows belong to no listed episode")
    return episodes


def import_parquet(store: Store, path: Path, skip_existing: bool = False) -> ImportReport:
    """Import every episode of an export file into ``store``.

    The whole file is validated before anything is written, so a bad file leaves the store
    unchanged. An episode already in the store is an error unless ``skip_existing``.
    """
    episodes = read_parquet_export(path)
    existing = {ep.meta.episode_id for ep in episodes if store.has_episode(ep.meta.episode_id)}
    if existing and not skip_existing:
        raise EpisodeExistsError(
            f"{len(existing)} episode(s) of {path} are already in the store "
            f"(for example {sorted(existing)[0]}); pass --skip-existing to import the others"
        )
    new = [ep for ep in episodes if ep.meta.episode_id not in existing]
    store.save_episodes(new)
    return ImportReport(imported=[ep.meta.episode_id for ep in new], skipped=sorted(existing))
