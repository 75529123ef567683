"""Shared fixtures: stores on SQLite and (when configured) PostgreSQL."""

from __future__ import annotations

import os
import uuid
from collections.abc import Iterator

import pytest

POSTGRES_URL_ENV = "PANCAKE_TEST_POSTGRES_URL"
"""Admin URL of a PostgreSQL server for the ``postgres`` tests; each test gets its own database."""


def _postgres_database(admin_url: str) -> Iterator[str]:
    """Create a fresh database on the server at ``admin_url``; yield its URL; drop it afterwards."""
    from sqlalchemy import create_engine, text
    from sqlalchemy.engine import make_url

    name = f"pancake_test_{uuid.uuid4().hex[:12]}"
    url = make_url(admin_url.replace("postgresql://", "postgresql+psycopg://", 1))
    admin = create_engine(url, isolation_level="AUTOCOMMIT")
    with admin.connect() as conn:
        conn.execute(text(f'CREATE DATABASE "{name}"'))
    try:
        yield url.set(database=name).render_as_string(hide_password=False)
    finally:
        with admin.connect() as conn:
            conn.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        admin.dispose()


@pytest.fixture(params=["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)])
def store_url(request, tmp_path) -> Iterator[str]:
    """A URL of an empty store: a SQLite file, and a PostgreSQL database for the ``postgres`` variant."""
    if request.param == "sqlite":
        yield f"sqlite:///{tmp_path / 'store.sqlite3'}"
        return
    yield from _postgres_database(_postgres_admin_url())


def _postgres_admin_url() -> str:
    """The PostgreSQL admin URL of the ``postgres`` tests: they fail in CI without it, else skip."""
    admin_url = os.environ.get(POSTGRES_URL_ENV)
    if not admin_url:
        if os.environ.get("CI"):
            pytest.fail(f"{POSTGRES_URL_ENV} is not set; .ci/run must start PostgreSQL and set it")
        pytest.skip(f"set {POSTGRES_URL_ENV} to run the PostgreSQL variant")
    return admin_url


@pytest.fixture
def postgres_url() -> Iterator[str]:
    """The URL of a fresh, empty PostgreSQL database (for tests marked ``postgres``)."""
    yield from _postgres_database(_postgres_admin_url())


@pytest.fixture
def store(store_url):
    from server.store import Store

    opened = Store.open(store_url)
    yield opened
    opened.close()
