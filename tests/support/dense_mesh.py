"""A dense synthetic alley mesh, like a 1 cm TSDF model of a long run: floor, windrow and curb as one height field."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def alley_mesh(length: float, width: float = 3.0, spacing: float = 0.01, seed: int = 0):
    """An Open3D legacy TriangleMesh of 2 * (length / spacing) * (width / spacing) triangles with vertex colours.

    Floor at z = 0, a 0.3 m windrow with lumps along x, a 0.4 m curb at y > 2.5; 1 mm noise.
    """
    import open3d as o3d

    rng = np.random.default_rng(seed)
    xs, ys = np.arange(0.0, length, spacing), np.arange(0.0, width, spacing)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    ridge = 0.3 * (0.8 + 0.2 * np.sin(gx * 2.1) * np.sin(gx * 0.37))
    z = np.clip(ridge * (1 - ((gy - 1.8) / 0.5) ** 2), 0.0, None) + np.where(gy > 2.5, 0.4, 0.0)
    z += rng.normal(0.0, 0.001, z.shape)
    vertices = np.c_[gx.ravel(), gy.ravel(), z.ravel()]
    index = np.arange(gx.size).reshape(gx.shape)
    a, b, c, d = index[:-1, :-1].ravel(), index[:-1, 1:].ravel(), index[1:, :-1].ravel(), index[1:, 1:].ravel()
    faces = np.r_[np.c_[a, c, b], np.c_[b, c, d]]
    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(vertices), o3d.utility.Vector3iVector(faces))
    mesh.vertex_colors = o3d.utility.Vector3dVector(np.clip(0.4 + z.ravel()[:, None] * [1.5, 1.2, 0.2], 0, 1))
    return mesh


def mesh_only_result(folder: Path, mesh):
    """A :class:`reconstruction.results.Reconstruction` whose folder holds only ``mesh`` as ``mesh.ply``
    (all that the preview reads), with no frames."""
    from labeling.trajectory import Trajectory
    from reconstruction.ply import write_ply
    from reconstruction.results import Reconstruction
    from reconstruction.tracker_config import TrackerConfig

    folder.mkdir(parents=True, exist_ok=True)
    write_ply(folder / "mesh.ply", mesh)
    return Reconstruction(folder, "alley", Trajectory(np.zeros(0), np.zeros((0, 4, 4))), [], "CPU:0",
                          TrackerConfig(), [], 0.0)
