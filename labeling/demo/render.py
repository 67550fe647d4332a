"""Render one frame of the demo scene: colour, noisy depth, exact depth and the label image."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from labeling.demo import sensor
from labeling.demo.raycast import cast
from labeling.demo.scene import LIGHT, DemoScene
from labeling.errors import BarnlabError
from labeling.choices import DEMO_SIZES
from labeling.projection import back_project
from labeling.run import Intrinsics

SIZES = dict(zip(DEMO_SIZES, ((320, 240), (640, 480)), strict=True))


def intrinsics(size: str) -> Intrinsics:
    """Kinect-like pinhole camera (525 px focal length at 640×480), scaled to ``size``."""
    if size not in SIZES:
        raise BarnlabError(f"unknown demo size {size!r}; use one of {', '.join(SIZES)}")
    width, height = SIZES[size]
    f = 525.0 * width / 640
    return Intrinsics(width, height, f, f, (width - 1) / 2, (height - 1) / 2)


@dataclass
class RenderedFrame:
    """``color`` H×W×3 uint8 RGB, ``depth`` H×W uint16 mm (0 = no measurement), ``true_depth`` float metres
    (inf = nothing hit), ``labels`` H×W uint16 (0 background, 1 silage, 2+ cow instances)."""

    color: np.ndarray
    depth: np.ndarray
    true_depth: np.ndarray
    labels: np.ndarray
    world_from_camera: np.ndarray


@lru_cache(maxsize=4)
def camera_rays(k: Intrinsics) -> np.ndarray:
    """H×W×3 ray directions in the camera frame with z = 1 (so a ray's t is the pixel's depth); read-only."""
    u, v = np.meshgrid(np.arange(k.width), np.arange(k.height))
    rays = back_project(u, v, 1.0, k)
    rays.flags.writeable = False
    return rays


def render_frame(scene: DemoScene, index: int, size: str = "small") -> RenderedFrame:
    """Frame ``index`` of the run at ``size``; identical for identical (scene seed, index, size)."""
    k = intrinsics(size)
    t = float(scene.times()[index])
    pose = scene.world_from_camera(t)
    rays = camera_rays(k)
    hits = cast(scene.primitives(t), pose, rays)
    rng = np.random.default_rng([scene.seed, index, k.width])
    incidence = np.abs(np.einsum("hwc,hwc->hw", hits.normals, hits.rays)) / np.linalg.norm(hits.rays, axis=-1)
    hit = np.isfinite(hits.depth)
    albedo = hits.albedo * scene.shadowing(hits.points, t)[..., None]
    color = sensor.expose(albedo, hits.normals, hit, LIGHT, rng)
    depth = sensor.measure_depth(hits.depth, incidence, rng, focal_px=k.fx)
    return RenderedFrame(color, depth, hits.depth.astype(np.float32), hits.labels, pose)
