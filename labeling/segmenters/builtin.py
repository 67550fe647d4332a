"""The built-in segmenter: GrabCut on colour plus depth, seeded by the prompts; needs no model file.

``embed`` downsizes the frame once (Lab colour, hole-filled depth). ``propose``
cuts a region of interest around the prompts and runs OpenCV's GrabCut on a
three-channel feature image: the two main colour axes of the region and its
depth, so a depth step is as strong an edge as a colour edge and the colour
models see how far each pixel is. The prompts seed GrabCut's trimap: outside
the box is background; inside, pixels at the object's depth are probably
foreground; each click marks a small disk as certain and the region around it
that looks like it (flood fill in feature space) as probable. ``previous``
seeds the trimap with the last mask so extra clicks refine it.
"""

from __future__ import annotations

import numpy as np

from labeling.run import Frame
from labeling.segmenters.base import Embedding, Prompts, Proposal

Box = tuple[int, int, int, int]  # x0, y0, x1, y1 (exclusive) in working pixels


class BuiltinSegmenter:
    """Colour- and depth-aware GrabCut. ``work_side`` is the longest side of the working image."""

    name = "builtin"

    def __init__(self, work_side: int = 320, iterations: int = 3):
        self.work_side = work_side
        self.iterations = iterations

    # ----- embed ---------------------------------------------------------

    def embed(self, frame: Frame) -> Embedding:
        import cv2

        h, w = frame.color.shape[:2]
        scale = min(1.0, self.work_side / max(h, w))
        size = (max(1, round(w * scale)), max(1, round(h * scale)))
        lab = cv2.cvtColor(cv2.resize(frame.color, size, interpolation=cv2.INTER_AREA), cv2.COLOR_RGB2LAB)
        arrays = {"lab": lab}
        if frame.depth is not None and np.any(frame.depth):
            arrays["depth"] = _filled_depth(cv2.resize(frame.depth, size, interpolation=cv2.INTER_NEAREST))
        return Embedding(self.name, (h, w), arrays)

    # ----- propose -------------------------------------------------------

    def propose(self, embedding: Embedding, prompts: Prompts, previous: Proposal | None = None) -> Proposal:
        import cv2

        h, w = embedding.image_size
        lab = embedding.arrays["lab"]
        depth = embedding.arrays.get("depth")
        wh, ww = lab.shape[:2]
        sx, sy = ww / w, wh / h
        positive = [(x * sx, y * sy) for x, y in prompts.positive]
        negative = [(x * sx, y * sy) for x, y in prompts.negative]
        box = None if prompts.box is None else _clip_box(
            (prompts.box[0] * sx, prompts.box[1] * sy, prompts.box[2] * sx, prompts.box[3] * sy), ww, wh)
        prev = None
        if previous is not None and previous.low_res_logits is not None:
            prev = cv2.resize(previous.low_res_logits.astype(np.float32), (ww, wh)) > 0
        if box is None and not positive and (prev is None or not prev.any()):
            return Proposal(np.zeros((h, w), bool), 0.0, np.full((wh, ww), -1.0, np.float32))

        grown = None
        if box is None and prev is None:
            grown = np.zeros((wh, ww), bool)
            for x, y in positive:
                grown |= _grown_region(x, y, depth, ww, wh)
        x0, y0, x1, y1 = _roi(box, positive, negative, prev, grown, ww, wh)
        feat = _features(lab[y0:y1, x0:x1], None if depth is None else depth[y0:y1, x0:x1])
        local = lambda pts: [(x - x0, y - y0) for x, y in pts]  # noqa: E731
        lbox = None if box is None else (box[0] - x0, box[1] - y0, box[2] - x0, box[3] - y0)
        seed = prev if prev is not None else grown
        trimap = _trimap(feat, lbox, local(positive), local(negative),
                         None if seed is None else seed[y0:y1, x0:x1],
                         None if depth is None else depth[y0:y1, x0:x1])
        initial = np.isin(trimap, (cv2.GC_FGD, cv2.GC_PR_FGD))
        fg = initial
        if np.any(trimap == cv2.GC_BGD) | np.any(trimap == cv2.GC_PR_BGD) and initial.any():
            bgd, fgd = np.zeros((1, 65), np.float64), np.zeros((1, 65), np.float64)
            try:
                cv2.grabCut(feat, trimap, None, bgd, fgd, self.iterations, cv2.GC_INIT_WITH_MASK)
                fg = np.isin(trimap, (cv2.GC_FGD, cv2.GC_PR_FGD))
            except cv2.error:  # a colour model with too few samples: keep the seed
                pass
        fg = _keep_prompted(fg, local(positive), lbox)

        work = np.zeros((wh, ww), np.float32)
        work[y0:y1, x0:x1] = fg
        logits = cv2.GaussianBlur(work, (0, 0), 0.7) * 8.0 - 4.0
        mask = cv2.resize(logits, (w, h), interpolation=cv2.INTER_LINEAR) > 0
        union = np.count_nonzero(fg | initial)
        score = float(np.count_nonzero(fg & initial) / union) if union else 0.0
        return Proposal(mask, score, logits)


