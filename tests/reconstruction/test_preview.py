"""Preview geometry: ground truth moved into the model frame, camera views, picking the nearest frame."""

from __future__ import annotations

import numpy as np

from reconstruction.preview import Preview, camera_view, groundtruth_in_model_frame, nearest_frame
from reconstruction.tracking_result import TrackedShare
from labeling.trajectory import Trajectory


def _pose(yaw: float, position) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    pose = np.eye(4)
    pose[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    pose[:3, 3] = position
    return pose


def _preview(poses: np.ndarray, indices) -> Preview:
    empty = np.zeros((0, 3))
    return Preview(empty.astype(np.float32), np.zeros((0, 3), np.int64), np.zeros((0, 3), np.uint8),
                   np.asarray(indices), poses, ["tracked"] * len(poses), None, [], "",
                   TrackedShare(len(poses), len(poses), len(poses)))


def test_groundtruth_is_anchored_at_the_first_matched_pose():
    times = np.arange(10) / 10.0
    truth = np.array([_pose(0.05 * k, (0.3 * k, 0.02 * k * k, 1.0)) for k in range(10)])
    world_to_model = _pose(0.7, (2.0, -1.0, 0.5))
    estimate = np.array([world_to_model @ p for p in truth])[3:]  # the estimate starts at frame 3
    moved = groundtruth_in_model_frame(Trajectory(times, truth), times[3:] + 0.001, estimate)
    assert np.allclose(moved, (world_to_model @ truth)[:, :3, 3], atol=1e-9)
    assert groundtruth_in_model_frame(Trajectory(times, truth), times + 100.0, truth) is None


def test_camera_view_looks_along_the_optical_axis_with_image_up():
    pose = _pose(np.pi / 2, (1.0, 2.0, 3.0))
    position, focal, up = camera_view(pose, distance=2.0)
    assert np.allclose(position, [1, 2, 3])
    assert np.allclose(focal, [1, 2, 5])  # camera z is world z here
    assert np.allclose(up, [1, 0, 0])  # image up = minus camera y, which the yaw turned to world -x


def test_nearest_frame_searches_every_path():
    a = _preview(np.array([_pose(0, (x, 0, 0)) for x in range(5)]), [0, 2, 4, 6, 8])
    b = _preview(np.array([_pose(0, (x, 1, 0)) for x in range(5)]), [1, 3, 5, 7, 9])
    assert nearest_frame([a, b], (2.1, 0.1, 0)) == 4
    assert nearest_frame([a, b], (3.0, 0.9, 0)) == 7
    assert nearest_frame([], (0, 0, 0)) is None
