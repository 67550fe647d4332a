"""`barnlab share`: copy a local project into an empty PostgreSQL database, in one transaction, counts verified.

Every table of the local database is copied with its ids (parents before the
tables that refer to them), by COPY; the id sequences are moved past the copied
ids, each table's row count is compared on both sides, and only then is the
transaction committed, so a failure leaves the database empty. Frame paths
stored relative to the project folder become relative to the shared project's
frames root: the folder's frames go on the shared storage, and each client
points ``BARNLAB_FRAMES_ROOT`` at its mount of them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from labeling.errors import BarnlabError, InputError
from labeling.project import Project
from labeling.project_location import FRAMES_ROOT_ENV
from labeling.project_schema import empty_server_schema


@dataclass(frozen=True)
class Shared:
    """What :func:`share_project` copied: rows per table, and how the frame paths are stored."""

    target: str  # host:port/db
    counts: dict[str, int]
    relative_frames: int
    absolute_frames: int

    def describe(self) -> str:
        rows = ", ".join(f"{table} {n}" for table, n in self.counts.items())
        text = f"shared to {self.target}: {rows} rows, counts verified"
        if self.relative_frames:
            text += (f"; {self.relative_frames} frame paths are relative to the frames root: put the project "
                     f"folder's frames on the shared storage and set {FRAMES_ROOT_ENV} to its mount on each client")
        if self.absolute_frames:
            text += f"; {self.absolute_frames} frame paths are absolute: other clients need them at the same paths"
        return text


def share_project(folder: str | Path, url: str) -> Shared:
    """Copy the local project in ``folder`` into the empty database at ``url`` (see the module's docstring)."""
    with Project.open(folder, write=False) as source:
        if source.shared:
            raise InputError(source.label, "is already a shared project; `barnlab share` copies a local folder")
        local = source._db
        tables = _parents_first(local)
        with empty_server_schema(url, "share copies a project into an empty database only",
                                 local.schema_version()) as target:
            counts = {}
            for table in tables:
                columns = [row[1] for row in local.execute(f"PRAGMA table_info({table})")]
                counts[table] = target.copy_rows(
                    table, columns, local.execute(f"SELECT {', '.join(columns)} FROM {table}"))
            target.sync_ids()
            for table, count in counts.items():
                found = target.execute(f"SELECT COUNT(*) FROM {table}").fetchone()[0]
                if found != count:
                    raise BarnlabError(f"{target.label}: {table} holds {found} rows after the copy, the "
                                       f"project {count}; nothing was shared")
        absolute = local.execute("SELECT COUNT(*) FROM frames WHERE color_path LIKE '/%'").fetchone()[0]
    return Shared(target.label, counts, counts.get("frames", 0) - absolute, absolute)


def _parents_first(db) -> list[str]:
    """The local database's tables, each after the tables its foreign keys refer to."""
    names = sorted(name for name in db.table_names() if not name.startswith("sqlite_"))  # not SQLite's own
    parents = {name: {row[2] for row in db.execute(f"PRAGMA foreign_key_list({name})")} - {name} for name in names}
    ordered: list[str] = []
    while len(ordered) < len(names):
        ready = [n for n in names if n not in ordered and parents[n] <= set(ordered)]
        if not ready:
            raise BarnlabError(f"{db.label}: the tables' foreign keys form a cycle; cannot order the copy")
        ordered += ready
    return ordered
