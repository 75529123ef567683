"""Alembic environment: runs on the connection that :func:`server.store.migrate.upgrade` passes in."""

from __future__ import annotations

from alembic import context

from server.store.tables import Base

target_metadata = Base.metadata
connection = context.config.attributes.get("connection")
if connection is None:
    raise RuntimeError("run migrations through server.store.migrate.upgrade(engine), not the alembic CLI")

context.configure(connection=connection, target_metadata=target_metadata, render_as_batch=True)
with context.begin_transaction():
    if connection.dialect.name == "postgresql":
        # Several servers may start at once against one shared store: serialise their upgrades.
        connection.exec_driver_sql("SELECT pg_advisory_xact_lock(7411020)")
    context.run_migrations()
