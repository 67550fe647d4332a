"""Trajectory accuracy as in the TUM RGB-D benchmark (Sturm et al., IROS 2012).

- Association: estimated and ground-truth poses are paired by nearest
  timestamps within ``max_difference`` seconds, one-to-one (closest pairs first).
- ATE: the estimate is aligned to the ground truth by the rigid motion
  (rotation and translation, no scale) that minimises the squared position
  error (Horn / Umeyama); ATE is the remaining position error.
- RPE: the error of relative motions between pose ``i`` and pose ``j``,
  ``(G_i^-1 G_j)^-1 (E_i^-1 E_j)``, over one frame and over one second; its
  translation in metres and its rotation angle in degrees. RPE needs no alignment.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from labeling.errors import BarnlabError
from labeling.trajectory import Trajectory

MAX_DIFFERENCE = 0.02
RPE_SECONDS = 1.0


@dataclass(frozen=True)
class ErrorStats:
    """Summary of per-pose (or per-pair) errors; NaN everywhere when ``count`` is 0."""

    rmse: float
    mean: float
    median: float
    max: float
    count: int

    @classmethod
    def of(cls, errors: np.ndarray) -> "ErrorStats":
        errors = np.asarray(errors, dtype=np.float64)
        if errors.size == 0:
            return cls(float("nan"), float("nan"), float("nan"), float("nan"), 0)
        return cls(float(np.sqrt(np.mean(errors ** 2))), float(np.mean(errors)), float(np.median(errors)),
                   float(np.max(errors)), int(errors.size))


@dataclass(frozen=True)
class EvaluationResult:
    """ATE (metres) and RPE per frame / per second (metres, degrees) of one estimate against ground truth."""

    matched: int
    estimate_poses: int
    groundtruth_poses: int
    ate: ErrorStats
    rpe_frame_translation: ErrorStats
    rpe_frame_rotation: ErrorStats
    rpe_second_translation: ErrorStats
    rpe_second_rotation: ErrorStats
    alignment: np.ndarray
    """4×4 rigid transform that maps the estimate's world onto the ground truth's."""

    def as_dict(self) -> dict:
        """Plain data for JSON (NaN becomes None)."""
        data = asdict(self)
        data["alignment"] = self.alignment.tolist()
        for value in data.values():
            if isinstance(value, dict):
                value.update({k: None for k, v in value.items() if isinstance(v, float) and np.isnan(v)})
        return data


def associate(first: np.ndarray, second: np.ndarray,
              max_difference: float = MAX_DIFFERENCE) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs ``(i, j)`` with ``|first[i] - second[j]| <= max_difference``, one-to-one,
    closest pairs chosen first (the TUM benchmark's ``associate.py``), sorted by ``i``."""
    first = np.asarray(first, dtype=np.float64)
    second = np.asarray(second, dtype=np.float64)
    order = np.argsort(second, kind="stable")
    sorted_second = second[order]
    # Candidates: every second[j] within the window of each first[i].
    low = np.searchsorted(sorted_second, first - max_difference, side="left")
    high = np.searchsorted(sorted_second, first + max_difference, side="right")
    rows = np.repeat(np.arange(len(first)), high - low)
    columns = np.concatenate([np.arange(a, b) for a, b in zip(low, high)]) if len(first) else np.zeros(0, int)
    columns = columns.astype(int)
    differences = np.abs(first[rows] - sorted_second[columns])
    keep = differences <= max_difference
    rows, columns, differences = rows[keep], columns[keep], differences[keep]
    used_first = np.zeros(len(first), bool)
    used_second = np.zeros(len(second), bool)
    pairs = []
    for k in np.lexsort((columns, rows, differences)):
        i, j = rows[k], columns[k]
        if not used_first[i] and not used_second[j]:
            used_first[i] = used_second[j] = True
            pairs.append((i, order[j]))
    pairs.sort()
    if not pairs:
        return np.zeros(0, int), np.zeros(0, int)
    a, b = np.array(pairs).T
    return a, b


