"""Reconstruction results on disk: trajectory, per-frame status, mesh and point cloud.

A result folder holds ``trajectory.tum`` (TUM format, depth timestamps),
``status.json`` (per-frame status, metrics and timings, device, config, mask
sources), ``mesh.ply`` and ``points.ply``. It is written into a temporary
sibling folder and renamed into place, so a folder is either complete or absent.
Without an explicit folder a result lives in the project's cache under
``reconstructions/<run>/<key>``, the key being a hash of everything that
determines the result, so the app reopens it instantly.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Sequence

import numpy as np

from labeling.atomic import atomic_folder, write_json
from labeling.errors import InputError
from labeling.trajectory import Trajectory, read_tum, write_tum
from reconstruction.ply import check_ply, write_ply
from reconstruction.tracker_config import TrackerConfig
from reconstruction.tracking_result import (EmptyModelError, FrameReport, TrackedRun, TrackingResult, extract_mesh,
                                            extract_points)

FILES = ("trajectory.tum", "status.json", "mesh.ply", "points.ply")


def result_key(config: dict, mask_sources: list[str], frames: list[int] | None) -> str:
    """A short stable hash of the tracker config, the mask sources and the frame selection."""
    text = json.dumps({"config": config, "masks": mask_sources, "frames": frames}, sort_keys=True)
    return hashlib.sha1(text.encode()).hexdigest()[:12]


def cache_folder(project, run: str, key: str) -> Path:
    return project.cache_dir / "reconstructions" / run / key


@dataclass
class Reconstruction(TrackedRun):
    """A run's reconstruction in its result folder: the same whether :func:`reconstruction.pipeline.reconstruct`
    just wrote it or :func:`load_result` read it back. The geometry is read from the folder on demand."""

    folder: Path
    run: str
    trajectory: Trajectory
    frames: list[FrameReport]
    device: str
    config: TrackerConfig
    mask_sources: list[str]
    created: float
    warnings: list[str] = field(default_factory=list)  # e.g. the model came close to its block budget

    @property
    def mesh_path(self) -> Path:
        return self.folder / "mesh.ply"

    @property
    def points_path(self) -> Path:
        return self.folder / "points.ply"

    def mesh(self):
        import open3d as o3d

        return o3d.io.read_triangle_mesh(str(self.mesh_path))

    def points(self):
        import open3d as o3d

        return o3d.io.read_point_cloud(str(self.points_path))

    def surface_points(self) -> np.ndarray:
        return np.asarray(self.points().points, dtype=np.float64)

    def document(self) -> dict:
        """What ``status.json`` holds."""
        return {
            "run": self.run, "device": self.device, "config": self.config.as_dict(),
            "mask_sources": self.mask_sources, "created": self.created, "warnings": self.warnings,
            "frame_count": len(self.frames), "status_counts": self.status_counts(), "ms_per_frame": self.stage_ms(),
            "tracking": self.share().as_dict(), "frames": [asdict(f) for f in self.frames],
        }

    @classmethod
    def from_document(cls, folder: Path, trajectory: Trajectory, document: dict) -> "Reconstruction":
        """The result that ``document`` (``status.json``) describes; keys that older versions did not write
        take their defaults."""
        reports = {f.name for f in fields(FrameReport)}
        settings = {f.name for f in fields(TrackerConfig)}
        written = document.get("config", {})
        config = {k: tuple(v) if isinstance(v, list) else v for k, v in written.items() if k in settings}
        if "raycast_correction" in written and "raycast" not in written:  # before the refined raycast
            config["raycast"] = "shifted" if written["raycast_correction"] else "plain"
        return cls(folder, document.get("run", folder.parent.name), trajectory,
                   [FrameReport(**{k: v for k, v in f.items() if k in reports}) for f in document.get("frames", [])],
                   document.get("device", ""), TrackerConfig(**config), list(document.get("mask_sources", [])),
                   float(document.get("created", 0.0)), list(document.get("warnings", [])))


def write_result(result: TrackingResult, folder: str | Path, run: str, warnings: Sequence[str] = ()) -> Reconstruction:
    """Write the four result files of ``result`` into ``folder`` atomically (replacing an older result there).

    Each file is verified (PLY counts and sizes read back); a failed write raises
    WriteError and leaves the older result as it was.
    """
    done = Reconstruction(Path(folder), run, result.trajectory, result.frames, result.device, result.config,
                          result.mask_sources, time.time(), list(warnings))
    with atomic_folder(done.folder) as staging:
        write_tum(staging / "trajectory.tum", done.trajectory)
        write_json(staging / "status.json", done.document(), indent=1)
        weight = result.surface_weight()
        mesh, points = extract_mesh(result, weight, legacy=True), extract_points(result, weight, legacy=True)
        if not (mesh.has_vertices() and points.has_points()):
            raise EmptyModelError(f"run {run!r}: the model has no surface ({result.share().text()}, "
                                  f"{weight:g}+ observations needed); nothing was written")
        write_ply(staging / "mesh.ply", mesh)
        write_ply(staging / "points.ply", points)
    return done


def load_result(folder: str | Path) -> Reconstruction:
    """Read a result folder written by :func:`write_result`, or raise InputError naming what is missing or cut off."""
    folder = Path(folder)
    missing = [name for name in FILES if not (folder / name).is_file()]
    if missing:
        raise InputError(folder, f"is not a complete reconstruction (missing {', '.join(missing)})")
    for name in ("mesh.ply", "points.ply"):
        check_ply(folder / name)
    path = folder / "status.json"
    try:
        document = json.loads(path.read_text())
        return Reconstruction.from_document(folder, read_tum(folder / "trajectory.tum"), document)
    except json.JSONDecodeError as exc:
        raise InputError(path, f"is not valid JSON ({exc})") from None
    except (AttributeError, KeyError, TypeError, ValueError) as exc:
        raise InputError(path, f"does not describe a reconstruction ({type(exc).__name__}: {exc})") from None
