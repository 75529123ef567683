"""Relational tables of the store (SQLAlchemy 2 declarative models).

Frames are stored as zstd-compressed Parquet chunks (one row of ``frame_chunks`` per flush),
so a long episode costs a few rows, not one row per frame, and a chunk is the unit of durability.
The schema is created and evolved only by the Alembic migrations in ``migrations/``.
"""

from __future__ import annotations

from datetime import datetime

from sqlalchemy import (
    JSON,
    DateTime,
    Float,
    ForeignKey,
    Index,
    Integer,
    LargeBinary,
    String,
    Text,
    UniqueConstraint,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column


class Base(DeclarativeBase):
    """Declarative base of the store's tables."""


class PlayerRow(Base):
    """A player (a person's nickname or a scripted player's name)."""

    __tablename__ = "players"

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    name: Mapped[str] = mapped_column(String(200), unique=True, nullable=False)
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), nullable=False)


class EpisodeRow(Base):
    """One episode's metadata, its judged results and who is writing it."""

    __tablename__ = "episodes"

    id: Mapped[str] = mapped_column(String(64), primary_key=True)
    player_id: Mapped[int] = mapped_column(ForeignKey("players.id"), nullable=False)
    device: Mapped[str] = mapped_column(String(100), nullable=False)
    seed: Mapped[int] = mapped_column(Integer, nullable=False)
    scene_config: Mapped[dict] = mapped_column(JSON, nullable=False)
    player_params: Mapped[dict] = mapped_column(JSON, nullable=False)
    software_version: Mapped[str] = mapped_column(String(100), nullable=False)
    dataset: Mapped[str] = mapped_column(String(200), nullable=False, default="")
    frame_rate_hz: Mapped[float] = mapped_column(Float, nullable=False)
    started_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), nullable=False)
    ended_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True))
    status: Mapped[str] = mapped_column(String(20), nullable=False)
    # Judged results: NULL outcome = phase not judged; failure set only for failed phases.
    pour_outcome: Mapped[str | None] = mapped_column(String(20))
    pour_failure: Mapped[str | None] = mapped_column(String(30))
    flip_outcome: Mapped[str | None] = mapped_column(String(20))
    flip_failure: Mapped[str | None] = mapped_column(String(30))
    outcome: Mapped[str] = mapped_column(String(20), nullable=False)
    n_frames: Mapped[int] = mapped_column(Integer, nullable=False, default=0)
    n_events: Mapped[int] = mapped_column(Integer, nullable=False, default=0)
    # Liveness of the writer, used at start-up to tell an abandoned episode from a live one.
    writer_host: Mapped[str | None] = mapped_column(String(255))
    writer_pid: Mapped[int | None] = mapped_column(Integer)
    writer_process_start: Mapped[str | None] = mapped_column(String(40))
    heartbeat_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True))
    abort_reason: Mapped[str | None] = mapped_column(Text)

    __table_args__ = (
        Index("ix_episodes_status", "status"),
        Index("ix_episodes_started_at", "started_at"),
        Index("ix_episodes_dataset", "dataset"),
    )


class EventRow(Base):
    """One semantic event of an episode, in recording order (``seq``)."""

    __tablename__ = "events"

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    episode_id: Mapped[str] = mapped_column(ForeignKey("episodes.id", ondelete="CASCADE"), nullable=False)
    seq: Mapped[int] = mapped_column(Integer, nullable=False)
    kind: Mapped[str] = mapped_column(String(40), nullable=False)
    t: Mapped[float] = mapped_column(Float, nullable=False)
    frame_index: Mapped[int] = mapped_column(Integer, nullable=False)
    data: Mapped[dict] = mapped_column(JSON, nullable=False)

    __table_args__ = (UniqueConstraint("episode_id", "seq", name="uq_events_episode_seq"),)


class FrameChunkRow(Base):
    """Frames ``first_frame .. first_frame + n_frames - 1`` of an episode as compressed Parquet."""

    __tablename__ = "frame_chunks"

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    episode_id: Mapped[str] = mapped_column(ForeignKey("episodes.id", ondelete="CASCADE"), nullable=False)
    chunk_index: Mapped[int] = mapped_column(Integer, nullable=False)
    first_frame: Mapped[int] = mapped_column(Integer, nullable=False)
    n_frames: Mapped[int] = mapped_column(Integer, nullable=False)
    data: Mapped[bytes] = mapped_column(LargeBinary, nullable=False)

    __table_args__ = (UniqueConstraint("episode_id", "chunk_index", name="uq_frame_chunks_episode_chunk"),)


class ModelRow(Base):
    """A trained outcome-detector model file (the predictor's ``.npz``), shared by every server.

    ``data`` holds the file's bytes; ``sha256`` names them, so a server caches a model on disk once
    per content. ``card`` is the model card (training episodes, metrics, software versions).
    """

    __tablename__ = "models"

    id: Mapped[str] = mapped_column(String(64), primary_key=True)
    segment: Mapped[str] = mapped_column(String(20), nullable=False)
    dataset: Mapped[str] = mapped_column(String(200), nullable=False)
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), nullable=False)
    source: Mapped[str] = mapped_column(String(40), nullable=False)
    sha256: Mapped[str] = mapped_column(String(64), nullable=False)
    n_bytes: Mapped[int] = mapped_column(Integer, nullable=False)
    card: Mapped[dict] = mapped_column(JSON, nullable=False)
    data: Mapped[bytes] = mapped_column(LargeBinary, nullable=False)

    __table_args__ = (Index("ix_models_segment_created", "segment", "created_at"),)
