"""A synthetic RGB-D room with exactly known camera poses, for reconstruction tests.

The room is an axis-aligned box seen from inside with two solid boxes in it;
depth is ray-traced analytically, colour is a checker texture on world
coordinates (so intensity-based odometry has gradients). Frames are written as
TUM-style PNGs and returned as a :class:`labeling.run.Run`.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from labeling.run import FrameRef, Intrinsics, Run

DEPTH_SCALE = 5000.0
ROOM = (np.array([-1.6, -1.2, -1.0]), np.array([1.6, 1.2, 2.6]))
BOXES = ((np.array([-1.0, 0.3, 1.2]), np.array([-0.3, 1.2, 1.9])),
         (np.array([0.4, -0.5, 1.6]), np.array([1.1, 0.4, 2.2])))


def intrinsics(width: int = 160, height: int = 120) -> Intrinsics:
    f = 0.8 * width
    return Intrinsics(width, height, f, f, (width - 1) / 2, (height - 1) / 2)


def pose(t: float, tilt: float = 0.0) -> np.ndarray:
    """World-from-camera at time ``t`` in [0, 1]: a smooth pan, tilt and sideways drift.

    ``tilt`` (degrees) turns the start away from the room's axes, so the walls are
    not aligned with the voxel grid of a model anchored at the first camera.
    """
    yaw, pitch, roll = np.radians(25 * t + tilt), np.radians(-8 * t + 0.6 * tilt), np.radians(5 * t + 0.3 * tilt)
    cy, sy, cp, sp, cr, sr = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll)
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rx = np.array([[1, 0, 0], [0, cp, -sp], [0, sp, cp]])
    rz = np.array([[cr, -sr, 0], [sr, cr, 0], [0, 0, 1]])
    out = np.eye(4)
    out[:3, :3] = ry @ rx @ rz
    out[:3, 3] = [0.25 * t, -0.1 * t, 0.15 * t]
    return out


def _slabs(origin, directions, low, high):
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (low - origin) / directions
        t2 = (high - origin) / directions
    return np.minimum(t1, t2), np.maximum(t1, t2)


def render(k: Intrinsics, world_from_camera: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(colour H×W×3 uint8, depth H×W float metres along the optical axis)."""
    u, v = np.meshgrid(np.arange(k.width), np.arange(k.height))
    rays = np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones_like(u, float)], axis=-1)
    directions = rays @ world_from_camera[:3, :3].T
    origin = world_from_camera[:3, 3]
    near, far = _slabs(origin, directions, *ROOM)
    t = far.min(axis=-1)  # leaving the room from inside
    for low, high in BOXES:
        near, far = _slabs(origin, directions, low, high)
        enter, leave = near.max(axis=-1), far.min(axis=-1)
        hit = (enter <= leave) & (enter > 0)
        t = np.where(hit & (enter < t), enter, t)
    points = origin + t[..., None] * directions
    checker = (np.floor(points * 5.0).astype(int).sum(axis=-1) % 2).astype(np.uint8)
    shade = (0.5 + 0.5 * np.cos(points[..., 0] * 3.0) * np.cos(points[..., 1] * 2.0))
    gray = (60 + 120 * checker + 60 * shade).clip(0, 255).astype(np.uint8)
    color = np.stack([gray, (gray * 0.8).astype(np.uint8), 255 - gray], axis=-1)
    return color, t  # rays have unit z, so the ray parameter is the depth


def write_run(folder: Path, count: int = 12, k: Intrinsics | None = None, name: str = "room",
              tilt: float = 0.0) -> tuple[Run, np.ndarray]:
    """Render ``count`` frames along :func:`pose` into ``folder``; returns the run and the true poses."""
    k = k or intrinsics()
    (folder / "rgb").mkdir(parents=True, exist_ok=True)
    (folder / "depth").mkdir(exist_ok=True)
    refs, poses = [], []
    for i in range(count):
        world_from_camera = pose(i / max(1, count - 1), tilt)
        color, depth = render(k, world_from_camera)
        stamp = 100.0 + i / 30.0
        color_path, depth_path = folder / "rgb" / f"{i:04d}.png", folder / "depth" / f"{i:04d}.png"
        cv2.imwrite(str(color_path), cv2.cvtColor(color, cv2.COLOR_RGB2BGR))
        cv2.imwrite(str(depth_path), np.round(depth * DEPTH_SCALE).astype(np.uint16))
        refs.append(FrameRef(i, stamp, color_path, depth_path, stamp))
        poses.append(world_from_camera)
    return Run(name, k, DEPTH_SCALE, refs, source=str(folder), source_format="synthetic"), np.array(poses)


def spoil_depth(run: Run, indices, seed: int = 0) -> None:
    """Overwrite the depth images of frames ``indices`` with uniform noise (0.2-3 m): no camera pose fits them."""
    shape = (run.intrinsics.height, run.intrinsics.width)
    noise = np.random.default_rng(seed).integers(1000, 15000, shape).astype(np.uint16)
    for index in indices:
        cv2.imwrite(str(run.frames[index].depth_path), noise)
