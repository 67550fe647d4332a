"""Free-space carving: model surface that a later frame sees through is taken out of the model.

A cow's head or leg that its mask missed, or a mask that came late, is fused like
static surface (thesis sec. 3.2: the head and leg fragments that stay). TSDF
integration repairs surface only within the truncation band of later depth, so a
fragment half a metre in front of the floor stays for good. Every ``carve_every``
integrated frames the carver renders the model at the frame's pose from every
block in view and compares that with the frame's masked depth: where the model's
surface lies more than the truncation band in front of what the frame measures,
the frame sees through it, so that surface is gone. Only connected regions of at
least ``MIN_AREA`` of the image count (after a 3×3 opening), so the rim of a rail
or post that the rendering puts a pixel off is left alone. The voxels within
``REACH`` voxels of those surface points get weight 0: no longer surface to the
raycast, the mesh or the point cloud, and open to be integrated afresh.
"""

from __future__ import annotations

import numpy as np

from labeling.projection import back_project, transform_points
from reconstruction.raycast_surface import depth_only_pose

MIN_AREA = 0.002  # share of the image a seen-through region must cover
REACH = 2  # voxels around each seen-through surface point that are cleared
STRIDE = 2  # every STRIDE-th pixel of a region, in each direction, is carved from


class FreeSpaceCarver:
    """Clears the model's surface that frames see through (module doc); a no-op while ``carve_every`` is 0."""

    def __init__(self, config, intrinsics, depth_scale: float, K):
        self.cfg, self.intrinsics, self.scale, self.K = config, intrinsics, depth_scale, K
        self.frames = 0
        self.cleared = 0  # voxels cleared so far

    def integrated(self, model, depth: np.ndarray, pose: np.ndarray) -> None:
        """After a frame (masked ``depth`` in sensor units) was integrated at ``pose``: clear the surface it sees
        through, every ``carve_every`` frames."""
        every = self.cfg.carve_every
        self.frames += 1
        if not every or self.frames % every:
            return
        rendered = self._render(model, depth, depth_only_pose(pose, self.cfg))
        if rendered is None:
            return
        measured = depth / self.scale
        through = seen_through(rendered, measured, self.cfg.trunc * self.cfg.voxel_size)
        if through.any():
            self.cleared += clear_voxels(model.voxel_grid, surface_points(rendered, through, self.intrinsics, pose),
                                         self.cfg.voxel_size, self.cfg.block_resolution)

    def _render(self, model, depth: np.ndarray, render_pose: np.ndarray) -> np.ndarray | None:
        """Model depth (m) at ``render_pose`` from every block in view, or None when none is."""
        import open3d.core as o3c

        cfg, grid = self.cfg, model.voxel_grid
        hashmap = grid.hashmap()
        keys = hashmap.key_tensor()[hashmap.active_buf_indices().to(o3c.int64)]
        in_view = blocks_in_view(keys.cpu().numpy(), render_pose, self.intrinsics,
                                 cfg.voxel_size * cfg.block_resolution, cfg.depth_max)
        if not in_view.any():
            return None
        blocks = keys[o3c.Tensor(np.flatnonzero(in_view), o3c.int64, keys.device)]
        extrinsic = o3c.Tensor(np.linalg.inv(render_pose), o3c.float64)
        result = grid.ray_cast(blocks, self.K, extrinsic, depth.shape[1], depth.shape[0], ["depth"], self.scale,
                               cfg.depth_min, cfg.depth_max, cfg.raycast_min_weight, cfg.trunc)
        return result["depth"].cpu().numpy()[..., 0] / self.scale


def blocks_in_view(keys: np.ndarray, world_from_camera: np.ndarray, k, block_size: float,
                   depth_max: float) -> np.ndarray:
    """Which blocks (N×3 block coordinates) have their centre within ``depth_max`` in front of the camera and in
    the image, widened by a block's half diagonal."""
    centres = transform_points(np.linalg.inv(world_from_camera), (keys + 0.5) * block_size)
    z = centres[:, 2]
    slack = 0.87 * block_size  # half a block's diagonal
    with np.errstate(divide="ignore", invalid="ignore"):
        u, v = k.fx * centres[:, 0] / z + k.cx, k.fy * centres[:, 1] / z + k.cy
        margin_u, margin_v = k.fx * slack / z, k.fy * slack / z
    return ((z > -slack) & (z < depth_max + slack) & (u > -margin_u) & (u < k.width + margin_u)
            & (v > -margin_v) & (v < k.height + margin_v)) | (np.abs(z) <= slack)


def seen_through(rendered: np.ndarray, measured: np.ndarray, margin: float) -> np.ndarray:
    """Pixels whose measured depth lies more than ``margin`` beyond the rendered model surface, in connected
    regions of at least MIN_AREA of the image after a 3×3 opening."""
    import cv2

    through = ((measured > 0) & (rendered > 0) & (measured - rendered > margin)).astype(np.uint8)
    through = cv2.morphologyEx(through, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    count, labels, stats, _ = cv2.connectedComponentsWithStats(through, connectivity=8)
    keep = np.flatnonzero(stats[1:, cv2.CC_STAT_AREA] >= MIN_AREA * through.size) + 1
    return np.isin(labels, keep)


def surface_points(rendered: np.ndarray, pixels: np.ndarray, k, world_from_camera: np.ndarray) -> np.ndarray:
    """World points (N×3) of the rendered surface at every STRIDE-th pixel of ``pixels``."""
    picked = np.zeros_like(pixels)
    picked[::STRIDE, ::STRIDE] = pixels[::STRIDE, ::STRIDE]
    v, u = np.nonzero(picked)
    return transform_points(world_from_camera, back_project(u, v, rendered[v, u], k))


def clear_voxels(grid, points: np.ndarray, voxel_size: float, block_resolution: int) -> int:
    """Set the weight of the voxels within REACH voxels of ``points`` (world) to 0; how many were in the model."""
    import open3d.core as o3c

    steps = np.arange(-REACH, REACH + 1)
    offsets = np.stack(np.meshgrid(steps, steps, steps, indexing="ij"), axis=-1).reshape(-1, 3)
    voxels = np.unique((np.floor(points / voxel_size).astype(np.int64)[:, None, :] + offsets).reshape(-1, 3), axis=0)
    blocks = np.floor_divide(voxels, block_resolution)
    local = voxels - blocks * block_resolution
    hashmap = grid.hashmap()
    device = hashmap.device
    buffers, found = hashmap.find(o3c.Tensor(blocks.astype(np.int32), o3c.int32, device))
    found = found.cpu().numpy().astype(bool)
    if not found.any():
        return 0
    flat = (buffers.cpu().numpy().astype(np.int64)[found] * block_resolution ** 3 + local[found, 0]
            + local[found, 1] * block_resolution + local[found, 2] * block_resolution ** 2)
    weight = grid.attribute("weight").reshape((-1,))
    weight[o3c.Tensor(flat, o3c.int64, device)] = o3c.Tensor.zeros((len(flat),), weight.dtype, device)
    return int(len(flat))
