"""How many voxel blocks a run needs, estimated before tracking, and a check that integration had room.

Open3D's CUDA hash map cannot grow: a model reserved too small stops taking new
surface without an error. :func:`estimate_blocks` sizes it from the run itself.
With ground-truth poses it takes the union of the blocks each sampled frame's
depth touches there (Open3D's own ``compute_unique_block_coordinates``: depth up
to ``depth_max``, the truncation band around each point). Without them it sweeps
a frame's blocks along the path (the alley length from the run's meta, else its
duration at the robot's top speed) in the direction of the camera's x axis, as
the robot drives sideways to its camera; the median over sampled frames. Both get a margin for drift and skipped
frames. During tracking :mod:`reconstruction.model_capacity` keeps room in the map (and grows it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from labeling.errors import BarnlabError
from labeling.run import Run

SAMPLES = 200  # frames read for the estimate at most
MARGIN = 1.3  # drift, frames between the samples, masks that differ from raw depth
ROBOT_SPEED = 0.5  # m/s, a feed-pushing robot's top speed: the path length of a run without poses or meta
BYTES_PER_VOXEL = 20  # the tracker's model: TSDF, weight and RGB as float32


@dataclass(frozen=True)
class BlockEstimate:
    blocks: int  # voxel blocks to reserve
    method: str  # "poses" (ground truth) or "sweep"
    sampled_frames: int
    path_m: float

    def megabytes(self, block_resolution: int) -> float:
        return self.blocks * block_resolution ** 3 * BYTES_PER_VOXEL / 2**20


def estimate_blocks(run: Run, voxel_size: float, block_resolution: int, depth_max: float, trunc: float,
                    frames: list[int] | None = None) -> BlockEstimate:
    """The voxel blocks the reconstruction of ``frames`` (default: all) of ``run`` will need, with a margin."""
    indices = list(range(len(run.frames))) if frames is None else list(frames)
    if not indices:
        raise BarnlabError(f"run {run.name!r}: no frames to size the model for")
    sample = indices[:: max(1, -(-len(indices) // SAMPLES))]
    counter = _BlockCounter(run, voxel_size, block_resolution, depth_max, trunc)
    poses = _groundtruth_poses(run, sample)
    if poses is not None:
        blocks = np.unique(np.concatenate([counter.blocks(i, pose) for i, pose in zip(sample, poses)]), axis=0)
        path = float(np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1).sum())
        return BlockEstimate(int(np.ceil(MARGIN * len(blocks))), "poses", len(sample), path)
    path = _path_length(run, indices)
    swept = [_swept(counter.blocks(i, np.eye(4)), path / (voxel_size * block_resolution))
             for i in sample[:: max(1, len(sample) // 20)]]
    if not any(swept):
        raise BarnlabError(f"run {run.name!r}: no depth within {depth_max} m on the sampled frames")
    return BlockEstimate(int(np.ceil(MARGIN * np.median([n for n in swept if n]))), "sweep", len(swept), path)


def _swept(blocks: np.ndarray, path_blocks: float) -> float:
    """Blocks that ``blocks`` (N×3, camera frame) cover when moved ``path_blocks`` along the camera's x axis:
    each row of blocks along x (same y, z) grows by the path."""
    if not len(blocks):
        return 0.0
    rows, row = np.unique(blocks[:, 1:], axis=0, return_inverse=True)
    low, high = np.full(len(rows), np.iinfo(np.int32).max), np.full(len(rows), np.iinfo(np.int32).min)
    np.minimum.at(low, row.ravel(), blocks[:, 0])
    np.maximum.at(high, row.ravel(), blocks[:, 0])
    return float(np.sum(high - low + 1) + len(rows) * path_blocks)


def sized_for_run(config, run: Run, frames: list[int] | None = None):
    """``config`` with its block count set to the run's estimate on CUDA, whose hash map cannot grow; unchanged
    on the CPU (its hash map grows on demand) or where the user chose a block count."""
    import dataclasses

    import open3d.core as o3c

    from reconstruction.rgbd import resolve_device

    if config.block_count is not None or resolve_device(config.device).get_type() != o3c.Device.DeviceType.CUDA:
        return config
    estimate = estimate_blocks(run, config.voxel_size, config.block_resolution, config.depth_max, config.trunc,
                               frames)
    return dataclasses.replace(config, block_count=estimate.blocks)


class _BlockCounter:
    """Block coordinates (N×3 int) one frame's depth touches at a pose, as Open3D's integration allocates them."""

    def __init__(self, run: Run, voxel_size: float, block_resolution: int, depth_max: float, trunc: float):
        import open3d as o3d
        import open3d.core as o3c

        from reconstruction.rgbd import intrinsic_tensor

        self.run, self.depth_max, self.trunc = run, depth_max, trunc
        self.K = intrinsic_tensor(run.intrinsics)
        self.grid = o3d.t.geometry.VoxelBlockGrid(("tsdf", "weight"), (o3c.float32, o3c.float32), ((1,), (1,)),
                                                  voxel_size, block_resolution, 1000, o3c.Device("CPU:0"))

    def blocks(self, index: int, world_from_camera: np.ndarray) -> np.ndarray:
        import open3d as o3d
        import open3d.core as o3c

        depth = self.run.load(index).depth
        if depth is None:
            raise BarnlabError(f"run {self.run.name!r}: frame {index} has no depth image")
        extrinsic = o3c.Tensor(np.linalg.inv(world_from_camera), o3c.float64)
        image = o3d.t.geometry.Image(o3c.Tensor(np.ascontiguousarray(depth)))
        try:
            found = self.grid.compute_unique_block_coordinates(image, self.K, extrinsic, self.run.depth_scale,
                                                               self.depth_max, self.trunc)
        except RuntimeError:  # no depth in range on this frame
            return np.zeros((0, 3), np.int32)
        return found.numpy().astype(np.int32)


def _groundtruth_poses(run: Run, indices: list[int]) -> np.ndarray | None:
    """World-from-camera of each frame from the run's ground truth, or None where any frame has none."""
    from reconstruction.evaluation import associate
    from labeling.trajectory import read_tum

    if run.groundtruth is None or not run.groundtruth.is_file():
        return None
    truth = read_tum(run.groundtruth)
    stamps = np.array([run.frames[i].depth_timestamp or run.frames[i].timestamp for i in indices])
    mine, theirs = associate(stamps, truth.timestamps)
    if len(mine) < len(indices):
        return None
    return truth.poses[theirs]


def _path_length(run: Run, indices: list[int]) -> float:
    """The alley length from the run's meta (``alley_length_m``), else its duration at the robot's top speed."""
    if "alley_length_m" in run.meta:
        return float(run.meta["alley_length_m"])
    stamps = [run.frames[i].timestamp for i in indices]
    return (max(stamps) - min(stamps)) * ROBOT_SPEED
