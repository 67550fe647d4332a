"""The hash-map guard during tracking (reconstruction.model_capacity), on the CPU with a deliberately small budget:
the decision with the numbers of a real run, the copy into a larger map, growth mid-run, a dropped block."""

from __future__ import annotations

import numpy as np
import open3d.core as o3c
import pytest

from labeling.errors import BarnlabError
from labeling.trajectory import Trajectory
from reconstruction.evaluation import evaluate
from reconstruction.model_capacity import ATTRIBUTES, GROWTH, HEADROOM, CapacityGuard, copied_grid, grown_capacity
from reconstruction.tracker import Tracker, TrackerConfig
from tests.support.demo_subset import demo_subset_project

CONFIG = TrackerConfig(device="cpu")
SMALL = 300  # blocks: fewer than the first frame touches


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    """(run, ground-truth trajectory, result with the CPU's own growing map, result with a fixed small map)."""
    project, poses = demo_subset_project(tmp_path_factory.mktemp("capacity"), list(range(0, 45, 3)))
    run = project.run("demo")
    project.close()
    truth = Trajectory(np.array([f.depth_stamp for f in run.frames]), np.stack(poses))
    ample = Tracker(CONFIG).run(run)
    small = Tracker(TrackerConfig(device="cpu", block_count=SMALL), fixed_hashmap=True).run(run)
    return run, truth, ample, small


def _blocks(grid) -> dict[tuple, list[np.ndarray]]:
    hashmap = grid.hashmap()
    active = hashmap.active_buf_indices().to(o3c.int64)
    keys = hashmap.key_tensor()[active].numpy()
    values = [grid.attribute(name)[active].numpy() for name in ATTRIBUTES]
    return {tuple(key): [v[i] for v in values] for i, key in enumerate(keys)}


def test_the_decision_with_the_numbers_of_a_real_run(demo):
    _, _, ample, _ = demo
    used = int(ample.model.voxel_grid.hashmap().size())
    frame_blocks = int(ample.model.frustum_block_coords.shape[0])  # the last frame's blocks
    assert 100 < frame_blocks < used
    room = used + int(HEADROOM * frame_blocks)
    assert grown_capacity(used, room, frame_blocks) is None
    assert grown_capacity(used, room - 1, frame_blocks) == GROWTH * (room - 1)  # doubles, which leaves room
    full = grown_capacity(used, used, frame_blocks)  # doubling would not leave room for two such frames here
    assert full == room and grown_capacity(used, full, frame_blocks) is None


def test_the_copy_holds_every_block_and_voxel_in_a_larger_map(demo):
    _, _, ample, _ = demo
    grid = ample.model.voxel_grid
    copy = copied_grid(grid, 3 * grid.hashmap().capacity(), CONFIG.voxel_size, CONFIG.block_resolution)
    assert copy.hashmap().capacity() == 3 * grid.hashmap().capacity()
    before, after = _blocks(grid), _blocks(copy)
    assert before.keys() == after.keys() and len(before) == grid.hashmap().size()
    for key, values in before.items():
        assert all(np.array_equal(a, b) for a, b in zip(values, after[key]))


def test_a_small_fixed_map_grows_during_tracking_and_keeps_the_run(demo):
    _, truth, ample, small = demo
    assert [g.frame for g in small.growths] == sorted(g.frame for g in small.growths)
    assert small.growths[0].old_capacity == SMALL
    assert all(g.new_capacity >= GROWTH * g.old_capacity for g in small.growths)
    hashmap = small.model.voxel_grid.hashmap()
    assert hashmap.capacity() == small.growths[-1].new_capacity > hashmap.size()
    assert small.status_counts()["lost"] == 0
    ate_small, ate_ample = (evaluate(truth, r.trajectory).ate.rmse for r in (small, ample))
    assert ate_small == pytest.approx(ate_ample, abs=0.002)
    assert hashmap.size() == pytest.approx(ample.model.voxel_grid.hashmap().size(), rel=0.02)
    assert "grew from 300 to" in small.growths[0].describe()


def test_a_dropped_block_stops_tracking_naming_the_run_the_frame_and_the_numbers(demo):
    _, _, ample, _ = demo
    guard = CapacityGuard(ample.model, "demo", CONFIG.voxel_size, CONFIG.block_resolution, fixed=True)
    guard.integrated(14)  # every block of the last frame is there
    touched = ample.model.frustum_block_coords
    ample.model.voxel_grid.hashmap().erase(touched[:5])  # as a full CUDA map leaves them out
    with pytest.raises(BarnlabError, match=rf"run 'demo', frame 14: .* hash map is full .*5 of the "
                                           rf"{touched.shape[0]} blocks this frame touches were dropped"):
        guard.integrated(14)
