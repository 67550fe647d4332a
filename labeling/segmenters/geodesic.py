"""Geodesic distance on an image: the cheapest path length where each step costs one plus the feature change."""

from __future__ import annotations

import numpy as np

PASSES = 2  # rounds of the four raster sweeps; two follow paths that turn up to three times


def step_costs(lab: np.ndarray, log_depth: np.ndarray | None, colour_weight: float, colour_floor: float,
               depth_weight: float, depth_floor: float) -> tuple[np.ndarray, np.ndarray]:
    """Costs of the steps right (H×W-1) and down (H-1×W): 1 + weight × (change above its noise floor)."""
    costs = []
    for axis, colour in zip((1, 0), colour_steps(lab)):
        cost = 1.0 + colour_weight * np.maximum(colour - colour_floor, 0.0)
        if log_depth is not None:
            cost += depth_weight * np.maximum(np.abs(np.diff(log_depth, axis=axis)) - depth_floor, 0.0)
        costs.append(cost.astype(np.float32))
    return costs[0], costs[1]


def colour_steps(lab: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The Lab colour change (slightly smoothed) of the steps right (H×W-1) and down (H-1×W)."""
    import cv2

    smooth = cv2.GaussianBlur(lab.astype(np.float32), (0, 0), 1.0)
    return tuple(np.linalg.norm(np.diff(smooth, axis=axis), axis=-1) for axis in (1, 0))


def distance(right: np.ndarray, down: np.ndarray, seeds: np.ndarray, passes: int = PASSES,
             left: np.ndarray | None = None, up: np.ndarray | None = None) -> np.ndarray:
    """Geodesic distance from the ``seeds`` (H×W bool) along 4-neighbour steps with the given costs.

    ``right[y, x]`` is the cost of stepping from (x, y) to (x + 1, y) and ``down[y, x]`` from (x, y) to
    (x, y + 1); ``left`` and ``up`` cost the steps back where they differ (directed costs).
    """
    left = right if left is None else left
    up = down if up is None else up
    h, w = seeds.shape
    d = np.where(seeds, 0.0, np.inf).astype(np.float32)
    columns, right_t, left_t = d.T, right.T, left.T
    for _ in range(passes):
        for y in range(1, h):
            np.minimum(d[y], d[y - 1] + down[y - 1], out=d[y])
        for y in range(h - 2, -1, -1):
            np.minimum(d[y], d[y + 1] + up[y], out=d[y])
        for x in range(1, w):
            np.minimum(columns[x], columns[x - 1] + right_t[x - 1], out=columns[x])
        for x in range(w - 2, -1, -1):
            np.minimum(columns[x], columns[x + 1] + left_t[x], out=columns[x])
    return d
