"""The segmenter protocol: ``embed`` once per frame (slow, cacheable), ``propose`` per prompt change (fast)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from labeling.run import Frame

Point = tuple[float, float]


@dataclass(frozen=True)
class Prompts:
    """Clicks and an optional box, in original image pixels (x right, y down)."""

    positive: tuple[Point, ...] = ()
    negative: tuple[Point, ...] = ()
    box: tuple[float, float, float, float] | None = None  # x0, y0, x1, y1

    def is_empty(self) -> bool:
        return not self.positive and not self.negative and self.box is None

    def to_json(self) -> dict:
        return {"positive": [list(p) for p in self.positive], "negative": [list(p) for p in self.negative],
                "box": list(self.box) if self.box is not None else None}

    @classmethod
    def from_json(cls, data: dict) -> "Prompts":
        box = data.get("box")
        return cls(tuple(tuple(p) for p in data.get("positive", ())),
                   tuple(tuple(p) for p in data.get("negative", ())),
                   tuple(box) if box is not None else None)


@dataclass
class Embedding:
    """What ``embed`` computed for one frame; ``arrays`` is saved to the cache as .npz."""

    model: str
    image_size: tuple[int, int]  # (height, width) of the original frame
    arrays: dict[str, np.ndarray] = field(default_factory=dict)


@dataclass
class Proposal:
    """A mask proposal: H×W bool, a quality score in [0, 1], and low-res logits to refine from."""

    mask: np.ndarray
    score: float
    low_res_logits: np.ndarray | None = None


class Segmenter(Protocol):
    name: str

    def embed(self, frame: Frame) -> Embedding: ...

    def propose(self, embedding: Embedding, prompts: Prompts, previous: Proposal | None = None) -> Proposal: ...
