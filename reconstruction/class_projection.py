"""Carry 2D class labels into a 3D model: each model point votes with the labels it projects onto."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

import numpy as np

from labeling.projection import project_points, transform_points
from labeling.run import Intrinsics


@dataclass(frozen=True)
class LabeledView:
    """One frame that carries labels: its pose (world_from_camera), depth in metres and label map."""

    world_from_camera: np.ndarray
    depth_m: np.ndarray
    labels: np.ndarray  # H×W uint8, 0 = background, k = class index k


def point_classes(points: np.ndarray, views: Iterable[LabeledView], intrinsics: Intrinsics,
                  class_count: int, depth_tolerance: float = 0.03) -> np.ndarray:
    """Class index per point (0 where no view saw it with a label), by majority vote.

    A view votes for a point only where the point is in front of the camera,
    inside the image, and within ``depth_tolerance`` metres of the view's
    measured depth there, so occluded points get no vote.
    """
    return classes_from_votes(point_votes(points, views, intrinsics, class_count, depth_tolerance))


def classes_from_votes(votes: np.ndarray) -> np.ndarray:
    """Majority class of each row of :func:`point_votes` (0 unless the class votes outnumber background)."""
    labeled = votes[:, 1:].sum(axis=1) > votes[:, 0]
    result = np.zeros(len(votes), dtype=np.uint8)
    result[labeled] = 1 + np.argmax(votes[labeled, 1:], axis=1)
    return result


def point_votes(points: np.ndarray, views: Iterable[LabeledView], intrinsics: Intrinsics,
                class_count: int, depth_tolerance: float = 0.03) -> np.ndarray:
    """N×(class_count + 1) vote counts: how many views saw each point with label 0, 1, ... (see point_classes)."""
    votes = np.zeros((len(points), class_count + 1), dtype=np.int32)
    for view in views:
        local = transform_points(np.linalg.inv(view.world_from_camera), points)
        u, v, inside = project_points(local, intrinsics, view.labels.shape)
        index = np.flatnonzero(inside)
        measured = view.depth_m[v[index], u[index]]
        visible = index[(measured > 0) & (np.abs(measured - local[index, 2]) < depth_tolerance)]
        cells = visible * votes.shape[1] + view.labels[v[visible], u[visible]].astype(np.int64)
        votes += np.bincount(cells, minlength=votes.size).reshape(votes.shape).astype(np.int32)
    return votes
