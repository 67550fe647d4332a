"""The project store: runs, frames, classes and annotations, in a folder's SQLite file or on PostgreSQL.

Every user edit is one transaction, so a crash loses nothing that was reported
as saved. Several processes may open one project at once: SQLite's WAL mode
gives them safe shared access (readers never block, writers wait their turn);
on PostgreSQL writers take turns the same way. Frames are referenced by path;
paths inside the project folder (a shared project: its frames root) are stored
relative to it so a project can be moved. Opening, paths and the cache are
:mod:`labeling.project_access`; the schema and its migrations
:mod:`labeling.project_schema`; every statement goes through a backend
(:mod:`labeling.project_backend`), which turns the database's failures into
clear errors.
"""

from __future__ import annotations

import json
import time
from typing import Iterable, Iterator

import numpy as np

from labeling.errors import BarnlabError, InputError, RunExists
from labeling.mask_check import frame_mask
from labeling.project_access import ProjectAccess
from labeling.project_backend import Backend
from labeling.project_classes import ClassStore, add_default_classes
from labeling.project_records import Annotation, ClassInfo, RunInfo, annotation_from_row  # noqa: F401 (re-exported)
from labeling.project_schema import DB_NAME  # noqa: F401 (the project file's name: part of the store's API)
from labeling.project_splits import SplitStore
from labeling.project_team import TeamStore, current_user
from labeling.run import FrameRef, Intrinsics, Run

SOURCES = ("prompt", "manual", "propagated", "model", "groundtruth", "imported")
HUMAN_SOURCES = ("prompt", "manual")  # made by a person in the editor: automatic runs never replace them
FRAME_STATUSES = ("todo", "in_progress", "done", "skipped")


