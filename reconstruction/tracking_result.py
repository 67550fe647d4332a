"""What tracking a run gives: per-frame reports, poses, the model, and the share of frames tracked.

A frame is *tracked* when it has a pose the checks accepted (status ``tracked``,
``recovered`` or ``relocalised``), *lost* otherwise. :class:`TrackedShare` turns
the statuses into the text the CLI, ``status.json`` and the 3D tab show; a model
into which no frame was integrated is an :class:`EmptyModelError`.
:class:`TrackedRun` is what every result offers, whether fresh from the tracker
(:class:`TrackingResult`, the model in memory) or in its result folder
(:class:`reconstruction.results.Reconstruction`), so no caller asks which it has.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from labeling.errors import BarnlabError
from labeling.trajectory import Trajectory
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


class TrackedRun(ABC):
    """A tracked run: per-frame reports, the ``trajectory`` of their poses (depth timestamps), the device and
    config it ran with, the names of its mask sources, and the model's surface points."""

    frames: list[FrameReport]
    trajectory: Trajectory
    device: str
    config: TrackerConfig
    mask_sources: list[str]

    @abstractmethod
    def surface_points(self) -> np.ndarray:
        """N×3 float64 points of the model's surface (seen by :meth:`surface_weight` frames or more)."""

    @property
    def status(self) -> list[str]:
        return [f.status for f in self.frames]

    def stage_ms(self) -> dict[str, float]:
        """Mean milliseconds per frame for each stage and in total."""
        means = {s: 1000.0 * float(np.mean([f.timings.get(s, 0.0) for f in self.frames])) for s in STAGES}
        means["total"] = sum(means.values())
        return means

    def status_counts(self) -> dict[str, int]:
        return {s: self.status.count(s) for s in STATUSES}

    def share(self) -> TrackedShare:
        return TrackedShare.of(self.status, [f.integrated for f in self.frames])

    def surface_weight(self) -> float:
        """Surfaces seen fewer than three times are noise, unless fewer frames were integrated at all (Open3D
        keeps the surface where the weight exceeds this)."""
        return min(3.0, max(1, sum(f.integrated for f in self.frames)) - 0.5)

    def frame_poses(self) -> dict[int, np.ndarray]:
        """Frame index -> world_from_camera of every frame that was not lost."""
        return {f.index: pose for f, pose in zip(self.frames, self.trajectory.poses) if f.status != "lost"}

    def describe(self) -> str:
        """E.g. "6 frames on CPU:0: 6 tracked, 0 recovered, 0 relocalised, 0 lost; 812 ms/frame (raycast 10,
        track 300, integrate 100); masks: annotations(cow,nearest)"."""
        counts = ", ".join(f"{n} {s}" for s, n in self.status_counts().items())
        stages = self.stage_ms()
        per_stage = ", ".join(f"{s} {stages[s]:.0f}" for s in ("raycast", "track", "integrate"))
        return (f"{len(self.frames)} frames on {self.device}: {counts}; {stages['total']:.0f} ms/frame ({per_stage}); "
                f"masks: {', '.join(self.mask_sources) or 'none'}")


@dataclass
class TrackingResult(TrackedRun):
    """Poses (N×4×4 world_from_camera) stamped with depth timestamps, per-frame reports, and the model."""

    timestamps: np.ndarray
    poses: np.ndarray
    frames: list[FrameReport]
    device: str
    config: TrackerConfig
    model: object | None = None  # open3d.t.pipelines.slam.Model
    mask_sources: list[str] = field(default_factory=list)

    @property
    def trajectory(self) -> Trajectory:
        return Trajectory(self.timestamps, self.poses)

    def surface_points(self) -> np.ndarray:
        return extract_points(self, self.surface_weight()).point.positions.numpy().astype(np.float64)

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
