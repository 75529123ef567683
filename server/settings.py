"""The server's one typed settings object, read from ``PANCAKE_*`` environment variables."""

from __future__ import annotations

from pathlib import Path

from pydantic import Field, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

DATABASE_FILE_NAME = "pancake.sqlite3"


class Settings(BaseSettings):
    """Settings of every ``pancake`` command and of the server.

    ``PANCAKE_DATA_DIR`` holds the embedded SQLite store (and other files the server writes);
    ``PANCAKE_DATABASE_URL`` overrides the store with any SQLAlchemy URL, for example
    ``postgresql://user:pass@host/db`` for a store shared by several servers.
    """

    model_config = SettingsConfigDict(env_prefix="PANCAKE_", extra="ignore")

    data_dir: Path = Field(default=Path("./data"), description="directory for the embedded store")
    database_url: str | None = Field(default=None, description="SQLAlchemy URL of the store")
    host: str = Field(default="127.0.0.1", description="address the server binds (0.0.0.0 to expose it)")
    port: int = Field(default=8000, ge=0, le=65535, description="the server's one public port")
    admin_token: str | None = Field(default=None, description="token of the admin routes (unset: disabled)")
    cors_origins: list[str] = Field(default_factory=list, description="extra origins allowed by CORS")
    max_upload_bytes: int = Field(default=64 * 1024 * 1024, gt=0, description="largest episode upload")
    log_json: bool = Field(default=False, description="log one JSON object per line")
    max_sessions: int = Field(
        default=16, ge=1, description="live game sessions at most; a create beyond answers 503 (Retry-After)"
    )
    session_idle_timeout_s: float = Field(
        default=300.0, gt=0, description="a session with no controller message for this long (s) ends"
    )
    state_rate_hz: float = Field(
        default=30.0, gt=0, le=60, description="rate of a session's state messages (Hz)"
    )
    session_steps_per_command: int = Field(
        default=4,
        description="1/240 s physics steps per command tick: 4 reads the latest pose at 60 Hz, 1 at 240 Hz",
    )
    ws_pose_rate_hz: float = Field(
        default=240.0, gt=0, description="client messages per second a connection may send (sustained)"
    )
    ws_pose_burst: int = Field(default=120, ge=1, description="client messages a connection may send at once")
    model_dir: Path | None = Field(
        default=None,
        description="directory of live-alert models <segment>.npz (unset: <data_dir>/models); "
        "the packaged default model is used for a segment without one",
    )
    viewer_enabled: bool = Field(default=True, description="stream each session's scene to a viser viewer")
    session_fluid_threads: int = Field(
        default=1,
        ge=1,
        description="CPU threads of each pouring session's SPH solver: one per session lets several "
        "sessions share the cores without oversubscribing them",
    )

    @field_validator("session_steps_per_command")
    @classmethod
    def _divides_frame(cls, v: int) -> int:
        if v not in (1, 2, 4):
            raise ValueError(f"must be 1, 2 or 4 (240, 120 or 60 Hz commands), got {v}")
        return v

    def models_path(self) -> Path:
        """Where live-alert models are looked up first: ``model_dir``, else ``<data_dir>/models``."""
        return self.model_dir if self.model_dir is not None else self.data_dir / "models"

    def store_url(self) -> str:
        """The store's SQLAlchemy URL: ``database_url`` if set, else a SQLite file in ``data_dir``."""
        if self.database_url:
            return self.database_url
        return f"sqlite:///{(self.data_dir / DATABASE_FILE_NAME).resolve()}"
