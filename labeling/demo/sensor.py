"""A Kinect-like RGB-D sensor model: shading and noise for colour, noise, quantisation and holes for depth."""

from __future__ import annotations

from functools import lru_cache

import numpy as np

DEPTH_SCALE = 1000.0  # depth PNGs hold millimetres
MIN_RANGE, MAX_RANGE = 0.4, 5.0  # metres; nothing is measured outside
BASELINE = 0.075  # metres between the Kinect v1's IR camera and its pattern projector
DISPARITY_FOCAL_BASELINE = 525.0 * BASELINE  # with its 525 px focal length (at 640 px)
DISPARITY_SUBPIXEL = 8.0
EDGE_DROPOUT, RANDOM_DROPOUT, GRAZING_COS = 0.6, 0.003, 0.12


def axial_sigma(depth: np.ndarray) -> np.ndarray:
    """Standard deviation of Kinect depth noise in metres (Nguyen et al., 2012)."""
    return 0.0012 + 0.0019 * (depth - 0.4) ** 2


def measure_depth(true_depth: np.ndarray, incidence_cos: np.ndarray, rng: np.random.Generator,
                  focal_px: float | None = None) -> np.ndarray:
    """Noisy H×W uint16 depth in millimetres from exact depth in metres (inf = no surface).

    Gaussian axial noise growing with depth squared, disparity quantisation in
    1/8 pixel steps, holes beyond the range, at grazing angles, along depth
    edges (with probability 0.6) and a few random ones. Given the image's
    ``focal_px``, also the projector shadow: the strip left of a nearer object
    that the pattern projector, 7.5 cm to the camera's right, cannot reach.
    """
    import cv2

    finite = np.isfinite(true_depth)
    z = np.where(finite, true_depth, 0.0)
    noisy = z + rng.standard_normal(z.shape, dtype=np.float32) * axial_sigma(z)
    with np.errstate(divide="ignore"):
        steps = np.round(DISPARITY_FOCAL_BASELINE * DISPARITY_SUBPIXEL / noisy)
        quantised = DISPARITY_FOCAL_BASELINE * DISPARITY_SUBPIXEL / steps
    valid = finite & (z > MIN_RANGE) & (z < MAX_RANGE) & (incidence_cos > GRAZING_COS)
    far = np.where(finite, z, MAX_RANGE * 2).astype(np.float32)
    kernel = np.ones((3, 3), np.uint8)
    edges = (cv2.dilate(far, kernel) - cv2.erode(far, kernel)) > 0.04 * far
    valid &= ~(edges & (rng.random(z.shape, dtype=np.float32) < EDGE_DROPOUT))
    valid &= rng.random(z.shape, dtype=np.float32) >= RANDOM_DROPOUT
    if focal_px is not None:
        valid &= ~projector_shadow(far, focal_px)
    return np.where(valid, np.round(quantised * DEPTH_SCALE), 0).astype(np.uint16)


def projector_shadow(depth: np.ndarray, focal_px: float) -> np.ndarray:
    """Pixels whose surface the projector cannot see past a nearer surface up to a few pixels to their right.

    The projector ray to a point at depth z crosses the image row towards the
    right; a surface ``j`` pixels to the right at depth z_f < z blocks it when
    ``j < focal_px * baseline * (1 / z_f - 1 / z)``.
    """
    h, w = depth.shape
    inverse = 1.0 / depth
    reach = focal_px * BASELINE * (inverse - 1.0 / MAX_RANGE)
    shadow = np.zeros((h, w), dtype=bool)
    for j in range(1, int(np.ceil(reach.max(initial=0.0))) + 1):
        blocks = focal_px * BASELINE * (inverse[:, j:] - inverse[:, :-j]) > j
        shadow[:, :-j] |= blocks
    return shadow


def expose(albedo: np.ndarray, normals: np.ndarray, hit: np.ndarray, light: np.ndarray,
           rng: np.random.Generator) -> np.ndarray:
    """H×W×3 uint8 RGB: ambient plus Lambert shading, slight vignetting and sensor noise."""
    lambert = np.clip((normals * light).sum(axis=-1), 0.0, None)
    radiance = albedo * ((0.5 + 0.55 * lambert) * _vignetting(*hit.shape))[..., None]
    radiance[~hit] = 0.2
    radiance += rng.standard_normal(radiance.shape, dtype=np.float32) * 0.01
    return np.clip(radiance * 255, 0, 255).astype(np.uint8)


@lru_cache(maxsize=4)
def _vignetting(height: int, width: int) -> np.ndarray:
    """Brightness falling off by 12 % towards the image corners."""
    yy, xx = np.mgrid[0:height, 0:width]
    r2 = ((xx - width / 2) / (width / 2)) ** 2 + ((yy - height / 2) / (height / 2)) ** 2
    return 1 - 0.12 * r2
