"""Initial schema: players, episodes, events, frame chunks.

Revision ID: 0001
Revises:
Create Date: 2026-12-13
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0001"
down_revision = None
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "players",
        sa.Column("id", sa.Integer, primary_key=True, autoincrement=True),
        sa.Column("name", sa.String(200), nullable=False, unique=True),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
    )
    op.create_table(
        "episodes",
        sa.Column("id", sa.String(64), primary_key=True),
        sa.Column("player_id", sa.Integer, sa.ForeignKey("players.id"), nullable=False),
        sa.Column("device", sa.String(100), nullable=False),
        sa.Column("seed", sa.Integer, nullable=False),
        sa.Column("scene_config", sa.JSON, nullable=False),
        sa.Column("player_params", sa.JSON, nullable=False),
        sa.Column("software_version", sa.String(100), nullable=False),
        sa.Column("dataset", sa.String(200), nullable=False),
        sa.Column("frame_rate_hz", sa.Float, nullable=False),
        sa.Column("started_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("ended_at", sa.DateTime(timezone=True)),
        sa.Column("status", sa.String(20), nullable=False),
        sa.Column("pour_outcome", sa.String(20)),
        sa.Column("pour_failure", sa.String(30)),
        sa.Column("flip_outcome", sa.String(20)),
        sa.Column("flip_failure", sa.String(30)),
        sa.Column("outcome", sa.String(20), nullable=False),
        sa.Column("n_frames", sa.Integer, nullable=False),
        sa.Column("n_events", sa.Integer, nullable=False),
        sa.Column("writer_host", sa.String(255)),
        sa.Column("writer_pid", sa.Integer),
        sa.Column("writer_process_start", sa.String(40)),
        sa.Column("heartbeat_at", sa.DateTime(timezone=True)),
        sa.Column("abort_reason", sa.Text),
    )
    op.create_index("ix_episodes_status", "episodes", ["status"])
    op.create_index("ix_episodes_started_at", "episodes", ["started_at"])
    op.create_index("ix_episodes_dataset", "episodes", ["dataset"])
    op.create_table(
        "events",
        sa.Column("id", sa.Integer, primary_key=True, autoincrement=True),
        sa.Column(
            "episode_id", sa.String(64), sa.ForeignKey("episodes.id", ondelete="CASCADE"), nullable=False
        ),
        sa.Column("seq", sa.Integer, nullable=False),
        sa.Column("kind", sa.String(40), nullable=False),
        sa.Column("t", sa.Float, nullable=False),
        sa.Column("frame_index", sa.Integer, nullable=False),
        sa.Column("data", sa.JSON, nullable=False),
        sa.UniqueConstraint("episode_id", "seq", name="uq_events_episode_seq"),
    )
    op.create_table(
        "frame_chunks",
        sa.Column("id", sa.Integer, primary_key=True, autoincrement=True),
        sa.Column(
            "episode_id", sa.String(64), sa.ForeignKey("episodes.id", ondelete="CASCADE"), nullable=False
        ),
        sa.Column("chunk_index", sa.Integer, nullable=False),
        sa.Column("first_frame", sa.Integer, nullable=False),
        sa.Column("n_frames", sa.Integer, nullable=False),
        sa.Column("data", sa.LargeBinary, nullable=False),
        sa.UniqueConstraint("episode_id", "chunk_index", name="uq_frame_chunks_episode_chunk"),
    )


def downgrade() -> None:
    op.drop_table("frame_chunks")
    op.drop_table("events")
    op.drop_index("ix_episodes_dataset", "episodes")
    op.drop_index("ix_episodes_started_at", "episodes")
    op.drop_index("ix_episodes_status", "episodes")
    op.drop_table("episodes")
    op.drop_table("players")
