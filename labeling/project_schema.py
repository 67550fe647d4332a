"""The project database's schema, and opening it: versioned migrations, the connection, transactions.

The schema has a version number (``PRAGMA user_version``); each entry of
:data:`MIGRATIONS` upgrades it by one, in one transaction, when a project is opened.
"""

from __future__ import annotations

import sqlite3
from pathlib import Path

from labeling.errors import InputError

DB_NAME = "barnlab.sqlite"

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
)
SCHEMA_VERSION = len(MIGRATIONS)


def connect(path: Path) -> sqlite3.Connection:
    """Open the database at ``path`` (WAL mode, foreign keys on) and bring its schema up to date."""
    try:
        db = sqlite3.connect(path, isolation_level=None, timeout=10.0, check_same_thread=False)
        db.execute("PRAGMA journal_mode=WAL")
        db.execute("PRAGMA synchronous=FULL")
        db.execute("PRAGMA foreign_keys=ON")
        version = db.execute("PRAGMA user_version").fetchone()[0]
    except sqlite3.DatabaseError as exc:
        raise InputError(path, f"is not a readable project database ({exc})") from None
    if version > SCHEMA_VERSION:
        db.close()
        raise InputError(path, f"was written by a newer barnlab (schema {version}, "
                               f"this one knows {SCHEMA_VERSION})")
    migrate(db, path, version)
    return db


def migrate(db: sqlite3.Connection, path: Path, version: int) -> None:
    """Apply the migrations from ``version`` on, each in its own transaction; close ``db`` if one fails."""
    for target in range(version, SCHEMA_VERSION):
        try:
            with Transaction(db):
                for statement in MIGRATIONS[target].split(";"):
                    if statement.strip():
                        db.execute(statement)
                db.execute(f"PRAGMA user_version = {target + 1}")
        except sqlite3.Error as exc:
            db.close()
            raise InputError(path, f"cannot migrate schema {target} to {target + 1} ({exc}); "
                                   "the file is unchanged") from None


class Transaction:
    """``with`` block running as one immediate SQLite transaction."""

    def __init__(self, db: sqlite3.Connection):
        self._db = db

    def __enter__(self) -> sqlite3.Connection:
        self._db.execute("BEGIN IMMEDIATE")
        return self._db

    def __exit__(self, exc_type, exc, tb) -> None:
        self._db.execute("COMMIT" if exc_type is None else "ROLLBACK")
