"""Two offsets in Open3D's TSDF pipeline and the tracker's corrections, on a synthetic room with known poses.

Raycast (see reconstruction/tracker.py): voxels hold the SDF at their corner,
the raycast reads the voxel ``floor(p / voxel)`` at ray point ``p`` without
interpolating, so the rendered surface lies on average +0.5 voxel along each
world axis; the refined raycast (reconstruction/raycast_surface.py) puts it back
on the surface. Integration: a voxel projecting to pixel coordinates ``(u, v)``
reads the depth of pixel ``(floor(u), floor(v))`` instead of the nearest one,
so each frame is fused half a pixel off.
"""

from __future__ import annotations

import numpy as np
import pytest

import tests.support.synthetic_room as room
from labeling.projection import back_project
from reconstruction import raycast_surface
from reconstruction.evaluation import evaluate
from reconstruction.tracker import Tracker, TrackerConfig
from labeling.trajectory import Trajectory

VOXEL = 0.02
TILT = 20.0  # walls not aligned with the voxel grid, as in a real scene


def _integrated_grid(k, world_from_camera, pixel_shift: float = 0.0):
    import open3d as o3d
    import open3d.core as o3c

    color, depth = room.render(k, world_from_camera)
    raw = np.round(depth * room.DEPTH_SCALE).astype(np.uint16)
    grid = o3d.t.geometry.VoxelBlockGrid(("tsdf", "weight", "color"), (o3c.float32, o3c.float32, o3c.float32),
                                         ((1), (1), (3)), VOXEL, 16, 2000, o3c.Device("CPU:0"))
    K = o3c.Tensor(k.matrix(), o3c.float64)
    matrix = k.matrix()
    matrix[:2, 2] += pixel_shift
    K_integrate = o3c.Tensor(matrix, o3c.float64)
    extrinsic = o3c.Tensor(np.linalg.inv(world_from_camera), o3c.float64)
    depth_image = o3d.t.geometry.Image(o3c.Tensor(raw))
    blocks = grid.compute_unique_block_coordinates(depth_image, K_integrate, extrinsic, room.DEPTH_SCALE, 4.0, 8.0)
    grid.integrate(blocks, depth_image, o3d.t.geometry.Image(o3c.Tensor(color)), K_integrate, extrinsic,
                   room.DEPTH_SCALE, 4.0, 8.0)
    return grid, blocks, K, depth


def _raycast_depth(grid, blocks, K, k, world_from_camera):
    import open3d.core as o3c

    extrinsic = o3c.Tensor(np.linalg.inv(world_from_camera), o3c.float64)
    result = grid.ray_cast(blocks, K, extrinsic, k.width, k.height, ["depth"], room.DEPTH_SCALE, 0.1, 4.0, -1.0, 8.0)
    return result["depth"].numpy()[..., 0] / room.DEPTH_SCALE


def test_raycast_is_half_a_voxel_off_and_the_shift_cancels_it():
    k = room.intrinsics()
    pose = room.pose(0.0, TILT)
    grid, blocks, K, truth = _integrated_grid(k, pose)
    shifted = pose.copy()
    shifted[:3, 3] += 0.5 * VOXEL
    # Rendering the model shifted by s from a camera shifted by s gives the true view from the
    # unshifted camera pixel for pixel, so both renderings are compared with the true depth at ``pose``.
    errors = {}
    for name, render_pose in (("plain", pose), ("corrected", shifted)):
        rendered = _raycast_depth(grid, blocks, K, k, render_pose)
        valid = rendered > 0
        assert valid.mean() > 0.9
        # Median: rays grazing depth edges can miss or hit the other surface, whatever the offset.
        errors[name] = float(np.median((rendered - truth)[valid])) / VOXEL
    # Measured: plain +0.53 voxel, corrected -0.02 voxel.
    assert 0.35 < errors["plain"] < 0.65
    assert abs(errors["corrected"]) < 0.1


def _view_with_voxels():
    """One tilted room view integrated, and its raycast with each pixel's eight voxels (what refine needs)."""
    import open3d.core as o3c

    k = room.intrinsics()
    pose = room.pose(0.0, TILT)
    grid, blocks, K, truth = _integrated_grid(k, pose, pixel_shift=0.5)
    result = grid.ray_cast(blocks, K, o3c.Tensor(np.linalg.inv(pose), o3c.float64), k.width, k.height,
                           ["depth"] + raycast_surface.ATTRIBUTES, room.DEPTH_SCALE, 0.1, 4.0, -1.0, 8.0)
    return k, pose, grid, blocks, K, truth, result


def test_the_refined_raycast_lies_on_the_integrated_surface():
    k, pose, grid, blocks, K, truth, result = _view_with_voxels()
    v, u = np.indices((k.height, k.width))
    refined = raycast_surface.refine(result, grid, room.DEPTH_SCALE, VOXEL, back_project(u, v, 1.0, k), pose[:3, :3])
    shifted = pose.copy()
    shifted[:3, 3] += 0.5 * VOXEL
    errors = {}
    for name, rendered in (("refined", refined), ("shifted", _raycast_depth(grid, blocks, K, k, shifted))):
        valid = rendered > 0
        assert valid.mean() > 0.9
        errors[name] = float(np.median(np.abs(rendered - truth)[valid])) / VOXEL
    # Measured: refined 0.12 voxel, shifted 0.25 voxel median distance from the true depth (one view).
    assert errors["refined"] < 0.16, errors
    assert errors["shifted"] > 1.6 * errors["refined"], errors


