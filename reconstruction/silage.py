"""Silage volume of a reconstruction, and the class of each model point, from the run's annotations.

The annotated frames' label maps (classes composited by priority,
:mod:`labeling.compositing`) are projected into the model with the
reconstruction's own estimated poses (:func:`reconstruction.class_projection.point_classes`);
the points labeled silage are then integrated above the floor fitted to the
rest (:func:`reconstruction.volume.silage_volume`). Class indices follow
:func:`labeling.compositing.class_indices`: 0 = no class, k = ``project.classes()[k - 1]``.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from labeling.compositing import class_indices, label_map
from labeling.errors import BarnlabError
from reconstruction.class_projection import LabeledView, classes_from_votes, point_votes
from reconstruction.tracking_result import TrackedRun
from reconstruction.volume import VolumeResult, silage_volume


def labeled_views(project, run_name: str, poses: dict[int, np.ndarray]) -> list[LabeledView]:
    """One view per annotated frame that has a pose: pose, depth in metres, composited label map.

    Images are undistorted like the tracker's input, so they match the model's
    pinhole projection.
    """
    from reconstruction.rgbd import undistorter_for

    run = project.run(run_name)
    undistorter = undistorter_for(run.intrinsics)
    classes = project.classes()
    shape = (run.intrinsics.height, run.intrinsics.width)
    views = []
    for index in project.labeled_frames(run_name):
        if index not in poses:
            continue
        frame = run.load(index)
        if frame.depth is None:
            continue
        labels = label_map(project.iter_annotations(run=run_name, frame_index=index), classes, shape)
        depth = frame.depth
        if undistorter is not None:  # nearest-neighbour resampling, as for depth
            depth, labels = undistorter.depth(depth), undistorter.depth(labels)
        views.append(LabeledView(poses[index], depth.astype(np.float32) / run.depth_scale, labels))
    return views


def model_classes(project, run_name: str, result: TrackedRun, points: np.ndarray, depth_tolerance: float = 0.05,
                  spread: float | None = None) -> np.ndarray:
    """Class index of each of ``points`` (N×3, model frame), voted by the annotated frames that see it.

    A view votes where the point lies within ``depth_tolerance`` metres of its
    measured depth (sensor noise plus pose error; occluders are further off).
    Points no view voted for (seen only between labeled frames, or at grazing
    angles) take the class of the nearest voted point within ``spread`` metres
    (default three voxels).
    """
    views = labeled_views(project, run_name, result.frame_poses())
    if not views:
        raise BarnlabError(f"run {run_name!r} has no annotated frame with a reconstructed pose; "
                           "label some frames of the reconstructed part first")
    votes = point_votes(points, views, project.run(run_name).intrinsics, len(project.classes()), depth_tolerance)
    classes = classes_from_votes(votes)
    voted = votes.sum(axis=1) > 0
    if voted.any() and not voted.all():
        radius = spread if spread is not None else 3.0 * result.config.voxel_size
        nearest, distance = _nearest(points[voted], points[~voted])
        classes[np.flatnonzero(~voted)[distance <= radius]] = classes[voted][nearest[distance <= radius]]
    return classes


def _nearest(dataset: np.ndarray, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index into ``dataset`` of each query's nearest point, and the distance to it.

    OpenCV's FLANN single k-d tree: exact and deterministic (the randomised trees
    drew from a shared random state, so the same model could get other classes),
    and unlike Open3D's NearestNeighborSearch safe on any thread (the app labels
    models on a worker thread).
    """
    import cv2

    index = cv2.flann_Index(np.ascontiguousarray(dataset, dtype=np.float32), {"algorithm": 4, "leaf_max_size": 10})
    nearest, squared = index.knnSearch(np.ascontiguousarray(queries, dtype=np.float32), 1, params={})
    return nearest[:, 0].astype(np.int64), np.sqrt(squared[:, 0])


def camera_positions(result: TrackedRun) -> np.ndarray:
    """K×3 positions of the result's cameras (lost frames left out) in recording order, model frame."""
    return np.array([pose[:3, 3] for pose in result.frame_poses().values()]).reshape(-1, 3)


def up_direction(result: TrackedRun) -> np.ndarray:
    """Mean up axis (-y of the camera frames) of the result's poses, in the model frame."""
    poses = np.array(list(result.frame_poses().values()))
    up = -poses[:, :3, 1].mean(axis=0)
    return up / np.linalg.norm(up)


def measure_silage(project, run_name: str, result: TrackedRun, classes: Sequence[str] = ("silage",),
                   voxel: float | None = None, points: np.ndarray | None = None) -> VolumeResult:
    """Volume of ``classes`` in the reconstruction ``result`` of ``run_name``, gridded at ``voxel`` metres.

    ``points`` defaults to the result's surface points; ``voxel`` to the result's voxel size.
    """
    index = class_indices(project.classes())
    unknown = [c for c in classes if c not in index]
    if unknown:
        raise BarnlabError(f"{project.label}: no class named {', '.join(unknown)} (classes: {', '.join(index)})")
    if points is None:
        points = result.surface_points()
    labels = model_classes(project, run_name, result, points)
    is_silage = np.isin(labels, [index[c] for c in classes])
    return silage_volume(points, is_silage, voxel or result.config.voxel_size, up=up_direction(result))


def write_height_map(volume: VolumeResult, path) -> None:
    """Save the height map image as PNG (rows along the alley), atomically."""
    from labeling.atomic import atomic_file, write_image

    with atomic_file(path) as temporary:
        write_image(temporary, volume.height_image()[..., ::-1])
