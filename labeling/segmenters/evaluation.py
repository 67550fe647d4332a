"""Measuring a segmenter against true masks: IoU from one box, and clicks needed (NoC) by a simulated annotator.

The click protocol is the standard one of interactive segmentation: each click
goes to the point deepest inside the largest error region (farthest from its
border), positive in a missed region, negative in a wrong one; every proposal
refines the previous one; at most ``max_clicks`` clicks. The annotator may
start from a box and click only to correct it.
"""

from __future__ import annotations

import numpy as np

from labeling.segmenters.base import Embedding, Prompts, Proposal, Segmenter


def iou(mask: np.ndarray, truth: np.ndarray) -> float:
    union = np.count_nonzero(mask | truth)
    return float(np.count_nonzero(mask & truth) / union) if union else 1.0


def box_of(mask: np.ndarray) -> tuple[float, float, float, float]:
    """The tight box ``(x0, y0, x1, y1)`` of a mask, x1/y1 exclusive."""
    rows, cols = np.nonzero(mask)
    return float(cols.min()), float(rows.min()), float(cols.max() + 1), float(rows.max() + 1)


def next_click(mask: np.ndarray, truth: np.ndarray) -> tuple[tuple[float, float], bool]:
    """The simulated annotator's next click ``((x, y), positive)``."""
    import cv2

    best = None
    for region, positive in ((truth & ~mask, True), (mask & ~truth, False)):
        padded = np.pad(region, 1).astype(np.uint8)
        depth = cv2.distanceTransform(padded, cv2.DIST_L2, 5)[1:-1, 1:-1]
        peak = float(depth.max())
        if peak > 0 and (best is None or peak > best[0]):
            y, x = np.unravel_index(int(np.argmax(depth)), depth.shape)
            best = (peak, (float(x), float(y)), positive)
    if best is None:
        raise ValueError("the mask equals the truth; there is nothing to click")
    return best[1], best[2]


def annotated(segmenter: Segmenter, embedding: Embedding, truth: np.ndarray, box=None, max_clicks: int = 20,
              stop_at: float = 1.0) -> list[Proposal]:
    """The simulated annotator's proposals: from ``box`` first where one is given, then after each click
    (refining with ``previous``), until one reaches ``stop_at`` IoU or ``max_clicks`` clicks were made."""
    prompts = Prompts(box=box)
    proposals = [segmenter.propose(embedding, prompts)] if box is not None else []
    mask = proposals[-1].mask if proposals else np.zeros_like(truth)
    clicks = 0
    while clicks < max_clicks and not (proposals and iou(mask, truth) >= stop_at) and np.any(mask != truth):
        point, is_positive = next_click(mask, truth)
        prompts = Prompts(prompts.positive + ((point,) if is_positive else ()),
                          prompts.negative + (() if is_positive else (point,)), box)
        proposals.append(segmenter.propose(embedding, prompts, proposals[-1] if proposals else None))
        mask, clicks = proposals[-1].mask, clicks + 1
    return proposals


def click_ious(segmenter: Segmenter, embedding: Embedding, truth: np.ndarray, max_clicks: int = 20,
               stop_at: float = 1.0) -> list[float]:
    """IoU after each simulated click from no prompt at all, until ``stop_at`` or ``max_clicks``."""
    return [iou(p.mask, truth) for p in annotated(segmenter, embedding, truth, None, max_clicks, stop_at)]


def clicks_needed(ious: list[float], threshold: float, max_clicks: int = 20) -> int:
    """NoC: the first click count reaching ``threshold`` IoU, else ``max_clicks``."""
    for count, value in enumerate(ious, start=1):
        if value >= threshold:
            return count
    return max_clicks
