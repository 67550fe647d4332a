"""Frames as several annotators share them: opening a frame claims it, leaving it releases the claim, and
"next unlabeled" passes over the frames someone else has open (the store's part is
:mod:`labeling.project_team`).

A window that crashes cannot release its claim, which would then stay until it
expires (:data:`~labeling.project_team.CLAIM_IDLE`). A :class:`ClaimLedger` notes,
in one small file per process, the frame each process holds; the next window of
the same user on the same machine releases the claims of processes that are gone
(:func:`release_abandoned`).
"""

from __future__ import annotations

import json
import os
import socket
import time
from pathlib import Path

from labeling.errors import BarnlabError
from labeling.project import Project
from labeling.project_team import CLAIM_IDLE, Claim


class ClaimLedger:
    """The frames this machine's barnlab processes hold, one JSON file per process in ``folder`` (the user's
    data folder; a home shared between machines keeps each machine's files apart by host name)."""

    def __init__(self, folder: Path, pid: int | None = None, host: str | None = None):
        self.folder = Path(folder)
        self.pid = os.getpid() if pid is None else pid
        self.host = socket.gethostname() if host is None else host

    @property
    def path(self) -> Path:
        return self.folder / f"{self.host}-{self.pid}.json"

    def note(self, project: Project, claim: Claim | None) -> None:
        """Note the claim this process holds on ``project`` now; None or someone else's claim: it holds none."""
        if claim is None or claim.user != project.user:
            self.path.unlink(missing_ok=True)
            return
        record = {"host": self.host, "pid": self.pid, "location": project.public_location, "user": claim.user,
                  "run": claim.run, "frame": claim.frame_index, "seen": claim.seen}
        self.folder.mkdir(parents=True, exist_ok=True)
        # renamed into place, not labeling.atomic.atomic_file: the note is written on every frame change and only
        # has to outlive this process, not the machine, so it skips that file's fsyncs
        staging = self.path.with_suffix(".tmp")
        staging.write_text(json.dumps(record))
        staging.replace(self.path)

    def abandoned(self) -> list[dict]:
        """The records of this host's processes that are gone (their files), oldest claim first; records of
        claims that have expired anyway, and unreadable ones, are removed."""
        found = []
        for path in self.folder.glob(f"{self.host}-*.json"):
            try:
                record = json.loads(path.read_text())
                pid, seen = int(record["pid"]), float(record["seen"])
            except (OSError, ValueError, KeyError, TypeError):
                path.unlink(missing_ok=True)
                continue
            if pid == self.pid or _running(pid):
                continue
            if time.time() - seen > CLAIM_IDLE:
                path.unlink(missing_ok=True)
            else:
                found.append({**record, "file": path})
        return sorted(found, key=lambda r: r["seen"])


def _running(pid: int) -> bool:
    """Whether process ``pid`` exists on this machine (where that cannot be asked safely, as on Windows: yes)."""
    if os.name != "posix":
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        pass
    return True


def open_frame(project: Project, run: str, frame_index: int, leaving: tuple[str, int] | None = None,
               ledger: ClaimLedger | None = None) -> Claim | None:
    """Open a frame to edit it: claim it (or renew this user's claim), releasing the frame ``leaving``; the
    ``ledger`` notes what this process holds.

    Returns the claim that holds the frame, someone else's where they have it open;
    None on a read-only project, where nothing is claimed. (The app also notes the
    frame's version as seen once it is on screen: :meth:`Project.see_frame`.)
    """
    claim = None if project.readonly else project.claim_frame(run, frame_index, leaving=leaving)
    if ledger is not None:
        ledger.note(project, claim)
    return claim


def leave_frame(project: Project, run: str, frame_index: int, ledger: ClaimLedger | None = None) -> None:
    """Release this user's claim on a frame they leave or close (nothing on a read-only project)."""
    if not project.readonly:
        project.release_frame(run, frame_index)
    if ledger is not None:
        ledger.note(project, None)


def release_abandoned(project: Project, ledger: ClaimLedger) -> list[Claim]:
    """On opening ``project``: release this user's claims that processes of this machine which are gone (a
    crashed window) still hold; returns them."""
    released = []
    for record in ledger.abandoned():
        if record["location"] != project.public_location or record["user"] != project.user:
            continue
        if not project.readonly:
            try:
                project.release_frame(record["run"], int(record["frame"]))
            except BarnlabError:  # the run or frame is gone: so is the claim
                pass
            released.append(Claim(record["run"], int(record["frame"]), record["user"], float(record["seen"])))
        record["file"].unlink(missing_ok=True)
    return released


def claimed_by_others(project: Project, run: str) -> dict[int, str]:
    """The frames of ``run`` someone else has open, with their user names."""
    return {index: claim.user for index, claim in project.claims(run).items() if claim.user != project.user}


def in_progress(user: str) -> str:
    """How the app and the command line say that someone has a frame open."""
    return f"in progress: {user}"
