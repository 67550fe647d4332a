"""Relocalisation after a tracking loss, on the synthetic room with known poses: gaps, global registration."""

from __future__ import annotations

import numpy as np
import pytest

import tests.support.synthetic_room as room
from reconstruction.evaluation import evaluate
from reconstruction.relocalise import Relocaliser, scale_motion
from reconstruction.tracker import Tracker, TrackerConfig, pose_difference
from labeling.trajectory import Trajectory

VOXEL = 0.02
CONFIG = TrackerConfig(voxel_size=VOXEL, depth_max=4.0, device="cpu")
KEPT = [0, 1, 2, 3, 13, 14, 15]  # frames 4-12 dropped: 10 intervals of 1.7 degrees and 2 cm each


@pytest.fixture(scope="module")
def fast_room(tmp_path_factory):
    return room.write_run(tmp_path_factory.mktemp("fast_room"), count=16, tilt=20.0)


def _truth(run, poses, indices) -> Trajectory:
    return Trajectory(np.array([run.frames[i].depth_timestamp for i in indices]),
                      np.linalg.inv(poses[0]) @ poses[indices])


def test_scale_motion_scales_angle_and_translation():
    motion = room.pose(0.3)
    half, triple = scale_motion(motion, 0.5), scale_motion(motion, 3.0)
    assert np.allclose(half[:3, :3] @ half[:3, :3], motion[:3, :3], atol=1e-9)
    assert np.allclose(half[:3, 3], motion[:3, 3] / 2) and np.allclose(triple[:3, 3], 3 * motion[:3, 3])
    assert pose_difference(np.eye(4), triple)[1] == pytest.approx(3 * pose_difference(np.eye(4), motion)[1])
    assert np.allclose(scale_motion(motion, 0.0), np.eye(4))


def test_a_gap_of_dropped_frames_is_bridged(fast_room):
    run, poses = fast_room
    without = Tracker(TrackerConfig(voxel_size=VOXEL, depth_max=4.0, device="cpu", relocalise=False)).run(
        run, frames=KEPT)
    assert without.status[4:] == ["lost"] * 3  # the motion over the gap is far beyond the one-frame prediction
    result = Tracker(CONFIG).run(run, frames=KEPT)
    assert result.status == ["tracked"] * 4 + ["relocalised", "tracked", "tracked"]
    assert "relocalised by constant velocity" in result.frames[4].note
    assert result.share().share == 1.0
    # Integration waits until three frames in a row (the relocalised one first) have accepted poses.
    assert [f.integrated for f in result.frames] == [True] * 4 + [False, False, True]
    assert evaluate(_truth(run, poses, KEPT), result.trajectory).ate.rmse < VOXEL


def test_frames_still_lost_stay_out_of_the_model(tmp_path):
    run, poses = room.write_run(tmp_path, count=16, tilt=20.0)
    room.spoil_depth(run, (5, 6), seed=5)
    result = Tracker(CONFIG).run(run, frames=range(10))
    assert result.status[5:7] == ["lost", "lost"]
    assert all("relocalisation failed" in f.note for f in result.frames[5:7])
    assert not any(f.integrated for f in result.frames[5:7])
    assert result.status[7] in ("tracked", "relocalised")
    good = [i for i in range(10) if i not in (5, 6)]
    estimate = Trajectory(result.timestamps[good], result.poses[good])
    assert evaluate(_truth(run, poses, good), estimate).ate.rmse < VOXEL


def test_global_registration_finds_a_camera_far_from_the_anchor(fast_room):
    run, poses = fast_room
    built = Tracker(CONFIG).run(run, frames=range(8))
    relocaliser = Relocaliser(CONFIG, run.intrinsics, run.depth_scale, built.model)
    anchor = built.poses[0]  # the search starts 12 frames (20 degrees, 24 cm) away from the answer
    found = relocaliser.register_globally(anchor, run.load(12).depth)
    assert found is not None
    truth = np.linalg.inv(poses[0]) @ poses[12]
    translation, rotation = pose_difference(truth, found)
    assert translation < 0.05 and rotation < 3.0


def test_global_registration_gives_up_where_the_model_has_no_surface_near_the_anchor(fast_room):
    run, poses = fast_room
    built = Tracker(CONFIG).run(run, frames=range(3))
    relocaliser = Relocaliser(CONFIG, run.intrinsics, run.depth_scale, built.model)
    far_away = np.eye(4)
    far_away[:3, 3] = (50.0, 0.0, 0.0)  # no model surface within reach of this camera
    assert relocaliser.register_globally(far_away, run.load(5).depth) is None
    assert relocaliser.register_globally(built.poses[0], np.zeros_like(run.load(5).depth)) is None
