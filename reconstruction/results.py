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
from dataclasses import asdict, dataclass
from pathlib import Path

from labeling.atomic import atomic_folder, write_json
from labeling.errors import InputError
from reconstruction.ply import check_ply, write_ply
from reconstruction.tracking_result import EmptyModelError, TrackedShare, TrackingResult, extract_mesh, extract_points
from labeling.trajectory import Trajectory, read_tum, write_tum

FILES = ("trajectory.tum", "status.json", "mesh.ply", "points.ply")


def result_key(config: dict, mask_sources: list[str], frames: list[int] | None) -> str:
    """A short stable hash of the tracker config, the mask sources and the frame selection."""
    text = json.dumps({"config": config, "masks": mask_sources, "frames": frames}, sort_keys=True)
    return hashlib.sha1(text.encode()).hexdigest()[:12]


def cache_folder(project, run: str, key: str) -> Path:
    return project.cache_dir / "reconstructions" / run / key


def status_document(result: TrackingResult, run: str, mask_sources: list[str]) -> dict:
    """What ``status.json`` holds."""
    return {
        "run": run, "device": result.device, "config": result.config.as_dict(), "mask_sources": mask_sources,
        "created": time.time(), "frame_count": len(result.frames), "status_counts": result.status_counts(),
        "ms_per_frame": result.stage_ms(), "tracking": result.share().as_dict(),
        "frames": [asdict(f) for f in result.frames],
    }


def write_result(result: TrackingResult, folder: str | Path, run: str, mask_sources: list[str]) -> Path:
    """Write the four result files into ``folder`` atomically (replacing an older result there).

    Each file is verified (PLY counts and sizes read back); a failed write raises
    WriteError and leaves the older result as it was.
    """
    folder = Path(folder)
    with atomic_folder(folder) as staging:
        write_tum(staging / "trajectory.tum", result.trajectory())
        write_json(staging / "status.json", status_document(result, run, mask_sources), indent=1)
        # Surfaces seen fewer than three times are noise, unless fewer frames were integrated at all
        # (Open3D keeps the surface where the weight exceeds the threshold).
        weight = min(3.0, max(1, sum(f.integrated for f in result.frames)) - 0.5)
        mesh, points = extract_mesh(result, weight, legacy=True), extract_points(result, weight, legacy=True)
        if not (mesh.has_vertices() and points.has_points()):
            raise EmptyModelError(f"run {run!r}: the model has no surface ({result.share().text()}, "
                                  f"{weight:g}+ observations needed); nothing was written")
        write_ply(staging / "mesh.ply", mesh)
        write_ply(staging / "points.ply", points)
    return folder


@dataclass
class StoredResult:
    """A result folder read back: trajectory and status now, geometry on demand."""

    folder: Path
    trajectory: Trajectory
    status: dict

    def mesh(self):
        import open3d as o3d

        return o3d.io.read_triangle_mesh(str(self.folder / "mesh.ply"))

    def points(self):
        import open3d as o3d

        return o3d.io.read_point_cloud(str(self.folder / "points.ply"))

    def share(self) -> TrackedShare:
        """The share of frames tracked (also for results written before ``status.json`` held it)."""
        frames = self.status.get("frames", [])
        return TrackedShare.of([f["status"] for f in frames], [f.get("integrated", False) for f in frames])


def load_result(folder: str | Path) -> StoredResult:
    """Read a result folder written by :func:`write_result`, or raise InputError naming what is missing or cut off."""
    folder = Path(folder)
    missing = [name for name in FILES if not (folder / name).is_file()]
    if missing:
        raise InputError(folder, f"is not a complete reconstruction (missing {', '.join(missing)})")
    for name in ("mesh.ply", "points.ply"):
        check_ply(folder / name)
    try:
        status = json.loads((folder / "status.json").read_text())
    except json.JSONDecodeError as exc:
        raise InputError(folder / "status.json", f"is not valid JSON ({exc})") from None
    return StoredResult(folder, read_tum(folder / "trajectory.tum"), status)
