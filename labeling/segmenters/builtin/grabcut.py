"""GrabCut's input (feature image and trimap) and what is kept of its answer."""

from __future__ import annotations

import numpy as np

from labeling.depth_steps import DEPTH_STEP
from labeling.segmenters.builtin.params import FLOOD_FLAGS, Box, BuiltinParams


def feature_image(p: BuiltinParams, lab: np.ndarray, log_depth: np.ndarray | None, seed: np.ndarray) -> np.ndarray:
    """uint8 H×W×3: the region's two main Lab axes stretched to 0-255, and its depth around the seed's.

    DEPTH_STEP of depth spans ``depth_levels`` grey levels, so a depth step is as strong an edge as a colour edge.
    """
    pixels = lab.reshape(-1, 3).astype(np.float32)
    centred = pixels - pixels.mean(axis=0)
    _, vectors = np.linalg.eigh(np.cov(centred.T) + 1e-3 * np.eye(3))
    axes = centred @ vectors[:, ::-1][:, :2]
    out = np.empty((pixels.shape[0], 3), np.uint8)
    for i in range(2):
        lo, hi = np.percentile(axes[:, i], (1, 99))
        out[:, i] = np.clip((axes[:, i] - lo) * (255.0 / max(hi - lo, 1e-6)), 0, 255)
    if log_depth is None:
        out[:, 2] = out[:, 0]
    else:
        level = float(np.median(log_depth[seed] if seed.any() else log_depth))
        out[:, 2] = np.clip(128 + (log_depth.reshape(-1) - level) * (p.depth_levels / DEPTH_STEP), 0, 255)
    return out.reshape(lab.shape[0], lab.shape[1], 3)


def grabcut_trimap(p: BuiltinParams, feat: np.ndarray, box: Box | None, positive, negative, seed: np.ndarray,
                   occluders: np.ndarray, grow_clicks: bool) -> np.ndarray:
    """GrabCut's seed mask: outside the box and occluders certain background, the seed probable
    foreground, clicks on top (with the similar-looking area around them when ``grow_clicks``)."""
    import cv2

    trimap = np.full(feat.shape[:2], cv2.GC_PR_BGD, np.uint8)
    if box is not None:
        trimap[:] = cv2.GC_BGD
        trimap[box[1]:box[3], box[0]:box[2]] = cv2.GC_PR_BGD
    trimap[(trimap != cv2.GC_BGD) & seed] = cv2.GC_PR_FGD
    trimap[occluders] = cv2.GC_BGD
    radius = max(1, round(p.click_radius * max(feat.shape[:2])))
    for points, probable, certain in ((positive, cv2.GC_PR_FGD, cv2.GC_FGD), (negative, cv2.GC_PR_BGD, cv2.GC_BGD)):
        for x, y in points if grow_clicks else ():
            trimap[similar_region(p, feat, x, y)] = probable
        for x, y in points:
            cv2.circle(trimap, (int(round(x)), int(round(y))), radius, int(certain), -1)
    return trimap


def similar_region(p: BuiltinParams, feat: np.ndarray, x: float, y: float) -> np.ndarray:
    """Pixels connected to the click through small steps in the feature image."""
    import cv2

    h, w = feat.shape[:2]
    seed = (int(np.clip(x, 0, w - 1)), int(np.clip(y, 0, h - 1)))
    flood = np.zeros((h + 2, w + 2), np.uint8)
    step = (p.similar,) * 3
    cv2.floodFill(feat.copy(), flood, seed, (0, 0, 0), step, step, FLOOD_FLAGS)
    return flood[1:-1, 1:-1].astype(bool)


def keep_prompted(p: BuiltinParams, fg: np.ndarray, positive) -> np.ndarray:
    """Keep the connected parts holding a positive click or the largest, and parts at least a fifth its size."""
    import cv2

    count, labels, stats, _ = cv2.connectedComponentsWithStats(fg.astype(np.uint8), connectivity=8)
    if count <= 2:
        return fg
    keep = {labels[int(np.clip(y, 0, fg.shape[0] - 1)), int(np.clip(x, 0, fg.shape[1] - 1))] for x, y in positive}
    keep.discard(0)
    if not keep:
        keep = {1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))}
    largest = max(stats[i, cv2.CC_STAT_AREA] for i in keep)
    keep |= {i for i in range(1, count) if stats[i, cv2.CC_STAT_AREA] >= p.keep_part * largest}
    return np.isin(labels, list(keep))


def agreement(a: np.ndarray, b: np.ndarray) -> float:
    union = np.count_nonzero(a | b)
    return float(np.count_nonzero(a & b) / union) if union else 0.0
