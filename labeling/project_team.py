"""The project store's shared-work part: who saved what, frame versions, claims on frames, progress per person.

Several annotators share one project. Each session of the store has a user name
(:func:`current_user`); every annotation records its author. Every change to a
frame (its annotations or its status) raises the frame's version and notes who
made it. A session remembers the version of each frame it has opened
(:meth:`TeamStore.see_frame`, the app does when it shows a frame); a change to such
a frame that someone else changed since then is refused with
:class:`EditConflict`, and the transaction is rolled back. Frames a session never
opened (the command line's one-shot edits) are changed without that check. The check is one
conditional UPDATE, so it is atomic on SQLite and on PostgreSQL alike.

Opening a frame claims it (:meth:`TeamStore.claim_frame`); a claim nobody
touched for :data:`CLAIM_IDLE` seconds has expired. Claim times come from the
clients' clocks.
"""

from __future__ import annotations

import getpass
import os
import time
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Iterable, Iterator, NamedTuple

from labeling.errors import BarnlabError
from labeling.project_changes import CHANNEL

CLAIM_IDLE = 600.0  # seconds without activity after which a claim has expired
UNKNOWN_AUTHOR = "unknown"  # annotations saved before authors were recorded


def current_user(setting: str | None = None) -> str:
    """Who is annotating: the app's setting, else ``$BARNLAB_USER``, else the operating system's login."""
    for name in (setting, os.environ.get("BARNLAB_USER")):
        if name and name.strip():
            return name.strip()
    try:
        return getpass.getuser()
    except (KeyError, OSError):  # no login name (a container without a passwd entry)
        return UNKNOWN_AUTHOR


@dataclass(frozen=True)
class Claim:
    """Who holds a frame, and when they last worked on it (``time.time()``)."""

    run: str
    frame_index: int
    user: str
    seen: float


class PersonProgress(NamedTuple):
    """One annotator's share of the work: annotations saved and the frames they lie on."""

    user: str
    annotations: int
    frames: int

    def describe(self) -> str:
        return f"{self.user}: {self.frames} frames, {self.annotations} annotations"


class EditConflict(BarnlabError):
    """Someone else changed the frame after this session saw it; nothing was saved."""

    def __init__(self, run: str, frame_index: int, by: str, me: str):
        self.run, self.frame_index, self.by = run, frame_index, by
        who = "you saved it in another window" if by == me else f"{by} saved it"
        super().__init__(f"frame {frame_index} of run {run!r} changed after you opened it ({who}); your change "
                         "was not saved. Reload the frame to see the newer masks, then edit again")


