"""The project database's schema, and finding, creating and opening it.

The schema has a version number (``PRAGMA user_version``; a ``schema_version``
table on PostgreSQL); each entry of :data:`MIGRATIONS` upgrades it by one, in one
transaction, when a project is opened. Both backends run the same list: the
statements are SQLite's, rewritten for PostgreSQL by :mod:`labeling.project_dialect`.
Only :func:`create_database` (a folder) and :func:`create_server_database` (a
shared project) make a database; opening requires an existing barnlab database
and opens a local one read-only where the project cannot be written.
"""

from __future__ import annotations

import os
import sqlite3
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator

from labeling.errors import InputError
from labeling.project_backend import Backend
from labeling.project_database import Database, ReadOnlyProject, sqlite_errors
from labeling.project_location import server_label
from labeling.project_postgres import ServerDatabase
from labeling.staging import staging_name

DB_NAME = "barnlab.sqlite"
SQLITE_MAGIC = b"SQLite format 3\x00"
TABLES = ("runs", "frames", "classes", "annotations", "splits", "split_roles")

# Each entry migrates the schema from version i to i + 1. Append, never edit.
MIGRATIONS: tuple[str, ...] = (
    """
    CREATE TABLE runs (
        id INTEGER PRIMARY KEY,
        name TEXT NOT NULL UNIQUE,
        source TEXT NOT NULL,
        source_format TEXT NOT NULL,
        width INTEGER NOT NULL, height INTEGER NOT NULL,
        fx REAL NOT NULL, fy REAL NOT NULL, cx REAL NOT NULL, cy REAL NOT NULL,
        distortion TEXT NOT NULL DEFAULT '[]',
        depth_scale REAL NOT NULL,
        groundtruth TEXT,
        meta TEXT NOT NULL DEFAULT '{}',
        created REAL NOT NULL
    );
    CREATE TABLE frames (
        id INTEGER PRIMARY KEY,
        run_id INTEGER NOT NULL REFERENCES runs(id) ON DELETE CASCADE,
        idx INTEGER NOT NULL,
        timestamp REAL NOT NULL,
        color_path TEXT NOT NULL,
        depth_path TEXT,
        depth_timestamp REAL,
        labeling INTEGER NOT NULL DEFAULT 1,
        status TEXT NOT NULL DEFAULT 'todo',
        UNIQUE (run_id, idx)
    );
    CREATE TABLE classes (
        id INTEGER PRIMARY KEY,
        name TEXT NOT NULL UNIQUE,
        color TEXT NOT NULL,
        priority INTEGER NOT NULL
    );
    CREATE TABLE annotations (
        id INTEGER PRIMARY KEY,
        frame_id INTEGER NOT NULL REFERENCES frames(id) ON DELETE CASCADE,
        class_id INTEGER NOT NULL REFERENCES classes(id) ON DELETE CASCADE,
        rle TEXT NOT NULL,
        area INTEGER NOT NULL,
        source TEXT NOT NULL,
        prompts TEXT NOT NULL DEFAULT '{}',
        created REAL NOT NULL,
        updated REAL NOT NULL
    );
    CREATE INDEX annotations_frame ON annotations(frame_id);
    CREATE INDEX annotations_class ON annotations(class_id);
    CREATE TABLE splits (
        id INTEGER PRIMARY KEY,
        name TEXT NOT NULL UNIQUE,
        params TEXT NOT NULL,
        created REAL NOT NULL
    );
    CREATE TABLE split_roles (
        split_id INTEGER NOT NULL REFERENCES splits(id) ON DELETE CASCADE,
        fold INTEGER NOT NULL,
        frame_id INTEGER NOT NULL REFERENCES frames(id) ON DELETE CASCADE,
        role TEXT NOT NULL,
        PRIMARY KEY (split_id, fold, frame_id)
    );
    """,
    """
    ALTER TABLE classes ADD COLUMN motion TEXT NOT NULL DEFAULT 'moving';
    UPDATE classes SET motion = 'static' WHERE name = 'silage';
    """,
    # Annotation ids are never reused (exports, undo and outside tools refer to them): rebuild the table with
    # AUTOINCREMENT. Copying the rows with their ids sets sqlite_sequence to the largest one.
    """
    CREATE TABLE annotations_v3 (
        id INTEGER PRIMARY KEY AUTOINCREMENT,
        frame_id INTEGER NOT NULL REFERENCES frames(id) ON DELETE CASCADE,
        class_id INTEGER NOT NULL REFERENCES classes(id) ON DELETE CASCADE,
        rle TEXT NOT NULL,
        area INTEGER NOT NULL,
        source TEXT NOT NULL,
        prompts TEXT NOT NULL DEFAULT '{}',
        created REAL NOT NULL,
        updated REAL NOT NULL
    );
    INSERT INTO annotations_v3 (id, frame_id, class_id, rle, area, source, prompts, created, updated)
        SELECT id, frame_id, class_id, rle, area, source, prompts, created, updated FROM annotations;
    DROP TABLE annotations;
    ALTER TABLE annotations_v3 RENAME TO annotations;
    CREATE INDEX annotations_frame ON annotations(frame_id);
    CREATE INDEX annotations_class ON annotations(class_id);
    """,
    # Shared work: each annotation's author, each frame's version and who made it, claims on frames.
    # Portable SQL: the PostgreSQL backend runs the same statements.
    """
    ALTER TABLE annotations ADD COLUMN author TEXT NOT NULL DEFAULT '';
    ALTER TABLE frames ADD COLUMN version INTEGER NOT NULL DEFAULT 0;
    ALTER TABLE frames ADD COLUMN edited_by TEXT NOT NULL DEFAULT '';
    CREATE TABLE claims (
        frame_id INTEGER PRIMARY KEY REFERENCES frames(id) ON DELETE CASCADE,
        user_name TEXT NOT NULL,
        seen DOUBLE PRECISION NOT NULL
    );
    CREATE INDEX annotations_author ON annotations(author);
    """,
)
SCHEMA_VERSION = len(MIGRATIONS)



