"""What tracking a run gives: per-frame reports, poses, the model, and the share of frames tracked.

A frame is *tracked* when it has a pose the checks accepted (status ``tracked``,
``recovered`` or ``relocalised``), *lost* otherwise. :class:`TrackedShare` turns
the statuses into the text the CLI, ``status.json`` and the 3D tab show; a model
into which no frame was integrated is an :class:`EmptyModelError`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from labeling.errors import BarnlabError
from reconstruction.tracker_config import TrackerConfig

STATUSES = ("tracked", "recovered", "relocalised", "lost")
STAGES = ("load", "mask", "raycast", "track", "relocalise", "integrate")
WARN_BELOW = 0.8  # a share of tracked frames below this gets a warning


class EmptyModelError(BarnlabError):
    """Tracking ended with nothing in the model; no result is written."""


@dataclass(frozen=True)
class TrackedShare:
    """How many of ``frames`` frames have an accepted pose (``tracked``) and how many were integrated."""

    frames: int
    tracked: int
    integrated: int

    @classmethod
    def of(cls, statuses: Sequence[str], integrated: Sequence[bool]) -> "TrackedShare":
        return cls(len(statuses), sum(s != "lost" for s in statuses), int(sum(bool(i) for i in integrated)))

    @property
    def lost(self) -> int:
        return self.frames - self.tracked

    @property
    def share(self) -> float:
        return self.tracked / self.frames if self.frames else 0.0

    @property
    def low(self) -> bool:
        return self.share < WARN_BELOW

    def text(self) -> str:
        """E.g. "tracked 35 of 120 frames (29 %); 85 lost"."""
        lost = f"; {self.lost} lost" if self.lost else ""
        return f"tracked {self.tracked} of {self.frames} frames ({100 * self.share:.0f} %){lost}"

    def warning(self) -> str:
        """A warning for a low share ("" when the share is fine)."""
        if not self.low:
            return ""
        return (f"warning: only {100 * self.share:.0f} % of the frames were tracked (below "
                f"{100 * WARN_BELOW:.0f} %); the model misses what the lost frames saw and may be misaligned")

    def as_dict(self) -> dict:
        return {"frames": self.frames, "tracked": self.tracked, "lost": self.lost, "integrated": self.integrated,
                "share": round(self.share, 4), "text": self.text(), "warning": self.warning()}


@dataclass
class FrameReport:
    """One frame's outcome: ``status`` in STATUSES, metrics of the accepted estimate, seconds per stage."""

    index: int
    timestamp: float
    status: str
    fitness: float = 0.0
    inlier_rmse: float = 0.0
    coverage: float = 1.0
    jump_translation: float = 0.0
    jump_rotation: float = 0.0
    masked_pixels: int = 0
    integrated: bool = False
    note: str = ""
    timings: dict[str, float] = field(default_factory=dict)


@dataclass
class TrackingResult:
    """Poses (N×4×4 world_from_camera) stamped with depth timestamps, per-frame reports, and the model."""

    timestamps: np.ndarray
    poses: np.ndarray
    frames: list[FrameReport]
    device: str
    config: TrackerConfig
    model: object | None = None  # open3d.t.pipelines.slam.Model
    growths: list = field(default_factory=list)  # reconstruction.model_capacity.Growth, one per hash-map growth

    @property
    def status(self) -> list[str]:
        return [f.status for f in self.frames]

    def trajectory(self):
        from labeling.trajectory import Trajectory

        return Trajectory(self.timestamps, self.poses)

    def stage_ms(self) -> dict[str, float]:
        """Mean milliseconds per frame for each stage and in total."""
        means = {s: 1000.0 * float(np.mean([f.timings.get(s, 0.0) for f in self.frames])) for s in STAGES}
        means["total"] = sum(means.values())
        return means

    def status_counts(self) -> dict[str, int]:
        return {s: self.status.count(s) for s in STATUSES}

    def share(self) -> TrackedShare:
        return TrackedShare.of(self.status, [f.integrated for f in self.frames])

    def require_model(self, run: str) -> None:
        """Raise :class:`EmptyModelError` (with the tracked share) when no frame was integrated."""
        share = self.share()
        if not share.integrated:
            raise EmptyModelError(f"run {run!r}: the model is empty, no frame was integrated ({share.text()}); "
                                  "nothing was written")


def extract_mesh(result: TrackingResult, weight_threshold: float = 3.0, legacy: bool = False):
    """Triangle mesh of the model (tensor geometry on the CPU, or legacy with ``legacy``)."""
    mesh = result.model.extract_trianglemesh(weight_threshold).cpu()
    return mesh.to_legacy() if legacy else mesh


def extract_points(result: TrackingResult, weight_threshold: float = 3.0, legacy: bool = False):
    """Surface point cloud of the model (tensor geometry on the CPU, or legacy with ``legacy``)."""
    points = result.model.extract_pointcloud(weight_threshold).cpu()
    return points.to_legacy() if legacy else points