class TeamStore:
    """The shared-work part of :class:`labeling.project.Project` (which provides ``_db``, ``_frame_id``,
    ``_run_id``, ``user`` and the ``_seen`` and ``_written`` version maps)."""

    @contextmanager
    def _transaction(self) -> Iterator:
        """One transaction (see :meth:`Backend.transaction`); the frame versions it wrote count as seen once
        it has committed."""
        self._written = {}
        with self._db.transaction() as db:
            yield db
        self._seen.update(self._written)

    def _edited(self, db, frame_ids: Iterable[int]) -> None:
        """Inside a transaction: count a change to each frame, refused where someone changed it since this
        session saw it; the change keeps this user's claim on the frame alive."""
        for frame_id in sorted(set(frame_ids)):
            seen = self._seen.get(frame_id)
            bump = "UPDATE frames SET version = version + 1, edited_by = ? WHERE id = ?"
            cursor = (db.execute(bump, (self.user, frame_id)) if seen is None
                      else db.execute(bump + " AND version = ?", (self.user, frame_id, seen)))
            if cursor.rowcount == 0:
                run, index, by = db.execute("SELECT r.name, f.idx, f.edited_by FROM frames f JOIN runs r"
                                            " ON r.id = f.run_id WHERE f.id = ?", (frame_id,)).fetchone()
                raise EditConflict(run, index, by, self.user)
            if seen is not None:  # a frame this session opened: its own change is seen too
                self._written[frame_id] = seen + 1
            db.execute("UPDATE claims SET seen = ? WHERE frame_id = ? AND user_name = ?",
                       (time.time(), frame_id, self.user))
        self._notify(db)

    def _notify(self, db) -> None:
        """Inside a transaction on a shared project: tell the LISTENing windows (at commit) that it changed."""
        if self.shared:
            db.execute("SELECT pg_notify(?, ?)", (CHANNEL, self.user))

    # ----- versions -------------------------------------------------------

    def frame_version(self, run: str, frame_index: int) -> tuple[int, str]:
        """The frame's version and who made it (``""`` before anyone changed it)."""
        return tuple(self._db.execute("SELECT version, edited_by FROM frames WHERE id = ?",
                                      (self._frame_id(run, frame_index),)).fetchone())

    def see_frame(self, run: str, frame_index: int, version: int | None = None) -> int:
        """Note that this session has seen the frame as it is now (opened or reloaded it), or as it was at
        ``version`` (seen by another session of the same work); returns that version."""
        frame_id = self._frame_id(run, frame_index)
        if version is None:
            version = self._db.execute("SELECT version FROM frames WHERE id = ?", (frame_id,)).fetchone()[0]
        self._seen[frame_id] = version
        return version

    def seen_version(self, run: str, frame_index: int) -> int | None:
        """The version of the frame this session last saw or made; None where it never opened the frame."""
        return self._seen.get(self._frame_id(run, frame_index))

    def data_version(self) -> int:
        """A number that changes whenever another connection commits to a local project (SQLite's data_version;
        a shared one notifies instead, see :mod:`labeling.project_changes`)."""
        return self._db.execute("PRAGMA data_version").fetchone()[0]

    # ----- claims ---------------------------------------------------------

    def claim_frame(self, run: str, frame_index: int, now: float | None = None,
                    leaving: tuple[str, int] | None = None) -> Claim:
        """Claim the frame for this user, or renew the claim; returns the claim that holds it, which is
        someone else's where they hold a claim that has not expired. The claim on the frame ``leaving``
        (run, index) is released in the same transaction."""
        now = time.time() if now is None else now
        frame_id = self._frame_id(run, frame_index)
        left = None if leaving is None else self._frame_id(*leaving)
        with self._transaction() as db:
            if left is not None:
                db.execute("DELETE FROM claims WHERE frame_id = ? AND user_name = ?", (left, self.user))
            db.execute("UPDATE frames SET version = version WHERE id = ?", (frame_id,))  # PostgreSQL: lock the row
            self._notify(db)  # the claim, or the one released: others' strips change
            db.execute("DELETE FROM claims WHERE frame_id = ? AND seen < ?", (frame_id, now - CLAIM_IDLE))
            row = db.execute("SELECT user_name, seen FROM claims WHERE frame_id = ?", (frame_id,)).fetchone()
            if row is not None and row[0] != self.user:
                return Claim(run, frame_index, row[0], row[1])
            db.execute("DELETE FROM claims WHERE frame_id = ?", (frame_id,))
            db.execute("INSERT INTO claims (frame_id, user_name, seen) VALUES (?, ?, ?)", (frame_id, self.user, now))
        return Claim(run, frame_index, self.user, now)

    def release_frame(self, run: str, frame_index: int) -> None:
        """Give up this user's claim on the frame (nothing where they hold none)."""
        with self._transaction() as db:
            db.execute("DELETE FROM claims WHERE frame_id = ? AND user_name = ?",
                       (self._frame_id(run, frame_index), self.user))
            self._notify(db)

    def claims(self, run: str, now: float | None = None) -> dict[int, Claim]:
        """The claims on frames of ``run`` that have not expired, by frame index."""
        now = time.time() if now is None else now
        rows = self._db.execute(
            "SELECT f.idx, c.user_name, c.seen FROM claims c JOIN frames f ON f.id = c.frame_id"
            " WHERE f.run_id = ? AND c.seen >= ? ORDER BY f.idx", (self._run_id(run), now - CLAIM_IDLE))
        return {index: Claim(run, index, user, seen) for index, user, seen in rows}

    # ----- progress -------------------------------------------------------

    def progress_by_person(self, run: str | None = None) -> list[PersonProgress]:
        """Annotations and annotated frames per author (of one run, or the whole project), most frames first."""
        where, args = ("", ()) if run is None else (
            " WHERE a.frame_id IN (SELECT id FROM frames WHERE run_id = ?)", (self._run_id(run),))
        rows = self._db.execute("SELECT a.author, COUNT(*), COUNT(DISTINCT a.frame_id) FROM annotations a"
                                + where + " GROUP BY a.author", args).fetchall()
        people = [PersonProgress(author or UNKNOWN_AUTHOR, count, frames) for author, count, frames in rows]
        return sorted(people, key=lambda p: (-p.frames, p.user))