class Project(TeamStore, ProjectAccess, SplitStore, ClassStore):
    """A barnlab project: a folder, or a shared one on PostgreSQL. Use :meth:`create` or :meth:`open`."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.user, self._seen, self._written = current_user(), {}, {}  # see labeling.project_team

    @classmethod
    def _fill_new(cls, db: Backend) -> None:
        add_default_classes(db)

    # ----- runs ----------------------------------------------------------

    def add_run(self, run: Run) -> RunInfo:
        """Store ``run`` and its frames in one transaction."""
        if not run.frames:
            raise InputError(run.source or run.name, "run has no frames")
        k = run.intrinsics
        with self._transaction() as db:
            if db.execute("SELECT 1 FROM runs WHERE name = ?", (run.name,)).fetchone():
                raise RunExists(run.name, self.label)
            run_id = db.insert(
                "INSERT INTO runs (name, source, source_format, width, height, fx, fy, cx, cy, distortion,"
                " depth_scale, groundtruth, meta, created) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (run.name, run.source, run.source_format, k.width, k.height, k.fx, k.fy, k.cx, k.cy,
                 json.dumps(list(k.distortion)), run.depth_scale, self._store_path(run.groundtruth),
                 json.dumps(run.meta), time.time()))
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
        return BarnlabError(f"{self.label}: no run named {name!r} (runs: {names})")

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

    def delete_run(self, name: str) -> None:
        """Delete a run with its frames, annotations and their split roles, in one transaction."""
        with self._transaction() as db:
            db.execute("DELETE FROM runs WHERE id = ?", (self._run_id(name),))

    def set_frame_status(self, run: str, frame_index: int, status: str) -> None:
        if status not in FRAME_STATUSES:
            raise BarnlabError(f"unknown frame status {status!r}; use one of {', '.join(FRAME_STATUSES)}")
        frame_id = self._frame_id(run, frame_index)
        with self._transaction() as db:
            self._edited(db, [frame_id])
            db.execute("UPDATE frames SET status = ? WHERE id = ?", (status, frame_id))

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

    # ----- annotations ---------------------------------------------------

    _ANNOTATION_SELECT = (
        "SELECT a.id, r.name, f.idx, c.name, a.rle, a.area, a.source, a.prompts, a.created, a.updated, a.author"
        " FROM annotations a JOIN frames f ON f.id = a.frame_id JOIN runs r ON r.id = f.run_id"
        " JOIN classes c ON c.id = a.class_id")

    def add_annotation(self, run: str, frame_index: int, class_name: str, mask: np.ndarray | dict,
                       source: str, prompts: dict | None = None) -> Annotation:
        """Store one mask (bool array or COCO RLE) as a new annotation, committed on return."""
        rows = self._annotation_rows([(run, frame_index, class_name, mask, source, prompts or {})])
        with self._transaction() as db:
            self._edited(db, [row[0] for row in rows])
            (annotation_id,) = _insert_annotations(db, rows)
        return self.annotation(annotation_id)

    def add_annotations(self, items: Iterable[tuple[str, int, str, dict, str, dict]]) -> int:
        """Bulk insert ``(run, frame_index, class, rle, source, prompts)`` rows in one transaction."""
        rows = self._annotation_rows(items)
        with self._transaction() as db:
            self._edited(db, [row[0] for row in rows])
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
            self._edited(db, [self._frame_id(run, frame_index)])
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
                         source, json.dumps(prompts), now, now, self.user))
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
            self._edited(db, [self._frame_id(old.run, old.frame_index)])
            db.execute("UPDATE annotations SET rle = ?, area = ?, source = ?, prompts = ?, updated = ? WHERE id = ?",
                       (json.dumps(rle), area, source or old.source,
                        json.dumps(old.prompts if prompts is None else prompts), time.time(), annotation_id))
        return self.annotation(annotation_id)

    def restore_annotation(self, annotation: Annotation) -> Annotation:
        """Put back a deleted annotation with its id and history (for undo)."""
        rle, area = frame_mask(annotation.rle, annotation.run, annotation.frame_index,
                               self._frame_size(annotation.run))
        frame_id = self._frame_id(annotation.run, annotation.frame_index)
        with self._transaction() as db:
            self._edited(db, [frame_id])
            db.execute(
                "INSERT INTO annotations (id, frame_id, class_id, rle, area, source, prompts, created, updated,"
                " author) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (annotation.id, frame_id, self.class_info(annotation.class_name).id, json.dumps(rle), area,
                 annotation.source, json.dumps(annotation.prompts), annotation.created, time.time(),
                 annotation.author))
        return self.annotation(annotation.id)

    def delete_annotation(self, annotation_id: int) -> None:
        with self._transaction() as db:
            frames = db.execute("SELECT frame_id FROM annotations WHERE id = ?", (annotation_id,)).fetchall()
            self._edited(db, [row[0] for row in frames])
            db.execute("DELETE FROM annotations WHERE id = ?", (annotation_id,))

    def annotation(self, annotation_id: int) -> Annotation:
        row = self._db.execute(self._ANNOTATION_SELECT + " WHERE a.id = ?", (annotation_id,)).fetchone()
        if row is None:
            raise BarnlabError(f"no annotation with id {annotation_id}")
        return annotation_from_row(row)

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
            yield annotation_from_row(row)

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
                " JOIN runs r ON r.id = f.run_id JOIN classes c ON c.id = a.class_id GROUP BY r.id, f.id, c.id"):
            areas.setdefault((run, index), {})[class_name] = area
        return areas

    def labeled_frames(self, run: str) -> list[int]:
        """Indices of the frames of ``run`` that carry at least one annotation."""
        rows = self._db.execute(
            "SELECT DISTINCT f.idx FROM frames f JOIN annotations a ON a.frame_id = f.id"
            " WHERE f.run_id = ? ORDER BY f.idx", (self._run_id(run),))
        return [r[0] for r in rows]


def _insert_annotations(db: Backend, rows: list[tuple]) -> list[int]:
    """Insert rows from :meth:`Project._annotation_rows` inside an open transaction; returns the new ids."""
    return [db.insert("INSERT INTO annotations (frame_id, class_id, rle, area, source, prompts, created, updated,"
                      " author) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)", row) for row in rows]
