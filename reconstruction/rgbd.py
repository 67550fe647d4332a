"""RGB-D frames for Open3D's tensor pipeline: undistortion, masking, device tensors.

Masking follows DESIGN.md: Open3D's tensor odometry and TSDF integration skip
every pixel whose depth is 0, so a dynamic-object mask is dilated by a few
pixels (normals, gradients and pyramids see the neighbours too) and the masked
depth pixels are set to 0.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np

from labeling.run import Intrinsics


def resolve_device(name: str | None = None):
    """``open3d.core.Device``: ``name`` ("cpu", "cuda", "CUDA:0", ...) or CUDA:0 when available, else CPU:0."""
    import open3d.core as o3c

    if name is None:
        return o3c.Device("CUDA:0" if o3c.cuda.is_available() else "CPU:0")
    name = name.upper()
    return o3c.Device(name if ":" in name else f"{name}:0")


def dilate(mask: np.ndarray, radius: int) -> np.ndarray:
    """``mask`` grown by ``radius`` pixels (elliptical structuring element)."""
    import cv2

    if radius <= 0 or not mask.any():
        return mask.astype(bool)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
    return cv2.dilate(mask.astype(np.uint8), kernel).astype(bool)


class Undistorter:
    """Removes the lens distortion of ``intrinsics`` (OpenCV model), keeping the same camera matrix.

    Colour is resampled bilinearly; depth and masks by nearest neighbour so no
    depth is invented across object edges.
    """

    def __init__(self, intrinsics: Intrinsics):
        self.intrinsics = intrinsics

    @property
    def active(self) -> bool:
        return any(abs(c) > 0 for c in self.intrinsics.distortion)

    @cached_property
    def _maps(self) -> tuple[np.ndarray, np.ndarray]:
        import cv2

        k = self.intrinsics
        matrix = k.matrix()
        return cv2.initUndistortRectifyMap(matrix, np.asarray(k.distortion, float), None, matrix,
                                           (k.width, k.height), cv2.CV_32FC1)

    def _remap(self, image: np.ndarray, interpolation: int) -> np.ndarray:
        import cv2

        return cv2.remap(image, *self._maps, interpolation, borderMode=cv2.BORDER_CONSTANT, borderValue=0)

    def color(self, color: np.ndarray) -> np.ndarray:
        import cv2

        return self._remap(color, cv2.INTER_LINEAR) if self.active else color

    def depth(self, depth: np.ndarray) -> np.ndarray:
        import cv2

        return self._remap(depth, cv2.INTER_NEAREST) if self.active else depth

    def mask(self, mask: np.ndarray | None) -> np.ndarray | None:
        import cv2

        if mask is None or not self.active:
            return mask
        return self._remap(mask.astype(np.uint8), cv2.INTER_NEAREST).astype(bool)


@lru_cache(maxsize=8)
def undistorter_for(intrinsics: Intrinsics) -> Undistorter | None:
    """A shared :class:`Undistorter` for ``intrinsics``, or None when it has no distortion."""
    undistorter = Undistorter(intrinsics)
    return undistorter if undistorter.active else None


def count_valid(depth: np.ndarray, depth_max: float, depth_scale: float) -> int:
    """Number of depth pixels odometry and integration use: non-zero and nearer than ``depth_max`` metres."""
    return int(np.count_nonzero((depth > 0) & (depth < depth_max * depth_scale)))


@dataclass
class PreparedFrame:
    """A frame ready for Open3D: undistorted colour, masked uint16 depth, and the dilated mask it used."""

    color: np.ndarray
    depth: np.ndarray
    mask: np.ndarray | None
    valid_pixels: int

    def masked(self, mask: np.ndarray | None, radius: int, depth_max: float, depth_scale: float) -> "PreparedFrame":
        """This frame with ``mask`` (dilated by ``radius``) also removed from the depth."""
        if mask is None or not mask.any():
            return self
        grown = dilate(mask, radius)
        depth = self.depth.copy()
        depth[grown] = 0
        return PreparedFrame(self.color, depth, grown if self.mask is None else grown | self.mask,
                             count_valid(depth, depth_max, depth_scale))

    def rgbd(self, device, float_color: bool = False):
        """``open3d.t.geometry.RGBDImage`` on ``device``; ``float_color`` gives colour as float32 in [0, 1]."""
        import open3d as o3d
        import open3d.core as o3c

        color = self.color.astype(np.float32) / 255.0 if float_color else self.color
        return o3d.t.geometry.RGBDImage(o3d.t.geometry.Image(o3c.Tensor(np.ascontiguousarray(color), device=device)),
                                        o3d.t.geometry.Image(o3c.Tensor(self.depth, device=device)))


def prepare(color: np.ndarray, depth: np.ndarray, mask: np.ndarray | None, mask_dilation: int,
            depth_max: float, depth_scale: float, undistorter: Undistorter | None = None) -> PreparedFrame:
    """Undistort, then zero the dilated ``mask`` in the depth; count the valid depth pixels left."""
    if undistorter is not None:
        color, depth, mask = undistorter.color(color), undistorter.depth(depth), undistorter.mask(mask)
    unmasked = PreparedFrame(color, depth, None, count_valid(depth, depth_max, depth_scale))
    return unmasked.masked(mask, mask_dilation, depth_max, depth_scale)


def intrinsic_tensor(intrinsics: Intrinsics):
    """3x3 float64 camera matrix as an Open3D tensor on the CPU (where Open3D expects it)."""
    import open3d.core as o3c

    return o3c.Tensor(intrinsics.matrix(), o3c.float64)
