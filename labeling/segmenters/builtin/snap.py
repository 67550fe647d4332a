"""The working-size mask as a proposal at the frame's size, its edge snapped to the image's edges."""

from __future__ import annotations

import numpy as np

from labeling.segmenters.base import Proposal
from labeling.segmenters.builtin.params import BuiltinParams


def to_proposal(p: BuiltinParams, work: np.ndarray, grey: np.ndarray | None, h: int, w: int, score: float, choices: int,
                choice: int) -> Proposal:
    """The working-size mask as a proposal at the frame's size, with smooth logits to refine from.

    At the frame's size the mask's edge snaps to the grey image's edges (a guided filter), where there is one.
    """
    import cv2

    logits = (cv2.GaussianBlur(work.astype(np.float32), (0, 0), p.logit_blur) * 2.0 - 1.0) * p.logit
    soft = cv2.resize(logits, (w, h), interpolation=cv2.INTER_LINEAR)
    if grey is None:
        return Proposal(soft > 0, score, logits, choices, choice)
    soft_mask = 1.0 / (1.0 + np.exp(-soft))
    mask = guided_filter(grey.astype(np.float32) / 255.0, soft_mask, p.guide_radius, p.guide_eps) > 0.5
    work_size = (logits.shape[1], logits.shape[0])  # the logits follow the snapped mask, so clicks refine what is shown
    logits = (cv2.resize(mask.astype(np.float32), work_size, interpolation=cv2.INTER_AREA) * 2.0 - 1.0) * p.logit
    return Proposal(mask, score, logits, choices, choice)


def guided_filter(guide: np.ndarray, values: np.ndarray, radius: int, eps: float) -> np.ndarray:
    """``values`` smoothed within windows of ``radius`` but keeping the edges of ``guide`` (He et al. 2010)."""
    import cv2

    mean = lambda a: cv2.boxFilter(a, -1, (2 * radius + 1, 2 * radius + 1))  # noqa: E731
    mean_guide, mean_values = mean(guide), mean(values)
    slope = (mean(guide * values) - mean_guide * mean_values) / (mean(guide * guide) - mean_guide ** 2 + eps)
    return mean(slope) * guide + mean(mean_values - slope * mean_guide)