def check_database_file(folder: Path) -> Path:
    """The project's database path, once it is a file that may be a barnlab database (else InputError)."""
    path = folder / DB_NAME
    leftovers = [name + "/" for name in ("cache", "runs") if (folder / name).is_dir()]
    if not path.is_file():
        if leftovers:
            raise InputError(path, f"is missing, though the folder holds {' and '.join(leftovers)}: "
                                   "the project's database was lost; restore it from a backup")
        raise InputError(folder, f"is not a barnlab project (no {DB_NAME}); create one with `barnlab new`")
    try:
        with open(path, "rb") as handle:
            head = handle.read(len(SQLITE_MAGIC))
    except OSError as exc:
        raise InputError(path, f"cannot be read ({exc.strerror})") from None
    if not head:
        lost = (f"the folder holds {' and '.join(leftovers)}, so the project's database was lost or truncated: "
                "restore it from a backup") if leftovers else "`barnlab new` creates a project"
        raise InputError(path, f"is empty (0 bytes), not a barnlab database; {lost}")
    if head != SQLITE_MAGIC:
        raise InputError(path, "is not a barnlab database (not an SQLite file)")
    return path


def check_schema(db: Backend) -> int:
    """The schema version of a barnlab database; InputError where it is none or a newer one."""
    version = db.schema_version()
    tables = db.table_names()
    if version > SCHEMA_VERSION:
        raise InputError(db.path, f"was written by a newer barnlab (schema {version}, "
                                  f"this one knows {SCHEMA_VERSION})")
    shared = isinstance(db.path, str)
    if version == 0 or not tables & set(TABLES):
        kind = f"tables: {', '.join(sorted(tables))}" if tables else "no tables"
        if shared:
            raise InputError(db.path, f"holds no barnlab project ({kind}); `barnlab new URL` makes one in an "
                                      "empty database, `barnlab share PROJECT URL` copies a local one there")
        raise InputError(db.path, f"is an SQLite database but not a barnlab project ({kind})")
    missing = [name for name in TABLES if name not in tables]
    if missing:
        hint = "" if shared else f"; run `barnlab check {db.path.parent}`"
        raise InputError(db.path, f"lacks the tables {', '.join(missing)}{hint}")
    return version


def writable(folder: Path) -> bool:
    """Whether this process may write the project's database and create its WAL files."""
    path = folder / DB_NAME
    files = [path, *(p for p in (Path(f"{path}-wal"), Path(f"{path}-shm")) if p.exists())]
    return all(os.access(p, os.W_OK) for p in (folder, *files))


def open_database(folder: Path, write: bool) -> Database:
    """Open the existing barnlab database of ``folder``, migrated to this version.

    A project this process cannot write is opened read-only (``write=False``) or
    refused with :class:`ReadOnlyProject` (``write=True``).
    """
    path = check_database_file(folder)
    if writable(folder):
        db = Database(_connect(path, "rw"), path)
    elif write:
        raise ReadOnlyProject(path)
    else:
        db = Database(connect_readonly(path), path, readonly=True)
    try:
        version = check_schema(db)
        if version < SCHEMA_VERSION and db.readonly:
            raise ReadOnlyProject(path, f"its schema {version} must be upgraded to {SCHEMA_VERSION} once, "
                                        "which needs it writable")
        if not db.readonly:
            db.execute("PRAGMA journal_mode=WAL")
            db.execute("PRAGMA synchronous=FULL")
        db.execute("PRAGMA foreign_keys=ON")
        migrate(db, version)
    except BaseException:
        db.close()
        raise
    return db


