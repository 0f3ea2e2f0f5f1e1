"""Migrations from an empty database, on SQLite and PostgreSQL; WAL on SQLite."""

from __future__ import annotations

from pathlib import Path

import pytest
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from sqlalchemy import inspect, text

from server.storage.db import Database, migrate
from server.storage.models import Base
from tests.server.live_server import database_url


@pytest.mark.parametrize("backend", ["sqlite", "postgresql"])
def test_migrations_build_the_models_schema_from_empty(backend: str, tmp_path: Path) -> None:
    url = database_url(backend) or f"sqlite:///{tmp_path / 'empty.sqlite3'}"
    db = Database(url)
    try:
        assert inspect(db.engine).get_table_names() == []
        migrate(db.engine)
        migrate(db.engine)  # a second start finds nothing to do
        tables = set(inspect(db.engine).get_table_names())
        assert set(Base.metadata.tables) <= tables
        assert "alembic_version" in tables
        with db.engine.connect() as conn:
            context = MigrationContext.configure(conn, opts={"compare_type": True})
            assert compare_metadata(context, Base.metadata) == []  # migration == models
        if backend == "sqlite":
            with db.engine.connect() as conn:
                assert conn.execute(text("PRAGMA journal_mode")).scalar() == "wal"
    finally:
        db.close()
