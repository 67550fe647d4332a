"""The project store: one SQLite file (WAL mode) plus a cache folder.

Every user edit is one transaction, so a crash loses nothing that was reported
as saved. Several processes may open one project at once: SQLite's WAL mode
gives them safe shared access (readers never block, writers wait their turn).
Frames are referenced by path; paths inside the project folder are stored
relative to it so a project folder can be moved.
"""

from __future__ import annotations

import json
import sqlite3
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Iterator

import numpy as np

from labeling import masks
from labeling.errors import BarnlabError, InputError
from labeling.mask_check import frame_mask
from labeling.run import FrameRef, Intrinsics, Run
from labeling.staging import sweep_project

DB_NAME = "barnlab.sqlite"
CACHE_NAME = "cache"
SOURCES = ("prompt", "manual", "propagated", "model", "groundtruth", "imported")
HUMAN_SOURCES = ("prompt", "manual")  # made by a person in the editor: automatic runs never replace them
FRAME_STATUSES = ("todo", "in_progress", "done", "skipped")
DEFAULT_CLASSES = (("cow", "#e6194b", 2), ("silage", "#3cb44b", 1))
# How a class moves between frames: "moving" objects are propagated by prompting the
# segmenter, "static" ones by warping through depth and the camera pose.
MOTIONS = ("moving", "static")
STATIC_DEFAULT_CLASSES = ("silage",)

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


@dataclass(frozen=True)
class ClassInfo:
    id: int
    name: str
    color: str
    priority: int
    motion: str = "moving"  # one of MOTIONS


@dataclass(frozen=True)
class RunInfo:
    id: int
    name: str
    frame_count: int
    labeling_count: int
    source_format: str


@dataclass(frozen=True)
class Annotation:
    id: int
    run: str
    frame_index: int
    class_name: str
    rle: dict
    area: int
    source: str
    prompts: dict
    created: float
    updated: float

    def mask(self) -> np.ndarray:
        return masks.decode(self.rle)


@dataclass(frozen=True)
class SplitInfo:
    name: str
    params: dict
    created: float


