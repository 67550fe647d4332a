"""Free-space carving (reconstruction.free_space) on the synthetic room: a box fused from one frame and then seen
through (the room rendered without it from the same camera) leaves the model; the static room loses nothing."""

from __future__ import annotations

import numpy as np
import pytest

import tests.support.synthetic_room as room
from reconstruction.free_space import FreeSpaceCarver
from reconstruction.rgbd import intrinsic_tensor
from reconstruction.tracker import TrackerConfig

CONFIG = TrackerConfig(device="cpu", voxel_size=0.02, depth_max=4.0, carve_every=1)
K = room.intrinsics()
POSE = room.pose(0.0)


def _frame(monkeypatch, with_boxes: bool):
    """(colour, depth in sensor units) of the room at POSE, with or without its two boxes."""
    if not with_boxes:
        monkeypatch.setattr(room, "BOXES", ())
    color, depth = room.render(K, POSE)
    monkeypatch.undo()
    return color, np.round(depth * room.DEPTH_SCALE).astype(np.uint16)


def _integrate(model, frame, index: int) -> None:
    import open3d as o3d
    import open3d.core as o3c
    from open3d.t.pipelines import slam

    color, depth = frame
    image = slam.Frame(K.height, K.width, intrinsic_tensor(K), o3c.Device("CPU:0"))
    image.set_data_from_image("depth", o3d.t.geometry.Image(o3c.Tensor(depth)))
    image.set_data_from_image("color", o3d.t.geometry.Image(o3c.Tensor(color)))
    model.update_frame_pose(index, o3c.Tensor(POSE, o3c.float64))
    model.integrate(image, room.DEPTH_SCALE, CONFIG.depth_max, CONFIG.trunc)


def _rendered(model) -> np.ndarray:
    import open3d.core as o3c

    grid = model.voxel_grid
    blocks = grid.hashmap().key_tensor()[grid.hashmap().active_buf_indices().to(o3c.int64)]
    result = grid.ray_cast(blocks, intrinsic_tensor(K), o3c.Tensor(np.linalg.inv(POSE), o3c.float64), K.width,
                           K.height, ["depth"], room.DEPTH_SCALE, 0.1, CONFIG.depth_max, 0.5, CONFIG.trunc)
    return result["depth"].numpy()[..., 0] / room.DEPTH_SCALE


@pytest.fixture
def model():
    import open3d.core as o3c
    from open3d.t.pipelines import slam

    return slam.Model(CONFIG.voxel_size, CONFIG.block_resolution, 4000, o3c.Tensor(np.eye(4)), o3c.Device("CPU:0"))


@pytest.mark.parametrize("carve", [False, True])
def test_a_box_seen_through_leaves_the_model_only_when_carved(monkeypatch, model, carve):
    boxed, empty = _frame(monkeypatch, True), _frame(monkeypatch, False)
    box = empty[1].astype(float) - boxed[1] > 0.3 * room.DEPTH_SCALE  # pixels where the box hides the wall
    assert box.mean() > 0.1
    carver = FreeSpaceCarver(CONFIG, K, room.DEPTH_SCALE, intrinsic_tensor(K))
    _integrate(model, boxed, 0)
    _integrate(model, empty, 1)
    if carve:
        carver.integrated(model, empty[1], POSE)
    wall = empty[1][box] / room.DEPTH_SCALE
    seen = _rendered(model)[box]
    on_wall = np.abs(seen - wall) < 0.05
    if carve:
        assert carver.cleared > 0 and on_wall.mean() > 0.85  # the box is gone: the wall shows through
    else:
        assert on_wall.mean() < 0.2  # outside the truncation band integration alone keeps the box


def test_a_static_scene_loses_nothing(monkeypatch, model):
    frame = _frame(monkeypatch, True)
    carver = FreeSpaceCarver(CONFIG, K, room.DEPTH_SCALE, intrinsic_tensor(K))
    for index in range(3):
        _integrate(model, frame, index)
        carver.integrated(model, frame[1], POSE)
    assert carver.frames == 3 and carver.cleared == 0  # it looked three times and took nothing
