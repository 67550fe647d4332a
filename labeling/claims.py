"""Frames as several annotators share them: opening a frame claims it, leaving it releases the claim, and
"next unlabeled" passes over the frames someone else has open (the store's part is
:mod:`labeling.project_team`)."""

from __future__ import annotations

from labeling.project import Project
from labeling.project_team import Claim


def open_frame(project: Project, run: str, frame_index: int, leaving: tuple[str, int] | None = None
               ) -> Claim | None:
    """Open a frame to edit it: claim it (or renew this user's claim), releasing the frame ``leaving``.

    Returns the claim that holds the frame, someone else's where they have it open;
    None on a read-only project, where nothing is claimed. (The app also notes the
    frame's version as seen once it is on screen: :meth:`Project.see_frame`.)
    """
    return None if project.readonly else project.claim_frame(run, frame_index, leaving=leaving)


def leave_frame(project: Project, run: str, frame_index: int) -> None:
    """Release this user's claim on a frame they leave or close (nothing on a read-only project)."""
    if not project.readonly:
        project.release_frame(run, frame_index)


def claimed_by_others(project: Project, run: str) -> dict[int, str]:
    """The frames of ``run`` someone else has open, with their user names."""
    return {index: claim.user for index, claim in project.claims(run).items() if claim.user != project.user}


def in_progress(user: str) -> str:
    """How the app and the command line say that someone has a frame open."""
    return f"in progress: {user}"
