"""One frame's annotations as a user lists and deletes them without the editor (``barnlab annotations``)."""

from __future__ import annotations

from dataclasses import dataclass

from labeling import masks
from labeling.errors import BarnlabError
from labeling.mask_check import MaskError, checked_mask
from labeling.project import Annotation, Project


@dataclass(frozen=True)
class AnnotationRow:
    """An annotation as listed: ``bbox`` is ``[x, y, w, h]``, None with the ``problem`` of a mask that does not fit."""

    id: int
    class_name: str
    source: str
    area: int
    bbox: list[float] | None
    updated: float
    problem: str | None = None


def frame_annotations(project: Project, run: str, frame_index: int) -> list[AnnotationRow]:
    """The annotations of one frame in insertion order, each mask checked against the frame's size."""
    loaded = project.run(run)
    loaded.check_index(frame_index)
    k = loaded.intrinsics
    rows = []
    for a in project.annotations(run, frame_index):
        try:
            checked_mask(a.rle, k.height, k.width)
            bbox, problem = masks.bbox(a.rle), None
        except MaskError as exc:
            bbox, problem = None, str(exc)
        rows.append(AnnotationRow(a.id, a.class_name, a.source, a.area, bbox, a.updated, problem))
    return rows


def delete_frame_annotation(project: Project, run: str, frame_index: int, annotation_id: int) -> Annotation:
    """Delete annotation ``annotation_id`` of that frame (one transaction); returns what was deleted."""
    project.run(run).check_index(frame_index)
    found = {a.id: a for a in project.annotations(run, frame_index)}
    if annotation_id not in found:
        ids = ", ".join(map(str, found)) or "none"
        raise BarnlabError(f"run {run!r} frame {frame_index} has no annotation {annotation_id} (its annotations: {ids})")
    project.delete_annotation(annotation_id)
    return found[annotation_id]
