"""PLY results are verified: counts in the header and the file's size, so a cut-off file is never taken as whole."""

from __future__ import annotations

import numpy as np
import open3d as o3d
import pytest

from labeling.errors import InputError
from reconstruction.ply import EMPTY_PLY, check_ply, write_ply


def sphere() -> o3d.geometry.TriangleMesh:
    mesh = o3d.geometry.TriangleMesh.create_sphere(resolution=12)
    mesh.compute_vertex_normals()
    mesh.paint_uniform_color([0.4, 0.6, 0.2])
    return mesh


def test_written_mesh_and_points_pass_their_check(tmp_path):
    mesh = sphere()
    write_ply(tmp_path / "mesh.ply", mesh)
    assert check_ply(tmp_path / "mesh.ply") == {"vertex": len(mesh.vertices), "face": len(mesh.triangles)}
    points = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.random.default_rng(0).random((500, 3))))
    write_ply(tmp_path / "points.ply", points)
    assert check_ply(tmp_path / "points.ply", {"vertex": 500}) == {"vertex": 500}
    assert len(o3d.io.read_point_cloud(str(tmp_path / "points.ply")).points) == 500


def test_empty_geometry_becomes_a_valid_vertexless_ply(tmp_path):
    write_ply(tmp_path / "mesh.ply", o3d.geometry.TriangleMesh())
    assert (tmp_path / "mesh.ply").read_text() == EMPTY_PLY
    assert check_ply(tmp_path / "mesh.ply", {"vertex": 0}) == {"vertex": 0}


def test_a_cut_off_or_miscounted_ply_is_refused(tmp_path):
    path, mesh = tmp_path / "mesh.ply", sphere()
    write_ply(path, mesh)
    whole = path.read_bytes()
    with pytest.raises(InputError, match=f"holds {len(mesh.triangles)} face entries where 300 were written"):
        check_ply(path, {"face": 300})
    path.write_bytes(whole[: len(whole) // 3])
    with pytest.raises(InputError, match=f"cut off after {len(whole) // 3} of its {len(whole)} bytes"):
        check_ply(path)
    path.write_bytes(whole[:40])
    with pytest.raises(InputError, match="header is cut off"):
        check_ply(path)


def test_a_cut_off_cached_result_is_not_loaded(tmp_path):
    from reconstruction.results import load_result
    from labeling.trajectory import Trajectory, write_tum

    folder = tmp_path / "result"
    folder.mkdir()
    write_tum(folder / "trajectory.tum", Trajectory(np.array([0.0]), np.eye(4)[None]))
    (folder / "status.json").write_text('{"frames": []}')
    write_ply(folder / "mesh.ply", sphere())
    write_ply(folder / "points.ply", o3d.geometry.PointCloud())
    assert load_result(folder).frames == []
    (folder / "mesh.ply").write_bytes((folder / "mesh.ply").read_bytes()[:2000])
    with pytest.raises(InputError, match="mesh.ply: the file is cut off after 2000 of its"):
        load_result(folder)
