"""Depth steps: neighbouring pixels on different surfaces, where depth changes by more than a few percent."""

from __future__ import annotations

import numpy as np

DEPTH_STEP = 0.02  # largest depth change between neighbouring pixels of one surface, in log depth (2 %)


def log_depth(depth: np.ndarray) -> np.ndarray:
    """float32 log of a depth image in any unit; unmeasured pixels (0) are NaN, so they make no step."""
    valid = depth > 0
    out = np.full(depth.shape, np.nan, np.float32)
    out[valid] = np.log(depth[valid].astype(np.float32))
    return out


def nearest_fill(values: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """``values`` with every pixel outside ``valid`` set to the value of the nearest valid pixel (some must be)."""
    import cv2

    if valid.all():
        return values
    _, nearest = cv2.distanceTransformWithLabels((~valid).astype(np.uint8), cv2.DIST_L2, 3,
                                                 labelType=cv2.DIST_LABEL_PIXEL)
    return values[valid][nearest - 1]


def far_side_of_steps(log_depth: np.ndarray, step: float = DEPTH_STEP) -> np.ndarray:
    """Pixels on the far side of a depth step to a 4-neighbour (near, thin things keep their pixels)."""
    far = np.zeros(log_depth.shape, bool)
    for first, second in ((np.s_[:-1], np.s_[1:]), (np.s_[:, :-1], np.s_[:, 1:])):  # down, then right neighbours
        a, b = log_depth[first], log_depth[second]
        jump = np.abs(a - b) > step
        far[first] |= jump & (a > b)
        far[second] |= jump & (b > a)
    return far


def bends(log_depth: np.ndarray, sigma: float = 1.5) -> tuple[np.ndarray, np.ndarray]:
    """How much the slope of (smoothed) log depth changes between neighbours: along x (H×W-1) and along y
    (H-1×W). Large where a surface bends, as where a leg meets the floor. Needs a depth without holes."""
    import cv2

    smooth = cv2.GaussianBlur(log_depth, (0, 0), sigma)
    return tuple(np.abs(np.diff(cv2.Sobel(smooth, cv2.CV_32F, int(axis == 1), int(axis == 0), ksize=3) / 8,
                                axis=axis)) for axis in (1, 0))


def creases(log_depth: np.ndarray, bend: float, sigma: float = 1.5) -> np.ndarray:
    """Pixels on either side of a bend (:func:`bends`) larger than ``bend``."""
    along_x, along_y = bends(log_depth, sigma)
    out = np.zeros(log_depth.shape, bool)
    for bent, (first, second) in ((along_x > bend, (np.s_[:, :-1], np.s_[:, 1:])),
                                  (along_y > bend, (np.s_[:-1], np.s_[1:]))):
        out[first] |= bent
        out[second] |= bent
    return out
