"""The embedding stage: depth without holes, and the neck rails and posts found in it."""

from __future__ import annotations

import numpy as np

from labeling.depth_steps import nearest_fill
from labeling.segmenters.builtin.params import BuiltinParams


def filled_depth(p: BuiltinParams, depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Depth as float32 without holes (wide unmeasured areas become far, specks take the nearest depth),
    and what became far (the wide areas and the specks beside them)."""
    import cv2

    depth = depth.astype(np.float32)
    holes = depth == 0
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))
    wide = cv2.morphologyEx(holes.astype(np.uint8), cv2.MORPH_OPEN, kernel).astype(bool)
    far = p.far * depth.max()
    depth[wide] = far
    filled = nearest_fill(depth, ~holes | wide)
    return filled, filled == far


def find_rails(p: BuiltinParams, log_depth: np.ndarray) -> np.ndarray:
    """Neck rails and the posts holding them: thin things in front of what lies on both sides of them
    (within ``rail_reach`` pixels, by more than ``rail_step`` in log depth) that run straight across much of the
    frame (``rail_length`` of its width), with the upright ones (``post_length`` of its height) that meet them.
    Legs are thin and in front too, but short and not joined to a rail."""
    import cv2

    h, w = log_depth.shape
    pad = max(p.rail_reach)
    padded = np.pad(log_depth, pad, mode="edge")
    step = p.rail_step
    farther = lambda dy, dx: padded[pad + dy:pad + dy + h, pad + dx:pad + dx + w] - log_depth > step  # noqa: E731
    thin = np.zeros((h, w), bool)
    for reach in p.rail_reach:
        for dy, dx in ((reach, 0), (0, reach)):
            thin |= farther(dy, dx) & farther(-dy, -dx)
    thin = cv2.morphologyEx(thin.astype(np.uint8), cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
    rails = cv2.morphologyEx(thin, cv2.MORPH_OPEN, np.ones((1, max(1, int(p.rail_length * w))), np.uint8))
    _, uprights = cv2.connectedComponents(
        cv2.morphologyEx(thin, cv2.MORPH_OPEN, np.ones((max(1, int(p.post_length * h)), 1), np.uint8)))
    meeting = np.unique(uprights[cv2.dilate(rails, np.ones((5, 5), np.uint8)).astype(bool)])
    return rails.astype(bool) | np.isin(uprights, meeting[meeting > 0])


def unclicked(rails: np.ndarray | None, positive, h: int, w: int) -> np.ndarray:
    """The rails, less any rail a positive click is on (then the rail is what the user wants)."""
    import cv2

    if rails is None or not rails.any():
        return np.zeros((h, w), bool)
    rails = rails.astype(bool)
    _, parts = cv2.connectedComponents(rails.astype(np.uint8), connectivity=8)
    clicked = {parts[int(np.clip(y, 0, h - 1)), int(np.clip(x, 0, w - 1))] for x, y in positive} - {0}
    return rails & ~np.isin(parts, list(clicked)) if clicked else rails
