"""Masked TSDF tracking on a synthetic room with known poses: masking, loss recovery, fitness, bad input."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

import tests.support.synthetic_room as room
from labeling.errors import BarnlabError
from labeling.run import FrameRef, Run
from reconstruction.evaluation import evaluate
from reconstruction.mask_sources import FixedMasks, MaskContext, ResidualMasks
from reconstruction.odometry import OdometryConfig, frame_to_frame
from reconstruction.tracker import Tracker, TrackerConfig
from reconstruction.tracking_result import extract_points
from labeling.trajectory import Trajectory

VOXEL = 0.02
CONFIG = TrackerConfig(voxel_size=VOXEL, depth_max=4.0, device="cpu")
BOX_LOW, BOX_HIGH = room.BOXES[1]  # the box in view


@pytest.fixture(scope="module")
def room_run(tmp_path_factory):
    return room.write_run(tmp_path_factory.mktemp("room"), count=14, tilt=20.0)


def _ate(run, poses, result) -> float:
    truth = Trajectory(np.array([f.depth_timestamp for f in run.frames]), np.linalg.inv(poses[0]) @ poses)
    return evaluate(truth, result.trajectory).ate.rmse


def _box_mask(run, world_from_camera, index) -> np.ndarray:
    """Pixels of frame ``index`` that see the box in view (from its exact depth and pose)."""
    k = run.intrinsics
    depth = cv2.imread(str(run.frames[index].depth_path), cv2.IMREAD_UNCHANGED) / room.DEPTH_SCALE
    u, v = np.meshgrid(np.arange(k.width), np.arange(k.height))
    camera = np.stack([(u - k.cx) / k.fx * depth, (v - k.cy) / k.fy * depth, depth], axis=-1)
    world = camera @ world_from_camera[:3, :3].T + world_from_camera[:3, 3]
    return np.all((world > BOX_LOW - 0.01) & (world < BOX_HIGH + 0.01), axis=-1)


def _points_in_box(result, poses) -> int:
    points = extract_points(result, weight_threshold=1.0).point.positions.numpy()
    world = points @ poses[0][:3, :3].T + poses[0][:3, 3]  # model frame = first camera
    margin = VOXEL
    return int(np.all((world > BOX_LOW - margin) & (world < BOX_HIGH + margin), axis=1).sum())


def test_masked_pixels_are_not_integrated(room_run):
    run, poses = room_run
    frames = [0, 1, 2]
    source = FixedMasks({i: _box_mask(run, poses[i], i) for i in frames}, "exact-box")
    assert all(source.masks[i].sum() > 200 for i in frames)
    plain = Tracker(CONFIG).run(run, frames=frames)
    masked = Tracker(CONFIG).run(run, [source], frames=frames)
    assert _points_in_box(plain, poses) > 300
    assert _points_in_box(masked, poses) == 0
    assert all(f.masked_pixels > 200 for f in masked.frames)


def _with_bad_depth(tmp_path, run, index: int, kind: str) -> Run:
    """A copy of ``run`` whose frame ``index`` has empty depth, noise, or a view from elsewhere."""
    path = tmp_path / f"bad_{index}.png"
    if kind == "empty":
        depth = np.zeros((run.intrinsics.height, run.intrinsics.width), np.uint16)
    elif kind == "noise":
        shape = (run.intrinsics.height, run.intrinsics.width)
        depth = np.random.default_rng(1).integers(1000, 15000, shape).astype(np.uint16)
    else:  # a jump: the camera seemingly turned away by 70 degrees
        far = room.pose(0.5, 20.0 + 70.0)
        depth = np.round(room.render(run.intrinsics, far)[1] * room.DEPTH_SCALE).astype(np.uint16)
    cv2.imwrite(str(path), depth)
    frames = list(run.frames)
    frames[index] = FrameRef(index, frames[index].timestamp, frames[index].color_path, path,
                             frames[index].depth_timestamp)
    return Run(run.name, run.intrinsics, run.depth_scale, frames)


@pytest.mark.parametrize("kind", ["empty", "noise", "jump"])
def test_tracking_loss_is_detected_and_recovered(tmp_path, room_run, kind):
    run, poses = room_run
    bad = 6
    result = Tracker(CONFIG).run(_with_bad_depth(tmp_path, run, bad, kind))
    status = result.status
    assert status[bad] == "lost"
    assert status[:bad] == ["tracked"] * bad
    assert status[bad + 1:] == ["tracked"] * (len(status) - bad - 1)
    integrated = [f.integrated for f in result.frames]
    # No integration while lost and until three frames in a row track against the model again.
    assert integrated[bad:bad + CONFIG.confirm_frames] == [False] * CONFIG.confirm_frames
    assert all(integrated[bad + CONFIG.confirm_frames:])
    good = [i for i in range(len(status)) if i != bad]
    truth = Trajectory(np.array([run.frames[i].depth_timestamp for i in good]),
                       np.linalg.inv(poses[0]) @ poses[good])
    estimate = Trajectory(result.timestamps[good], result.poses[good])
    assert evaluate(truth, estimate).ate.rmse < VOXEL


def test_frame_to_frame_fallback_marks_frames_recovered(room_run):
    run, poses = room_run
    # Demand more raycast coverage than any frame can have: every frame after the first falls back.
    config = TrackerConfig(voxel_size=VOXEL, depth_max=4.0, device="cpu", min_coverage=1.01)
    result = Tracker(config).run(run)
    assert result.status == ["tracked"] + ["recovered"] * (len(run.frames) - 1)
    # Recovered frames are integrated, so the model grows where the raycast does not reach yet.
    assert all(f.integrated for f in result.frames)
    assert all("coverage" in f.note for f in result.frames[1:])
    assert _ate(run, poses, result) < VOXEL


def test_frame_to_frame_mode_tracks(room_run):
    run, poses = room_run
    result = Tracker(TrackerConfig(voxel_size=VOXEL, depth_max=4.0, device="cpu", mode="frame-to-frame")).run(run)
    assert result.status == ["tracked"] * len(run.frames)
    assert _ate(run, poses, result) < VOXEL / 2


def test_run_without_depth_is_refused(room_run):
    run, _ = room_run
    colour_only = Run("colour-only", run.intrinsics, run.depth_scale,
                      [FrameRef(f.index, f.timestamp, f.color_path) for f in run.frames])
    with pytest.raises(BarnlabError, match="colour-only.*no depth"):
        Tracker(CONFIG).run(colour_only)


def test_fitness_is_normalised_by_valid_pixels(room_run):
    import open3d as o3d
    import open3d.core as o3c
    from open3d.t.pipelines import odometry

    run, _ = room_run
    source, target = run.load(1), run.load(0)
    half = np.zeros(source.depth.shape, bool)
    half[:, : source.depth.shape[1] // 2] = True
    config = OdometryConfig(mask_dilation=0, device="cpu")
    full = frame_to_frame(source, target, run.intrinsics, run.depth_scale, config=config)
    masked = frame_to_frame(source, target, run.intrinsics, run.depth_scale, source_mask=half, config=config)
    assert full.ok and masked.ok
    # Open3D's own fitness divides by every pixel and halves with the mask ...
    depth = source.depth.copy()
    depth[half] = 0
    rgbd = lambda frame, d: o3d.t.geometry.RGBDImage(o3d.t.geometry.Image(o3c.Tensor(frame.color)),
                                                     o3d.t.geometry.Image(o3c.Tensor(d)))
    raw = odometry.rgbd_odometry_multi_scale(rgbd(source, depth), rgbd(target, target.depth),
                                             o3c.Tensor(run.intrinsics.matrix()), o3c.Tensor(np.eye(4)),
                                             run.depth_scale, 3.0).fitness
    assert raw < 0.6 * full.fitness_valid
    # ... ours is the inlier share of the pixels that could take part.
    assert masked.fitness_valid > 0.8
    assert abs(masked.fitness_valid - full.fitness_valid) < 0.1
    # Masking half the view barely changes the estimate on a static scene.
    assert np.abs(masked.transform - full.transform).max() < 0.01


def test_residual_source_finds_an_object_the_model_does_not_have(room_run):
    run, poses = room_run
    frame = run.load(3)
    model = cv2.imread(str(run.frames[3].depth_path), cv2.IMREAD_UNCHANGED) / room.DEPTH_SCALE
    depth = model.copy()
    depth[40:80, 60:100] = 0.8  # something new in front of the wall
    depth[10, 10] = 0.5  # a single noisy pixel
    found = ResidualMasks(threshold=0.1, min_area=0.01).mask(MaskContext(frame, depth, model))
    assert found[45:75, 65:95].all()
    assert not found[10, 10]
    assert found.sum() < 1.2 * 40 * 40


def test_residual_masks_keep_an_object_that_moves_in_out_of_the_model(tmp_path, room_run):
    from reconstruction.mask_sources import ResidualMasks

    run, poses = room_run
    frames = list(run.frames)
    for i in range(4, 8):  # a flat object 0.9 m in front of the camera from frame 4 on
        depth = cv2.imread(str(frames[i].depth_path), cv2.IMREAD_UNCHANGED)
        depth[40:80, 60:100] = int(0.9 * room.DEPTH_SCALE)
        path = tmp_path / f"object_{i}.png"
        cv2.imwrite(str(path), depth)
        frames[i] = FrameRef(i, frames[i].timestamp, frames[i].color_path, path, frames[i].depth_timestamp)
    moved_in = Run(run.name, run.intrinsics, run.depth_scale, frames[:8])
    plain = Tracker(CONFIG).run(moved_in)
    masked = Tracker(CONFIG).run(moved_in, [ResidualMasks()])
    # Surfaces a view sees for the first time in front of known background (a box's side) count as
    # residual too, so the static frames are not free of masks, but they keep most of the image.
    assert max(f.masked_pixels for f in masked.frames[:4]) < 0.15 * 160 * 120
    assert all(f.masked_pixels >= 40 * 40 for f in masked.frames[4:])
    assert masked.status == ["tracked"] * 8

    def near_camera(result) -> int:  # model points less than 1.2 m in front of the first camera
        points = extract_points(result, weight_threshold=1.0).point.positions.numpy()
        return int((points[:, 2] < 1.2).sum())

    assert near_camera(plain) > 100
    assert near_camera(masked) == 0
