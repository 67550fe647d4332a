"""The project store's split plans: each plan's parameters and the role of every frame in every fold."""

from __future__ import annotations

import json
import time
from typing import Iterable

from labeling.errors import BarnlabError
from labeling.project_records import SplitInfo


class SplitStore:
    """The split-plan part of :class:`labeling.project.Project` (which provides ``_db``, ``_transaction``,
    ``_frame_id`` and ``label``)."""

    def save_split(self, name: str, params: dict, roles: Iterable[tuple[int, str, int, str]],
                   replace: bool = False) -> None:
        """Store a split plan: ``roles`` holds ``(fold, run, frame_index, role)``.

        A plan of that name is replaced only with ``replace``; the name check and the
        insert are one transaction, so of two processes saving one name, one fails.
        """
        frame_ids: dict[tuple[str, int], int] = {}
        rows = []
        for fold, run, index, role in roles:
            if (run, index) not in frame_ids:
                frame_ids[(run, index)] = self._frame_id(run, index)
            rows.append((fold, frame_ids[(run, index)], role))
        with self._transaction() as db:
            if db.execute("SELECT 1 FROM splits WHERE name = ?", (name,)).fetchone():
                if not replace:
                    raise BarnlabError(f"{self.label}: a split named {name!r} exists; replace it or choose "
                                       "another name", setting="replace")
                db.execute("DELETE FROM splits WHERE name = ?", (name,))
            split_id = db.insert("INSERT INTO splits (name, params, created) VALUES (?, ?, ?)",
                                 (name, json.dumps(params), time.time()))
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
            raise BarnlabError(f"{self.label}: no split named {name!r} (splits: {known})")
        return self._db.execute(
            "SELECT s.fold, r.name, f.idx, s.role FROM split_roles s JOIN frames f ON f.id = s.frame_id"
            " JOIN runs r ON r.id = f.run_id WHERE s.split_id = ? ORDER BY s.fold, r.id, f.idx",
            (row[0],)).fetchall()

    def delete_split(self, name: str) -> None:
        self.split_roles(name)
        with self._transaction() as db:
            db.execute("DELETE FROM splits WHERE name = ?", (name,))
