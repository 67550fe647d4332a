"""The shared project's PostgreSQL backend: the store's statements on a psycopg connection pool.

:class:`ServerDatabase` offers what :class:`labeling.project_database.Database`
offers for SQLite (see :mod:`labeling.project_backend`), the statements rewritten
by :mod:`labeling.project_dialect`. Statements outside a transaction run on any
pooled connection (autocommit); a transaction holds one connection for its
block, in the thread that opened it, and takes a transaction-level advisory lock
first, so writers take turns as SQLite's ``BEGIN IMMEDIATE`` makes them.
Failures become one line naming the server (:mod:`labeling.project_server_errors`).
"""

from __future__ import annotations

import threading
from contextlib import contextmanager
from typing import Iterator

from labeling.project_dialect import statements, to_postgres
from labeling.project_server_errors import ServerUnreachable, server_errors

CONNECT_TIMEOUT = 10  # seconds to wait for the server (connecting, or a free pooled connection)
POOL_SIZE = 4
WRITE_LOCK = 0x6261726E  # advisory lock key ("barn") every write transaction holds until it ends
VERSION_TABLE = "schema_version"


class ServerDatabase:
    """A PostgreSQL database holding one shared project, reached through a connection pool."""

    readonly = False  # what a role may not do, the server refuses (a permission error, one line)

    def __init__(self, url: str, label: str):
        import psycopg
        from psycopg_pool import ConnectionPool

        self.Error = psycopg.Error  # what a failed statement that the error translation does not know raises
        self.url, self.label, self.path = url, label, label
        self._local = threading.local()
        with server_errors(label):  # one direct connection first: the pool would only time out on a bad URL
            psycopg.connect(url, connect_timeout=CONNECT_TIMEOUT, application_name="barnlab").close()
        self.pool = ConnectionPool(url, min_size=1, max_size=POOL_SIZE, timeout=CONNECT_TIMEOUT, open=False,
                                   kwargs={"autocommit": True, "connect_timeout": CONNECT_TIMEOUT,
                                           "application_name": "barnlab"})
        try:
            with server_errors(label):
                self.pool.open(wait=True, timeout=CONNECT_TIMEOUT)
        except BaseException:
            self.pool.close()
            raise

    @contextmanager
    def _connection(self) -> Iterator:
        held = getattr(self._local, "connection", None)
        if held is not None:
            yield held
            return
        with self.pool.connection() as connection:
            yield connection

    @contextmanager
    def _errors(self) -> Iterator[None]:
        """Translate failures (:func:`server_errors`); after a lost connection, drop the pool's broken ones,
        so the next statement connects afresh instead of failing on the next stale connection."""
        try:
            with server_errors(self.label):
                yield
        except ServerUnreachable:
            if getattr(self._local, "connection", None) is None:
                self.pool.check()
            raise

    def execute(self, sql: str, args=()) -> "Rows":
        with self._errors(), self._connection() as connection:
            cursor = connection.execute(to_postgres(sql), tuple(args))
            return Rows(cursor.fetchall() if cursor.description else [], cursor.rowcount)

    def executemany(self, sql: str, rows) -> "Rows":
        with self._errors(), self._connection() as connection:
            cursor = connection.cursor()
            cursor.executemany(to_postgres(sql), [tuple(row) for row in rows])
            return Rows([], cursor.rowcount)

    def insert(self, sql: str, args=()) -> int:
        """Run one INSERT and return the new row's id."""
        return self.execute(sql + " RETURNING id", args).fetchone()[0]

    @contextmanager
    def transaction(self) -> Iterator["ServerDatabase"]:
        """One transaction on one connection: committed when the block ends, rolled back when it fails."""
        with self._errors(), self.pool.connection() as connection, connection.transaction():
            connection.execute("SELECT pg_advisory_xact_lock(%s)", (WRITE_LOCK,))
            self._local.connection = connection
            try:
                yield self
            finally:
                self._local.connection = None

    def table_names(self) -> set[str]:
        return {row[0] for row in self.execute(
            "SELECT table_name FROM information_schema.tables WHERE table_schema = current_schema()")}

    def schema_version(self) -> int:
        if VERSION_TABLE not in self.table_names():
            return 0
        row = self.execute(f"SELECT version FROM {VERSION_TABLE}").fetchone()
        return row[0] if row else 0

    def apply_migration(self, script: str, version: int) -> None:
        """Run one migration script inside the open transaction and record ``version``."""
        for statement in statements(script):
            self.execute(statement)
        self.sync_ids()
        self.execute(f"CREATE TABLE IF NOT EXISTS {VERSION_TABLE} (version INTEGER NOT NULL)")
        self.execute(f"DELETE FROM {VERSION_TABLE}")
        self.execute(f"INSERT INTO {VERSION_TABLE} (version) VALUES (?)", (version,))

    def sync_ids(self) -> None:
        """Move each id sequence past the largest id stored (rows copied with their ids leave it behind).

        A sequence is never moved back, so ids given out once are never given out again.
        """
        for table, column in self.execute(
                "SELECT table_name, column_name FROM information_schema.columns"
                " WHERE table_schema = current_schema() AND is_identity = 'YES'").fetchall():
            sequence = self.execute("SELECT pg_get_serial_sequence(?, ?)", (table, column)).fetchone()[0]
            last, called = self.execute(f"SELECT last_value, is_called FROM {sequence}").fetchone()
            largest = self.execute(f"SELECT COALESCE(MAX({column}), 0) FROM {table}").fetchone()[0]
            self.execute("SELECT setval(?, ?, false)", (sequence, max(largest + 1, last + 1 if called else last)))

    def copy_rows(self, table: str, columns: list[str], rows) -> int:
        """Write ``rows`` into ``table`` by COPY (the fast bulk path) in the open transaction; returns how many."""
        count = 0
        with self._errors(), self._connection() as connection:
            with connection.cursor().copy(f"COPY {table} ({', '.join(columns)}) FROM STDIN") as copy:
                for row in rows:
                    copy.write_row(row)
                    count += 1
        return count

    def integrity_check(self) -> str:
        """``ok``: the server keeps pages and foreign keys consistent itself; it has no check to run per database."""
        self.execute("SELECT 1")
        return "ok"

    def close(self) -> None:
        self.pool.close()


class Rows:
    """A statement's rows, fetched whole (the connection goes back to the pool at once)."""

    def __init__(self, rows: list, rowcount: int):
        self._rows, self.rowcount = rows, rowcount

    def fetchone(self):
        return self._rows[0] if self._rows else None

    def fetchall(self) -> list:
        return list(self._rows)

    def __iter__(self):
        return iter(self._rows)
