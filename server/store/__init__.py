"""The durable episode store (SQLAlchemy 2 + Alembic; SQLite by default, PostgreSQL by URL)."""

from server.store.engine import StoreError
from server.store.store import (
    EpisodeExistsError,
    EpisodeFilter,
    EpisodeNotFoundError,
    EpisodeSummary,
    Store,
    StoredEpisode,
)
from server.store.writer import EpisodeWriter

__all__ = [
    "EpisodeExistsError",
    "EpisodeFilter",
    "EpisodeNotFoundError",
    "EpisodeSummary",
    "EpisodeWriter",
    "Store",
    "StoreError",
    "StoredEpisode",
]