def _filled_depth(depth: np.ndarray) -> np.ndarray:
    """Depth as float32 with each hole (0) set to the nearest measured depth."""
    import cv2

    depth = depth.astype(np.float32)
    holes = depth == 0
    if not holes.any():
        return depth
    _, labels = cv2.distanceTransformWithLabels(holes.astype(np.uint8), cv2.DIST_L2, 3,
                                                labelType=cv2.DIST_LABEL_PIXEL)
    return depth[~holes][labels - 1]


def _clip_box(box: tuple[float, float, float, float], w: int, h: int) -> Box:
    x0, x1 = sorted((box[0], box[2]))
    y0, y1 = sorted((box[1], box[3]))
    x0, y0 = int(np.clip(np.floor(x0), 0, w - 1)), int(np.clip(np.floor(y0), 0, h - 1))
    return x0, y0, int(np.clip(np.ceil(x1), x0 + 1, w)), int(np.clip(np.ceil(y1), y0 + 1, h))


def _roi(box: Box | None, positive, negative, prev, grown, w: int, h: int) -> Box:
    """The working region: the box, the previous or grown mask and the clicks, with a margin for background."""
    xs, ys = [], []
    if box is not None:
        xs += [box[0], box[2]]
        ys += [box[1], box[3]]
    for region in (prev, grown):
        if region is not None and region.any():
            rows, cols = np.nonzero(region)
            xs += [cols.min(), cols.max() + 1]
            ys += [rows.min(), rows.max() + 1]
    for x, y in (*positive, *negative):
        xs += [x, x + 1]
        ys += [y, y + 1]
    x0, x1, y0, y1 = min(xs), max(xs), min(ys), max(ys)
    margin = max(4.0, 0.1 * max(x1 - x0, y1 - y0))
    return _clip_box((x0 - margin, y0 - margin, x1 + margin, y1 + margin), w, h)


def _grown_region(x: float, y: float, depth: np.ndarray | None, w: int, h: int) -> np.ndarray:
    """The depth-connected surface around a click (a window around it when there is no depth)."""
    import cv2

    half = 0.15 * max(w, h)
    x0, y0, x1, y1 = _clip_box((x - half, y - half, x + half, y + half), w, h)
    window = np.zeros((h, w), bool)
    window[y0:y1, x0:x1] = True
    if depth is None:
        return window
    seed = (int(np.clip(x, 0, w - 1)), int(np.clip(y, 0, h - 1)))
    tolerance = 0.02 * float(depth[seed[1], seed[0]]) + 1e-3
    flood = np.zeros((h + 2, w + 2), np.uint8)
    cv2.floodFill(depth.copy(), flood, seed, 0, tolerance, tolerance,
                  4 | cv2.FLOODFILL_MASK_ONLY | (255 << 8))
    grown = flood[1:-1, 1:-1].astype(bool)
    return grown if 9 <= np.count_nonzero(grown) <= 0.5 * w * h else window


def _features(lab: np.ndarray, depth: np.ndarray | None) -> np.ndarray:
    """uint8 H×W×3: the two main Lab axes of the region and its depth, each stretched to 0-255."""
    pixels = lab.reshape(-1, 3).astype(np.float32)
    centred = pixels - pixels.mean(axis=0)
    _, vectors = np.linalg.eigh(np.cov(centred.T) + 1e-3 * np.eye(3))
    axes = centred @ vectors[:, ::-1][:, :2]
    channels = [axes[:, 0], axes[:, 1], depth.reshape(-1) if depth is not None else axes[:, 0]]
    out = np.empty((lab.shape[0] * lab.shape[1], 3), np.uint8)
    for i, channel in enumerate(channels):
        lo, hi = np.percentile(channel, (1, 99))
        out[:, i] = np.clip((channel - lo) * (255.0 / max(hi - lo, 1e-6)), 0, 255)
    return out.reshape(lab.shape[0], lab.shape[1], 3)


