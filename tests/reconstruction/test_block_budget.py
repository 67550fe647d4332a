"""The voxel-block estimate that sizes the CUDA hash map, checked against a real CPU run of demo frames."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from reconstruction.block_budget import estimate_blocks, sized_for_run
from reconstruction.tracker import Tracker, TrackerConfig
from labeling.trajectory import Trajectory, write_tum
from tests.support.demo_subset import demo_subset_project

CONFIG = TrackerConfig(device="cpu")
STEP = 3  # every 3rd demo frame: the whole 3.6 m of the bundled alley in 40 frames


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    """(run with ground truth, blocks the real CPU run allocated, its model)."""
    folder = tmp_path_factory.mktemp("budget")
    project, poses = demo_subset_project(folder, list(range(0, 120, STEP)))
    run = project.run("demo")
    project.close()
    write_tum(folder / "groundtruth.txt", Trajectory(np.array([f.timestamp for f in run.frames]), np.stack(poses)))
    result = Tracker(CONFIG).run(run)
    assert result.status_counts()["lost"] == 0
    return dataclasses.replace(run, groundtruth=folder / "groundtruth.txt"), result.model


def _estimate(run):
    return estimate_blocks(run, CONFIG.voxel_size, CONFIG.block_resolution, CONFIG.depth_max, CONFIG.trunc)


def test_estimate_from_groundtruth_poses_covers_the_real_run_within_twice(demo):
    run, model = demo
    used = model.voxel_grid.hashmap().size()
    estimate = _estimate(run)
    assert estimate.method == "poses" and estimate.path_m == pytest.approx(0.45 * 117 / 15, rel=0.05)
    assert used <= estimate.blocks <= 2 * used


def test_estimate_without_poses_sweeps_a_frame_along_the_alley(demo):
    run, model = demo
    used = model.voxel_grid.hashmap().size()
    estimate = _estimate(dataclasses.replace(run, groundtruth=None, meta={"alley_length_m": 0.45 * 117 / 15}))
    assert estimate.method == "sweep"
    assert used <= estimate.blocks <= 2 * used
    shorter = _estimate(dataclasses.replace(run, groundtruth=None, meta={"alley_length_m": 1.0}))
    assert shorter.blocks < estimate.blocks  # it grows with the alley


def test_the_cpu_keeps_its_growing_hash_map(demo):
    run, model = demo
    assert sized_for_run(CONFIG, run) is CONFIG