def test_the_device_gather_finds_the_same_voxels_as_the_numpy_one():
    """The gather a GPU's grid takes (on the device, then copied) run on the CPU: the same eight values per pixel."""
    k, _, grid, _, _, _, result = _view_with_voxels()
    pixels = np.flatnonzero(result["mask"].numpy().reshape(-1, 8).all(axis=1))
    assert len(pixels) > 0.8 * k.width * k.height
    tsdf = grid.attribute("tsdf").reshape((-1,))
    args = (tsdf, result["index"], result["mask"], pixels)
    on_host, on_device = (raycast_surface.corner_values(*args, on_device=flag) for flag in (False, True))
    assert on_host.shape == (len(pixels), 8) and np.array_equal(on_host, on_device)
    assert np.abs(on_host).max() <= 1.0  # TSDF values, truncated


def _bilinear(image: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    u0, v0 = np.floor(u).astype(int), np.floor(v).astype(int)
    du, dv = u - u0, v - v0
    return ((1 - du) * (1 - dv) * image[v0, u0] + du * (1 - dv) * image[v0, u0 + 1]
            + (1 - du) * dv * image[v0 + 1, u0] + du * dv * image[v0 + 1, u0 + 1])


def test_integration_reads_the_pixel_below_and_half_a_pixel_fixes_it():
    k = room.intrinsics()
    pose = room.pose(0.0, TILT)
    errors = {}
    for name, shift in (("plain", 0.0), ("corrected", 0.5)):
        grid, _, _, truth = _integrated_grid(k, pose, shift)
        points = grid.extract_point_cloud(0.5).point.positions.numpy()
        camera = (points - pose[:3, 3]) @ pose[:3, :3]
        u = camera[:, 0] / camera[:, 2] * k.fx + k.cx
        v = camera[:, 1] / camera[:, 2] * k.fy + k.cy
        inside = (u > 1) & (v > 1) & (u < k.width - 2) & (v < k.height - 2)
        u, v, z = u[inside], v[inside], camera[inside, 2]
        smooth = _bilinear((np.hypot(*np.gradient(truth)) < 0.2).astype(float), u, v) == 1.0  # away from depth edges
        errors[name] = float(np.mean(np.abs(z - _bilinear(truth, u, v))[smooth])) / VOXEL
    # Measured: plain 0.51 voxel, corrected 0.15 voxel mean distance from the true surface.
    assert errors["corrected"] < 0.3
    assert errors["plain"] > 2 * errors["corrected"]


@pytest.fixture(scope="module")
def room_run(tmp_path_factory):
    return room.write_run(tmp_path_factory.mktemp("room"), count=16, tilt=TILT)


def _ate(run, poses, result) -> float:
    truth = Trajectory(np.array([f.depth_timestamp for f in run.frames]), np.linalg.inv(poses[0]) @ poses)
    return evaluate(truth, result.trajectory).ate.rmse


@pytest.mark.parametrize("surface, bends", [("refined", 30.0), ("shifted", 0.0)])
def test_frame_to_model_tracking_drifts_without_a_correction(room_run, surface, bends):
    run, poses = room_run
    config = TrackerConfig(voxel_size=VOXEL, depth_max=4.0, device="cpu", raycast=surface, bend_angle=bends)
    corrected = Tracker(config).run(run)
    plain = Tracker(TrackerConfig(voxel_size=VOXEL, depth_max=4.0, device="cpu", raycast="plain")).run(run)
    assert corrected.status == ["tracked"] * len(run.frames)
    ate_corrected, ate_plain = _ate(run, poses, corrected), _ate(run, poses, plain)
    assert ate_corrected < 0.5 * VOXEL
    assert ate_plain > 2.5 * ate_corrected


def test_frames_can_be_tracked_against_surface_fused_from_enough_frames(room_run):
    """``track_min_weight``: the young edge of the model (fused by few frames, at the image's border) is not
    rendered for tracking. Over the first frames the threshold is half the frames fused, so every frame is still
    tracked against the model, and later the model covers less of each frame."""
    run, poses = room_run
    results = {weight: Tracker(TrackerConfig(voxel_size=VOXEL, depth_max=4.0, device="cpu",
                                             track_min_weight=weight)).run(run) for weight in (0.0, 4.0)}
    for result in results.values():
        assert result.status == ["tracked"] * len(run.frames)
        assert _ate(run, poses, result) < 0.5 * VOXEL
    coverage = {weight: np.array([f.coverage for f in result.frames]) for weight, result in results.items()}
    assert np.all(coverage[4.0][1:] > 0.5)  # the ramp: never too little model to track against
    assert np.all(coverage[4.0][9:] < coverage[0.0][9:])  # from frame 9 on (8 fused) it is 4
