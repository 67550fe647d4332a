"""One frame's annotations: as a user lists them (``barnlab annotations``), and in the Label tab's drawing order."""

from __future__ import annotations

from dataclasses import dataclass

from labeling import masks
from labeling.mask_check import MaskError, checked_mask
from labeling.project import Project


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
    author: str = ""  # who saved it ("" before authors were recorded)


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
        rows.append(AnnotationRow(a.id, a.class_name, a.source, a.area, bbox, a.updated, problem, a.author))
    return rows



def drawing_order(project: Project, run: str, frame_index: int) -> list:
    """The frame's annotations as the Label tab draws them: by class priority (lowest first), then by id."""
    priority = {c.name: c.priority for c in project.classes()}
    return sorted(project.annotations(run, frame_index), key=lambda a: (priority.get(a.class_name, 0), a.id))


def next_in_turn(annotations: list, selected: int | None) -> int | None:
    """The id after ``selected`` when stepping through ``annotations`` topmost (last drawn) first; None if none."""
    ids = [a.id for a in reversed(annotations)]
    if not ids:
        return None
    position = ids.index(selected) + 1 if selected in ids else 0
    return ids[position % len(ids)]