def create_database(folder: Path, fill: Callable[[Database], None]) -> None:
    """Write a new database for ``folder``: the schema and what ``fill`` inserts, complete before it appears.

    It is built under a temporary name and linked into place, so a crash leaves no
    half-made project and an existing database is never replaced.
    """
    path = folder / DB_NAME
    staging = staging_name(path, "tmp")  # a killed `barnlab new` leaves it for labeling.staging to clean
    try:
        folder.mkdir(parents=True, exist_ok=True)
        if not os.access(folder, os.W_OK):
            raise InputError(folder, "is not writable: no project can be created there")
        db = Database(sqlite3.connect(staging, isolation_level=None), path)
        try:
            migrate(db, 0)
            with db.transaction():
                fill(db)
        finally:
            db.close()
        try:
            os.link(staging, path)
        except FileExistsError:
            raise InputError(folder, "already holds a barnlab project") from None
        except OSError:  # a file system without hard links: rename, after one more look
            if path.exists():
                raise InputError(folder, "already holds a barnlab project") from None
            os.rename(staging, path)
    except OSError as exc:
        raise InputError(folder, f"cannot hold a new project ({exc.strerror})") from None
    finally:
        for leftover in (staging, Path(f"{staging}-journal")):
            leftover.unlink(missing_ok=True)


def migrate(db: Backend, version: int) -> None:
    """Apply the migrations from ``version`` on, each in its own transaction.

    Each transaction reads the version again, so of two clients opening an old
    shared project at once, one migrates and the other finds it done.
    """
    for target in range(version, SCHEMA_VERSION):
        try:
            with db.transaction():
                if db.schema_version() == target:
                    db.apply_migration(MIGRATIONS[target], target + 1)
        except db.Error as exc:
            what = "database" if isinstance(db.path, str) else "file"
            raise InputError(db.path, f"cannot migrate schema {target} to {target + 1} ({_one_line(exc)}); "
                                      f"the {what} is unchanged") from None


def open_server_database(url: str) -> ServerDatabase:
    """Connect to the shared project at ``url`` and migrate it to this version."""
    db = ServerDatabase(url, server_label(url))
    try:
        migrate(db, check_schema(db))
    except BaseException:
        db.close()
        raise
    return db


@contextmanager
def empty_server_schema(url: str, why: str, version: int = SCHEMA_VERSION) -> Iterator[ServerDatabase]:
    """A transaction on the empty database at ``url`` holding the schema up to ``version``, committed when the
    block ends; InputError (saying ``why`` it must be empty) where the database holds tables.

    PostgreSQL's DDL is transactional, so a failure leaves the database empty.
    """
    db = ServerDatabase(url, server_label(url))
    try:
        with db.transaction():
            tables = db.table_names()
            if tables:
                raise InputError(db.label, f"is not empty (tables: {', '.join(sorted(tables))}); {why}")
            for target, script in enumerate(MIGRATIONS[:version]):
                db.apply_migration(script, target + 1)
            yield db
    finally:
        db.close()


def create_server_database(url: str, fill: Callable[[Backend], None]) -> None:
    """Make a new shared project in the empty database at ``url``: the schema and what ``fill`` inserts."""
    with empty_server_schema(url, "a new project needs an empty database and never replaces one") as db:
        fill(db)


def _one_line(exc: Exception) -> str:
    return " ".join(str(exc).split())


def _connect(path: Path, mode: str, immutable: bool = False) -> sqlite3.Connection:
    """A connection to the existing file at ``path`` (``mode`` rw or ro); never creates one."""
    uri = f"{path.as_uri()}?mode={mode}" + ("&immutable=1" if immutable else "")
    with sqlite_errors(path):
        return sqlite3.connect(uri, uri=True, isolation_level=None, timeout=10.0, check_same_thread=False)


def connect_readonly(path: Path) -> sqlite3.Connection:
    """A read-only connection; where sqlite cannot make the WAL index (no -shm), the file is read as immutable."""
    db = _connect(path, "ro")
    with sqlite_errors(path):
        try:
            db.execute("SELECT count(*) FROM sqlite_master").fetchone()
            return db
        except sqlite3.OperationalError:  # unable to open: no -shm, and none can be created
            db.close()
    wal = Path(f"{path}-wal")
    if wal.exists() and wal.stat().st_size:
        raise ReadOnlyProject(path, f"{wal.name} holds changes not yet in {path.name}, and sqlite cannot read "
                                    "them without writing; open the project once where it is writable")
    return _connect(path, "ro", immutable=True)
