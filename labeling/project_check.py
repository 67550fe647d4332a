"""`barnlab check`: what is wrong with a project database, what of it can be read, and a copy of what can.

The check never writes the project: it opens the database read-only, runs
sqlite's integrity and foreign-key checks, compares the schema version, reads
every table row by row (past damaged pages) and checks every readable mask
against its frame (``decode_masks``: decoding it).
:func:`recover_project` writes the readable rows into a new project.
"""

from __future__ import annotations

import json
import sqlite3
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from labeling import masks
from labeling.errors import InputError
from labeling.project_database import Database
from labeling.project_schema import (DB_NAME, SCHEMA_VERSION, TABLES, check_database_file, check_schema,
                                     connect_readonly, create_database)

SHOWN = 10  # problems of one kind listed by name; the rest are counted
# Columns holding frame or ground-truth paths, stored relative to the project folder where they lie inside it.
PATH_COLUMNS = {"frames": ("color_path", "depth_path"), "runs": ("groundtruth",)}


@dataclass
class TableRows:
    """The rows of one table that could be read, by rowid; ``complete`` when the whole table was read."""

    name: str
    columns: list[str]
    rows: dict[int, tuple]
    complete: bool


@dataclass
class CheckReport:
    """What :func:`check_project` found; ``lines()`` is the text the CLI prints."""

    path: Path
    version: int
    problems: list[str] = field(default_factory=list)
    tables: dict[str, TableRows] = field(default_factory=dict)
    bad_masks: list[int] = field(default_factory=list)  # ids of annotations whose mask is not valid
    last_annotation_id: int = 0  # the largest annotation id ever handed out, as far as it can be read

    @property
    def healthy(self) -> bool:
        return not self.problems

    def lines(self, hint: bool = True) -> list[str]:
        """The report as text; ``hint`` adds how to recover an unhealthy project."""
        lines = [f"{self.path}: schema {self.version}, " + ("healthy" if self.healthy else
                                                            f"{len(self.problems)} problems")]
        lines += [f"problem: {p}" for p in self.problems]
        for table in self.tables.values():
            readable = f"{len(table.rows)} rows" + ("" if table.complete else " readable (the rest is lost)")
            lines.append(f"  {table.name:12} {readable}")
        if hint and not self.healthy:
            lines.append(f"recover the readable rows into a new project with `barnlab check {self.path.parent} "
                         "--recover NEW_FOLDER`")
        return lines

    def to_dict(self) -> dict:
        return {"path": str(self.path), "version": self.version, "healthy": self.healthy, "problems": self.problems,
                "tables": {t.name: {"readable": len(t.rows), "complete": t.complete} for t in self.tables.values()},
                "bad_masks": self.bad_masks}


def check_project(folder: str | Path, decode_masks: bool = False) -> CheckReport:
    """Check the database of the project in ``folder`` without changing it; ``decode_masks`` decodes every mask
    (thorough, slower) instead of reading its area from the RLE."""
    folder = Path(folder).expanduser().resolve()
    path = check_database_file(folder)
    db = Database(connect_readonly(path), path, readonly=True)
    try:
        version = check_schema(db)
        report = CheckReport(path, version)
        _sqlite_checks(db.connection, report)
        for name in TABLES:
            report.tables[name] = table = _readable_rows(db.connection, name)
            if not table.complete:
                report.problems.append(f"table {name}: rows on damaged pages cannot be read")
        report.bad_masks = _bad_masks(report.tables, decode_masks)
        report.last_annotation_id = _last_annotation_id(db.connection, report.tables["annotations"])
        if report.bad_masks:
            report.problems.append(f"{len(report.bad_masks)} annotations hold masks that are not valid (ids "
                                   + ", ".join(map(str, report.bad_masks[:SHOWN]))
                                   + (", ..." if len(report.bad_masks) > SHOWN else "") + ")")
    finally:
        db.close()
    return report


def recover_project(folder: str | Path, out: str | Path) -> tuple[CheckReport, dict[str, int]]:
    """Write a new project at ``out`` with every readable row of ``folder``'s database that still fits.

    Rows keep their ids. A row whose parent row was lost (a frame of an unreadable
    run, say) and an annotation whose mask does not decode to its stored area are left out. Frame paths
    are made absolute, so the new project finds the old one's frames. Returns the
    check report and the number of rows copied per table.
    """
    folder = Path(folder).expanduser().resolve()
    out = Path(out).expanduser().resolve()
    if (out / DB_NAME).exists():
        raise InputError(out, "already holds a barnlab project; pick a new folder for the recovered one")
    if out == folder:
        raise InputError(out, "is the damaged project itself; pick a new folder for the recovered one")
    report = check_project(folder, decode_masks=True)
    copied: dict[str, int] = {}

    def fill(db: Database) -> None:
        kept: dict[str, set[int]] = {}  # ids copied, per table
        bad = set(report.bad_masks)
        for name in TABLES:
            table = report.tables[name]
            target = [row[1] for row in db.execute(f"PRAGMA table_info({name})").fetchall()]
            columns = [c for c in table.columns if c in target]  # an older schema's columns; new ones get defaults
            parents = [(table.columns.index(row[3]), row[2])  # (column, parent table) of each foreign key
                       for row in db.execute(f"PRAGMA foreign_key_list({name})").fetchall()]
            ids = [table.columns.index("id")] if "id" in table.columns else []
            rows = [row for row in table.rows.values()
                    if all(row[i] in kept[parent] for i, parent in parents)
                    and not (name == "annotations" and row[ids[0]] in bad)]
            db.executemany(f"INSERT INTO {name} ({', '.join(columns)}) VALUES ({', '.join('?' * len(columns))})",
                           [[_absolute(folder, name, c, row[table.columns.index(c)]) for c in columns]
                            for row in rows])
            kept[name] = {row[i] for row in rows for i in ids}
            copied[name] = len(rows)
        # ids of lost annotations are not handed out again either
        last = report.last_annotation_id
        if not db.execute("UPDATE sqlite_sequence SET seq = max(seq, ?) WHERE name = 'annotations'", (last,)).rowcount:
            db.execute("INSERT INTO sqlite_sequence (name, seq) VALUES ('annotations', ?)", (last,))

    create_database(out, fill)
    return report, copied


