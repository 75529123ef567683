"""The server's one typed settings object, read from ``PANCAKE_*`` environment variables."""

from __future__ import annotations

from pathlib import Path

from pydantic import Field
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

    def store_url(self) -> str:
        """The store's SQLAlchemy URL: ``database_url`` if set, else a SQLite file in ``data_dir``."""
        if self.database_url:
            return self.database_url
        return f"sqlite:///{(self.data_dir / DATABASE_FILE_NAME).resolve()}"
