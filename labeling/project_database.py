"""The project's SQLite connection: sqlite's failures become one clear error that names the project file.

Every statement the store runs goes through :class:`Database`. A full disk, a
read-only file, a damaged page or a lock held too long becomes a
:class:`~labeling.errors.BarnlabError`, and the transaction it interrupted is
rolled back, so the file keeps what it held before.
"""

from __future__ import annotations

import shutil
import sqlite3
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator

from labeling.atomic import free_space
from labeling.errors import InputError
from labeling.project_dialect import statements

# sqlite's primary result codes (https://www.sqlite.org/rescode.html) that a user's situation causes.
SQLITE_BUSY, SQLITE_READONLY, SQLITE_IOERR, SQLITE_CORRUPT = 5, 8, 10, 11
SQLITE_FULL, SQLITE_CANTOPEN, SQLITE_NOTADB = 13, 14, 26
LOW_SPACE = 1 << 20  # bytes: an I/O error with less free space than this is a full disk


class ReadOnlyProject(InputError):
    """The project cannot be written (read-only folder, file or file system); nothing was changed."""

    def __init__(self, path: str | Path, detail: str = "this command changes it, so it did nothing"):
        super().__init__(path, f"the project is read-only: {detail}")


class DiskFull(InputError):
    """The disk holding the project is full; the change was rolled back."""


class DamagedDatabase(InputError):
    """The database file has damaged pages or is not a database; ``barnlab check`` tells what is readable."""

    def __init__(self, path: Path, detail: str):
        super().__init__(path, f"the project database is damaged ({detail}); "
                               f"run `barnlab check {path.parent}` to see what can be recovered")


def translate(exc: sqlite3.Error, path: Path) -> InputError | None:
    """The user-facing error for a sqlite failure on the database at ``path``; None where it is a bug."""
    if isinstance(exc, (sqlite3.IntegrityError, sqlite3.ProgrammingError, sqlite3.InterfaceError)):
        return None
    code = (getattr(exc, "sqlite_errorcode", None) or 0) & 0xFF
    if code in (SQLITE_FULL, SQLITE_IOERR):
        if code == SQLITE_FULL or shutil.disk_usage(path.parent).free < LOW_SPACE:
            return DiskFull(path, f"disk full: the change was not saved; {free_space(path.parent)} at {path.parent}")
        return InputError(path, f"disk I/O error ({exc}): the change was not saved")
    if code == SQLITE_READONLY:
        return ReadOnlyProject(path, f"{exc}; nothing was changed")
    if code in (SQLITE_CORRUPT, SQLITE_NOTADB):
        return DamagedDatabase(path, str(exc))
    if code == SQLITE_BUSY:
        return InputError(path, "another barnlab process kept the project locked for too long; "
                                "nothing was changed, try again")
    if code == SQLITE_CANTOPEN:
        return InputError(path, f"cannot be opened ({exc})")
    return None


@contextmanager
def translated(errors: type[Exception], translation: Callable[[Exception, object], Exception | None],
               where) -> Iterator[None]:
    """Raise ``errors`` inside the block as ``translation(exc, where)`` gives them (unchanged where it gives None)."""
    try:
        yield
    except errors as exc:
        error = translation(exc, where)
        if error is None:
            raise
        raise error from None


def sqlite_errors(path: Path):
    """Raise sqlite failures inside the block as the errors :func:`translate` gives."""
    return translated(sqlite3.Error, translate, path)


class Database:
    """A sqlite connection whose statements and transactions report failures through :func:`translate`."""

    Error = sqlite3.Error  # what a failed statement that :func:`translate` does not know raises

    def __init__(self, connection: sqlite3.Connection, path: Path, readonly: bool = False):
        self.connection = connection
        self.path = path
        self.label = str(path)
        self.readonly = readonly

    def execute(self, sql: str, args=()) -> "Cursor":
        with sqlite_errors(self.path):
            return Cursor(self.connection.execute(sql, args), self.path)

    def executemany(self, sql: str, rows) -> "Cursor":
        with sqlite_errors(self.path):
            return Cursor(self.connection.executemany(sql, rows), self.path)

    @contextmanager
    def transaction(self) -> Iterator["Database"]:
        """One immediate transaction: committed when the block ends, rolled back when it (or the commit) fails."""
        if self.readonly:
            raise ReadOnlyProject(self.path)
        with sqlite_errors(self.path):
            self.connection.execute("BEGIN IMMEDIATE")
            try:
                yield self
                self.connection.execute("COMMIT")
            except BaseException:
                if self.connection.in_transaction:  # sqlite rolls back by itself after some errors (a full disk)
                    self.connection.execute("ROLLBACK")
                raise

    def insert(self, sql: str, args=()) -> int:
        """Run one INSERT and return the new row's id."""
        return self.execute(sql, args).lastrowid

    def table_names(self) -> set[str]:
        return {row[0] for row in self.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}

    def schema_version(self) -> int:
        return self.execute("PRAGMA user_version").fetchone()[0]

    def apply_migration(self, script: str, version: int) -> None:
        """Run one migration script inside the open transaction and record ``version``."""
        for statement in statements(script):
            self.execute(statement)
        self.execute(f"PRAGMA user_version = {int(version)}")

    def integrity_check(self) -> str:
        return self.execute("PRAGMA integrity_check").fetchone()[0]

    def close(self) -> None:
        self.connection.close()


class Cursor:
    """A sqlite cursor whose row fetching reports failures (a damaged page read late) like :class:`Database`."""

    def __init__(self, cursor: sqlite3.Cursor, path: Path):
        self._cursor = cursor
        self._path = path
        self.lastrowid = cursor.lastrowid
        self.rowcount = cursor.rowcount

    def fetchone(self):
        with sqlite_errors(self._path):
            return self._cursor.fetchone()

    def fetchall(self) -> list:
        with sqlite_errors(self._path):
            return self._cursor.fetchall()

    def __iter__(self):
        while True:
            with sqlite_errors(self._path):
                rows = self._cursor.fetchmany(256)
            if not rows:
                return
            yield from rows
