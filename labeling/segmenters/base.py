"""The segmenter protocol: ``embed`` once per frame (slow, cacheable), ``propose`` per prompt change (fast)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from labeling.run import Frame

Point = tuple[float, float]
MASK_LOGIT = 4.0  # magnitude of the logits a mask becomes when fed back as the previous proposal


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
    """What the editor, propagation, the cache and the CLI ask of a segmenter; a class may subclass it for the
    defaults: runs on the CPU, its embeddings named by ``name``, a mask fed back as full-size logits."""

    name: str
    provider: str = "CPU"  # where it runs: "CPU" or "CUDA"

    @property
    def cache_key(self) -> str:
        """Names the embeddings ``embed`` computes (their cache folder): it changes whenever they would."""
        return self.name

    def describe(self) -> str:
        """What it is, in one line (the status bar's tooltip, the Segmenter menu)."""
        return f"segmenter {self.name}"

    def as_previous(self, mask: np.ndarray) -> Proposal:
        """``mask`` (the user's, or one warped from another frame) as the previous proposal to refine: its logits
        ±MASK_LOGIT in the frame ``propose`` takes them in (the full-size frame, by default)."""
        return Proposal(mask, 1.0, np.where(mask, MASK_LOGIT, -MASK_LOGIT).astype(np.float32))

    def embed(self, frame: Frame) -> Embedding: ...

    def propose(self, embedding: Embedding, prompts: Prompts, previous: Proposal | None = None) -> Proposal: ...