def _trimap(feat: np.ndarray, box: Box | None, positive, negative, seed, depth) -> np.ndarray:
    """GrabCut's seed mask for the region."""
    import cv2

    h, w = feat.shape[:2]
    trimap = np.full((h, w), cv2.GC_PR_BGD, np.uint8)
    if box is not None:
        trimap[:] = cv2.GC_BGD
        inside = np.zeros((h, w), bool)
        inside[box[1]:box[3], box[0]:box[2]] = True
        likely = inside & _at_object_depth(depth, box, positive) if depth is not None else inside
        trimap[inside] = cv2.GC_PR_BGD
        trimap[likely] = cv2.GC_PR_FGD
    if seed is not None:
        allowed = trimap != cv2.GC_BGD
        trimap[allowed & seed] = cv2.GC_PR_FGD
        trimap[allowed & ~seed] = cv2.GC_PR_BGD
    radius = max(1, round(0.01 * max(h, w)))
    for points, probable, certain in ((positive, cv2.GC_PR_FGD, cv2.GC_FGD), (negative, cv2.GC_PR_BGD, cv2.GC_BGD)):
        for x, y in points:
            trimap[_similar_region(feat, x, y)] = probable
        for x, y in points:
            cv2.circle(trimap, (int(round(x)), int(round(y))), radius, int(certain), -1)
    return trimap


def _at_object_depth(depth: np.ndarray, box: Box, positive) -> np.ndarray:
    """Pixels whose depth is near the object's: the clicks' depth, else the depth of the box's central part."""
    if positive:
        ref = np.array([depth[int(np.clip(y, 0, depth.shape[0] - 1)), int(np.clip(x, 0, depth.shape[1] - 1))]
                        for x, y in positive])
    else:
        x0, y0, x1, y1 = box
        cx, cy, qx, qy = (x0 + x1) // 2, (y0 + y1) // 2, max(1, (x1 - x0) // 4), max(1, (y1 - y0) // 4)
        ref = np.array([np.median(depth[cy - qy:cy + qy + 1, cx - qx:cx + qx + 1])])
    inside = depth[box[1]:box[3], box[0]:box[2]]
    spread = max(0.15 * float(np.median(ref)), float(np.percentile(np.abs(inside - np.median(ref)), 50)))
    return np.min(np.abs(depth[..., None] - ref[None, None, :]), axis=2) < spread


def _similar_region(feat: np.ndarray, x: float, y: float) -> np.ndarray:
    """Pixels connected to the click through small steps in the feature image."""
    import cv2

    h, w = feat.shape[:2]
    seed = (int(np.clip(x, 0, w - 1)), int(np.clip(y, 0, h - 1)))
    flood = np.zeros((h + 2, w + 2), np.uint8)
    cv2.floodFill(feat.copy(), flood, seed, (0, 0, 0), (6, 6, 6), (6, 6, 6),
                  4 | cv2.FLOODFILL_MASK_ONLY | (1 << 8))
    return flood[1:-1, 1:-1].astype(bool)


def _keep_prompted(fg: np.ndarray, positive, box: Box | None) -> np.ndarray:
    """Keep the connected parts that hold a positive click, else the largest part inside the box."""
    import cv2

    count, labels, stats, _ = cv2.connectedComponentsWithStats(fg.astype(np.uint8), connectivity=8)
    if count <= 2:
        return fg
    keep = {labels[int(np.clip(y, 0, fg.shape[0] - 1)), int(np.clip(x, 0, fg.shape[1] - 1))] for x, y in positive}
    keep.discard(0)
    if not keep:
        keep = {1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))}
    largest = max(stats[i, cv2.CC_STAT_AREA] for i in keep)
    keep |= {i for i in range(1, count) if stats[i, cv2.CC_STAT_AREA] >= 0.2 * largest}
    return np.isin(labels, list(keep))
