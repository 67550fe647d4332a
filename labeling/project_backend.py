"""The project store's backend interface: what :class:`labeling.project.Project` needs of a database.

Two backends implement it: :class:`labeling.project_database.Database` (SQLite, the
embedded default: one file in the project folder) and
:class:`labeling.project_postgres.ServerDatabase` (PostgreSQL, a shared project).
Statements are written once, in SQLite's dialect with ``?`` placeholders.
"""

from __future__ import annotations

from contextlib import AbstractContextManager
from pathlib import Path
from typing import Iterable, Protocol


class Backend(Protocol):
    path: Path | str  # the database file, or the server's ``host:port/db``: what errors name
    label: str  # the same, as text
    readonly: bool
    Error: type[Exception]  # what a failed statement that the backend's error translation does not know raises

    def execute(self, sql: str, args=()):
        """Run one statement; the result has ``fetchone``, ``fetchall``, iteration and ``rowcount``."""

    def executemany(self, sql: str, rows: Iterable) -> object: ...

    def insert(self, sql: str, args=()) -> int:
        """Run one INSERT and return the new row's id."""

    def transaction(self) -> AbstractContextManager["Backend"]:
        """One write transaction (writers take turns): committed when the block ends, rolled back when it fails."""

    def table_names(self) -> set[str]: ...

    def schema_version(self) -> int: ...

    def apply_migration(self, script: str, version: int) -> None:
        """Run one entry of ``MIGRATIONS`` inside the open transaction and record ``version``."""

    def integrity_check(self) -> str: ...

    def close(self) -> None: ...
