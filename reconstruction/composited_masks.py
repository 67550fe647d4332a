"""The exact object masks of a run with composited objects (labeling.demo.composite), as a mask source."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from labeling.demo.composite import read_mask
from labeling.run import Run


class CompositedMasks:
    """Mask source (see :mod:`reconstruction.mask_sources`) giving a composited run's exact object masks."""

    name = "composited-objects"
    needs_raycast = False

    def __init__(self, run: Run):
        self._run = run

    def mask(self, context) -> np.ndarray:
        return read_mask(Path(self._run.source), self._run.frames[context.frame.index])
