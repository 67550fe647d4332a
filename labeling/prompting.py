"""How one user gesture changes the prompts or the proposal: the arithmetic behind the Label tab's clicks,
boxes, Tab and brush strokes (Qt-free; the editor pushes the results on its undo stack)."""

from __future__ import annotations

import dataclasses

import numpy as np

from labeling import mask_edit
from labeling.segmenters.base import Prompts, Proposal

MIN_BOX = 2  # pixels: a narrower or lower box is a slip of the mouse, not a prompt


def with_point(prompts: Prompts, x: float, y: float, positive: bool) -> Prompts:
    """``prompts`` plus a click at (x, y); new prompts start from the segmenter's best guess (choice 0)."""
    point = (round(x, 1), round(y, 1))
    if positive:
        return dataclasses.replace(prompts, positive=prompts.positive + (point,), choice=0)
    return dataclasses.replace(prompts, negative=prompts.negative + (point,), choice=0)


def with_box(prompts: Prompts, x0: float, y0: float, x1: float, y1: float, shape: tuple[int, int]) -> Prompts | None:
    """``prompts`` with the box clipped to a frame of ``shape`` (h, w); None for a box too small to mean one."""
    h, w = shape
    box = (max(0.0, x0), max(0.0, y0), min(float(w), x1), min(float(h), y1))
    if box[2] - box[0] < MIN_BOX or box[3] - box[1] < MIN_BOX:
        return None
    return dataclasses.replace(prompts, box=tuple(round(v, 1) for v in box), choice=0)


def next_choice(prompts: Prompts, proposal: Proposal) -> Prompts:
    """``prompts`` asking for the segmenter's next mask after ``proposal``'s."""
    return dataclasses.replace(prompts, choice=(proposal.choice + 1) % proposal.choices)


def stroked(proposal: Proposal | None, shape: tuple[int, int], points: list[tuple[float, float]], radius: int,
            erase: bool) -> Proposal:
    """``proposal`` (or an empty one on a frame of ``shape``) after a brush or eraser stroke along ``points``."""
    base = proposal.mask if proposal is not None else np.zeros(shape, bool)
    mask = mask_edit.stroke(base, points, radius, not erase)
    return Proposal(mask, 1.0) if proposal is None else dataclasses.replace(proposal, mask=mask)


def inside(shape: tuple[int, int], x: float, y: float) -> bool:
    """Whether image point (x, y) lies on a frame of ``shape`` (h, w)."""
    return 0 <= x < shape[1] and 0 <= y < shape[0]