def _sqlite_checks(db: sqlite3.Connection, report: CheckReport) -> None:
    """sqlite's integrity and foreign-key checks, as problems; a damaged file can fail them part way."""
    try:
        messages = [line for row in db.execute("PRAGMA integrity_check(100)") for line in row[0].splitlines()]
    except sqlite3.DatabaseError as exc:
        messages = [str(exc)]
    if messages != ["ok"]:
        report.problems += [f"integrity: {m}" for m in messages[:SHOWN]]
        if len(messages) > SHOWN:
            report.problems.append(f"integrity: {len(messages) - SHOWN} more messages")
    try:
        orphans: dict[tuple[str, str], int] = {}
        for table, _rowid, parent, _fk in db.execute("PRAGMA foreign_key_check"):
            orphans[(table, parent)] = orphans.get((table, parent), 0) + 1
    except sqlite3.DatabaseError as exc:
        report.problems.append(f"foreign keys cannot be checked ({exc})")
        return
    report.problems += [f"{count} rows of {table} refer to missing rows of {parent}"
                        for (table, parent), count in orphans.items()]


def _readable_rows(db: sqlite3.Connection, name: str) -> TableRows:
    """Every row of table ``name`` that can be read: a scan, then (past a damaged page) one rowid at a time."""
    columns = [row[1] for row in db.execute(f"PRAGMA table_info({name})")]
    select = f"SELECT rowid, {', '.join(columns)} FROM {name}"
    rows: dict[int, tuple] = {}
    try:
        for row in db.execute(select + " ORDER BY rowid"):
            rows[row[0]] = row[1:]
        return TableRows(name, columns, rows, True)
    except sqlite3.DatabaseError:
        pass
    try:
        top = db.execute(f"SELECT max(rowid) FROM {name}").fetchone()[0] or 0
    except sqlite3.DatabaseError:
        top = 0
    for rowid in range(1, max(top, max(rows, default=0) + 100_000) + 1):
        if rowid not in rows:
            try:
                row = db.execute(select + " WHERE rowid = ?", (rowid,)).fetchone()
            except sqlite3.DatabaseError:
                continue
            if row is not None:
                rows[rowid] = row[1:]
    return TableRows(name, columns, dict(sorted(rows.items())), False)


def _last_annotation_id(db: sqlite3.Connection, annotations: TableRows) -> int:
    try:
        row = db.execute("SELECT seq FROM sqlite_sequence WHERE name = 'annotations'").fetchone()
    except sqlite3.DatabaseError:
        row = None
    return max([row[0] if row else 0, *annotations.rows])


def _bad_masks(tables: dict[str, TableRows], decode: bool) -> list[int]:
    """Ids of readable annotations whose RLE is not a mask of its frame's size with the stored area.

    The area is read from the RLE (fast: no mask is made), with ``decode`` from the decoded mask too,
    which also finds counts that do not add up to the frame (about 1 ms per 640x480 mask).
    """
    def column(table: TableRows, row: tuple, name: str):
        return row[table.columns.index(name)]

    runs, frames, annotations = tables["runs"], tables["frames"], tables["annotations"]
    size = {column(runs, r, "id"): [column(runs, r, "height"), column(runs, r, "width")] for r in runs.rows.values()}
    frame_size = {column(frames, f, "id"): size.get(column(frames, f, "run_id")) for f in frames.rows.values()}
    bad = []
    for row in annotations.rows.values():
        area = column(annotations, row, "area")
        try:
            rle = json.loads(column(annotations, row, "rle"))
            size = frame_size.get(column(annotations, row, "frame_id")) or list(rle["size"])
            ok = list(rle["size"]) == size and masks.area(rle) == area <= size[0] * size[1]
            if ok and decode:
                ok = int(np.count_nonzero(masks.decode(rle))) == area
        except (ValueError, TypeError, KeyError, OverflowError):
            ok = False
        if not ok:
            bad.append(column(annotations, row, "id"))
    return bad


def _absolute(folder: Path, table: str, column: str, value):
    """``value``, made an absolute path inside ``folder`` where it is a stored relative path."""
    if column in PATH_COLUMNS.get(table, ()) and value is not None and not Path(value).is_absolute():
        return str(folder / value)
    return value