def align_rigid(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """4×4 rigid transform ``T`` minimising ``sum |T source_k - target_k|^2`` for (N, 3) points (Umeyama, no scale)."""
    source_mean, target_mean = source.mean(axis=0), target.mean(axis=0)
    covariance = (target - target_mean).T @ (source - source_mean) / len(source)
    u, _, vt = np.linalg.svd(covariance)
    reflection = np.eye(3)
    if np.linalg.det(u) * np.linalg.det(vt) < 0:
        reflection[2, 2] = -1.0
    transform = np.eye(4)
    transform[:3, :3] = u @ reflection @ vt
    transform[:3, 3] = target_mean - transform[:3, :3] @ source_mean
    return transform


def rotation_angles(rotations: np.ndarray) -> np.ndarray:
    """Angles in radians of (N, 3, 3) rotation matrices (accurate for small angles too)."""
    r = rotations
    axis = np.stack([r[:, 2, 1] - r[:, 1, 2], r[:, 0, 2] - r[:, 2, 0], r[:, 1, 0] - r[:, 0, 1]], axis=-1)
    return np.arctan2(np.linalg.norm(axis, axis=-1), np.trace(r, axis1=1, axis2=2) - 1.0)


def relative_errors(groundtruth: np.ndarray, estimate: np.ndarray, i: np.ndarray,
                    j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Translation (m) and rotation (deg) errors of the relative motions from pose ``i`` to pose ``j``."""
    truth = np.linalg.inv(groundtruth[i]) @ groundtruth[j]
    estimated = np.linalg.inv(estimate[i]) @ estimate[j]
    error = np.linalg.inv(truth) @ estimated
    return np.linalg.norm(error[:, :3, 3], axis=-1), np.degrees(rotation_angles(error[:, :3, :3]))


def second_pairs(timestamps: np.ndarray, seconds: float, tolerance: float) -> tuple[np.ndarray, np.ndarray]:
    """Pairs ``(i, j)`` where ``timestamps[j]`` is the one closest to ``timestamps[i] + seconds``,
    kept when it is within ``tolerance`` of it."""
    goal = timestamps + seconds
    j = np.clip(np.searchsorted(timestamps, goal), 1, max(len(timestamps) - 1, 1))
    j = np.where(np.abs(timestamps[j - 1] - goal) <= np.abs(timestamps[j] - goal), j - 1, j)
    keep = (np.abs(timestamps[j] - goal) <= tolerance) & (j > np.arange(len(timestamps)))
    return np.flatnonzero(keep), j[keep]


def evaluate(groundtruth: Trajectory, estimate: Trajectory,
             max_difference: float = MAX_DIFFERENCE) -> EvaluationResult:
    """ATE and RPE of ``estimate`` against ``groundtruth``; raise BarnlabError when fewer than 3 poses match."""
    gt_index, est_index = associate(groundtruth.timestamps, estimate.timestamps, max_difference)
    if len(gt_index) < 3:
        raise BarnlabError(
            f"only {len(gt_index)} of {len(estimate)} estimated poses have a ground-truth pose within "
            f"{max_difference} s (estimate spans {_span(estimate)}, ground truth {_span(groundtruth)}); "
            "at least 3 are needed")
    truth = groundtruth.poses[gt_index]
    estimated = estimate.poses[est_index]
    alignment = align_rigid(estimated[:, :3, 3], truth[:, :3, 3])
    aligned = alignment[:3, :3] @ estimated[:, :3, 3].T + alignment[:3, 3:4]
    ate = np.linalg.norm(aligned.T - truth[:, :3, 3], axis=-1)
    consecutive = np.arange(len(est_index) - 1)
    frame_t, frame_r = relative_errors(truth, estimated, consecutive, consecutive + 1)
    i, j = second_pairs(estimate.timestamps[est_index], RPE_SECONDS, max_difference)
    second_t, second_r = relative_errors(truth, estimated, i, j)
    return EvaluationResult(
        matched=len(gt_index), estimate_poses=len(estimate), groundtruth_poses=len(groundtruth),
        ate=ErrorStats.of(ate),
        rpe_frame_translation=ErrorStats.of(frame_t), rpe_frame_rotation=ErrorStats.of(frame_r),
        rpe_second_translation=ErrorStats.of(second_t), rpe_second_rotation=ErrorStats.of(second_r),
        alignment=alignment)


def _span(trajectory: Trajectory) -> str:
    if len(trajectory) == 0:
        return "no time (it is empty)"
    return f"{trajectory.timestamps[0]:.3f}..{trajectory.timestamps[-1]:.3f}"
