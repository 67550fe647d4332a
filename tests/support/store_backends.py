"""The project store's two backends for parametrized tests: a local folder (SQLite) and a PostgreSQL database.

``store_location`` is a factory of fresh, empty project locations on one backend;
tests that use it run once per backend. On PostgreSQL the frames root and the
shared cache point into the test's tmp_path (environment variables, so the
processes a test starts see them too).
"""

from __future__ import annotations

import itertools
import sqlite3
from pathlib import Path

import pytest

from labeling.project_location import CACHE_ENV, FRAMES_ROOT_ENV

BACKENDS = ("sqlite", "postgresql")


@pytest.fixture(params=BACKENDS)
def store_location(request, tmp_path, monkeypatch):
    """A function returning a new location each call: a folder under tmp_path, or a new database's URL."""
    if request.param == "sqlite":
        numbers = itertools.count()
        return lambda: tmp_path / f"project{next(numbers)}"
    server = request.getfixturevalue("postgres_server")
    monkeypatch.setenv(FRAMES_ROOT_ENV, str(tmp_path))
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "shared-cache"))
    return server.database


def raw_rows(location: str | Path, sql: str) -> list[tuple]:
    """Rows of one statement run on the project's database directly, past the store (SQLite or PostgreSQL)."""
    if isinstance(location, str):
        import psycopg

        with psycopg.connect(location, autocommit=True) as db:
            cursor = db.execute(sql)
            return [tuple(row) for row in cursor.fetchall()] if cursor.description else []
    db = sqlite3.connect(Path(location) / "barnlab.sqlite")
    try:
        rows = db.execute(sql).fetchall()
        db.commit()
        return rows
    finally:
        db.close()


def set_schema_version(location: str | Path, version: int) -> None:
    """Write the stored schema version directly (``PRAGMA user_version`` or the ``schema_version`` table)."""
    raw_rows(location, f"UPDATE schema_version SET version = {version}" if isinstance(location, str)
             else f"PRAGMA user_version = {version}")