class Project:
    """A barnlab project folder. Use :meth:`create` or :meth:`open`."""

    def __init__(self, folder: Path, connection: sqlite3.Connection):
        self.folder = folder
        self._db = connection

    # ----- opening -------------------------------------------------------

    @classmethod
    def create(cls, folder: str | Path) -> "Project":
        """Create a new project in ``folder`` (which may exist but must not hold a project)."""
        folder = Path(folder).expanduser().resolve()
        if (folder / DB_NAME).exists():
            raise InputError(folder, "already holds a barnlab project")
        if folder.exists() and not folder.is_dir():
            raise InputError(folder, "is a file, not a folder")
        folder.mkdir(parents=True, exist_ok=True)
        project = cls._connect(folder)
        with project._transaction() as db:
            db.executemany("INSERT INTO classes (name, color, priority) VALUES (?, ?, ?)", DEFAULT_CLASSES)
            db.executemany("UPDATE classes SET motion = 'static' WHERE name = ?",
                           [(name,) for name in STATIC_DEFAULT_CLASSES])
        return project

    @classmethod
    def open(cls, folder: str | Path) -> "Project":
        """Open an existing project, migrating its schema if it is older than this version."""
        folder = Path(folder).expanduser().resolve()
        if not (folder / DB_NAME).is_file():
            raise InputError(folder, f"is not a barnlab project (no {DB_NAME}); create one with `barnlab new`")
        sweep_project(folder)
        return cls._connect(folder)

    @classmethod
    def _connect(cls, folder: Path) -> "Project":
        path = folder / DB_NAME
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
        project = cls(folder, db)
        project._migrate(version)
        (folder / CACHE_NAME).mkdir(exist_ok=True)
        return project

    def _migrate(self, version: int) -> None:
        for target in range(version, SCHEMA_VERSION):
            try:
                with self._transaction() as db:
                    for statement in MIGRATIONS[target].split(";"):
                        if statement.strip():
                            db.execute(statement)
                    db.execute(f"PRAGMA user_version = {target + 1}")
            except sqlite3.Error as exc:
                self.close()
                raise InputError(self.folder / DB_NAME, f"cannot migrate schema {target} to {target + 1} ({exc}); "
                                                        "the file is unchanged") from None

    def close(self) -> None:
        self._db.close()

    def __enter__(self) -> "Project":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def cache_dir(self) -> Path:
        return self.folder / CACHE_NAME

    def _transaction(self):
        return _Transaction(self._db)

    def integrity_check(self) -> str:
        return self._db.execute("PRAGMA integrity_check").fetchone()[0]

    # ----- paths ---------------------------------------------------------

    def _store_path(self, path: Path | None) -> str | None:
        if path is None:
            return None
        path = Path(path).resolve()
        try:
            return path.relative_to(self.folder).as_posix()
        except ValueError:
            return str(path)

    def _load_path(self, stored: str | None) -> Path | None:
        if stored is None:
            return None
        path = Path(stored)
        return path if path.is_absolute() else self.folder / path

    # ----- runs ----------------------------------------------------------

    def add_run(self, run: Run) -> RunInfo:
        """Store ``run`` and its frames in one transaction."""
        if not run.frames:
            raise InputError(run.source or run.name, "run has no frames")
        k = run.intrinsics
        with self._transaction() as db:
            if db.execute("SELECT 1 FROM runs WHERE name = ?", (run.name,)).fetchone():
                raise BarnlabError(f"a run named {run.name!r} already exists in {self.folder}; pass another --name")
            cursor = db.execute(
                "INSERT INTO runs (name, source, source_format, width, height, fx, fy, cx, cy, distortion,"
                " depth_scale, groundtruth, meta, created) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (run.name, run.source, run.source_format, k.width, k.height, k.fx, k.fy, k.cx, k.cy,
                 json.dumps(list(k.distortion)), run.depth_scale, self._store_path(run.groundtruth),
                 json.dumps(run.meta), time.time()))
            run_id = cursor.lastrowid
            db.executemany(
                "INSERT INTO frames (run_id, idx, timestamp, color_path, depth_path, depth_timestamp, labeling)"
                " VALUES (?, ?, ?, ?, ?, ?, ?)",
                [(run_id, f.index, f.timestamp, self._store_path(f.color_path), self._store_path(f.depth_path),
                  f.depth_timestamp, int(f.labeling)) for f in run.frames])
        return self.run_info(run.name)

    def runs(self) -> list[RunInfo]:
        rows = self._db.execute(
            "SELECT r.id, r.name, COUNT(f.id), COALESCE(SUM(f.labeling), 0), r.source_format"
            " FROM runs r LEFT JOIN frames f ON f.run_id = r.id GROUP BY r.id ORDER BY r.id").fetchall()
        return [RunInfo(*row) for row in rows]

    def run_info(self, name: str) -> RunInfo:
        for info in self.runs():
            if info.name == name:
                return info
        raise self._no_run(name)

    def _no_run(self, name: str) -> BarnlabError:
        names = ", ".join(r.name for r in self.runs()) or "none"
        return BarnlabError(f"{self.folder}: no run named {name!r} (runs: {names})")

    def _run_id(self, name: str) -> int:
        row = self._db.execute("SELECT id FROM runs WHERE name = ?", (name,)).fetchone()
        if row is None:
            raise self._no_run(name)
        return row[0]

    def run(self, name: str) -> Run:
        """The stored run with every frame, paths resolved."""
        row = self._db.execute(
            "SELECT id, source, source_format, width, height, fx, fy, cx, cy, distortion, depth_scale,"
            " groundtruth, meta FROM runs WHERE name = ?", (name,)).fetchone()
        if row is None:
            raise self._no_run(name)
        run_id, source, fmt, w, h, fx, fy, cx, cy, dist, scale, gt, meta = row
        frames = [
            FrameRef(idx, ts, self._load_path(color), self._load_path(depth), dts, bool(lab))
            for idx, ts, color, depth, dts, lab in self._db.execute(
                "SELECT idx, timestamp, color_path, depth_path, depth_timestamp, labeling FROM frames"
                " WHERE run_id = ? ORDER BY idx", (run_id,))
        ]
        return Run(name, Intrinsics(w, h, fx, fy, cx, cy, tuple(json.loads(dist))), scale, frames,
                   self._load_path(gt), source, fmt, json.loads(meta))

    def set_frame_status(self, run: str, frame_index: int, status: str) -> None:
        if status not in FRAME_STATUSES:
            raise BarnlabError(f"unknown frame status {status!r}; use one of {', '.join(FRAME_STATUSES)}")
        with self._transaction() as db:
            db.execute("UPDATE frames SET status = ? WHERE id = ?", (status, self._frame_id(run, frame_index)))

    def frame_statuses(self, run: str) -> dict[int, str]:
        rows = self._db.execute("SELECT idx, status FROM frames WHERE run_id = ? AND labeling = 1",
                                (self._run_id(run),))
        return dict(rows.fetchall())

    def _frame_id(self, run: str, frame_index: int) -> int:
        row = self._db.execute("SELECT f.id FROM frames f JOIN runs r ON r.id = f.run_id"
                               " WHERE r.name = ? AND f.idx = ?", (run, frame_index)).fetchone()
        if row is None:
            self._run_id(run)
            raise BarnlabError(f"run {run!r} has no frame {frame_index}")
        return row[0]

    # ----- classes -------------------------------------------------------

    def classes(self) -> list[ClassInfo]:
        """Classes in label-index order (index 1, 2, ...; 0 is the implicit background)."""
        return [ClassInfo(*r) for r in self._db.execute(
            "SELECT id, name, color, priority, motion FROM classes ORDER BY id")]

    def class_info(self, name: str) -> ClassInfo:
        for info in self.classes():
            if info.name == name:
                return info
        known = ", ".join(c.name for c in self.classes())
        raise BarnlabError(f"{self.folder}: no class named {name!r} (classes: {known})")

    def add_class(self, name: str, color: str, priority: int, motion: str = "moving") -> ClassInfo:
        _check_motion(motion)
        with self._transaction() as db:
            if db.execute("SELECT 1 FROM classes WHERE name = ?", (name,)).fetchone():
                raise BarnlabError(f"a class named {name!r} already exists")
            db.execute("INSERT INTO classes (name, color, priority, motion) VALUES (?, ?, ?, ?)",
                       (name, color, priority, motion))
        return self.class_info(name)

    def update_class(self, name: str, *, new_name: str | None = None, color: str | None = None,
                     priority: int | None = None, motion: str | None = None) -> ClassInfo:
        info = self.class_info(name)
        _check_motion(motion or info.motion)
        with self._transaction() as db:
            db.execute("UPDATE classes SET name = ?, color = ?, priority = ?, motion = ? WHERE id = ?",
                       (new_name or info.name, color or info.color,
                        info.priority if priority is None else priority, motion or info.motion, info.id))
        return self.class_info(new_name or info.name)

    # ----- annotations ---------------------------------------------------

    _ANNOTATION_SELECT = (
        "SELECT a.id, r.name, f.idx, c.name, a.rle, a.area, a.source, a.prompts, a.created, a.updated"
        " FROM annotations a JOIN frames f ON f.id = a.frame_id JOIN runs r ON r.id = f.run_id"
        " JOIN classes c ON c.id = a.class_id")

    def add_annotation(self, run: str, frame_index: int, class_name: str, mask: np.ndarray | dict,
                       source: str, prompts: dict | None = None) -> Annotation:
        """Store one mask (bool array or COCO RLE) as a new annotation, committed on return."""
        rows = self._annotation_rows([(run, frame_index, class_name, mask, source, prompts or {})])
        with self._transaction() as db:
            (annotation_id,) = _insert_annotations(db, rows)
        return self.annotation(annotation_id)

    def add_annotations(self, items: Iterable[tuple[str, int, str, dict, str, dict]]) -> int:
        """Bulk insert ``(run, frame_index, class, rle, source, prompts)`` rows in one transaction."""
        rows = self._annotation_rows(items)
        with self._transaction() as db:
            _insert_annotations(db, rows)
        return len(rows)

    def replace_annotations(self, run: str, frame_index: int, classes: Iterable[str], sources: Iterable[str],
                            new_items: Iterable[tuple[str, np.ndarray | dict, str, dict]]
                            ) -> tuple[list[Annotation], list[Annotation]]:
        """Swap the frame's annotations of ``classes`` whose source is in ``sources`` for ``new_items``.

        ``new_items`` holds ``(class, mask or RLE, source, prompts)``. Deleting and
        inserting is one transaction, so a failure leaves the old annotations.
        Returns ``(removed, added)``; :meth:`restore_annotation` brings removed ones back.
        """
        classes, sources = set(classes), set(sources)
        rows = self._annotation_rows((run, frame_index, *item) for item in new_items)
        with self._transaction() as db:
            removed = [a for a in self.annotations(run, frame_index) if a.class_name in classes and a.source in sources]
            db.executemany("DELETE FROM annotations WHERE id = ?", [(a.id,) for a in removed])
            added = _insert_annotations(db, rows)
        return removed, [self.annotation(i) for i in added]

    def _annotation_rows(self, items: Iterable[tuple[str, int, str, np.ndarray | dict, str, dict]]) -> list[tuple]:
        """Checked INSERT rows for ``(run, frame_index, class, mask or RLE, source, prompts)`` items."""
        frame_ids, sizes = {}, {}
        class_ids = {c.name: c.id for c in self.classes()}
        now = time.time()
        rows = []
        for run, index, class_name, mask, source, prompts in items:
            if source not in SOURCES:
                raise BarnlabError(f"unknown annotation source {source!r}; use one of {', '.join(SOURCES)}")
            if (run, index) not in frame_ids:
                frame_ids[(run, index)] = self._frame_id(run, index)
            if class_name not in class_ids:
                self.class_info(class_name)
            if run not in sizes:
                sizes[run] = self._frame_size(run)
            rle, area = frame_mask(mask, run, index, sizes[run])
            rows.append((frame_ids[(run, index)], class_ids[class_name], json.dumps(rle), area,
                         source, json.dumps(prompts), now, now))
        return rows

    def _frame_size(self, run: str) -> tuple[int, int]:
        """``(height, width)`` of the frames of ``run``: every mask stored on them has this size."""
        row = self._db.execute("SELECT height, width FROM runs WHERE name = ?", (run,)).fetchone()
        if row is None:
            raise self._no_run(run)
        return row

    def update_annotation(self, annotation_id: int, mask: np.ndarray | dict, source: str | None = None,
                          prompts: dict | None = None) -> Annotation:
        old = self.annotation(annotation_id)
        rle, area = frame_mask(mask, old.run, old.frame_index, self._frame_size(old.run))
        with self._transaction() as db:
            db.execute("UPDATE annotations SET rle = ?, area = ?, source = ?, prompts = ?, updated = ? WHERE id = ?",
                       (json.dumps(rle), area, source or old.source,
                        json.dumps(old.prompts if prompts is None else prompts), time.time(), annotation_id))
        return self.annotation(annotation_id)

    def restore_annotation(self, annotation: Annotation) -> Annotation:
        """Put back a deleted annotation with its id and history (for undo)."""
        rle, area = frame_mask(annotation.rle, annotation.run, annotation.frame_index,
                               self._frame_size(annotation.run))
        with self._transaction() as db:
            db.execute(
                "INSERT INTO annotations (id, frame_id, class_id, rle, area, source, prompts, created, updated)"
                " VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (annotation.id, self._frame_id(annotation.run, annotation.frame_index),
                 self.class_info(annotation.class_name).id, json.dumps(rle), area,
                 annotation.source, json.dumps(annotation.prompts), annotation.created, time.time()))
        return self.annotation(annotation.id)

    def delete_annotation(self, annotation_id: int) -> None:
        with self._transaction() as db:
            db.execute("DELETE FROM annotations WHERE id = ?", (annotation_id,))

    def annotation(self, annotation_id: int) -> Annotation:
        row = self._db.execute(self._ANNOTATION_SELECT + " WHERE a.id = ?", (annotation_id,)).fetchone()
        if row is None:
            raise BarnlabError(f"no annotation with id {annotation_id}")
        return _annotation(row)

    def annotations(self, run: str | None = None, frame_index: int | None = None,
                    class_name: str | None = None) -> list[Annotation]:
        """Annotations filtered by run, frame and class, ordered by run, frame, then insertion."""
        return list(self.iter_annotations(run, frame_index, class_name))

    def iter_annotations(self, run: str | None = None, frame_index: int | None = None,
                         class_name: str | None = None) -> Iterator[Annotation]:
        clauses, args = [], []
        for column, value in (("r.name", run), ("f.idx", frame_index), ("c.name", class_name)):
            if value is not None:
                clauses.append(f"{column} = ?")
                args.append(value)
        if run is not None:
            self._run_id(run)
        where = (" WHERE " + " AND ".join(clauses)) if clauses else ""
        for row in self._db.execute(self._ANNOTATION_SELECT + where + " ORDER BY r.id, f.idx, a.id", args):
            yield _annotation(row)

    def labeled_counts(self, run: str) -> dict[str, int]:
        """Number of frames of ``run`` with at least one annotation, per class."""
        rows = self._db.execute(
            "SELECT c.name, COUNT(DISTINCT a.frame_id) FROM classes c"
            " LEFT JOIN annotations a ON a.class_id = c.id"
            " AND a.frame_id IN (SELECT id FROM frames WHERE run_id = ?) GROUP BY c.id ORDER BY c.id",
            (self._run_id(run),))
        return dict(rows.fetchall())

    def class_areas(self) -> dict[tuple[str, int], dict[str, int]]:
        """Annotated pixels per class of every annotated frame, keyed by ``(run, frame_index)`` (no RLE decoded)."""
        areas: dict[tuple[str, int], dict[str, int]] = {}
        for run, index, class_name, area in self._db.execute(
                "SELECT r.name, f.idx, c.name, SUM(a.area) FROM annotations a JOIN frames f ON f.id = a.frame_id"
                " JOIN runs r ON r.id = f.run_id JOIN classes c ON c.id = a.class_id GROUP BY a.frame_id, a.class_id"):
            areas.setdefault((run, index), {})[class_name] = area
        return areas

    def labeled_frames(self, run: str) -> list[int]:
        """Indices of the frames of ``run`` that carry at least one annotation."""
        rows = self._db.execute(
            "SELECT DISTINCT f.idx FROM frames f JOIN annotations a ON a.frame_id = f.id"
            " WHERE f.run_id = ? ORDER BY f.idx", (self._run_id(run),))
        return [r[0] for r in rows]

    # ----- splits --------------------------------------------------------

    def save_split(self, name: str, params: dict, roles: Iterable[tuple[int, str, int, str]]) -> None:
        """Store a split plan: ``roles`` holds ``(fold, run, frame_index, role)``; replaces a plan of that name."""
        frame_ids: dict[tuple[str, int], int] = {}
        rows = []
        for fold, run, index, role in roles:
            if (run, index) not in frame_ids:
                frame_ids[(run, index)] = self._frame_id(run, index)
            rows.append((fold, frame_ids[(run, index)], role))
        with self._transaction() as db:
            db.execute("DELETE FROM splits WHERE name = ?", (name,))
            split_id = db.execute("INSERT INTO splits (name, params, created) VALUES (?, ?, ?)",
                                  (name, json.dumps(params), time.time())).lastrowid
            db.executemany(f"INSERT INTO split_roles (split_id, fold, frame_id, role) VALUES ({split_id}, ?, ?, ?)",
                           rows)

    def splits(self) -> list[SplitInfo]:
        return [SplitInfo(n, json.loads(p), c)
                for n, p, c in self._db.execute("SELECT name, params, created FROM splits ORDER BY id")]

    def split_roles(self, name: str) -> list[tuple[int, str, int, str]]:
        """``(fold, run, frame_index, role)`` rows of a stored plan."""
        row = self._db.execute("SELECT id FROM splits WHERE name = ?", (name,)).fetchone()
        if row is None:
            known = ", ".join(s.name for s in self.splits()) or "none"
            raise BarnlabError(f"{self.folder}: no split named {name!r} (splits: {known})")
        return self._db.execute(
            "SELECT s.fold, r.name, f.idx, s.role FROM split_roles s JOIN frames f ON f.id = s.frame_id"
            " JOIN runs r ON r.id = f.run_id WHERE s.split_id = ? ORDER BY s.fold, r.id, f.idx",
            (row[0],)).fetchall()

    def delete_split(self, name: str) -> None:
        self.split_roles(name)
        with self._transaction() as db:
            db.execute("DELETE FROM splits WHERE name = ?", (name,))


def _check_motion(motion: str) -> None:
    if motion not in MOTIONS:
        raise BarnlabError(f"unknown class motion {motion!r}; use one of {', '.join(MOTIONS)}")


def _insert_annotations(db: sqlite3.Connection, rows: list[tuple]) -> list[int]:
    """Insert rows from :meth:`Project._annotation_rows` inside an open transaction; returns the new ids."""
    return [db.execute("INSERT INTO annotations (frame_id, class_id, rle, area, source, prompts, created, updated)"
                       " VALUES (?, ?, ?, ?, ?, ?, ?, ?)", row).lastrowid for row in rows]


def _annotation(row) -> Annotation:
    aid, run, idx, cls, rle, area, source, prompts, created, updated = row
    return Annotation(aid, run, idx, cls, json.loads(rle), area, source, json.loads(prompts), created, updated)


class _Transaction:
    """``with`` block running as one immediate SQLite transaction."""

    def __init__(self, db: sqlite3.Connection):
        self._db = db

    def __enter__(self) -> sqlite3.Connection:
        self._db.execute("BEGIN IMMEDIATE")
        return self._db

    def __exit__(self, exc_type, exc, tb) -> None:
        self._db.execute("COMMIT" if exc_type is None else "ROLLBACK")
