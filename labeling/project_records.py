"""The plain records the project store hands out: classes, runs, annotations, split plans."""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from labeling import masks


@dataclass(frozen=True)
class ClassInfo:
    id: int
    name: str
    color: str
    priority: int
    motion: str = "moving"  # one of MOTIONS


@dataclass(frozen=True)
class RunInfo:
    id: int
    name: str
    frame_count: int
    labeling_count: int
    source_format: str


@dataclass(frozen=True)
class Annotation:
    id: int
    run: str
    frame_index: int
    class_name: str
    rle: dict
    area: int
    source: str
    prompts: dict
    created: float
    updated: float
    author: str = ""  # the user name of whoever saved it ("" before authors were recorded)

    def mask(self) -> np.ndarray:
        return masks.decode(self.rle)


@dataclass(frozen=True)
class SplitInfo:
    name: str
    params: dict
    created: float


def annotation_from_row(row) -> Annotation:
    """An :class:`Annotation` from a row of ``Project._ANNOTATION_SELECT``."""
    aid, run, idx, cls, rle, area, source, prompts, created, updated, author = row
    return Annotation(aid, run, idx, cls, json.loads(rle), area, source, json.loads(prompts), created, updated,
                      author)
