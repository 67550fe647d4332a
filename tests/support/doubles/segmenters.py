"""Test double segmenters: fast and predictable, or deliberately slow to embed."""

from __future__ import annotations

import time

import numpy as np

from labeling.run import Frame
from labeling.segmenters.base import Embedding, Prompts, Proposal, Segmenter


class DiscSegmenterDouble(Segmenter):
    """Proposes the union of discs of ``radius`` around the positive clicks minus discs around negative ones.

    ``embed`` sleeps ``embed_seconds`` (to imitate a heavy encoder); ``propose`` counts its calls and
    records the ``previous`` it was given.
    """

    name = "disc-double"

    def __init__(self, radius: int = 6, embed_seconds: float = 0.0):
        self.radius = radius
        self.embed_seconds = embed_seconds
        self.embedded: list[int] = []
        self.previous: list[Proposal | None] = []

    def embed(self, frame: Frame) -> Embedding:
        time.sleep(self.embed_seconds)
        self.embedded.append(frame.index)
        return Embedding(self.name, frame.color.shape[:2], {"index": np.array(frame.index)})

    def propose(self, embedding: Embedding, prompts: Prompts, previous: Proposal | None = None) -> Proposal:
        self.previous.append(previous)
        h, w = embedding.image_size
        yy, xx = np.mgrid[0:h, 0:w]
        mask = np.zeros((h, w), bool)
        for points, value in ((prompts.positive, True), (prompts.negative, False)):
            for x, y in points:
                mask[(xx - int(x)) ** 2 + (yy - int(y)) ** 2 <= self.radius ** 2] = value
        return Proposal(mask, 1.0, None)
