"""Preview geometry: ground truth in the model frame, camera views, picking the nearest frame, decimated meshes."""

from __future__ import annotations

import numpy as np

from labeling.trajectory import Trajectory
from reconstruction.ply import check_ply, write_ply
from reconstruction.preview import (Preview, camera_view, decimate, groundtruth_in_model_frame, load_preview,
                                    nearest_frame, preview_mesh)
from reconstruction.tracking_result import TrackedShare
from tests.support.dense_mesh import alley_mesh, mesh_only_result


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


def test_a_mesh_over_the_limit_is_previewed_decimated_and_the_preview_is_kept(tmp_path):
    import open3d as o3d

    mesh = alley_mesh(4.0, 1.0)  # 79,002 triangles at 1 cm
    stored = mesh_only_result(tmp_path / "result", mesh)
    full_file = (stored.folder / "mesh.ply").read_bytes()
    small, full = preview_mesh(stored, 20_000)
    assert full == len(mesh.triangles) == 79_002
    assert 12_000 < len(small.triangles) <= 20_000 and small.has_vertex_colors()
    cached = stored.folder / "preview-20000.ply"
    assert check_ply(cached)["face"] == len(small.triangles)
    assert (stored.folder / "mesh.ply").read_bytes() == full_file  # the full mesh stays for exports
    box = o3d.geometry.TriangleMesh.create_box()
    write_ply(cached, box)  # reopening reads the kept preview, not the full mesh
    assert len(preview_mesh(stored, 20_000)[0].triangles) == len(box.triangles)
    cached.write_bytes(cached.read_bytes()[:300])  # a cut-off preview is made again
    assert len(preview_mesh(stored, 20_000)[0].triangles) == len(small.triangles)
    assert sorted(p.name for p in stored.folder.iterdir()) == ["mesh.ply", "preview-20000.ply"]


def test_a_mesh_within_the_limit_is_shown_whole_and_says_so(tmp_path):
    stored = mesh_only_result(tmp_path / "result", alley_mesh(1.0, 0.5))
    shown, full = preview_mesh(stored, 20_000)
    assert len(shown.triangles) == full and not any(p.name.startswith("preview") for p in stored.folder.iterdir())
    preview = _preview(np.array([_pose(0, (0, 0, 0))]), [0])
    preview.faces, preview.folder = np.zeros((1_912_000, 3), np.int64), str(stored.folder)
    assert preview.describe() == f"full mesh: 1.91 M triangles, {stored.folder / 'mesh.ply'}"
    preview.full_triangles = 6_300_000
    assert preview.describe() == f"preview: 1.91 M of 6.3 M triangles; full mesh: {stored.folder / 'mesh.ply'}"
    assert preview.describe(tmp_path) == "preview: 1.91 M of 6.3 M triangles; full mesh: result/mesh.ply"


def test_load_preview_shows_a_long_runs_mesh_decimated(tmp_path):
    stored = mesh_only_result(tmp_path / "result", alley_mesh(4.0, 1.0))
    preview = load_preview(stored, max_triangles=20_000)
    assert preview.full_triangles == 79_002 and len(preview.faces) <= 20_000
    assert len(preview.colors) == len(preview.vertices) and preview.faces.max() < len(preview.vertices)
    assert preview.describe().startswith(f"preview: {len(preview.faces) / 1e6:.3g} M of 0.079 M triangles")


def test_decimation_stays_under_the_target_at_the_finest_voxel_it_finds():
    mesh = alley_mesh(3.0, 1.0, spacing=0.005)  # 238,402 triangles
    for target in (5_000, 50_000):
        small = decimate(mesh, target)
        assert 0.5 * target < len(small.triangles) <= target
