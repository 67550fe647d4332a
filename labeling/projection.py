"""Pinhole projection between pixels and camera-frame points: one rule for what a camera sees."""

from __future__ import annotations

import numpy as np

from labeling.run import Intrinsics

MIN_DEPTH = 1e-6
"""Points with z at or below this (metres, camera frame) are behind the camera or on its plane: not projected."""


def project_points(points: np.ndarray, intrinsics: Intrinsics,
                   shape: tuple[int, int] | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nearest pixel ``(u, v)`` of each camera-frame point (``...×3``) and whether it lands in the image.

    ``shape`` is the image's (height, width), by default the intrinsics' size. A point is
    visible where ``z > MIN_DEPTH`` and its rounded pixel lies inside the image; ``u`` and
    ``v`` are -1 for points behind the camera.
    """
    height, width = shape if shape is not None else (intrinsics.height, intrinsics.width)
    z = points[..., 2]
    front = z > MIN_DEPTH
    u = np.full(z.shape, -1, dtype=np.int64)
    v = np.full(z.shape, -1, dtype=np.int64)
    u[front] = np.round(intrinsics.fx * points[..., 0][front] / z[front] + intrinsics.cx)
    v[front] = np.round(intrinsics.fy * points[..., 1][front] / z[front] + intrinsics.cy)
    visible = front & (u >= 0) & (u < width) & (v >= 0) & (v < height)
    return u, v, visible


def back_project(u: np.ndarray, v: np.ndarray, z: np.ndarray | float, intrinsics: Intrinsics) -> np.ndarray:
    """Camera-frame points (``...×3``) of pixels ``(u, v)`` seen at depth ``z``; ``z = 1`` gives ray directions."""
    z = np.broadcast_to(np.asarray(z, np.float64), np.shape(u))
    return np.stack([(u - intrinsics.cx) / intrinsics.fx * z, (v - intrinsics.cy) / intrinsics.fy * z, z], axis=-1)


def transform_points(transform: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Points (``...×3``) moved by a 4×4 rigid transform."""
    return points @ transform[:3, :3].T + transform[:3, 3]
