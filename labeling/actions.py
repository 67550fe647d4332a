"""The edits a user makes on one frame, one function each, called by both the GUI (its undo commands) and the CLI."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from labeling.errors import BarnlabError
from labeling.project import Annotation, Project
from labeling.segmenters.base import Prompts, Proposal


@dataclass(frozen=True)
class Accepted:
    """An accepted proposal: the stored annotation and the frame's status before (what undo restores)."""

    annotation: Annotation
    old_status: str


def accept_proposal(project: Project, run: str, frame_index: int, class_name: str, proposal: Proposal,
                    prompts: Prompts, segmenter: str) -> Accepted:
    """Store ``proposal``'s mask as an annotation of ``class_name`` and start the frame (``todo`` → ``in_progress``).

    A prompted proposal has source ``prompt`` and keeps the prompts with the choice made, the segmenter's
    name, its score and how many masks it offered; a mask drawn without prompts has source ``manual``.
    """
    if not proposal.mask.any():
        raise BarnlabError(f"the proposal on frame {frame_index} is empty; nothing was saved")
    if prompts.is_empty():
        source, stored = "manual", prompts.to_json()
    else:
        source = "prompt"
        stored = {**dataclasses.replace(prompts, choice=proposal.choice).to_json(),
                  "segmenter": segmenter, "score": proposal.score, "choices": proposal.choices}
    old_status = frame_status(project, run, frame_index)
    annotation = project.add_annotation(run, frame_index, class_name, proposal.mask, source, stored)
    if old_status == "todo":
        project.set_frame_status(run, frame_index, "in_progress")
    return Accepted(annotation, old_status)


def undo_accept(project: Project, accepted: Accepted) -> None:
    """Take an accepted proposal back: delete its annotation and restore the frame's status."""
    project.delete_annotation(accepted.annotation.id)
    project.set_frame_status(accepted.annotation.run, accepted.annotation.frame_index, accepted.old_status)


def redo_accept(project: Project, accepted: Accepted) -> Accepted:
    """Store an undone accept again (same id and times) and start the frame again."""
    annotation = project.restore_annotation(accepted.annotation)
    if accepted.old_status == "todo":
        project.set_frame_status(annotation.run, annotation.frame_index, "in_progress")
    return Accepted(annotation, accepted.old_status)


def frame_status(project: Project, run: str, frame_index: int) -> str:
    """The labeling status of one frame (``todo`` when never set)."""
    return project.frame_statuses(run).get(frame_index, "todo")


def delete_annotation(project: Project, run: str, frame_index: int, annotation_id: int) -> Annotation:
    """Delete annotation ``annotation_id`` of that frame (one transaction); returns what was deleted."""
    project.run(run).check_index(frame_index)
    found = {a.id: a for a in project.annotations(run, frame_index)}
    if annotation_id not in found:
        ids = ", ".join(map(str, found)) or "none"
        raise BarnlabError(f"run {run!r} frame {frame_index} has no annotation {annotation_id} (its annotations: {ids})")
    project.delete_annotation(annotation_id)
    return found[annotation_id]
