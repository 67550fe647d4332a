"""What the 3D preview shows, as plain arrays: mesh, camera path with per-frame status, ground truth, class colours.

The app turns these into VTK objects; every pose and colour computation lives here.
A mesh over :data:`PREVIEW_TRIANGLES` (a long run) is shown decimated by
Open3D's vertex clustering, which takes under a minute on 6 M triangles where
quadric decimation takes ten (``tests/benchmarks/preview_decimation.py``).
The decimated mesh is kept beside the full one in the result folder
(``preview-<target>.ply``), so reopening a result does not decimate again; the
full ``mesh.ply`` stays as it is, for exports.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from labeling.atomic import atomic_file
from labeling.compositing import palette
from labeling.errors import InputError, WriteError
from labeling.projection import transform_points
from reconstruction.evaluation import associate
from reconstruction.ply import check_ply, write_ply
from reconstruction.results import Reconstruction
from reconstruction.silage import model_classes
from reconstruction.tracking_result import TrackedShare
from labeling.trajectory import read_tum

UNLABELED_RGB = (150, 150, 150)
PREVIEW_TRIANGLES = 2_000_000  # the 3D tab stays interactive up to about this many triangles


@dataclass
class Preview:
    """One reconstruction ready to draw. Positions are in the model frame (the first tracked camera)."""

    vertices: np.ndarray  # N×3 float32
    faces: np.ndarray  # M×3 int64
    colors: np.ndarray  # N×3 uint8 (the integrated colour)
    frame_indices: np.ndarray  # K frame indices of the trajectory's poses
    poses: np.ndarray  # K×4×4 world_from_camera
    status: list[str]  # K statuses: tracked / recovered / relocalised / lost
    groundtruth: np.ndarray | None  # G×3 true camera positions moved into the model frame, or None
    mask_sources: list[str]
    folder: str
    share: TrackedShare  # how many frames were tracked
    full_triangles: int = 0  # triangles of the full mesh when ``faces`` is a decimated preview of it, else 0

    def describe(self, root: Path | None = None) -> str:
        """What is shown: ``preview: 1.91 M of 6.3 M triangles; full mesh: PATH`` (or the full mesh's size).

        PATH is relative to ``root`` (the project folder, say) when it lies in it.
        """
        path = Path(self.folder) / "mesh.ply"
        if root is not None and path.is_relative_to(root):
            path = path.relative_to(root)
        if self.full_triangles:
            return (f"preview: {len(self.faces) / 1e6:.3g} M of {self.full_triangles / 1e6:.3g} M triangles; "
                    f"full mesh: {path}")
        return f"full mesh: {len(self.faces) / 1e6:.3g} M triangles, {path}"

    @property
    def positions(self) -> np.ndarray:
        return self.poses[:, :3, 3]

    def marked(self, status: str) -> np.ndarray:
        """Positions of the frames with ``status``."""
        return self.positions[[s == status for s in self.status]].reshape(-1, 3)

    def pose_of(self, frame_index: int) -> np.ndarray | None:
        """Pose of ``frame_index``, or of the nearest reconstructed frame; None when the result has no poses."""
        if not len(self.frame_indices):
            return None
        return self.poses[int(np.argmin(np.abs(self.frame_indices - frame_index)))]


def load_preview(stored: Reconstruction, groundtruth_path=None, max_triangles: int = PREVIEW_TRIANGLES) -> Preview:
    """A result in its folder as a :class:`Preview`.

    A mesh of more than ``max_triangles`` triangles is shown as its decimated preview (:func:`preview_mesh`).
    """
    mesh, full = preview_mesh(stored, max_triangles)
    vertices = np.asarray(mesh.vertices, dtype=np.float32)
    colors = (np.clip(np.asarray(mesh.vertex_colors), 0, 1) * 255).astype(np.uint8) if mesh.has_vertex_colors() \
        else np.full((len(vertices), 3), 200, np.uint8)
    frames = stored.frames
    poses = stored.trajectory.poses
    truth = None
    if groundtruth_path is not None:
        truth = groundtruth_in_model_frame(read_tum(groundtruth_path), stored.trajectory.timestamps, poses)
    return Preview(vertices, np.asarray(mesh.triangles, dtype=np.int64), colors,
                   np.array([f.index for f in frames], dtype=np.int64), poses, stored.status,
                   truth, list(stored.mask_sources), str(stored.folder), stored.share(),
                   full if len(mesh.triangles) < full else 0)


def preview_mesh(stored: Reconstruction, max_triangles: int = PREVIEW_TRIANGLES):
    """The stored result's mesh, decimated to at most ``max_triangles`` where it has more; and its full count.

    The decimated mesh is read from ``preview-<max_triangles>.ply`` when an earlier call
    left it there, else made and stored there (atomically; on a read-only project it is
    just not kept).
    """
    import open3d as o3d

    full = check_ply(stored.mesh_path).get("face", 0)
    if full <= max_triangles:
        return stored.mesh(), full
    cached = stored.folder / f"preview-{max_triangles}.ply"
    try:
        if check_ply(cached).get("face", max_triangles + 1) <= max_triangles:
            return o3d.io.read_triangle_mesh(str(cached)), full
    except InputError:
        pass  # not made yet, or cut off: make it again
    small = decimate(stored.mesh(), max_triangles)
    try:
        with atomic_file(cached) as temporary:
            write_ply(temporary, small)
    except WriteError:
        pass  # a read-only project: decimated again next time
    return small, full


def decimate(mesh, max_triangles: int):
    """``mesh`` (Open3D legacy) by vertex clustering at the finest voxel found that leaves at most ``max_triangles``.

    The first voxel is the one at which a surface of the mesh's area has ``max_triangles``
    triangles (two per voxel face); while that leaves too many, it grows by their square
    root. Vertex colours are averaged per voxel.
    """
    import open3d as o3d

    voxel = max(float(np.sqrt(2.0 * mesh.get_surface_area() / max_triangles)), 1e-6)
    while True:
        small = mesh.simplify_vertex_clustering(voxel, o3d.geometry.SimplificationContraction.Average)
        if len(small.triangles) <= max_triangles:
            return small
        voxel *= 1.02 * float(np.sqrt(len(small.triangles) / max_triangles))


def groundtruth_in_model_frame(groundtruth, timestamps: np.ndarray, poses: np.ndarray) -> np.ndarray | None:
    """True camera positions in the estimate's frame, anchored at the first pose both have (None if none match).

    Anchoring on one pose, not a least-squares fit, keeps drift visible and
    works for the straight paths of a robot, along which a fit cannot find the roll.
    """
    gt_index, est_index = associate(groundtruth.timestamps, timestamps)
    if not len(gt_index):
        return None
    model_from_truth = poses[est_index[0]] @ np.linalg.inv(groundtruth.poses[gt_index[0]])
    positions = groundtruth.poses[:, :3, 3]
    return transform_points(model_from_truth, positions)


def class_colors(project, run_name: str, stored: Reconstruction,
                 vertices: np.ndarray) -> tuple[np.ndarray, list[tuple[str, str]]]:
    """Per-vertex RGB by projected annotation class (grey where none), and the legend ``[(name, "#rrggbb")]``."""
    classes = project.classes()
    table = palette(classes)
    table[0] = UNLABELED_RGB
    labels = model_classes(project, run_name, stored, vertices.astype(np.float64))
    present = set(np.unique(labels).tolist())
    legend = [(c.name, c.color) for i, c in enumerate(classes) if i + 1 in present]
    if 0 in present:
        legend.append(("no label", "#%02x%02x%02x" % UNLABELED_RGB))
    return table[labels], legend


def camera_view(pose: np.ndarray, distance: float = 1.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Viewer camera at a recorded camera pose: (position, focal point ``distance`` ahead, view-up)."""
    position = pose[:3, 3]
    return position, position + distance * pose[:3, 2], -pose[:3, 1]


def overview_direction(preview: Preview) -> tuple[np.ndarray, np.ndarray]:
    """(direction from the scene towards the viewer, view-up) for a view from behind and above the cameras."""
    forward, up = preview.poses[:, :3, 2].mean(axis=0), -preview.poses[:, :3, 1].mean(axis=0)
    return -forward + 1.5 * up, up


def nearest_frame(previews: list[Preview], point) -> int | None:
    """Frame index of the camera position nearest to ``point`` on any of the previews' paths."""
    best, frame = np.inf, None
    for preview in previews:
        if len(preview.positions):
            distances = np.linalg.norm(preview.positions - np.asarray(point, dtype=np.float64), axis=1)
            k = int(np.argmin(distances))
            if distances[k] < best:
                best, frame = float(distances[k]), int(preview.frame_indices[k])
    return frame
