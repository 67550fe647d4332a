"""The segmenter protocol: ``embed`` once per frame (slow, cacheable), ``propose`` per prompt change (fast)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from labeling.run import Frame

Point = tuple[float, float]


@dataclass(frozen=True)
class Prompts:
    """Clicks and an optional box, in original image pixels (x right, y down).

    ``choice`` picks among the masks a segmenter offers for the same prompts (SAM's multimask output,
    the built-in segmenter's alternative reading); 0 is the segmenter's best guess. ``Proposal.choices``
    says how many there are.
    """

    positive: tuple[Point, ...] = ()
    negative: tuple[Point, ...] = ()
    box: tuple[float, float, float, float] | None = None  # x0, y0, x1, y1
    choice: int = 0

    def is_empty(self) -> bool:
        return not self.positive and not self.negative and self.box is None

    def to_json(self) -> dict:
        return {"positive": [list(p) for p in self.positive], "negative": [list(p) for p in self.negative],
                "box": list(self.box) if self.box is not None else None, "choice": self.choice}

    @classmethod
    def from_json(cls, data: dict) -> "Prompts":
        box = data.get("box")
        return cls(tuple(tuple(p) for p in data.get("positive", ())),
                   tuple(tuple(p) for p in data.get("negative", ())),
                   tuple(box) if box is not None else None, int(data.get("choice", 0)))


@dataclass
class Embedding:
    """What ``embed`` computed for one frame; ``arrays`` is saved to the cache as .npz."""

    model: str
    image_size: tuple[int, int]  # (height, width) of the original frame
    arrays: dict[str, np.ndarray] = field(default_factory=dict)


@dataclass
class Proposal:
    """A mask proposal: H×W bool, a quality score in [0, 1], low-res logits to refine from, how many
    choices (``Prompts.choice``) the segmenter offers for these prompts and which of them this is
    (``Prompts.choice`` modulo ``choices``)."""

    mask: np.ndarray
    score: float
    low_res_logits: np.ndarray | None = None
    choices: int = 1
    choice: int = 0


class Segmenter(Protocol):
    name: str

    def embed(self, frame: Frame) -> Embedding: ...

    def propose(self, embedding: Embedding, prompts: Prompts, previous: Proposal | None = None) -> Proposal: ...
