"""Silage volume from a labeled reconstruction: floor plane, height map, integral.

The floor is the dominant plane of the non-silage surface (RANSAC). The silage
surface is gridded in floor coordinates at the voxel size; each cell's height
is the highest silage point above the floor, gaps inside the windrow's
footprint take the mean of their seen neighbours, and the volume is the sum of heights times the cell
area. The alley direction is the principal axis of the silage footprint.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from labeling.errors import BarnlabError


@dataclass
class VolumeResult:
    volume_m3: float
    length_m: float
    cell_size: float
    floor_plane: tuple[float, float, float, float]  # a, b, c, d with a x + b y + c z + d = 0, normal up
    height_map: np.ndarray  # rows along the alley, metres above the floor, 0 outside the windrow

    @property
    def volume_per_m(self) -> float:
        return self.volume_m3 / self.length_m if self.length_m > 0 else 0.0

    def summary(self) -> dict:
        return {"volume_m3": self.volume_m3, "length_m": self.length_m, "volume_per_m": self.volume_per_m,
                "cell_size_m": self.cell_size, "floor_plane": list(self.floor_plane),
                "max_height_m": float(self.height_map.max(initial=0.0))}

    def height_image(self) -> np.ndarray:
        """The height map as an RGB uint8 image (turbo colour map, black outside the windrow)."""
        import cv2

        top = max(float(self.height_map.max(initial=0.0)), 1e-6)
        scaled = np.clip(self.height_map / top * 255.0, 0, 255).astype(np.uint8)
        image = cv2.cvtColor(cv2.applyColorMap(scaled, cv2.COLORMAP_TURBO), cv2.COLOR_BGR2RGB)
        image[self.height_map <= 0] = 0
        return image


def fit_floor(points: np.ndarray, distance: float, seed: int = 0) -> np.ndarray:
    """RANSAC plane ``(a, b, c, d)`` with unit normal through the most points."""
    import open3d as o3d

    if len(points) < 3:
        raise BarnlabError("too few non-silage points to fit the floor plane")
    o3d.utility.random.seed(seed)
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points.astype(np.float64)))
    plane, _ = cloud.segment_plane(distance_threshold=distance, ransac_n=3, num_iterations=2000)
    plane = np.asarray(plane, dtype=np.float64)
    return plane / np.linalg.norm(plane[:3])


def silage_volume(points: np.ndarray, is_silage: np.ndarray, cell_size: float,
                  floor_distance: float | None = None) -> VolumeResult:
    """Volume of the silage points above the floor fitted to the other points."""
    import cv2

    silage = points[is_silage]
    if len(silage) < 10:
        raise BarnlabError("the reconstruction has no silage surface (no points labeled silage)")
    plane = fit_floor(points[~is_silage], floor_distance or 2.0 * cell_size)
    normal = plane[:3]
    heights = silage @ normal + plane[3]
    if np.median(heights) < 0:
        plane, normal, heights = -plane, -normal, -heights
    in_plane = silage - np.outer(heights, normal)
    centred = in_plane - in_plane.mean(axis=0)
    _, _, axes = np.linalg.svd(centred, full_matrices=False)
    along, across = axes[0], np.cross(normal, axes[0])
    coords = np.c_[centred @ along, centred @ across]
    cells = np.floor((coords - coords.min(axis=0)) / cell_size).astype(np.int64)
    shape = tuple(cells.max(axis=0) + 1)
    height_map = np.zeros(shape, dtype=np.float32)
    np.maximum.at(height_map, (cells[:, 0], cells[:, 1]), np.clip(heights, 0, None).astype(np.float32))
    seen = np.zeros(shape, dtype=np.uint8)
    seen[cells[:, 0], cells[:, 1]] = 1
    footprint = cv2.morphologyEx(seen, cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8))
    gaps = (footprint > 0) & (seen == 0)
    if gaps.any():
        kernel = (5, 5)
        weight = cv2.blur(seen.astype(np.float32), kernel, borderType=cv2.BORDER_CONSTANT)
        mean = cv2.blur(height_map, kernel, borderType=cv2.BORDER_CONSTANT) / np.maximum(weight, 1e-6)
        height_map[gaps] = mean[gaps]
    height_map[footprint == 0] = 0
    length = float(np.count_nonzero(footprint.any(axis=1)) * cell_size)
    volume = float(height_map.sum() * cell_size * cell_size)
    return VolumeResult(volume, length, cell_size, tuple(float(v) for v in plane), height_map)
