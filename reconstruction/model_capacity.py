"""Room in the model's voxel hash map, kept during tracking, so integration never drops surface unnoticed.

Open3D's CUDA hash map cannot grow: once full, integration stops allocating blocks
without an error. After every integration :class:`CapacityGuard` checks that the
hash map kept every block the frame touched (``HashMap.find``; a dropped one
stops tracking) and that it still has room for a frame whose blocks are all new
(the most blocks one frame has touched so far, times ``HEADROOM``). When it has not, the model moves into
a hash map ``GROWTH`` times larger before the next frame: the same block keys and
voxels, copied on the device (Open3D's ``HashMap.insert``), so the model is the
same and no frame is integrated twice. When the copy cannot be made (device
memory) or a frame's blocks were dropped all the same, tracking stops with a
:class:`BarnlabError` naming the run, the frame and the numbers. On the CPU the
hash map grows by itself; the guard is off there unless asked for (``fixed``).
"""

from __future__ import annotations

from dataclasses import dataclass

from labeling.errors import BarnlabError

HEADROOM = 2.0  # room kept for this many frames' worth of new blocks
GROWTH = 2.0  # a full hash map moves into one this many times larger
ATTRIBUTES = ("tsdf", "weight", "color")  # the voxel attributes of Open3D's slam.Model


@dataclass(frozen=True)
class Growth:
    frame: int  # the frame after whose integration the model grew
    used: int
    old_capacity: int
    new_capacity: int

    def describe(self) -> str:
        return (f"the model's voxel hash map grew from {self.old_capacity} to {self.new_capacity} blocks after frame "
                f"{self.frame} ({self.used} used)")


def grown_capacity(used: int, capacity: int, frame_blocks: int) -> int | None:
    """The capacity to move into when ``used`` of ``capacity`` blocks leave less room than ``HEADROOM`` frames
    of ``frame_blocks`` new blocks each; None while there is room."""
    needed = used + int(HEADROOM * frame_blocks)
    if needed <= capacity:
        return None
    return max(int(GROWTH * capacity), needed)


class CapacityGuard:
    """Checks (and grows) a ``slam.Model``'s hash map after each integrated frame of ``run_name``."""

    def __init__(self, model, run_name: str, voxel_size: float, block_resolution: int, fixed: bool):
        self.model, self.run_name, self.fixed = model, run_name, fixed
        self.voxel_size, self.block_resolution = voxel_size, block_resolution
        self.capacity = int(model.voxel_grid.hashmap().capacity())
        self.frame_blocks = 0
        self.growths: list[Growth] = []

    def integrated(self, frame: int) -> None:
        """Call after ``frame`` was integrated: raise when the hash map filled up, grow it when it nears full."""
        import open3d.core as o3c

        if not self.fixed:
            return
        hashmap, touched = self.model.voxel_grid.hashmap(), self.model.frustum_block_coords
        used, self.frame_blocks = int(hashmap.size()), max(self.frame_blocks, int(touched.shape[0]))
        missing = int(touched.shape[0]) - int(hashmap.find(touched)[1].to(o3c.int64).sum().item())
        if missing:
            raise BarnlabError(
                f"run {self.run_name!r}, frame {frame}: the model's voxel hash map is full ({used} of "
                f"{self.capacity} blocks), {missing} of the {touched.shape[0]} blocks this frame touches were "
                "dropped. Reconstruct with a larger block count")
        capacity = grown_capacity(used, self.capacity, self.frame_blocks)
        if capacity is None:
            return
        try:
            self.model.voxel_grid = copied_grid(self.model.voxel_grid, capacity, self.voxel_size,
                                                self.block_resolution)
        except RuntimeError as exc:  # Open3D: out of device memory
            raise BarnlabError(
                f"run {self.run_name!r}, frame {frame}: the model's voxel hash map is nearly full ({used} of "
                f"{self.capacity} blocks) and a larger one ({capacity} blocks) could not be made: {exc}. "
                "Reconstruct a shorter stretch or with larger voxels") from exc
        self.growths.append(Growth(frame, used, self.capacity, capacity))
        self.capacity = capacity


def copied_grid(grid, capacity: int, voxel_size: float, block_resolution: int):
    """A VoxelBlockGrid on ``grid``'s device with room for ``capacity`` blocks, holding ``grid``'s blocks."""
    import open3d as o3d
    import open3d.core as o3c

    hashmap = grid.hashmap()
    attributes = [grid.attribute(name) for name in ATTRIBUTES]
    grown = o3d.t.geometry.VoxelBlockGrid(ATTRIBUTES, [a.dtype for a in attributes],
                                          [tuple(a.shape[4:]) for a in attributes], voxel_size, block_resolution,
                                          capacity, hashmap.device)
    active = hashmap.active_buf_indices().to(o3c.int64)
    grown.hashmap().insert(hashmap.key_tensor()[active], [a[active] for a in attributes])
    return grown
